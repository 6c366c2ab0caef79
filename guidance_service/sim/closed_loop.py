"""In-process closed loop: path -> controller (6.13) -> thrust allocation (6.2) -> plant (4.2).

One control step (:func:`closed_loop_step`), at the current time ``t`` with the vessel state
``x(t)`` and path variable ``s(t)``:

1. ``eta_d(s)`` and its s-derivatives from the path; speed assignment ``v_s(t, s)``
   (:func:`~guidance_service.control.backstepping.assign_speed`);
2. the control law (6.13) and update law (6.10)
   (:func:`~guidance_service.control.backstepping.control_law`) give ``tau`` and ``s_dot``;
3. the allocator distributes ``tau``; the plant is driven by the **achieved**
   ``tau = B f`` of the allocation (what the thrusters can deliver), held over the step;
4. the plant (4.2) is integrated by RK4 over ``dt``; ``s`` by forward Euler
   (``s <- clamp(s + s_dot dt, 0, s_end)``), which is what a digital implementation of the
   update law does.

In a current or wind (``flow``) the plant is the relative-velocity model
(:func:`~guidance_service.models.integrators.rk4_step_env`), and the simulated plant may be
another model than the controller's (``plant``, :mod:`guidance_service.models.mismatch`); with
neither the step is exactly today's (4.2). With ``disturbance_estimate`` on, the controller's
estimate ``b_hat`` is carried from step to step: the record's ``next_bias``
(forward Euler, clipped to ``+-disturbance_max``; :mod:`guidance_service.control.backstepping`).

The path is an argument of every step, so a caller (scenario runner, daemon) may replace or
extend it between steps: ``s`` is the global path variable of the path passed in.
:func:`guidance_step` is steps 1-3 alone, for a caller that measures the state instead of
simulating it (the daemon); :func:`run_follow` is the plain loop over a fixed path until
arrival or a time limit.

Everything here is pure: no I/O, no clocks; progress reporting is a caller-supplied callback.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from guidance_service.allocation.result import AllocationResult
from guidance_service.control.backstepping import (
    ControlOutput,
    assign_speed,
    check_gains,
    control_law,
    next_bias,
)
from guidance_service.control.params import DEFAULT_CONTROLLER, ControllerParams
from guidance_service.models.cse1 import CSE1_MODEL, Cse1Model, VesselState
from guidance_service.models.environment import Flow
from guidance_service.models.integrators import rk4_step, rk4_step_env
from guidance_service.params.schema import field_spec
from guidance_service.paths.bezier import PathSample

Vec3 = tuple[float, float, float]


class PathLike(Protocol):
    """What the loop needs from a path: the global path variable's end and a sample there."""

    @property
    def end_sigma(self) -> float: ...

    def sample(self, sigma: float) -> PathSample: ...


class Allocator(Protocol):
    """A thrust allocator (section 6.2): ``allocate(tau) -> AllocationResult``."""

    def allocate(self, tau: Vec3) -> AllocationResult: ...


@dataclass(frozen=True, slots=True)
class FollowParams:
    """Closed-loop simulation settings and the controller's parameters."""

    dt_s: float = field_spec(0.01, lo=1e-4, hi=0.5, unit="s", doc="control step (100 Hz); plant RK4 step")
    plant_substeps: int = field_spec(1, lo=1, hi=100, doc="RK4 plant steps per control step")
    max_time_s: float = field_spec(600.0, lo=0.0, lo_open=True, hi=1e6, unit="s", doc="time limit")
    arrival_radius_m: float = field_spec(
        0.1, lo=0.0, lo_open=True, hi=100.0, unit="m", doc="arrived: s at its end and this close to it"
    )
    record_interval_s: float = field_spec(
        0.05, lo=0.0, hi=10.0, unit="s", doc="keep a StepRecord this often (0: every step)"
    )
    settle_time_s: float = field_spec(
        10.0, lo=0.0, hi=1e6, unit="s", doc="tracking-error statistics start after this"
    )
    control: ControllerParams = field_spec(DEFAULT_CONTROLLER, doc="controller (section 6.1)")


