"""One whole planning step: encounter assessment + waypoint choice + Bézier QP segment.

:func:`guidance_service.guidance.stepwise.plan_next` from a state with one planned leg, own
ship heading south towards (-8, 0), a head-on vessel ahead and N - 1 other moving obstacles
(radius 0.5 m, fixed seed) spread over a square that grows with N (about one per 9 m^2).
Targets of issue 3: median <= 250 us with 50 obstacles, <= 1.5 ms with 1,000, checked on the
in-situ column: the planning steps of a ``guidance-sim run`` of the same scene (own ship (8, 0) ->
(-8, 0), same obstacles moving on) replayed with the control steps between them
(:mod:`benchmarks.insitu`); its note gives the run's own median (``planner_step_median_us`` of
report.json, which must agree with the in-situ column within 20 %) and the recorded calls hot.

``breakdown`` cases time the stages of that step one by one, each on its own (so with warm
caches: inside the whole step every stage is slower, and the stages add up to less than the
step): the arrival-time estimate, the obstacle prediction, the planning assessment, the
planner, the QP segment and the path append.
"""

from __future__ import annotations

import math
import random

from benchmarks import insitu
from benchmarks.harness import Case
from guidance_service.encounters.assessment import assess_indexed
from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.paths.path import plan_segment
from guidance_service.planners.base import PlannerInput
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays

_WS = Workspace()
_START = (8.0, 0.0)
_TARGET = (-8.0, 0.0)


def _scene(n: int, seed: int = 11) -> tuple[Obstacle, ...]:
    rng = random.Random(seed)
    side = max(21.0, 3.0 * math.sqrt(n))
    obs = [Obstacle("head_on", 1.0, 0.1, 0.1, 0.0, 1.5)]
    while len(obs) < n:
        pn, pe = rng.uniform(-side / 2, side / 2), rng.uniform(-side / 2, side / 2)
        if math.dist((pn, pe), _START) < 4.0 or math.dist((pn, pe), _TARGET) < 2.0:
            continue
        a = rng.uniform(0.0, 2.0 * math.pi)
        obs.append(Obstacle(f"o{len(obs)}", pn, pe, 0.1 * math.cos(a), 0.1 * math.sin(a), 0.5))
    return tuple(obs)


def _case(method: str, n: int, target_us: float) -> Case:
    params = GuidanceParams(method=method)
    own = OwnShip(_START[0], _START[1], math.pi, -0.2, 0.0)
    obstacles = _scene(n)
    first = stepwise.plan_next(stepwise.start(_START, _TARGET), params, _WS, 0.0, own, 0.0, obstacles)

    def run() -> object:
        return stepwise.plan_next(first, params, _WS, 0.0, own, 0.2, obstacles)

    return Case(
        f"{method} plan step, {n} obstacles",
        run,
        number=20,
        repeat=51,
        target_us=target_us,
        insitu=lambda: _insitu(method, n),
    )


def _insitu(method: str, n: int) -> tuple[float, str]:
    f = insitu.figures(n, method)
    agree = f.plan_run_us / f.plan_insitu_us
    flag = "ok" if abs(agree - 1.0) <= 0.2 else "MISS"
    return f.plan_insitu_us, (
        f"run {f.plan_run_us:,.0f} us ({agree:.2f}x in situ, {flag}); recorded calls hot "
        f"{f.plan_hot_us:,.0f} us; {f.n_plans} steps"
    )


def _breakdown(method: str, n: int) -> list[Case]:
    """The stages of the step of :func:`_case`, each timed alone (same inputs as in the step)."""
    params = GuidanceParams(method=method)
    own = OwnShip(_START[0], _START[1], math.pi, -0.2, 0.0)
    obstacles = _scene(n)
    first = stepwise.plan_next(stepwise.start(_START, _TARGET), params, _WS, 0.0, own, 0.0, obstacles)
    path = first.path
    assert path is not None
    dt = stepwise.remaining_time_s(path, 0.2, params.speed_mps, params.max_yaw_rate_rps)
    own_then = stepwise._own_at(first, own, params.speed_mps)
    obs_then = ObstacleArrays.predicted_from(obstacles, dt)
    margin = params.risk_margin_m
    encounters, positions = assess_indexed(
        own_then, obs_then, params.encounter, first.encounters, safety_margin_m=margin
    )
    step_dt = params.sf.n_r * min(_WS.d_x, _WS.d_y) / params.speed_mps
    inp = PlannerInput(
        _WS, own_then, path.end_point, first.target, obs_then, encounters, dt, step_dt, positions
    )
    registered, own_params = params.planner, params.planner_params
    planner = lambda: registered.step(inp, own_params)  # noqa: E731
    nxt = planner().next_waypoint
    seg = plan_segment(path.segments[-1], path.end_point, nxt, params.path)
    stages = {
        "arrival time + own ship": lambda: (
            stepwise.remaining_time_s(path, 0.2, params.speed_mps, params.max_yaw_rate_rps),
            stepwise._own_at(first, own, params.speed_mps),
        ),
        "obstacle prediction": lambda: ObstacleArrays.predicted_from(obstacles, dt),
        "assessment": lambda: assess_indexed(
            own_then, obs_then, params.encounter, first.encounters, safety_margin_m=margin
        ),
        "planner": planner,
        "QP segment": lambda: plan_segment(path.segments[-1], path.end_point, nxt, params.path),
        "path append": lambda: path.append(seg),
    }
    return [
        Case(f"breakdown {method} {n}: {name}", func, number=100 if n >= 1000 else 300, repeat=9)
        for name, func in stages.items()
    ]


def cases() -> list[Case]:
    return [
        _case("nf", 1, 250.0),
        _case("sf", 1, 250.0),
        _case("nf", 50, 250.0),
        _case("sf", 50, 250.0),
        _case("nf", 1000, 1500.0),
        _case("sf", 1000, 1500.0),
        *_breakdown("nf", 50),
        *_breakdown("sf", 50),
        *_breakdown("nf", 1000),
        *_breakdown("sf", 1000),
    ]
