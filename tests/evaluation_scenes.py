"""Purpose-built trajectories for the evaluator tests (full scale unless scaled: ships at 6 m/s,
ranges in km, 1 s samples). Courses in degrees clockwise from north."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from guidance_service.evaluation import (
    FULL_SCALE,
    CheckResult,
    Evaluation,
    EvaluationParams,
    Mission,
    OwnTrajectory,
    TargetResult,
    TargetTrajectory,
    evaluate,
)

DT = 1.0


def legs(
    start_ne: tuple[float, float],
    segments: Sequence[tuple[float, float, float]],
    t_end: float,
    dt: float = DT,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, north, east, heading, v_north, v_east)`` of a vessel that, from each segment's start
    time ``t0`` on, steers course ``course_deg`` at ``speed``: segments ``(t0, course_deg, speed)``
    in increasing ``t0`` (the first at 0). Step turns; positions integrated exactly per sample."""
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    course = np.empty_like(t)
    speed = np.empty_like(t)
    for t0, c, u in segments:
        m = t >= t0 - 1e-9
        course[m] = math.radians(c)
        speed[m] = u
    vn, ve = speed * np.cos(course), speed * np.sin(course)
    n = start_ne[0] + np.concatenate(([0.0], np.cumsum(vn[:-1] * dt)))
    e = start_ne[1] + np.concatenate(([0.0], np.cumsum(ve[:-1] * dt)))
    return t, n, e, course, vn, ve


def own(start_ne, segments, t_end, dt=DT) -> OwnTrajectory:
    t, n, e, h, vn, ve = legs(start_ne, segments, t_end, dt)
    return OwnTrajectory(t, n, e, h, vn, ve)


def target(id_, start_ne, segments, t_end, radius_m=0.0, dt=DT) -> TargetTrajectory:
    t, n, e, _, vn, ve = legs(start_ne, segments, t_end, dt)
    return TargetTrajectory(id_, t, n, e, vn, ve, radius_m)


def mission_of(o: OwnTrajectory, speed_mps: float = 6.0) -> Mission:
    """A mission that ends where own ship ends (C9 passes unless a test wants otherwise)."""
    return Mission(
        (float(o.north_m[0]), float(o.east_m[0])), (float(o.north_m[-1]), float(o.east_m[-1])), speed_mps
    )


def run(
    o: OwnTrajectory,
    targets: Sequence[TargetTrajectory],
    params: EvaluationParams = FULL_SCALE,
    mission: Mission | None = None,
) -> Evaluation:
    return evaluate(o, targets, mission if mission is not None else mission_of(o), params)


def one(o: OwnTrajectory, tg: TargetTrajectory, params: EvaluationParams = FULL_SCALE) -> TargetResult:
    return run(o, [tg], params).targets[0]


def check(r: TargetResult | Evaluation, name: str) -> CheckResult:
    checks = r.checks if isinstance(r, TargetResult) else r.run_checks
    found = [c for c in checks if c.name == name]
    assert found, f"no check {name} in {[c.name for c in checks]}"
    return found[0]


# --- standard full-scale encounters (own ship from the origin, north at 6 m/s) -------------------

T_END = 2000.0


def head_on_target(t_end: float = T_END, east_m: float = 0.0, **kw) -> TargetTrajectory:
    """Reciprocal course, 12 km ahead: collision at t = 1000 s if nobody acts."""
    return target("ho", (12000.0, east_m), [(0.0, 180.0, 6.0)], t_end, **kw)


def crossing_from_starboard(t_end: float = T_END, ahead_m: float = 0.0) -> TargetTrajectory:
    """From 45 deg on own starboard bow heading west; meets own ship's track at (6000, 0) at
    t = 1000 s + ahead_m / 6 (ahead_m > 0: own ship crosses ahead of it)."""
    return target("cr", (6000.0, 6000.0 + ahead_m), [(0.0, 270.0, 6.0)], t_end)


def crossing_from_port(t_end: float = T_END) -> TargetTrajectory:
    """From 45 deg on own port bow heading east; collision at (6000, 0) at t = 1000 s."""
    return target("cp", (6000.0, -6000.0), [(0.0, 90.0, 6.0)], t_end)
