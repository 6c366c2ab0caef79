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

The loop is pure except for the injected ``clock`` used to time planner steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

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
from guidance_service.params.profile import VesselProfile
from guidance_service.params.schema import from_mapping, to_mapping
from guidance_service.planners import registry
from guidance_service.sim.closed_loop import FollowParams, StepRecord, closed_loop_step
from guidance_service.sim.position_loop import position_step
from guidance_service.sim.scenario import Scenario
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
    """Guidance parameters for a scenario: defaults (or ``base``) with its ``[planner.*]`` overrides,
    its path speed and, with a ``[vessel]`` table, the profile's turning ability as the yaw-rate
    limit of the arrival-time estimate."""
    g = base if base is not None else GuidanceParams()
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


def _own_ship(state: VesselState) -> OwnShip:
    c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
    vn = c * state.surge_mps - s * state.sway_mps
    ve = s * state.surge_mps + c * state.sway_mps
    return OwnShip(state.north_m, state.east_m, state.heading_rad, vn, ve)


def evaluation_params_for(scenario: Scenario) -> EvaluationParams:
    """The evaluator's defaults at the CSE1 basin scale for the scenario's own-ship speed
    (:func:`~guidance_service.evaluation.params.basin_scale`: 6 NM ring -> 9 m, 12 kn -> speed)."""
    return EvaluationParams().scaled(*basin_scale(own_speed_mps=scenario.own.speed_mps))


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
) -> ScenarioRun:
    """Run ``scenario`` with ``method`` (a planner of :func:`~guidance_service.planners.registry.methods`)."""
    gp = guidance_params_for(scenario, method, guidance)
    fp = follow if follow is not None else FollowParams()
    ctrl = replace(fp.control, speed_mps=scenario.own.speed_mps)
    profile = scenario.vessel.load() if scenario.vessel is not None else VesselProfile()
    underactuated = not profile.fully_actuated
    if scenario.vessel is not None:  # the profile's turning ability limits the path speed
        ctrl = replace(ctrl, max_yaw_rate_rps=profile.max_yaw_rate_rps)
    if underactuated:
        fp = replace(fp, arrival_radius_m=max(fp.arrival_radius_m, 0.25 * profile.length_m))
    steering = SteeringParams()
    model = Cse1Model(profile.model)
    allocator = QpAllocator(profile.thrusters)
    ws = scenario.workspace
    obstacles0 = scenario.obstacles_at(0.0)
    n_obs = len(obstacles0)
    radii = np.array([o.radius_m for o in obstacles0])

    start = scenario.own.start_m
    state = VesselState(start[0], start[1], scenario.own.heading_rad, 0.0, 0.0, 0.0)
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
                profile.max_yaw_rate_rps, dt, t,
            )  # fmt: skip
        else:
            state, sigma, rec = closed_loop_step(state, sigma, gstate.path, model, allocator, ctrl, dt, t)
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
    )
