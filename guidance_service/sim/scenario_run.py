"""In-process scenario run: planner -> Bézier QP -> controller -> allocator -> plant, obstacles moving.

The loop reuses, unchanged, the stepwise guidance (:mod:`guidance_service.guidance.stepwise`)
and the closed-loop control step (:func:`guidance_service.sim.closed_loop.closed_loop_step`).
At every control step the obstacles are at their constant-velocity positions; the guidance
plans the next leg when the vessel enters the last planned one. The run ends when the vessel
is within the arrival radius of the target with the whole path followed, or at the scenario's
``duration_s``.

Results are judged after the run from the recorded trajectories only: collision (centre
distance below an obstacle's radius at any control step), minimum clearance, path length and
the COLREGs evaluation of :func:`guidance_service.evaluation.evaluate` (:func:`evaluate_records`:
own ship's course over ground from its recorded NED velocity, the obstacles as recorded targets,
the mission from the scenario, judged at the basin scale for the scenario's own-ship speed).

The vessel is the scenario's ``[vessel]`` profile (CSE1 without one). A fully actuated one runs
the thrust-mode step of section 6.1; an underactuated one (the Otter) the position-mode step of
:mod:`guidance_service.sim.position_loop` (moving setpoint, Rover-style steering), with the
profile's turning ability as the yaw-rate limit of the speed assignment and the guidance's
arrival-time estimate, and arrival within a quarter of its length.

Current and wind (the scenario's ``[environment]``, :mod:`guidance_service.models.environment`)
act on the plant through the relative-velocity model, sampled once per control step; a plant
mismatch (``[plant] mismatch``, :mod:`guidance_service.models.mismatch`) perturbs the simulated
plant while the controller keeps the design model. The controller's disturbance estimate is on
when asked, or by default (``disturbance_estimate=None``) whenever the run has a current, wind or
a mismatch, so still-water runs are exactly today's. The path-following error is kept for every
control step after ``settle_time_s``: ``|p - p_d(s)|`` and the cross-track distance.

The loop is pure except for the injected ``clock`` used to time planner steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from guidance_service.allocation.qp import QpAllocator
from guidance_service.control.steering import SteeringParams
from guidance_service.evaluation import (
    Evaluation,
    EvaluationParams,
    Mission,
    OwnTrajectory,
    TargetTrajectory,
    basin_scale,
    evaluate,
)
from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams, GuidanceState
from guidance_service.models.cse1 import Cse1Model, VesselState
from guidance_service.models.environment import EnvironmentParams, EnvironmentProcess
from guidance_service.models.mismatch import Mismatch, perturb
from guidance_service.params.profile import VesselProfile
from guidance_service.params.schema import from_mapping, to_mapping
from guidance_service.planners import registry
from guidance_service.sim.closed_loop import FollowParams, StepRecord, closed_loop_step
from guidance_service.sim.position_loop import position_step
from guidance_service.sim.scenario import PlantSpec, Scenario
from guidance_service.world import OwnShip


@dataclass(frozen=True, slots=True, eq=False)
class ScenarioRun:
    """Outcome of one scenario with one method."""

    scenario: Scenario
    method: str
    records: tuple[StepRecord, ...]
    obstacle_north_m: np.ndarray
    """Shape (n_records, n_obstacles): obstacle positions at the record times."""
    obstacle_east_m: np.ndarray
    guidance: GuidanceState
    reached: bool
    collision: bool
    time_s: float
    min_clearance_m: float
    travelled_m: float
    evaluation: Evaluation
    planner_step_us: tuple[float, ...]
    environment: EnvironmentParams | None = None
    """Current and wind of the run (None: still water, no wind)."""
    mismatch: Mismatch | None = None
    """The simulated plant's perturbation (None: the plant is the design model)."""
    disturbance_estimate: bool = False
    rms_tracking_error_m: float | None = None
    """rms of ``|p - p_d(s)|`` over the control steps after ``settle_time_s`` (None: none)."""
    max_tracking_error_m: float | None = None
    rms_cross_track_m: float | None = None
    """rms of the cross-track distance from the path's tangent at ``p_d(s)``, same steps."""
    max_cross_track_m: float | None = None

    @property
    def path_length_m(self) -> float:
        """Length of the planned Bézier path (the thesis' 'path length', Table 7.5)."""
        return self.guidance.path.length() if self.guidance.path is not None else 0.0

    @property
    def planner_step_median_us(self) -> float:
        return float(np.median(self.planner_step_us)) if self.planner_step_us else 0.0


def guidance_params_for(
    scenario: Scenario, method: str, base: GuidanceParams | None = None
) -> GuidanceParams:
    """Guidance parameters for a scenario: defaults (or ``base``) with its ``[guidance]`` and
    ``[planner.*]`` overrides, its path speed and, with a ``[vessel]`` table, the profile's turning
    ability as the yaw-rate limit of the arrival-time estimate."""
    g = base if base is not None else GuidanceParams()
    if scenario.guidance:
        g = from_mapping(GuidanceParams, _merged(to_mapping(g), scenario.guidance), "guidance")
    planners = {}
    for key in registry.params_keys():  # [planner.<key>] over GuidanceParams.<key>
        own = getattr(g, key)
        over = scenario.planner.get(key, {})
        planners[key] = from_mapping(type(own), {**to_mapping(own), **over}, f"planner.{key}")
    g = replace(g, method=method, speed_mps=scenario.own.speed_mps, **planners)
    if scenario.vessel is not None:
        g = replace(g, max_yaw_rate_rps=scenario.vessel.load().max_yaw_rate_rps)
    g.validate()
    return g