@dataclass(frozen=True, slots=True)
class StepRecord:
    """One control step: the state at ``t_s`` and what was decided and applied over ``[t, t+dt]``."""

    t_s: float
    state: VesselState
    sigma: float
    north_d_m: float
    east_d_m: float
    heading_d_rad: float
    tau_commanded: Vec3
    tau_achieved: Vec3
    sigma_dot: float
    v_s: float
    tracking_error_m: float
    """``|p - p_d(s)|``."""
    V2: float
    saturated: bool
    solver: str
    fallback: bool
    cross_track_error_m: float = 0.0
    """Signed distance of ``p`` from the path's tangent line at ``p_d(s)`` (positive: to starboard)."""
    next_bias: Vec3 = (0.0, 0.0, 0.0)
    """The disturbance estimate ``b_hat`` for the next step (zero when it is off)."""


_ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class GuidanceStep:
    """Controller and allocator output for one step, without the plant (what a daemon sends)."""

    sample: PathSample
    """``eta_d(s)`` and its s-derivatives at the step's ``s``."""
    control: ControlOutput
    allocation: AllocationResult
    next_sigma: float
    """``clamp(s + s_dot dt, 0, s_end)``."""


def guidance_step(
    state: VesselState,
    sigma: float,
    path: PathLike,
    model: Cse1Model,
    allocator: Allocator,
    params: ControllerParams,
    dt_s: float,
    t_s: float = 0.0,
    bias: Vec3 | None = None,
) -> GuidanceStep:
    """Steps 1-3 of the module docstring for a measured ``state``: control law, allocation, next ``s``.

    ``bias`` is the disturbance estimate (used with ``params.disturbance_estimate``)."""
    end = path.end_sigma
    smp = path.sample(sigma)
    out = control_law(model, state.eta, state.nu, smp, assign_speed(smp, end, t_s, params), params, bias)
    alloc = allocator.allocate(out.tau)
    new_sigma = sigma + out.sigma_dot * dt_s
    if new_sigma > end:
        new_sigma = end
    elif new_sigma < 0.0:
        new_sigma = 0.0
    return GuidanceStep(smp, out, alloc, new_sigma)


def closed_loop_step(
    state: VesselState,
    sigma: float,
    path: PathLike,
    model: Cse1Model,
    allocator: Allocator,
    params: ControllerParams,
    dt_s: float,
    t_s: float = 0.0,
    plant_substeps: int = 1,
    *,
    plant: Cse1Model | None = None,
    flow: Flow | None = None,
    bias: Vec3 | None = None,
) -> tuple[VesselState, float, StepRecord]:
    """One control step (module docstring). Returns ``(state(t+dt), s(t+dt), record of step)``.

    ``plant``: the simulated model (default ``model``, the controller's); ``flow``: current and
    wind held over the step (None: still water); ``bias``: the disturbance estimate ``b_hat``
    (the previous record's ``next_bias``)."""
    g = guidance_step(state, sigma, path, model, allocator, params, dt_s, t_s, bias)
    smp = g.sample
    out = g.control
    alloc = g.allocation
    tau = alloc.tau_achieved
    pm = model if plant is None else plant
    if flow is None:
        if plant_substeps == 1:
            new_state = rk4_step(pm, state, tau, dt_s)
        else:
            new_state = state
            h = dt_s / plant_substeps
            for _ in range(plant_substeps):
                new_state = rk4_step(pm, new_state, tau, h)
    else:
        new_state = state
        h = dt_s / plant_substeps
        for _ in range(plant_substeps):
            new_state = rk4_step_env(pm, new_state, tau, h, flow)
    new_sigma = g.next_sigma
    if params.disturbance_estimate:
        nb = next_bias(bias if bias is not None else _ZERO3, out.bias_dot, dt_s, params)
    else:
        nb = _ZERO3
    en = state.north_m - smp.north_m
    ee = state.east_m - smp.east_m
    xs, ys, _ = smp.d1
    tn = math.hypot(xs, ys)
    cross = (xs * ee - ys * en) / tn if tn > 0.0 else 0.0
    rec = StepRecord(
        t_s,
        state,
        sigma,
        smp.north_m,
        smp.east_m,
        smp.heading_rad,
        out.tau,
        tau,
        out.sigma_dot,
        out.v_s,
        math.hypot(en, ee),
        out.V2,
        alloc.saturated,
        alloc.solver,
        alloc.fallback,
        cross,
        nb,
    )
    return new_state, new_sigma, rec


