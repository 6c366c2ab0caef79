"""The SIL autopilot's onboard dynamic-positioning / heading controller (GUIDED and HOLD). Pure.

Not from the thesis (which controls the vessel along paths, section 6.1); this is the simple
controller a DP autopilot would run to hold or follow a position/velocity/heading setpoint.
It is a cascade of proportional loops with model feed-forward, per axis:

* position loop (NED): ``v_d = v_ff + sat(k_pos e_p, max_speed)``, ``e_p = p_ref - p``, with
  ``sat`` limiting the vector's norm; velocity-only references skip it (``v_d = v_ff``);
* heading loop: ``r_d = r_ff + sat(k_psi angle_diff(psi_ref, psi), max_yaw_rate)``; a
  rate-only reference uses ``r_d = r_ff``;
* velocity loop (BODY): ``nu_d = (R(psi)^T v_d, r_d)`` and
  ``tau = M K_v (nu_d - nu) + D nu_d``, ``K_v = diag(k_vel, k_vel, k_r)``, with M (4.6) and
  D (4.8) of the CSE1 model; the ``D nu_d`` feed-forward removes the steady-state velocity
  error of the linear damping (Coriolis (4.7) is not compensated).

Neglecting coupling, each translational axis is ``e'' + k_vel e' + k_vel k_pos e = 0`` and the
heading ``e'' + k_r e' + k_r k_psi e = 0``: with the defaults (``k_pos = 0.2``, ``k_vel = 0.8``,
``k_psi = 0.5``, ``k_r = 2``) both are critically damped, natural frequencies 0.4 and 1 rad/s.
Finally each component of ``tau`` is clipped to the vessel's maximum generalised force on that
axis (``max_generalised_forces``); the allocator then distributes it over the thrusters.

A position with a velocity is a moving reference: ``p_ref(t) = p + v (t - t_setpoint)``.

An underactuated profile (``actuation = "underactuated"``, the Otter: no sway force) is not
station-kept by this cascade but steered like ArduPilot Rover (heading and speed towards the
reference, loitering bow-on at a still one: :func:`guidance_service.control.steering.steer`,
gains ``[steering]``, speed and turn-rate limits from the profile); its ``tau`` has ``Y = 0``
and is not clipped here (the allocator keeps the propellers within their limits). A velocity-
or heading-only reference is steered from where the vessel is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guidance_service.control.steering import SteeringParams, steer
from guidance_service.frames import angle_diff, ned_to_body
from guidance_service.models.cse1 import Cse1Model, VesselState
from sil_vessel.autopilot import GuidedTarget, HoldPoint
from sil_vessel.config import StationKeepingConfig

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Reference:
    """What the controller tracks at one instant (NED position/velocity, heading, yaw rate)."""

    north_m: float | None
    east_m: float | None
    vel_north_mps: float
    vel_east_mps: float
    heading_rad: float | None
    yaw_rate_rps: float


def reference_from_target(target: GuidedTarget, now_s: float) -> Reference:
    """The reference of a GUIDED target at ``now_s`` (position extrapolated with its velocity)."""
    north, east = target.north_m, target.east_m
    if north is not None and east is not None:
        dt = max(0.0, now_s - target.time_s)
        north += target.vel_north_mps * dt
        east += target.vel_east_mps * dt
    return Reference(
        north, east, target.vel_north_mps, target.vel_east_mps, target.heading_rad, target.yaw_rate_rps
    )


#: goto: a bearing error beyond this turns the vessel on the spot before it drives [rad]
TURN_FIRST_RAD = math.pi / 4


def reference_toward(north_m: float, east_m: float, state: VesselState, radius_m: float) -> Reference:
    """Drive to a point (goto, RTL, AUTO waypoints). Farther than ``radius_m``: the bow on the
    bearing ``chi = atan2(e_east, e_north)``; while ``|chi - psi| > TURN_FIRST_RAD`` the vessel
    turns on the spot (velocity reference zero, no position loop), else the position loop drives
    it there. Within ``radius_m``: the position loop only, no heading loop (the yaw rate is
    damped to zero). Turning first keeps the saturated yaw moment from being spent against the
    sway damping, which otherwise makes a 180 deg goto circle."""
    dn, de = north_m - state.north_m, east_m - state.east_m
    if math.hypot(dn, de) <= radius_m:
        return Reference(north_m, east_m, 0.0, 0.0, None, 0.0)
    bearing = math.atan2(de, dn)
    if abs(angle_diff(bearing, state.heading_rad)) > TURN_FIRST_RAD:
        return Reference(None, None, 0.0, 0.0, bearing, 0.0)
    return Reference(north_m, east_m, 0.0, 0.0, bearing, 0.0)


def reference_from_hold(hold: HoldPoint) -> Reference:
    """Station keeping at a held pose."""
    return Reference(hold.north_m, hold.east_m, 0.0, 0.0, hold.heading_rad, 0.0)


def _clip(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)


@dataclass(frozen=True, slots=True)
class Underactuated:
    """How an underactuated hull is steered: the gains and the profile's speed and turn-rate limits."""

    steering: SteeringParams
    max_speed_mps: float
    max_yaw_rate_rps: float