def _merged(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` applied table by table."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def _own_ship(state: VesselState) -> OwnShip:
    c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
    vn = c * state.surge_mps - s * state.sway_mps
    ve = s * state.surge_mps + c * state.sway_mps
    return OwnShip(state.north_m, state.east_m, state.heading_rad, vn, ve)


def evaluation_params_for(scenario: Scenario) -> EvaluationParams:
    """The evaluator's parameters of the scenario's ``[evaluation] profile``: by default the CSE1
    basin scale for its own-ship speed (:func:`~guidance_service.evaluation.params.basin_scale`:
    6 NM ring -> 9 m, 12 kn -> speed); ``small_craft``: 100 / 50 / 30 m at scale 1."""
    if scenario.evaluation.profile == "basin":
        return EvaluationParams().scaled(*basin_scale(own_speed_mps=scenario.own.speed_mps))
    return scenario.evaluation.params(scenario.own.speed_mps)


def evaluate_records(
    scenario: Scenario,
    records: Sequence[StepRecord],
    arrival_radius_m: float,
    params: EvaluationParams | None = None,
) -> Evaluation:
    """The COLREGs evaluation of recorded steps: own ship's NED velocity over ground from its
    heading, surge and sway (eq. (4.5)); the scenario's obstacles at the record times (constant
    velocity, as simulated), radius = keep-out radius; mission = start, target, planned speed."""
    times = np.array([r.t_s for r in records])
    psi = np.array([r.state.heading_rad for r in records])
    u = np.array([r.state.surge_mps for r in records])
    v = np.array([r.state.sway_mps for r in records])
    own = OwnTrajectory(
        times,
        np.array([r.state.north_m for r in records]),
        np.array([r.state.east_m for r in records]),
        psi,
        np.cos(psi) * u - np.sin(psi) * v,
        np.sin(psi) * u + np.cos(psi) * v,
    )
    targets = [
        TargetTrajectory.constant_velocity(
            o.id, times, o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps, o.radius_m
        )
        for o in scenario.obstacles_at(0.0)
    ]
    mission = Mission(scenario.own.start_m, scenario.own.target_m, scenario.own.speed_mps, arrival_radius_m)
    return evaluate(own, targets, mission, params if params is not None else evaluation_params_for(scenario))


def run_scenario(
    scenario: Scenario,
    method: str,
    *,
    guidance: GuidanceParams | None = None,
    follow: FollowParams | None = None,
    evaluation_params: EvaluationParams | None = None,
    clock: Callable[[], float] = time.perf_counter,
    progress: Callable[[float, VesselState], None] | None = None,
    progress_interval_s: float = 20.0,
    environment: EnvironmentParams | None = None,
    plant: PlantSpec | None = None,
    disturbance_estimate: bool | None = None,
    steering: SteeringParams | None = None,
) -> ScenarioRun:
    """Run ``scenario`` with ``method`` (a planner of :func:`~guidance_service.planners.registry.methods`).

    ``steering``: the gains of an underactuated profile's heading-and-speed steering (defaults).

    ``environment`` and ``plant`` replace the scenario's ``[environment]`` and ``[plant]``;
    ``disturbance_estimate`` None: on iff there is a current, wind or mismatch (module docstring).
    """
    gp = guidance_params_for(scenario, method, guidance)
    fp = follow if follow is not None else FollowParams()
    env = environment if environment is not None else scenario.environment
    if env is not None and env.calm:
        env = None
    spec = plant if plant is not None else scenario.plant
    profile = scenario.vessel.load() if scenario.vessel is not None else VesselProfile()
    underactuated = not profile.fully_actuated
    model = Cse1Model(profile.model)
    mismatch = perturb(model.params, spec.mismatch, spec.seed) if spec.mismatch > 0.0 else None
    plant_model = Cse1Model(mismatch.params) if mismatch is not None else None
    if disturbance_estimate is None:
        disturbance_estimate = fp.control.disturbance_estimate or env is not None or mismatch is not None
    ctrl = replace(fp.control, speed_mps=scenario.own.speed_mps, disturbance_estimate=disturbance_estimate)
    if scenario.vessel is not None:  # the profile's turning ability limits the path speed
        ctrl = replace(ctrl, max_yaw_rate_rps=profile.max_yaw_rate_rps)
    if underactuated:
        fp = replace(fp, arrival_radius_m=max(fp.arrival_radius_m, 0.25 * profile.length_m))
    steering = steering if steering is not None else SteeringParams()
    allocator = QpAllocator(profile.thrusters)
    if scenario.own.initial_speed_mps > 0.0:  # already under way: no start ramp from rest
        ctrl = replace(ctrl, start_ramp_s=0.0)
    ws = scenario.workspace
    obstacles0 = scenario.obstacles_at(0.0)
    n_obs = len(obstacles0)
    radii = np.array([o.radius_m for o in obstacles0])

    start = scenario.own.start_m
    own0 = scenario.own
    state = VesselState(start[0], start[1], own0.heading_rad, own0.initial_speed_mps, 0.0, 0.0)
    gstate = stepwise.start(start, scenario.own.target_m)
    sigma = 0.0
    dt = fp.dt_s
    n_max = math.ceil(scenario.duration_s / dt - 1e-9)
    rec_every = max(1, round(fp.record_interval_s / dt)) if fp.record_interval_s > 0 else 1
    prog_every = max(1, round(progress_interval_s / dt))
    tn, te = scenario.own.target_m

    records: list[StepRecord] = []
    obs_n: list[np.ndarray] = []
    obs_e: list[np.ndarray] = []
    step_us: list[float] = []
    collision = False
    min_clear = math.inf
    reached = False
    travelled = 0.0
    on0 = np.array([o.north_m for o in obstacles0])
    oe0 = np.array([o.east_m for o in obstacles0])
    ovn = np.array([o.velocity_north_mps for o in obstacles0])
    ove = np.array([o.velocity_east_mps for o in obstacles0])
    process = EnvironmentProcess(env, dt) if env is not None else None
    flow = process.flow if process is not None else None
    bias = None
    still = process is None and plant_model is None and not disturbance_estimate
    settle = fp.settle_time_s
    err_sq = cross_sq = err_max = cross_max = 0.0
    n_err = 0
    k = 0
    while k < n_max:
        t = k * dt
        if stepwise.needs_plan(gstate, sigma):
            obstacles = scenario.obstacles_at(t)
            t0 = clock()
            gstate = stepwise.plan_next(gstate, gp, ws, t, _own_ship(state), sigma, obstacles)
            step_us.append((clock() - t0) * 1e6)
        if gstate.path is None:
            raise RuntimeError(f"{scenario.name}/{method}: the planner found no first waypoint")
        prev = state
        if underactuated:
            state, sigma, rec = position_step(
                state, sigma, gstate.path, model, allocator, ctrl, steering, profile.max_speed_mps,
                profile.max_yaw_rate_rps, dt, t, plant=plant_model, flow=flow,
            )  # fmt: skip
        elif still:  # the call as before the environment existed (benchmarks.insitu records it)
            state, sigma, rec = closed_loop_step(state, sigma, gstate.path, model, allocator, ctrl, dt, t)
        else:
            state, sigma, rec = closed_loop_step(
                state,
                sigma,
                gstate.path,
                model,
                allocator,
                ctrl,
                dt,
                t,
                plant=plant_model,
                flow=flow,
                bias=bias,
            )
        if disturbance_estimate:
            bias = rec.next_bias
        if process is not None:
            flow = process.advance()
        if t >= settle:
            e = rec.tracking_error_m
            c = abs(rec.cross_track_error_m)
            err_sq += e * e
            cross_sq += c * c
            err_max = max(err_max, e)
            cross_max = max(cross_max, c)
            n_err += 1
        travelled += math.hypot(state.north_m - prev.north_m, state.east_m - prev.east_m)
        if n_obs:
            pn = on0 + ovn * t
            pe = oe0 + ove * t
            clear = np.hypot(prev.north_m - pn, prev.east_m - pe) - radii
            cmin = float(clear.min())
            min_clear = min(min_clear, cmin)
            collision |= cmin < 0.0
        if k % rec_every == 0:
            records.append(rec)
            if n_obs:
                obs_n.append(pn)
                obs_e.append(pe)
        if progress is not None and k % prog_every == 0:
            progress(t, state)
        k += 1
        if (
            gstate.final_planned
            and sigma >= gstate.path.end_sigma
            and math.hypot(state.north_m - tn, state.east_m - te) <= fp.arrival_radius_m
        ):
            reached = True
            break
    obs_n_arr = np.array(obs_n) if n_obs else np.zeros((len(records), 0))
    obs_e_arr = np.array(obs_e) if n_obs else np.zeros((len(records), 0))
    evaluation = evaluate_records(scenario, records, fp.arrival_radius_m, evaluation_params)
    return ScenarioRun(
        scenario=scenario,
        method=method,
        records=tuple(records),
        obstacle_north_m=obs_n_arr,
        obstacle_east_m=obs_e_arr,
        guidance=gstate,
        reached=reached,
        collision=collision,
        time_s=k * dt,
        min_clearance_m=min_clear if n_obs else math.inf,
        travelled_m=travelled,
        evaluation=evaluation,
        planner_step_us=tuple(step_us),
        environment=env,
        mismatch=mismatch,
        disturbance_estimate=disturbance_estimate,
        rms_tracking_error_m=math.sqrt(err_sq / n_err) if n_err else None,
        max_tracking_error_m=err_max if n_err else None,
        rms_cross_track_m=math.sqrt(cross_sq / n_err) if n_err else None,
        max_cross_track_m=cross_max if n_err else None,
    )
