"""Placement of a following workspace (``[workspace] mode = "follow"``): a grid per planning step.

The planners look at one ring of grid nodes around the current waypoint and need the target
inside the grid (the navigation function's boundary term (5.3) is a ball around the grid's
centre); nothing else of the grid is computed. So a mission of any length is planned on a grid
placed at every step around the current waypoint ``p_c`` and the target ``p_t``:

* **resolution**: ``d = U T_leg / n_r``: an ``n_r``-cell step takes ``T_leg`` at the path speed
  ``U`` (thesis basin: 0.2 m/s, 5 cells of 0.2 m, ``T_leg`` = 5 s; the leg is then 1.25 turning
  radii ``U / r_max`` at r_max = 0.25 rad/s at any speed). ``d`` is rounded to a multiple of
  1/64 m (at least 1/64 m), so ``L / N`` gives back exactly ``d`` in floating point at any
  extent: the planners' per-resolution tables (keyed on ``(n_r, d_x, d_y)``) stay hit while the
  grid moves. ``cell_m`` overrides the rule.
* **extent**: the bounding box of ``p_c`` and ``p_t`` grown by the margin
  ``max(R_a, 2 n_r d)`` on every side (``R_a`` the encounter assessment range: an obstacle the
  planners react to, and the detour around it, lie inside the grid; ``2 n_r d``: a whole ring fits
  around both points), its edges rounded outward to whole cells. ``margin_m`` overrides the rule.
* **lattice**: the nodes are ``anchor + (k d, l d)`` for integers ``k, l`` with the anchor the
  first waypoint of the guidance (the start of the leg). The grid's edges move in whole cells as
  the vessel goes, so every node of one step's grid is a node of the next, and the waypoints the
  planners choose (nodes) stay on one lattice: re-centring by fractions of a cell would snap the
  current waypoint to a different point at every step.
"""

from __future__ import annotations

import math

from guidance_service.world.workspace import FollowRule, Workspace

#: the grid spacing quantum (m): multiples of it are exact binary fractions
CELL_QUANTUM_M = 1.0 / 64.0
#: the most cells along one axis (:class:`Workspace` ``cells`` upper bound)
MAX_CELLS = 100_000

Point = tuple[float, float]


def follow_cell_m(rule: FollowRule, speed_mps: float, n_r: int) -> float:
    """Grid spacing ``d``: ``rule.cell_m`` when set, else ``U T_leg / n_r`` rounded to 1/64 m."""
    if rule.cell_m > 0.0:
        return float(rule.cell_m)
    if not (math.isfinite(speed_mps) and speed_mps > 0.0) or n_r < 1:
        raise ValueError(f"follow workspace: need a path speed > 0 and n_r >= 1, got {speed_mps!r}, {n_r!r}")
    raw = speed_mps * rule.leg_time_s / n_r
    return max(1, round(raw / CELL_QUANTUM_M)) * CELL_QUANTUM_M


def follow_margin_m(rule: FollowRule, cell_m: float, n_r: int, assessment_range_m: float) -> float:
    """Margin on every side: ``rule.margin_m`` when set, else ``max(R_a, 2 n_r d)``."""
    if rule.margin_m > 0.0:
        return float(rule.margin_m)
    return max(float(assessment_range_m), 2.0 * n_r * cell_m)


def follow_workspace(
    anchor: Point, current: Point, target: Point, cell_m: float, margin_m: float
) -> Workspace:
    """The grid of spacing ``cell_m`` on the lattice through ``anchor`` covering ``current`` and
    ``target`` with ``margin_m`` on every side (edges rounded outward to whole cells).
    ``ValueError`` for non-finite input or more than :data:`MAX_CELLS` cells along an axis."""
    vals = (*anchor, *current, *target, cell_m, margin_m)
    if not all(math.isfinite(v) for v in vals) or cell_m <= 0.0 or margin_m < 0.0:
        raise ValueError(f"follow workspace: bad input {vals!r}")
    size: list[float] = []
    cells: list[int] = []
    center: list[float] = []
    for axis in (0, 1):
        lo = min(current[axis], target[axis]) - margin_m - anchor[axis]
        hi = max(current[axis], target[axis]) + margin_m - anchor[axis]
        k_lo = math.floor(lo / cell_m)
        k_hi = math.ceil(hi / cell_m)
        n = max(k_hi - k_lo, 2)
        k_hi = k_lo + n
        if n > MAX_CELLS:
            raise ValueError(
                f"follow workspace: {n} cells of {cell_m:g} m along {'north' if axis == 0 else 'east'} "
                f"(at most {MAX_CELLS}): a coarser workspace.follow.cell_m or a shorter leg"
            )
        cells.append(n)
        size.append(n * cell_m)
        center.append(anchor[axis] + 0.5 * (k_lo + k_hi) * cell_m)
    return Workspace(size_m=(size[0], size[1]), cells=(cells[0], cells[1]), center_m=(center[0], center[1]))


def place(
    workspace: Workspace,
    anchor: Point,
    current: Point,
    target: Point,
    speed_mps: float,
    n_r: int,
    assessment_range_m: float,
) -> Workspace:
    """The grid of one planning step: ``workspace`` itself when its mode is ``fixed``, else the
    following grid of :func:`follow_workspace` with the rules of the module docstring."""
    if not workspace.follows:
        return workspace
    rule = workspace.follow
    d = follow_cell_m(rule, speed_mps, n_r)
    return follow_workspace(anchor, current, target, d, follow_margin_m(rule, d, n_r, assessment_range_m))