@dataclass(frozen=True, slots=True)
class StationKeeper:
    """The cascaded DP controller of the module docstring, for one model and force envelope;
    with ``underactuated`` set, the Rover-style steering instead."""

    params: StationKeepingConfig
    model: Cse1Model
    tau_max: Vec3
    underactuated: Underactuated | None = None

    def __post_init__(self) -> None:
        if self.underactuated is not None:
            return
        if len(self.tau_max) != 3 or not all(math.isfinite(t) and t > 0.0 for t in self.tau_max):
            raise ValueError(f"tau_max must be three positive finite numbers, got {self.tau_max!r}")

    def desired_velocity(self, ref: Reference, state: VesselState) -> Vec3:
        """``nu_d = (u_d, v_d, r_d)`` in BODY from the position and heading loops."""
        p = self.params
        vn, ve = ref.vel_north_mps, ref.vel_east_mps
        if ref.north_m is not None and ref.east_m is not None:
            cn = p.position_gain_1ps * (ref.north_m - state.north_m)
            ce = p.position_gain_1ps * (ref.east_m - state.east_m)
            mag = math.hypot(cn, ce)
            if mag > p.max_speed_mps:
                s = p.max_speed_mps / mag
                cn *= s
                ce *= s
            vn += cn
            ve += ce
        r_d = ref.yaw_rate_rps
        if ref.heading_rad is not None:
            r_d += _clip(
                p.heading_gain_1ps * angle_diff(ref.heading_rad, state.heading_rad), p.max_yaw_rate_rps
            )
        u_d, v_d = ned_to_body(vn, ve, state.heading_rad)
        return (u_d, v_d, r_d)

    def tau(self, ref: Reference, state: VesselState) -> Vec3:
        """``tau = clip(M K_v (nu_d - nu) + D nu_d, tau_max)`` (see the module docstring); for an
        underactuated hull the steering's ``(X, 0, N)``."""
        ua = self.underactuated
        if ua is not None:
            north, east = ref.north_m, ref.east_m
            if north is None or east is None:
                north, east = state.north_m, state.east_m
            return steer(
                ua.steering, self.model, state, north, east, ref.vel_north_mps, ref.vel_east_mps,
                ref.heading_rad, ua.max_speed_mps, ua.max_yaw_rate_rps,
            ).tau  # fmt: skip
        m = self.model
        kv = self.params.velocity_gain_1ps
        kr = self.params.yaw_rate_gain_1ps
        u_d, v_d, r_d = self.desired_velocity(ref, state)
        a_u = kv * (u_d - state.surge_mps)
        a_v = kv * (v_d - state.sway_mps)
        a_r = kr * (r_d - state.yaw_rate_rps)
        X = m.m11 * a_u + m.d11 * u_d
        Y = m.m22 * a_v + m.m23 * a_r + m.d22 * v_d + m.d23 * r_d
        N = m.m23 * a_v + m.m33 * a_r + m.d32 * v_d + m.d33 * r_d
        xm, ym, nm = self.tau_max
        return (_clip(X, xm), _clip(Y, ym), _clip(N, nm))
