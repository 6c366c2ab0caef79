"""In-process position-mode step for an underactuated hull: path -> moving setpoint -> steering -> plant.

What ``guidance-service`` in ``setpoint_mode = "position"`` and ``sil-vessel``'s GUIDED steering
do over MAVLink, in one pure step (the thrust-mode step of section 6.1 is
:func:`~guidance_service.sim.closed_loop.closed_loop_step`; an underactuated vessel cannot run it):

1. the reference ``p_d(s)`` with the speed assignment ``v_s`` (3.4)
   (:func:`~guidance_service.control.backstepping.assign_speed`), slowed by the leash:
   ``s_dot = v_s * leash(|p - p_d(s)|)`` (1 within ``leash_m``, falling linearly to 0 at twice it,
   as the daemon's position mode);
2. the setpoint ``(p_d(s), p_d^s(s) s_dot)`` (position and velocity, NED), steered by
   :func:`~guidance_service.control.steering.steer` (heading and speed, differential thrust);
3. the allocator distributes ``tau = (X, 0, N)``; the plant (4.2), in a current and wind the
   relative-velocity model, is driven by the achieved ``tau`` over ``dt`` (RK4);
   ``s <- clamp(s + s_dot dt, 0, s_end)``.

The record's ``V2`` is 0 (no Lyapunov function in position mode).
"""

from __future__ import annotations

import math

from guidance_service.control.backstepping import assign_speed
from guidance_service.control.params import ControllerParams
from guidance_service.control.steering import SteeringParams, steer
from guidance_service.models.cse1 import Cse1Model, VesselState
from guidance_service.models.environment import Flow
from guidance_service.models.integrators import rk4_step, rk4_step_env
from guidance_service.sim.closed_loop import Allocator, PathLike, StepRecord

#: the daemon's default ``control.position_leash_m`` [m]
POSITION_LEASH_M = 1.0


def leash(error_m: float, leash_m: float) -> float:
    """1 within ``leash_m`` of the reference, falling linearly to 0 at ``2 leash_m``."""
    if error_m <= leash_m:
        return 1.0
    return max(0.0, 2.0 - error_m / leash_m)


def position_step(
    state: VesselState,
    sigma: float,
    path: PathLike,
    model: Cse1Model,
    allocator: Allocator,
    params: ControllerParams,
    steering: SteeringParams,
    max_speed_mps: float,
    max_yaw_rate_rps: float,
    dt_s: float,
    t_s: float = 0.0,
    leash_m: float = POSITION_LEASH_M,
    plant: Cse1Model | None = None,
    flow: Flow | None = None,
) -> tuple[VesselState, float, StepRecord]:
    """One position-mode step (module docstring). Returns ``(state(t+dt), s(t+dt), record)``.
    ``plant``: the simulated hull when it differs from ``model`` (plant mismatch); ``flow``: the
    current and wind over the step (the relative-velocity model of ``rk4_step_env``)."""
    smp = path.sample(sigma)
    spd = assign_speed(smp, path.end_sigma, t_s, params)
    err = math.hypot(state.north_m - smp.north_m, state.east_m - smp.east_m)
    sd = spd.v_s * leash(err, leash_m)
    xs, ys, _ = smp.d1
    cmd = steer(
        steering, model, state, smp.north_m, smp.east_m, xs * sd, ys * sd, smp.heading_rad,
        max_speed_mps, max_yaw_rate_rps,
    )  # fmt: skip
    alloc = allocator.allocate(cmd.tau)
    tau = alloc.tau_achieved
    hull = plant if plant is not None else model
    if flow is None:
        new_state = rk4_step(hull, state, tau, dt_s)
    else:
        new_state = rk4_step_env(hull, state, tau, dt_s, flow)
    new_sigma = min(max(sigma + sd * dt_s, 0.0), path.end_sigma)
    rec = StepRecord(
        t_s,
        state,
        sigma,
        smp.north_m,
        smp.east_m,
        smp.heading_rad,
        cmd.tau,
        tau,
        sd,
        spd.v_s,
        err,
        0.0,
        alloc.saturated,
        alloc.solver,
        alloc.fallback,
    )
    return new_state, new_sigma, rec
