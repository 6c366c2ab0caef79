"""The following workspace: the placement rule (world/placement.py) and its use per planning step."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.params.schema import ParamError, from_mapping
from guidance_service.world import OwnShip, Workspace
from guidance_service.world.placement import (
    CELL_QUANTUM_M,
    follow_cell_m,
    follow_margin_m,
    follow_workspace,
    place,
)
from guidance_service.world.workspace import FollowRule

coord = st.floats(-5000.0, 5000.0, allow_nan=False)
point = st.tuples(coord, coord)
cell = st.integers(16, 640).map(lambda k: k * CELL_QUANTUM_M)  # 0.25 m .. 10 m (below 100000 cells)
margin = st.floats(0.0, 3000.0, allow_nan=False)


def _on_lattice(x: float, anchor: float, d: float) -> bool:
    k = (x - anchor) / d
    return abs(k - round(k)) < 1e-6


@given(point, point, point, cell, margin)
def test_own_ship_and_target_inside_with_the_margin(anchor, current, target, d, m):
    ws = follow_workspace(anchor, current, target, d, m)
    for axis, lo in ((0, ws.north_min_m), (1, ws.east_min_m)):
        hi = lo + ws.size_m[axis]
        for p in (current, target):
            assert lo - 1e-6 <= p[axis] - m
            assert p[axis] + m <= hi + 1e-6
    assert ws.contains(*current) and ws.contains(*target)


@given(point, point, point, cell, margin)
def test_nodes_on_the_lattice_through_the_anchor_and_spacing_exact(anchor, current, target, d, m):
    ws = follow_workspace(anchor, current, target, d, m)
    assert ws.d_x == d and ws.d_y == d  # exact: the planners' tables keyed on (n_r, d_x, d_y) stay hit
    for i, j in ((0, 0), (ws.cells[0], ws.cells[1]), (ws.cells[0] // 2, 1)):
        n, e = ws.node(i, j)
        assert _on_lattice(n, anchor[0], d) and _on_lattice(e, anchor[1], d)


@given(point, point, point, cell, margin)
def test_extent_bounds(anchor, current, target, d, m):
    ws = follow_workspace(anchor, current, target, d, m)
    for axis in (0, 1):
        span = abs(current[axis] - target[axis]) + 2.0 * m
        assert ws.size_m[axis] == ws.cells[axis] * d
        assert ws.size_m[axis] >= span - 1e-6
        assert ws.size_m[axis] <= max(span + 2.0 * d, 2.0 * d) + 1e-6
        assert ws.cells[axis] >= 2


@given(point, point, point, cell, margin, st.tuples(st.integers(-50, 50), st.integers(-50, 50)))
def test_moving_by_whole_cells_keeps_the_nodes(anchor, current, target, d, m, shift):
    a = follow_workspace(anchor, current, target, d, m)
    moved = (current[0] + shift[0] * d, current[1] + shift[1] * d)
    b = follow_workspace(anchor, moved, target, d, m)
    # every node of one grid is a node of the other (the same lattice)
    assert _on_lattice(b.north_min_m, a.north_min_m, d) and _on_lattice(b.east_min_m, a.east_min_m, d)


def test_cell_and_margin_rules():
    rule = FollowRule()
    assert follow_cell_m(rule, 1.0, 5) == 1.0  # U T_leg / n_r = 1 * 5 / 5
    assert follow_cell_m(rule, 0.2, 5) == 13 * CELL_QUANTUM_M  # 0.2 rounded to 1/64 m
    assert follow_cell_m(rule, 1e-4, 5) == CELL_QUANTUM_M  # never below the quantum
    assert follow_cell_m(FollowRule(cell_m=2.5), 1.0, 5) == 2.5  # the override as given
    assert follow_margin_m(rule, 1.0, 5, 3000.0) == 3000.0  # the assessment range
    assert follow_margin_m(rule, 1.0, 5, 3.0) == 10.0  # at least a ring around both points
    assert follow_margin_m(FollowRule(margin_m=42.0), 1.0, 5, 3000.0) == 42.0
    with pytest.raises(ValueError, match="path speed"):
        follow_cell_m(rule, 0.0, 5)


def test_too_many_cells_and_bad_input_are_clear_errors():
    with pytest.raises(ValueError, match="at most 100000"):
        follow_workspace((0.0, 0.0), (0.0, 0.0), (200_000.0, 0.0), 1.0, 10.0)
    with pytest.raises(ValueError, match="bad input"):
        follow_workspace((0.0, 0.0), (math.nan, 0.0), (10.0, 0.0), 1.0, 10.0)


def test_fixed_mode_is_the_workspace_itself():
    ws = Workspace()
    assert place(ws, (0.0, 0.0), (8.0, 0.0), (-8.0, 0.0), 0.2, 5, 12.0) is ws


def test_workspace_table_mode_is_validated():
    ws = from_mapping(Workspace, {"mode": "follow", "follow": {"cell_m": 1.0}}, "workspace")
    assert ws.follows and ws.follow.cell_m == 1.0
    with pytest.raises(ParamError, match=r"workspace\.mode"):
        from_mapping(Workspace, {"mode": "rolling"}, "workspace")
    with pytest.raises(ParamError, match=r"workspace\.follow\.leg_time_s"):
        from_mapping(Workspace, {"follow": {"leg_time_s": 0.0}}, "workspace")


def test_stepwise_plans_a_far_target_on_one_lattice():
    """Legs towards a target 3 km away, no obstacles: every planned waypoint but the target is a
    node of the lattice through the start, and the legs are n_r cells of the rule's d."""
    params = GuidanceParams(speed_mps=1.0)
    ws = Workspace(mode="follow")
    start, target = (0.3, -0.7), (3000.0, 400.0)
    g = stepwise.start(start, target)
    own = OwnShip(start[0], start[1], 0.0, 1.0, 0.0)
    for _ in range(12):
        g = stepwise.plan_next(g, params, ws, 0.0, own, float(g.path.n_segments - 1) if g.path else 0.0, ())
    d = follow_cell_m(ws.follow, 1.0, params.planner_params.n_r)
    assert len(g.waypoints) == 13
    for w in g.waypoints[1:]:
        assert _on_lattice(w[0], start[0], d) and _on_lattice(w[1], start[1], d)
    dist = [math.dist(g.waypoints[k], target) for k in range(len(g.waypoints))]
    assert all(b < a for a, b in itertools.pairwise(dist))  # every leg closes on the target
    with pytest.raises(ValueError, match="outside the workspace"):  # the fixed grid could not plan it
        stepwise.plan_next(
            stepwise.start(start, target), GuidanceParams(method="nf"), Workspace(), 0.0, own, 0.0, ()
        )
