"""The straight fallback planner: ``n_r`` cells straight towards the target, if that is clear.

The waypoint is ``p_c + min(1, n_r min(d_x, d_y) / |p_t - p_c|) (p_t - p_c)`` from the current
waypoint ``p_c`` (the target itself when it is that close); the step is ``stuck`` when that
point lies on or inside an obstacle's circle (``|p - p_i| <= r_i``, obstacles at the planning
time) or does not move. It takes the parameters of the planner it stands in for (their
``n_r``).
"""

from __future__ import annotations

import math
from typing import Any

from guidance_service.planners.base import PlannerInput, PlannerStep
from guidance_service.planners.registry import Registration, register
from guidance_service.world import Workspace
from guidance_service.world.obstacles import obstacle_values

Point = tuple[float, float]


def straight_point(current: Point, target: Point, workspace: Workspace, n_r: int) -> Point:
    """The point ``n_r`` cells (``n_r min(d_x, d_y)``) from ``current`` towards ``target``."""
    dn, de = target[0] - current[0], target[1] - current[1]
    d = math.hypot(dn, de)
    reach = n_r * min(workspace.d_x, workspace.d_y)
    if d <= reach:
        return target
    return (current[0] + dn / d * reach, current[1] + de / d * reach)


def inside_any(p: Point, inp: PlannerInput) -> bool:
    """Whether ``p`` lies on or inside the circle of one of ``inp.obstacles``."""
    v = obstacle_values(inp.obstacles)
    return any(
        math.hypot(p[0] - n, p[1] - e) <= r for n, e, r in zip(*v[:, [0, 1, 4]].T.tolist(), strict=True)
    )


def step(inp: PlannerInput, params: Any) -> PlannerStep:
    """The straight step (module docstring); ``params`` has the stuck planner's ``n_r``."""
    current = inp.current_waypoint
    nxt = straight_point(current, inp.target, inp.workspace, params.n_r)
    moved = math.dist(nxt, current) > 1e-9
    blocked = inside_any(nxt, inp)
    reached = math.dist(nxt, inp.target) < 1e-9
    return PlannerStep(nxt, reached, math.dist(nxt, inp.target), 1, blocked or not moved)


register(Registration("straight", "straight", object, None, step, method=False, amends=True, order=10))