@dataclass(frozen=True, slots=True)
class FollowResult:
    """Outcome of :func:`run_follow`; statistics are over every control step."""

    records: tuple[StepRecord, ...]
    reached: bool
    time_s: float
    final_state: VesselState
    final_sigma: float
    n_steps: int
    n_saturated: int
    n_fallbacks: int
    solver_steps: tuple[tuple[str, int], ...]
    """Steps per allocator ``solver`` label, most used first."""
    rms_tracking_error_m: float | None
    """Over the steps after ``settle_time_s`` (None if the run ended before)."""
    max_tracking_error_m: float | None
    final_distance_m: float
    """Distance from the vessel to the path's end point at the end of the run."""
    qp_solver: str = field(default="")
    """The allocator's QP solver name, if it has one."""

    @property
    def saturated_fraction(self) -> float:
        return self.n_saturated / self.n_steps if self.n_steps else 0.0


def initial_state_on_path(path: PathLike, sigma: float = 0.0) -> VesselState:
    """The vessel at rest on the path at ``sigma``, heading along it."""
    smp = path.sample(sigma)
    return VesselState(smp.north_m, smp.east_m, smp.heading_rad, 0.0, 0.0, 0.0)


def run_follow(
    path: PathLike,
    start_state: VesselState,
    *,
    model: Cse1Model = CSE1_MODEL,
    allocator: Allocator | None = None,
    params: FollowParams | None = None,
    sigma0: float = 0.0,
    progress: Callable[[StepRecord], None] | None = None,
    progress_interval_s: float = 10.0,
) -> FollowResult:
    """Follow ``path`` from ``start_state`` (path variable ``sigma0``) until arrival or ``max_time_s``.

    Arrival: ``s`` has reached ``path.end_sigma`` and the vessel is within ``arrival_radius_m``
    of the path's end point. ``allocator`` defaults to :class:`~guidance_service.allocation.qp.QpAllocator`
    for CSE1. ``progress`` is called with the step record about every ``progress_interval_s`` of
    simulated time. Raises ``ValueError`` for inconsistent gains (:func:`check_gains`) or a bad
    ``sigma0``.
    """
    p = params if params is not None else FollowParams()
    ctrl = p.control
    ctrl.validate()
    check_gains(model, ctrl)
    if allocator is None:
        from guidance_service.allocation.qp import QpAllocator

        allocator = QpAllocator()
    end = path.end_sigma
    if not (0.0 <= sigma0 <= end):
        raise ValueError(f"sigma0 must be in [0, {end}], got {sigma0!r}")
    end_smp = path.sample(end)
    end_n, end_e = end_smp.north_m, end_smp.east_m
    dt = p.dt_s
    n_max = math.ceil(p.max_time_s / dt - 1e-9)
    rec_every = max(1, round(p.record_interval_s / dt)) if p.record_interval_s > 0.0 else 1
    prog_every = max(1, round(progress_interval_s / dt))
    settle = p.settle_time_s
    radius = p.arrival_radius_m
    substeps = p.plant_substeps

    state = start_state
    sigma = float(sigma0)
    records: list[StepRecord] = []
    solvers: dict[str, int] = {}
    n_sat = n_fb = 0
    sq_sum = 0.0
    n_err = 0
    err_max = 0.0
    reached = False
    k = 0
    rec: StepRecord | None = None
    while k < n_max:
        t = k * dt
        state, sigma, rec = closed_loop_step(state, sigma, path, model, allocator, ctrl, dt, t, substeps)
        if k % rec_every == 0:
            records.append(rec)
        if progress is not None and k % prog_every == 0:
            progress(rec)
        solvers[rec.solver] = solvers.get(rec.solver, 0) + 1
        n_sat += rec.saturated
        n_fb += rec.fallback
        if t >= settle:
            e = rec.tracking_error_m
            sq_sum += e * e
            n_err += 1
            if e > err_max:
                err_max = e
        k += 1
        if sigma >= end and math.hypot(state.north_m - end_n, state.east_m - end_e) <= radius:
            reached = True
            break
    if rec is not None and records[-1] is not rec:
        records.append(rec)
    qp = getattr(getattr(allocator, "params", None), "solver", "")
    return FollowResult(
        records=tuple(records),
        reached=reached,
        time_s=k * dt,
        final_state=state,
        final_sigma=sigma,
        n_steps=k,
        n_saturated=n_sat,
        n_fallbacks=n_fb,
        solver_steps=tuple(sorted(solvers.items(), key=lambda kv: (-kv[1], kv[0]))),
        rms_tracking_error_m=math.sqrt(sq_sum / n_err) if n_err else None,
        max_tracking_error_m=err_max if n_err else None,
        final_distance_m=math.hypot(state.north_m - end_n, state.east_m - end_e),
        qp_solver=qp if isinstance(qp, str) else "",
    )
