"""Heading-and-speed steering of an underactuated hull (no sway force), as ArduPilot Rover does. Pure.

ArduPilot Rover in GUIDED drives a boat to a position target with its waypoint navigation: a
desired heading towards the target, a desired speed that falls with the distance to it, and two
inner loops, a turn-rate controller (steering) and a speed controller (throttle); once at the
target a boat loiters, pointing its bow at the point and driving forward or astern. This module
is that structure for the 3-DOF model (4.2) with differential thrust (only X and N):

* target point: ``p_t = p_ref + v_ref T_la`` (``T_la = lookahead_s``; a moving reference is
  chased a little ahead of itself; Rover ignores the velocity of a position target, here it is
  the speed feed-forward ``U_ff = |v_ref|``);
* navigation (``|p_t - p| > loiter_radius_m`` or a moving reference): desired course
  ``chi_d = atan2(e_E, e_N)`` of ``e = p_t - p``, steered as the heading ``psi_d = chi_d - beta``
  with the drift angle ``beta = atan2(v, u)`` of the velocity over ground (clipped to
  ``max_drift_deg``; only above 0.1 m/s surge), so a current across the track is crabbed into;
  the bearing terms below use ``chi_d``; desired speed
  ``u_d = sat(U_ff + k_pos e_a, 0, u_max) max(0, cos(psi_d - psi))`` with ``e_a`` the distance to
  ``p_ref`` along ``psi_d`` (speed from distance; slower while the bow is off the bearing, as
  Rover slows in turns);
* loiter (a still reference within ``loiter_radius_m``): the bow points at the point while it is
  farther than ``loiter_deadband_m``, else the reference heading (or the present one) is kept;
  ``u_d = sat(k_pos d cos(psi_t - psi), -u_max, u_max)`` with ``psi_t`` the bearing to the point,
  so the hull creeps forward or astern onto it;
* turn rate: ``r_d = sat(k_psi (psi_d - psi), r_max)`` (``r_max`` the profile's turning ability),
  ``N = m33 k_r (r_d - r) + d33 r_d + c_N(nu) + d32 v``; speed:
  ``X = m11 k_u (u_d - u) + d11 u_d + c_X(nu)``; ``Y = 0``. ``c_X = -(m22 v + m23 r) r`` and
  ``c_N = (m22 - m11) u v + m23 u r`` are the rows of ``C(nu) nu`` (4.7) at the measured velocity:
  the Munk moment ``(m22 - m11) u v`` makes a slender hull directionally unstable (for the Otter
  at 1 m/s it outweighs ``m33 k_r``), so it is cancelled rather than fought by the rate loop.

Neglecting the sway coupling, heading obeys ``e'' + k_r e' + k_r k_psi e = 0`` and surge
``e' + k_u e = 0``: with ``k_r = 4 k_psi`` the heading loop is critically damped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guidance_service.frames import angle_diff
from guidance_service.models.cse1 import Cse1Model, VesselState
from guidance_service.params.schema import field_spec

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class SteeringParams:
    """Gains of :func:`steer` (``[station_keeping]`` of sil-vessel for an underactuated profile)."""

    position_gain_1ps: float = field_spec(0.5, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_pos")
    speed_gain_1ps: float = field_spec(1.0, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_u")
    heading_gain_1ps: float = field_spec(0.5, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_psi")
    yaw_rate_gain_1ps: float = field_spec(2.0, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_r")
    lookahead_s: float = field_spec(
        2.0, lo=0.0, hi=60.0, unit="s", doc="T_la: a moving reference is chased this far ahead"
    )
    loiter_radius_m: float = field_spec(
        1.0, lo=0.0, lo_open=True, hi=1000.0, unit="m", doc="a still reference this close: loiter at it"
    )
    loiter_deadband_m: float = field_spec(
        0.2, lo=0.0, hi=1000.0, unit="m", doc="loitering this close: keep the heading instead of pointing"
    )
    max_drift_deg: float = field_spec(
        30.0, lo=0.0, hi=60.0, unit="deg",
        doc="navigating: heading = bearing - drift angle (course over ground), |drift| up to this (0: off)",
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class SteeringCommand:
    """What :func:`steer` decided: desired heading, speed and yaw rate, and ``tau = (X, 0, N)``."""

    heading_rad: float
    speed_mps: float
    yaw_rate_rps: float
    tau: Vec3
    loiter: bool


def _sat(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def steer(
    params: SteeringParams,
    model: Cse1Model,
    state: VesselState,
    north_m: float,
    east_m: float,
    vel_north_mps: float,
    vel_east_mps: float,
    heading_rad: float | None,
    max_speed_mps: float,
    max_yaw_rate_rps: float,
) -> SteeringCommand:
    """Heading and speed towards the reference ``(north_m, east_m)`` moving at ``(vel_north_mps,
    vel_east_mps)`` (module docstring); ``heading_rad`` is only used when loitering on the point."""
    p = params
    psi = state.heading_rad
    u_ff = math.hypot(vel_north_mps, vel_east_mps)
    tn = north_m + vel_north_mps * p.lookahead_s
    te = east_m + vel_east_mps * p.lookahead_s
    dn, de = tn - state.north_m, te - state.east_m
    dist = math.hypot(dn, de)
    loiter = u_ff == 0.0 and dist <= p.loiter_radius_m
    if not loiter:
        psi_d = math.atan2(de, dn)
        cn, ce = math.cos(psi_d), math.sin(psi_d)
        lim = math.radians(p.max_drift_deg)
        if lim > 0.0 and state.surge_mps > 0.1:  # course, not heading: cancel the drift of a current
            psi_d -= _sat(math.atan2(state.sway_mps, state.surge_mps), -lim, lim)
        along = (north_m - state.north_m) * cn + (east_m - state.east_m) * ce
        u_d = _sat(u_ff + p.position_gain_1ps * along, 0.0, max_speed_mps)
        u_d *= max(0.0, math.cos(angle_diff(psi_d, psi)))
    else:
        bearing = math.atan2(de, dn) if dist > 0.0 else psi
        keep = heading_rad if heading_rad is not None else psi
        psi_d = bearing if dist > p.loiter_deadband_m else keep
        u_d = _sat(
            p.position_gain_1ps * dist * math.cos(angle_diff(bearing, psi)), -max_speed_mps, max_speed_mps
        )
    r_d = _sat(p.heading_gain_1ps * angle_diff(psi_d, psi), -max_yaw_rate_rps, max_yaw_rate_rps)
    m = model
    u, v, r = state.surge_mps, state.sway_mps, state.yaw_rate_rps
    c_x = -(m.m22 * v + m.m23 * r) * r
    c_n = (m.m22 - m.m11) * u * v + m.m23 * u * r
    X = m.m11 * p.speed_gain_1ps * (u_d - u) + m.d11 * u_d + c_x
    N = m.m33 * p.yaw_rate_gain_1ps * (r_d - r) + m.d33 * r_d + c_n + m.d32 * v
    return SteeringCommand(psi_d, u_d, r_d, (X, 0.0, N), loiter)
