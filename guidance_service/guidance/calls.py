"""One planner call as a record: the inputs :func:`~guidance_service.guidance.stepwise.plan_next`
took besides its parameters, and its outcome. The daemon loop returns one per call
(``StepOutput.planner_calls``); a recording keeps them (:mod:`guidance_service.recording.planner_calls`)
so that :mod:`guidance_service.recording.replay` calls the planner again with exactly these inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

from guidance_service.world import Obstacle, OwnShip

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class PlannerCall:
    """One call of :func:`~guidance_service.guidance.stepwise.plan_next` by the loop: every input
    it took besides the parameters, and its outcome (what a recording needs to replay it exactly,
    :mod:`guidance_service.recording.replay`)."""

    t_s: float
    sigma: float
    own: OwnShip
    obstacles: tuple[Obstacle, ...]
    waypoints: tuple[Point, ...]
    """The waypoints of the guidance state passed in (a replan's already without its future leg)."""
    target: Point
    replan: str | None
    """The replan's reason; None for a regular plan."""
    next_waypoint: Point | None
    """The waypoint added; None when the call added none (``plan_none``; a replan keeps its leg)."""
