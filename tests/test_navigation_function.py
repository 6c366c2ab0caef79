"""Navigation-function planner (thesis section 5.1, eqs. (5.1)-(5.7)) and the COLREGs filter."""

from __future__ import annotations

import dataclasses
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.frames import body_to_ned, wrap_pi
from guidance_service.params import ParamError, from_mapping
from guidance_service.planners import stream_function as sf
from guidance_service.planners._nf_rows import row_table
from guidance_service.planners.base import PlannerInput, Variant
from guidance_service.planners.colregs_filter import (
    ColregsFilterParams,
    algorithm2_head_on_flag,
    not_ahead_of_bow,
)
from guidance_service.planners.navigation_function import (
    TABLE_7_3_KAPPA,
    NavigationFunctionParams,
    boundary_radius_m,
    delta_potential,
    log_potential,
    log_potential_grid,
    potential,
    potential_grid,
    step,
)
from guidance_service.sim.scenario import validate_planner_overrides
from guidance_service.world import Obstacle, OwnShip, Workspace
from tests.oracles import nf_reference
from tests.oracles.colregs_reference import colregs_filter

WS = Workspace()  # 20 m x 20 m, 100 x 100 cells (Table 7.2)
BIG = Workspace(size_m=(40.0, 40.0), cells=(200, 200))  # room for rotated scenes, same d = 0.2 m
#: the additions to (5.6)-(5.7) switched off: these tests pin the thesis' equations
THESIS = {"turn_weight": 0.0, "clearance_m": 0.0, "min_step_cells": 0, "turn_rate_rps": 0.0}


def nf_params(**kw: object) -> NavigationFunctionParams:
    """Table 7.3 parameters with the thesis' candidate set and cost (no additions)."""
    return NavigationFunctionParams(**{**THESIS, **kw})  # type: ignore[arg-type]


P = nf_params()
START, TARGET, SPEED = (8.0, 0.0), (-8.0, 0.0), 0.2


def cross(a: tuple[float, float], b: tuple[float, float]) -> float:
    """NED cross product: > 0 when ``b`` points to starboard of ``a``."""
    return a[0] * b[1] - a[1] * b[0]


def sub(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    return (a[0] - b[0], a[1] - b[1])


def own_at(p: tuple[float, float], heading_rad: float, speed: float = SPEED) -> OwnShip:
    return OwnShip(p[0], p[1], heading_rad, speed * math.cos(heading_rad), speed * math.sin(heading_rad))


def encounter(own: OwnShip, obs: Obstacle, situation: Situation, role: Role, risk: bool = True) -> Encounter:
    """An Encounter with the geometry computed from the states (CPA/TCPA at constant velocity)."""
    dn, de = obs.north_m - own.north_m, obs.east_m - own.east_m
    dist = math.hypot(dn, de)
    beta = wrap_pi(math.atan2(de, dn) - own.heading_rad)
    alpha = wrap_pi(math.atan2(-de, -dn) - obs.course_rad)
    vn, ve = obs.velocity_north_mps - own.velocity_north_mps, obs.velocity_east_mps - own.velocity_east_mps
    vv = vn * vn + ve * ve
    tcpa = -(dn * vn + de * ve) / vv if vv > 1e-12 else 0.0
    cpa = math.hypot(dn + vn * tcpa, de + ve * tcpa) if tcpa > 0 else dist
    side = (
        Side.AHEAD
        if abs(beta) <= math.radians(10)
        else Side.ASTERN
        if abs(beta) >= math.radians(112.5)
        else Side.STARBOARD
        if beta > 0
        else Side.PORT
    )
    dchi = wrap_pi(obs.course_rad - own.course_rad)
    return Encounter(obs.id, situation, role, "", side, dist, beta, alpha, dchi, cpa, tcpa, risk)


def rotate_scene(theta: float, pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Rotate NED points/vectors about the origin by ``theta`` (clockwise, like a heading)."""
    return [body_to_ned(p[0], p[1], theta) for p in pts]


def naive_potential(p, target, obstacles, r0, kappa):
    """Direct (5.1)-(5.3) in float64 (overflows to inf like any naive product): the non-log
    reference."""
    gamma = np.float64((p[0] - target[0]) ** 2 + (p[1] - target[1]) ** 2)
    prod = np.float64(max(r0 * r0 - (p[0] ** 2 + p[1] ** 2), 0.0))
    for o in obstacles:
        d2 = (p[0] - o.north_m) ** 2 + (p[1] - o.east_m) ** 2
        prod *= d2 if d2 > o.radius_m**2 else 0.0
    return gamma / (gamma**kappa + prod) ** (1.0 / kappa)


def decimal_log_potential(p, target, obstacles, r0, kappa) -> float:
    """(5.1)-(5.3) in 60-digit decimal arithmetic (exponent range 1e+-999999): the exact
    reference where float64 overflows."""
    with localcontext() as ctx:
        ctx.prec = 60
        d = Decimal
        gamma = (d(p[0]) - d(target[0])) ** 2 + (d(p[1]) - d(target[1])) ** 2
        prod = d(r0) ** 2 - (d(p[0]) ** 2 + d(p[1]) ** 2)
        for o in obstacles:
            prod *= (d(p[0]) - d(o.north_m)) ** 2 + (d(p[1]) - d(o.east_m)) ** 2
        k = d(kappa)
        u = gamma / (gamma**k + prod) ** (d(1) / k)
        return float(u.ln())


def far_ring(n: int, radius_m: float = 80.0, r_i: float = 0.1) -> tuple[Obstacle, ...]:
    """``n`` small static obstacles on a circle far outside the basin, symmetric about the
    east = 0 line (mirror pairs), so they cannot favour either side of the direct line."""
    out = []
    for k in range(n // 2):
        a = math.pi * (k + 0.5) / (n // 2)
        out.append(Obstacle(f"a{k}", radius_m * math.cos(a), radius_m * math.sin(a), 0.0, 0.0, r_i))
        out.append(Obstacle(f"b{k}", radius_m * math.cos(a), -radius_m * math.sin(a), 0.0, 0.0, r_i))
    return tuple(out)


# --- parameters ------------------------------------------------------------------------------


def test_defaults_are_table_7_3():
    assert (P.kappa, P.gamma1, P.n_h, P.n_r, P.conflict_range_m, P.obstacle_radius_m) == (
        1.6,
        0.05,
        5,
        5,
        2.0,
        1.5,
    )
    assert TABLE_7_3_KAPPA == (1.6, 1.6, 2.2, 2.2, 3.8, 3.8, 4.8, 5.4)


def test_params_from_toml_mapping_validate_naming_the_key():
    p = from_mapping(NavigationFunctionParams, {"kappa": 2.2, "colregs": {"safety_cpa_m": 3.0}}, "planner.nf")
    assert p.kappa == 2.2 and p.colregs.safety_cpa_m == 3.0
    with pytest.raises(ParamError, match=r"planner\.nf\.kappa"):
        from_mapping(NavigationFunctionParams, {"kappa": 0.0}, "planner.nf")
    with pytest.raises(ParamError, match=r"planner\.nf\.boundary"):
        from_mapping(NavigationFunctionParams, {"boundary": "square"}, "planner.nf")
    with pytest.raises(ParamError, match=r"planner\.nf\.colregs\.overtaking_side"):
        from_mapping(NavigationFunctionParams, {"colregs": {"overtaking_side": "port"}}, "planner.nf")
    with pytest.raises(ParamError, match=r"planner\.nf\.nr"):
        validate_planner_overrides({"nf": {"nr": 3}})
    validate_planner_overrides({"nf": {"kappa": 5.4, "n_r": 4}})


def test_direct_construction_rejects_bad_values():
    with pytest.raises(ValueError, match="kappa"):
        NavigationFunctionParams(kappa=-1.0)
    with pytest.raises(ValueError, match="n_r"):
        NavigationFunctionParams(n_r=0)


def test_boundary_radius_choices():
    assert boundary_radius_m(WS, P) == pytest.approx(math.hypot(10, 10) + math.hypot(0.2, 0.2))
    assert boundary_radius_m(WS, NavigationFunctionParams(boundary="inscribed")) == 10.0
    assert boundary_radius_m(WS, NavigationFunctionParams(boundary="none")) is None


# --- the potential (5.1)-(5.4) ---------------------------------------------------------------


OBS3 = (
    Obstacle("a", 2.0, 1.0, 0.0, 0.0, 1.5),
    Obstacle("b", -3.0, -2.5, 0.1, 0.0, 1.5),
    Obstacle("c", -1.0, 5.0, 0.0, -0.1, 1.0),
)


@pytest.mark.parametrize("obs", [OBS3[0], OBS3[1], OBS3[2]])
def test_potential_is_one_on_and_inside_an_obstacle(obs):
    r = obs.radius_m
    for p in [
        (obs.north_m + r, obs.east_m),
        (obs.north_m, obs.east_m - r),
        (obs.north_m + 0.3 * r, obs.east_m + 0.2 * r),
        obs.position,
    ]:
        assert potential(p, TARGET, OBS3, WS, P) == 1.0
        assert log_potential(p, TARGET, OBS3, WS, P) == 0.0
    assert potential((obs.north_m + 1.01 * r, obs.east_m), TARGET, OBS3, WS, P) < 1.0


def test_potential_is_zero_at_the_target_and_in_unit_interval():
    assert potential(TARGET, TARGET, OBS3, WS, P) == 0.0
    assert log_potential(TARGET, TARGET, OBS3, WS, P) == -math.inf
    grid = np.linspace(-10, 10, 41)
    u = potential_grid(grid[:, None], grid[None, :], TARGET, OBS3, WS, P)
    assert u.shape == (41, 41) and np.all((u >= 0.0) & (u <= 1.0)) and np.isfinite(u).all()


def test_obstacle_wins_when_the_target_is_inside_it():
    obs = (Obstacle("t", TARGET[0], TARGET[1], 0.0, 0.0, 1.0),)
    assert potential(TARGET, TARGET, obs, WS, P) == 1.0


@pytest.mark.parametrize("kappa", [1.6, 3.8, 5.4])
@pytest.mark.parametrize("p", [(8.0, 0.0), (0.0, 0.0), (4.0, -3.0), (-7.0, 6.5), (-1.0, 2.7)])
def test_potential_equals_the_direct_formula(p, kappa):
    params = nf_params(kappa=kappa)
    r0 = boundary_radius_m(WS, params)
    ref = naive_potential(p, TARGET, OBS3, r0, kappa)
    assert potential(p, TARGET, OBS3, WS, params) == pytest.approx(ref, rel=1e-12)


def test_potential_without_boundary_term_and_outside_inscribed_ball():
    none = nf_params(boundary="none")
    p = (4.0, -3.0)
    gamma = (p[0] - TARGET[0]) ** 2 + p[1] ** 2
    prod = math.prod((p[0] - o.north_m) ** 2 + (p[1] - o.east_m) ** 2 for o in OBS3)
    assert potential(p, TARGET, OBS3, WS, none) == pytest.approx(gamma / (gamma**1.6 + prod) ** (1 / 1.6))
    inscribed = nf_params(boundary="inscribed")
    assert potential((9.0, 9.0), TARGET, OBS3, WS, inscribed) == 1.0  # corner: outside r_0 = 10 m


def test_potential_grid_matches_the_scalar_function():
    pts_n = np.array([8.0, 0.0, 4.0, -7.0, 2.0, -8.0])
    pts_e = np.array([0.0, 0.0, -3.0, 6.5, 1.0, 0.0])
    grid = potential_grid(pts_n, pts_e, TARGET, OBS3, WS, P)
    assert grid == pytest.approx(
        [potential((n, e), TARGET, OBS3, WS, P) for n, e in zip(pts_n, pts_e, strict=True)]
    )
    chunked = log_potential_grid(pts_n, pts_e, TARGET, OBS3, WS, P, chunk_elements=2)
    whole = log_potential_grid(pts_n, pts_e, TARGET, OBS3, WS, P)
    np.testing.assert_allclose(chunked, whole, rtol=1e-15)
    assert chunked[-1] == -math.inf and grid[-1] == 0.0


@pytest.mark.parametrize("n", [100, 500, 1000])
def test_log_space_is_finite_and_exact_where_the_naive_product_overflows(n):
    obs = far_ring(n)
    r0 = boundary_radius_m(WS, P)
    p = (3.0, 1.0)
    betas = np.array([(p[0] - o.north_m) ** 2 + (p[1] - o.east_m) ** 2 for o in obs])
    with np.errstate(over="ignore"):
        assert np.prod(betas) == math.inf  # the product of (5.1) overflows float64
    for kappa in (1.6, float(n)):  # Table 7.3 kappa, and the recommended kappa ~ N_o
        params = nf_params(kappa=kappa)
        with np.errstate(over="ignore", invalid="ignore"):
            naive = naive_potential(p, TARGET, obs, r0, kappa)
        lu = log_potential(p, TARGET, obs, WS, params)
        assert math.isfinite(lu)
        assert lu == pytest.approx(decimal_log_potential(p, TARGET, obs, r0, kappa), rel=1e-9)
        if kappa == float(n):  # U is O(0.01) here, but the naive formula gives inf / inf or 0
            assert math.exp(lu) > 1e-3 and not naive > 0.0


@pytest.mark.parametrize("n", [100, 500, 1000])
def test_step_with_many_far_symmetric_obstacles_heads_straight_for_the_target(n):
    obs = far_ring(n)
    for kappa in (1.6, float(n)):
        params = nf_params(kappa=kappa)
        inp = PlannerInput(WS, own_at(START, math.pi), START, TARGET, obs, step_dt_s=5.0)
        for variant in Variant:
            res = step(inp, params, variant)
            assert res.next_waypoint == pytest.approx((7.0, 0.0)) and math.isfinite(res.cost)
            assert not res.stuck and res.candidates == 120


def test_log_space_keeps_the_sign_of_delta_u_when_u_underflows():
    mover = Obstacle("m", 0.0, 0.0, 0.1, 0.0, 1.5)  # moving north
    obs = (mover, *far_ring(1000))
    ahead, behind = (2.2, 0.0), (-2.2, 0.0)
    for p, sign in ((ahead, 1.0), (behind, -1.0)):
        now = log_potential(p, TARGET, obs, WS, P)
        nxt = log_potential(p, TARGET, (mover.predicted(5.0), *obs[1:]), WS, P)
        assert math.isfinite(now) and now < -700.0  # U itself underflows to 0 in float64
        assert math.exp(now) == 0.0 and delta_potential(p, TARGET, obs, WS, P, 5.0) == 0.0
        assert math.copysign(1.0, nxt - now) == sign


def test_delta_u_is_positive_ahead_of_and_negative_behind_a_moving_obstacle():
    obs = (Obstacle("m", 0.0, 2.0, 0.0, 0.2, 1.5),)  # moving east
    for dt in (1.0, 5.0):
        assert delta_potential((0.0, 4.5), TARGET, obs, WS, P, dt) > 0.0  # it comes towards p
        assert delta_potential((0.0, -0.5), TARGET, obs, WS, P, dt) < 0.0  # it moves away from p
        assert delta_potential((0.0, 2.0), TARGET, obs, WS, P, 0.0) == 0.0


# --- candidate set (5.6) and cost (5.7) --------------------------------------------------------


def test_candidate_set_is_the_chebyshev_ring_without_the_current_node():
    inp = PlannerInput(WS, own_at((2.0, 1.0), math.pi), (2.0, 1.0), TARGET, ())
    res = step(inp, P, Variant.ORIGINAL)
    assert res.candidates == (2 * P.n_r + 1) ** 2 - 1 == 120
    corner = PlannerInput(WS, own_at((10.0, 10.0), math.pi), (10.0, 10.0), TARGET, ())
    assert step(corner, P, Variant.ORIGINAL).candidates == (P.n_r + 1) ** 2 - 1
    small = nf_params(n_r=2)
    assert step(inp, small, Variant.ORIGINAL).candidates == 24


def test_current_waypoint_is_snapped_to_the_nearest_node():
    inp = PlannerInput(WS, own_at((2.03, 0.96), math.pi), (2.03, 0.96), TARGET, ())
    nxt = step(inp, P, Variant.ORIGINAL).next_waypoint
    assert WS.chebyshev_cells(nxt, (2.0, 1.0)) == pytest.approx(P.n_r)


def test_cost_is_eq_5_7_and_target_in_range_is_chosen():
    inp = PlannerInput(WS, own_at((0.0, 0.0), math.pi), (0.0, 0.0), TARGET, OBS3)
    res = step(inp, P, Variant.ORIGINAL)
    u = potential(res.next_waypoint, TARGET, OBS3, WS, P)
    assert res.cost == pytest.approx(u + P.gamma1 * math.dist(res.next_waypoint, TARGET), rel=1e-9)
    near = PlannerInput(WS, own_at((-7.2, 0.6), math.pi), (-7.2, 0.6), TARGET, ())
    done = step(near, P)
    assert done.reached and done.next_waypoint == TARGET
    blocked = PlannerInput(WS, own_at((-7.2, 0.6), math.pi), (-7.2, 0.6), TARGET, (Obstacle("t", -8.0, 0.5),))
    res = step(blocked, P)
    assert not res.reached and "target within range but blocked" in res.notes


def test_candidates_inside_obstacles_now_or_next_are_never_chosen():
    # the direct step (7, 0) is free now but inside the obstacle after step_dt_s
    obs = (Obstacle("x", 5.2, 0.0, 0.3, 0.0, 1.5),)
    inp = PlannerInput(WS, own_at(START, math.pi), START, TARGET, obs, step_dt_s=5.0)
    for variant in Variant:
        nxt = step(inp, P, variant).next_waypoint
        assert math.dist(nxt, obs[0].position) > 1.5
        assert math.dist(nxt, obs[0].predicted(5.0).position) > 1.5


def test_no_free_candidate_returns_the_current_node_stuck():
    wall = tuple(Obstacle(f"w{k}", 8.0 + dn, dn2, 0.0, 0.0, 0.9) for k, (dn, dn2) in enumerate(
        [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
    ))  # fmt: skip
    inp = PlannerInput(WS, own_at(START, math.pi), START, TARGET, wall)
    res = step(inp, P)
    assert res.stuck and res.next_waypoint == START and res.candidates == 0


def test_stuck_on_a_plateau_of_the_cost():
    flat = nf_params(gamma1=0.0, boundary="inscribed")
    inp = PlannerInput(WS, own_at((9.8, 9.8), math.pi), (9.8, 9.8), TARGET, ())
    assert step(inp, flat, Variant.ORIGINAL).stuck  # U = 1 outside the boundary ball: no descent
    assert not step(PlannerInput(WS, own_at(START, math.pi), START, TARGET, OBS3), P).stuck


def test_bad_input_raises_value_error():
    own = own_at(START, math.pi)
    with pytest.raises(ValueError, match="current_waypoint"):
        step(PlannerInput(WS, own, (math.nan, 0.0), TARGET, ()), P)
    with pytest.raises(ValueError, match="outside the workspace"):
        step(PlannerInput(WS, own, START, (30.0, 0.0), ()), P)
    with pytest.raises(ValueError, match="step_dt_s"):
        step(PlannerInput(WS, own, START, TARGET, (), step_dt_s=-1.0), P)
    with pytest.raises(ValueError, match="target"):
        potential((0.0, 0.0), (math.inf, 0.0), (), WS, P)


obstacle_st = st.builds(
    Obstacle,
    st.just("o"),
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    st.floats(0.3, 2.0),
)


@settings(max_examples=150)
@given(
    cur=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    target=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    obstacles=st.lists(obstacle_st, max_size=6),
    dt=st.floats(0.0, 10.0),
    situation=st.sampled_from(list(Situation)),
    role=st.sampled_from(list(Role)),
    variant=st.sampled_from(list(Variant)),
)
def test_step_picks_a_free_grid_node_within_the_chebyshev_range(cur, target, obstacles, dt, situation, role,
                                                              variant):  # fmt: skip
    obstacles = tuple(
        Obstacle(f"o{k}", *o.position, *o.velocity, o.radius_m) for k, o in enumerate(obstacles)
    )
    own = own_at(cur, 1.0)
    encs = tuple(encounter(own, o, situation, role) for o in obstacles[:2])
    res = step(PlannerInput(WS, own, cur, target, obstacles, encs, 0.0, dt), P, variant)
    pc = WS.node(*WS.nearest_node(*cur))
    nxt = res.next_waypoint
    assert WS.chebyshev_cells(pc, nxt) <= P.n_r + 1e-9 and math.isfinite(res.cost)
    if res.candidates == 0:
        assert res.stuck and nxt == pc
        return
    if res.reached:
        assert nxt == target
    else:
        i, j = WS.nearest_node(*nxt)
        assert WS.node(i, j) == pytest.approx(nxt) and nxt != pc
    for o in obstacles:
        assert math.dist(nxt, o.position) > o.radius_m
        assert math.dist(nxt, o.predicted(dt).position) > o.radius_m


# --- decision module: COLREGs rules ----------------------------------------------------------


@pytest.mark.parametrize("theta_deg", [0.0, 37.0, 90.0, 200.0, 311.0])
@pytest.mark.parametrize("offset_m", [0.0, 0.3, -0.3])
def test_head_on_step_goes_to_starboard_of_the_direct_line_in_any_orientation(theta_deg, offset_m):
    th = math.radians(theta_deg)
    start, target, o_pos, o_vel = rotate_scene(th, [START, TARGET, (0.0, offset_m), (0.1, 0.0)])
    obs = (Obstacle("h", *o_pos, *o_vel, 1.5),)
    own = own_at(start, math.pi + th)
    enc = (encounter(own, obs[0], Situation.HEAD_ON, Role.GIVE_WAY),)
    inp = PlannerInput(BIG, own, start, target, obs, enc, 0.0, 5.0)
    res = step(inp, P, Variant.COLREGS)
    pc = BIG.node(*BIG.nearest_node(*start))
    assert cross(sub(target, pc), sub(res.next_waypoint, pc)) > 0.0
    assert any("Rule 14" in n for n in res.notes)


@pytest.mark.parametrize("theta_deg", [0.0, 37.0, 90.0, 200.0, 311.0])
def test_original_variant_passes_to_port_where_colregs_goes_starboard(theta_deg):
    th = math.radians(theta_deg)
    # a head-on vessel slightly to own starboard (west of the line when heading south), 5 m ahead
    start, target, o_pos, o_vel = rotate_scene(th, [(5.0, 0.0), TARGET, (0.0, -0.4), (0.1, 0.0)])
    obs = (Obstacle("h", *o_pos, *o_vel, 1.5),)
    own = own_at(start, math.pi + th)
    enc = (encounter(own, obs[0], Situation.HEAD_ON, Role.GIVE_WAY),)
    inp = PlannerInput(BIG, own, start, target, obs, enc, 0.0, 5.0)
    pc = BIG.node(*BIG.nearest_node(*start))
    original = step(inp, P, Variant.ORIGINAL).next_waypoint
    colregs = step(inp, P, Variant.COLREGS).next_waypoint
    assert cross(sub(target, pc), sub(original, pc)) < 0.0  # port: a Rule 14 violation
    assert cross(sub(target, pc), sub(colregs, pc)) > 0.0
    assert step(inp, P, Variant.ORIGINAL) == step(
        PlannerInput(BIG, own, start, target, obs, (), 0.0, 5.0), P, Variant.ORIGINAL
    )  # the original ignores encounters


@pytest.mark.parametrize("theta_deg", [0.0, 37.0, 90.0, 200.0])
def test_crossing_give_way_does_not_lead_ahead_of_the_other_vessel(theta_deg):
    th = math.radians(theta_deg)
    # scenario 3: a vessel from own starboard (west) heading east on a collision course
    start, target, o_pos, o_vel = rotate_scene(th, [(6.0, 0.0), TARGET, (2.0, -3.0), (0.0, 0.15)])
    obs = Obstacle("c", *o_pos, *o_vel, 1.5)
    own = own_at(start, math.pi + th)
    enc = (encounter(own, obs, Situation.CROSSING, Role.GIVE_WAY),)
    inp = PlannerInput(BIG, own, start, target, (obs,), enc, 0.0, 5.0)
    pc = BIG.node(*BIG.nearest_node(*start))
    res = step(inp, P, Variant.COLREGS)
    d = np.array([res.next_waypoint[0] - pc[0]]), np.array([res.next_waypoint[1] - pc[1]])
    assert not_ahead_of_bow(pc, *d, obs, 5.0)[0]
    los = sub(obs.predicted(5.0).position, pc)
    assert cross(los, sub(res.next_waypoint, pc)) > 0.0  # turned to starboard of the other
    original = step(inp, P, Variant.ORIGINAL).next_waypoint
    assert cross(sub(target, pc), sub(original, pc)) < 0.0  # the baseline turns to port, ahead of it


def test_not_ahead_of_bow_geometry():
    other = Obstacle("c", 0.0, -3.0, 0.0, 0.2, 1.0)  # heading east along north = 0
    origin = (2.0, 0.0)
    dn = np.array([-4.0, -4.0, -1.0])
    de = np.array([2.0, -6.0, 0.0])
    # crosses 1 m ahead of its bow at s = 0.5 | crosses behind it | does not reach the track
    assert list(not_ahead_of_bow(origin, dn, de, other, 10.0)) == [False, True, True]
    on_track = not_ahead_of_bow((0.0, 0.0), dn, de, other, 10.0)
    assert on_track.all()


@pytest.mark.parametrize("situation", [Situation.CROSSING, Situation.OVERTAKEN])
def test_stand_on_keeps_course_while_the_cpa_is_safe(situation):
    # a give-way vessel on own port side that is acting (CPA safe); target off to starboard
    target = (-8.0, -6.0)
    obs = (Obstacle("g", 2.0, 6.0, 0.0, -0.1, 1.5),)
    own = own_at(START, math.pi)
    enc = encounter(own, obs[0], situation, Role.STAND_ON)
    safe = dataclasses.replace(enc, cpa_m=4.0)
    inp = PlannerInput(WS, own, START, target, obs, (safe,), 0.0, 5.0)
    res = step(inp, P, Variant.COLREGS)
    heading = math.atan2(res.next_waypoint[1] - START[1], res.next_waypoint[0] - START[0])
    assert abs(wrap_pi(heading - math.pi)) <= math.radians(P.colregs.stand_on_half_angle_deg)
    free = step(inp, P, Variant.ORIGINAL).next_waypoint
    assert abs(wrap_pi(math.atan2(free[1] - START[1], free[0] - START[0]) - math.pi)) > math.radians(20)


def test_stand_on_acts_when_cpa_is_unsafe_but_never_turns_to_port_for_a_port_vessel():
    target = (-8.0, 6.0)  # the unconstrained step would turn to port (east when heading south)
    obs = (Obstacle("g", 4.0, 3.0, 0.0, -0.15, 1.5),)
    own = own_at(START, math.pi)
    enc = encounter(own, obs[0], Situation.CROSSING, Role.STAND_ON)
    assert enc.side is Side.PORT and enc.cpa_m < 2.5 and enc.tcpa_s < 20.0
    inp = PlannerInput(WS, own, START, target, obs, (enc,), 0.0, 5.0)
    res = step(inp, P, Variant.COLREGS)
    assert any("Rule 17(b)" in n for n in res.notes)
    assert not any("keep course" in n for n in res.notes)
    assert cross((-1.0, 0.0), sub(res.next_waypoint, START)) >= 0.0  # not to port of the course
    r = np.arange(-5, 6) * 0.2
    dn, de = (x.ravel() for x in np.meshgrid(r, r, indexing="ij"))
    cp = ColregsFilterParams()
    plain = dataclasses.replace(cp, stand_on=dataclasses.replace(cp.stand_on, crossing_turn=False))
    mask = colregs_filter(START, dn, de, own, (enc,), {"g": obs[0]}, 5.0, plain).mask
    assert mask.sum() == 66 and np.all(de[mask] <= 0.0)  # every port-turn candidate is removed
    # with the substantial starboard alteration: only headings >= 30 deg to starboard of south,
    # i.e. west of the line de = -tan(30 deg) |dn| through the origin (heading south: dn < 0)
    turned = colregs_filter(START, dn, de, own, (enc,), {"g": obs[0]}, 5.0, cp).mask
    assert np.array_equal(turned, mask & (-de >= math.sin(math.radians(30.0)) * np.hypot(dn, de) - 1e-9))


def test_rule_17c_also_holds_for_a_vessel_fine_on_the_port_bow():
    # the stand-on vessel's encounter with the other 5 deg on the port bow: side AHEAD, not PORT
    own = own_at(START, math.pi)
    brg = math.pi - math.radians(5.0)
    g = Obstacle("g", START[0] + 5.0 * math.cos(brg), START[1] + 5.0 * math.sin(brg), 0.0, -0.05, 1.5)
    enc = dataclasses.replace(
        encounter(own, g, Situation.CROSSING, Role.STAND_ON), cpa_m=0.5, tcpa_s=10.0, side=Side.AHEAD
    )
    assert enc.relative_bearing_rad < 0.0
    r = np.arange(-5, 6) * 0.2
    dn, de = (x.ravel() for x in np.meshgrid(r, r, indexing="ij"))
    mask = colregs_filter(START, dn, de, own, (enc,), {"g": g}, 5.0, ColregsFilterParams()).mask
    assert np.all(de[mask] <= 0.0)  # no candidate to port (east when heading south)


def test_filter_skips_a_rule_that_would_remove_every_candidate():
    own = own_at((0.0, 0.0), math.pi)
    a = Obstacle("a", -4.0, 0.0, 0.1, 0.0)  # head-on, dead ahead
    encs = (encounter(own, a, Situation.HEAD_ON, Role.GIVE_WAY),)
    r = np.arange(-5, 6) * 0.2
    dn, de = (x.ravel() for x in np.meshgrid(r, r, indexing="ij"))
    keep = (dn != 0) | (de != 0)
    dn, de = dn[keep], de[keep]
    port_only = de > 0.0  # e.g. obstacles left only port-side candidates free
    res = colregs_filter((0.0, 0.0), dn, de, own, encs, {"a": a}, 5.0, ColregsFilterParams(), port_only)
    assert np.array_equal(res.mask, port_only)
    assert res.notes == ("a: Rule 14 starboard of line of sight would remove all candidates, skipped",)
    full = colregs_filter((0.0, 0.0), dn, de, own, encs, {"a": a}, 5.0, ColregsFilterParams())
    assert full.mask.any() and np.all(de[full.mask] < 0.0)
    # abaft the beam the line-of-sight rule no longer applies
    behind = Obstacle("a", 3.0, 1.0, 0.1, 0.0)
    res = colregs_filter((0.0, 0.0), dn, de, own, encs, {"a": behind}, 5.0, ColregsFilterParams())
    assert res.mask.all() and res.notes == ()
    # ignored: no situation, or neither role nor risk, or an unknown obstacle
    quiet = (
        encounter(own, a, Situation.NONE, Role.NONE),
        encounter(own, a, Situation.HEAD_ON, Role.NONE, risk=False),
        encounter(own, Obstacle("zz", 1.0, 1.0), Situation.HEAD_ON, Role.GIVE_WAY),
    )
    res = colregs_filter((0.0, 0.0), dn, de, own, quiet, {"a": a}, 5.0, ColregsFilterParams())
    assert res.mask.all() and res.notes == ("zz: encounter without obstacle, ignored",)


def test_overtaking_keeps_out_of_the_way_to_starboard():
    obs = Obstacle("s", 5.5, 0.1, -0.06, 0.0, 1.5)  # slow vessel ahead on the same course
    own = own_at(START, math.pi)
    enc = (encounter(own, obs, Situation.OVERTAKING, Role.GIVE_WAY),)
    inp = PlannerInput(WS, own, START, TARGET, (obs,), enc, 0.0, 5.0)
    nxt = step(inp, P).next_waypoint
    assert cross(sub(obs.predicted(5.0).position, START), sub(nxt, START)) > 0.0
    assert any("Rule 13 starboard of line of sight" in n for n in step(inp, P).notes)
    either = nf_params(colregs=ColregsFilterParams(overtaking_side="either"))
    assert not any("line of sight" in n for n in step(inp, either).notes)


def test_algorithm2_literal_head_on_flag():
    head_on = (Obstacle("h", 0.0, 0.5, 0.1, 0.0),)
    assert algorithm2_head_on_flag(START, TARGET, head_on, WS.d_y, P.n_h) == 0
    assert algorithm2_head_on_flag(START, TARGET, (Obstacle("h", 0.0, 1.5, 0.1, 0.0),), WS.d_y, P.n_h) == 1
    assert algorithm2_head_on_flag(START, TARGET, (Obstacle("h", 0.0, 0.5, 0.1, 0.05),), WS.d_y, P.n_h) == 1
    assert algorithm2_head_on_flag(START, TARGET, (Obstacle("h", 9.0, 0.0, 0.1, 0.0),), WS.d_y, P.n_h) == 1


# --- multi-step rollouts (planner only, obstacles at constant velocity) ----------------------


def rollout(obstacles, situation, role, variant=Variant.COLREGS, max_steps=120):
    """Step waypoint to waypoint at SPEED; the encounter role is held while the vessels close
    (as the assessment keeps an established role). Returns the waypoints, the times and whether
    the target was reached."""
    n_r_len = P.n_r * WS.d_x
    dt = n_r_len / SPEED
    pos, heading, t = START, math.pi, 0.0
    path, times = [pos], [0.0]
    for _ in range(max_steps):
        obs = tuple(o.predicted(t) for o in obstacles)
        own = own_at(pos, heading)
        encs = tuple(
            e
            for e in (encounter(own, o, situation, role) for o in obs)
            if e.tcpa_s > 0.0 or e.distance_m < 2.5
        )
        res = step(PlannerInput(WS, own, pos, TARGET, obs, encs, t, dt), P, variant)
        nxt = res.next_waypoint
        seg = math.dist(pos, nxt)
        if seg > 0:
            heading = math.atan2(nxt[1] - pos[1], nxt[0] - pos[0])
        t += seg / SPEED
        pos = nxt
        path.append(pos)
        times.append(t)
        if res.reached:
            return path, times, True
    return path, times, False


def sampled(path, times, obstacle, n=40):
    """(own position, obstacle position) pairs sampled along every segment, in time order."""
    out = []
    for (p0, t0), (p1, t1) in zip(
        zip(path, times, strict=True), zip(path[1:], times[1:], strict=True), strict=False
    ):
        for s in np.linspace(0.0, 1.0, n):
            q = (p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1]))
            out.append((q, obstacle.predicted(t0 + s * (t1 - t0)).position))
    return out


def test_rollout_head_on_reaches_target_passing_port_to_port():
    ts = Obstacle("ts1", -6.0, 0.0, 0.1, 0.0, 1.5)  # thesis scenario 2
    path, times, reached = rollout((ts,), Situation.HEAD_ON, Role.GIVE_WAY)
    assert reached and path[-1] == TARGET
    pairs = sampled(path, times, ts)
    assert min(math.dist(q, o) for q, o in pairs) > ts.radius_m
    q, o = min(pairs, key=lambda qo: math.dist(*qo))
    assert cross(ts.velocity, sub(q, o)) < 0.0  # own ship on the other's port side at the CPA
    _, _, reached_o = rollout((ts,), Situation.HEAD_ON, Role.GIVE_WAY, Variant.ORIGINAL)
    assert reached_o


def track_crossings(pairs, other):
    """The (own, other) samples where own ship has just crossed the other's course line."""
    out, last = [], 0.0
    for q, o in pairs:
        side = cross(other.velocity, sub(q, o))
        if side != 0.0:
            if last * side < 0.0:
                out.append((q, o))
            last = side
    return out


def test_rollout_crossing_reaches_target_passing_astern():
    ts = Obstacle("ts1", 0.0, -5.5, 0.0, 0.12, 1.5)  # thesis scenario 3, from own starboard
    path, times, reached = rollout((ts,), Situation.CROSSING, Role.GIVE_WAY)
    assert reached and path[-1] == TARGET
    pairs = sampled(path, times, ts)
    assert min(math.dist(q, o) for q, o in pairs) > ts.radius_m
    # wherever own ship crosses the other's course line, it is astern of the other
    crossings = track_crossings(pairs, ts)
    assert crossings
    for q, o in crossings:
        assert (q[0] - o[0]) * ts.velocity[0] + (q[1] - o[1]) * ts.velocity[1] < 0.0


def test_rollout_original_crossing_passes_ahead_of_the_bow():
    ts = Obstacle("ts1", 0.0, -5.5, 0.0, 0.12, 1.5)
    path, times, reached = rollout((ts,), Situation.CROSSING, Role.GIVE_WAY, Variant.ORIGINAL)
    assert reached
    crossings = track_crossings(sampled(path, times, ts), ts)
    ahead = [(q[0] - o[0]) * ts.velocity[0] + (q[1] - o[1]) * ts.velocity[1] > 0.0 for q, o in crossings]
    assert ahead and all(ahead)  # the baseline never crosses astern (Fig. 8.9-like violation)


@pytest.mark.parametrize(
    "ts",
    [
        Obstacle("ts1", -6.0, 0.0, 0.1, 0.0, 1.5),  # scenario 2, head-on
        Obstacle("ts1", 0.0, -5.5, 0.0, 0.12, 1.5),  # scenario 3, crossing from starboard
        Obstacle("ts1", 0.0, 5.0, 0.0, -0.125, 1.5),  # crossing from port: own ship stands on
    ],
)
def test_rollout_with_the_encounter_assessment_reaches_the_target_clear(ts):
    assessment = pytest.importorskip("guidance_service.encounters.assessment")
    dt = P.n_r * WS.d_x / SPEED
    pos, heading, t, previous = START, math.pi, 0.0, {}
    path, times = [pos], [0.0]
    for _ in range(120):
        own = own_at(pos, heading)
        obs = (ts.predicted(t),)
        encs = assessment.assess(own, obs, previous=previous)
        previous = {e.obstacle_id: e for e in encs}
        res = step(PlannerInput(WS, own, pos, TARGET, obs, encs, t, dt), P)
        nxt = res.next_waypoint
        if nxt != pos:
            heading = math.atan2(nxt[1] - pos[1], nxt[0] - pos[0])
        t += math.dist(pos, nxt) / SPEED
        pos = nxt
        path.append(pos)
        times.append(t)
        if res.reached:
            break
    assert res.reached
    assert min(math.dist(q, o) for q, o in sampled(path, times, ts)) > ts.radius_m


def test_motion_columns_numpy_and_python_paths_agree():
    from guidance_service.planners.navigation_function import _motion_columns

    rng = np.random.default_rng(3)
    k = 20
    near = np.vstack(
        (rng.uniform(-5, 5, (2, k)), rng.uniform(-0.3, 0.3, (2, k)), rng.uniform(0.5, 2, (1, k)))
    )
    many = _motion_columns(near, 5.0, 4.0)  # numpy path
    for j in range(k):
        one = _motion_columns(near[:, j : j + 1], 5.0, 4.0)  # Python-float path
        np.testing.assert_allclose(many[:, [j, k + j, 2 * k + j]], one, rtol=1e-14, atol=1e-14)


def test_crowded_scene_with_many_near_obstacles_picks_a_clear_waypoint():
    ring = tuple(
        Obstacle(
            f"r{k}", 8.0 + 2.6 * math.cos(a), 2.6 * math.sin(a), 0.05 * math.sin(a), -0.05 * math.cos(a), 0.4
        )
        for k, a in enumerate(np.linspace(0.0, 2.0 * math.pi, 30, endpoint=False))
    )
    inp = PlannerInput(WS, own_at(START, math.pi), START, TARGET, ring, step_dt_s=5.0)
    for variant in Variant:
        res = step(inp, P, variant)
        nxt = res.next_waypoint
        assert res.candidates > 0 and nxt != START
        for o in ring:
            for s in np.linspace(0.0, 1.0, 21):  # own ship reaches nxt after |nxt - start| / 0.2 m/s
                t = s * math.dist(START, nxt) / 0.2
                q = (START[0] + s * (nxt[0] - START[0]), START[1] + s * (nxt[1] - START[1]))
                assert math.dist(q, o.predicted(t).position) > o.radius_m


# --- additions to (5.6)-(5.7) (defaults of NavigationFunctionParams; 0 = the thesis) ------------


def test_defaults_switch_the_additions_on():
    d = NavigationFunctionParams()
    assert d.turn_weight > 0.0 and d.clearance_m > 0.0 and d.min_step_cells > 1 and d.turn_rate_rps > 0.0


@pytest.mark.parametrize("course_deg", [160.0, 200.0])
def test_turn_weight_prefers_the_candidate_closest_to_own_course(course_deg):
    crs = math.radians(course_deg)
    inp = PlannerInput(WS, own_at(START, crs), START, TARGET, ())
    thesis = step(inp, P, Variant.ORIGINAL).next_waypoint
    smooth = step(inp, nf_params(turn_weight=0.03), Variant.ORIGINAL)
    assert thesis == pytest.approx((7.0, 0.0))  # (5.7): straight at the target

    def turn(p: tuple[float, float]) -> float:
        return abs(wrap_pi(math.atan2(p[1] - START[1], p[0] - START[0]) - crs))

    assert turn(smooth.next_waypoint) < turn(thesis)
    # the reported cost stays (5.7) of the chosen waypoint, without the penalty
    u = potential(smooth.next_waypoint, TARGET, (), WS, P)
    assert smooth.cost == pytest.approx(u + P.gamma1 * math.dist(smooth.next_waypoint, TARGET), rel=1e-9)


def test_min_step_cells_drops_the_inner_candidates():
    inp = PlannerInput(WS, own_at((2.0, 1.0), math.pi), (2.0, 1.0), TARGET, ())
    res = step(inp, nf_params(min_step_cells=4), Variant.ORIGINAL)
    assert res.candidates == 120 - (2 * 3 + 1) ** 2 + 1 == 72
    assert WS.chebyshev_cells(res.next_waypoint, (2.0, 1.0)) >= 4 - 1e-9


def test_clearance_margin_keeps_candidates_off_the_keep_out_circle():
    rock = (Obstacle("rock", 7.0, 1.0, 0.0, 0.0, 0.9),)  # the direct step (7, 0) is 1.0 m from it
    inp = PlannerInput(WS, own_at(START, math.pi), START, TARGET, rock)
    greedy = nf_params(gamma1=10.0)  # the distance term dominates U: the step hugs the rock
    assert step(inp, greedy, Variant.ORIGINAL).next_waypoint == pytest.approx((7.0, 0.0))
    res = step(inp, nf_params(gamma1=10.0, clearance_m=0.3), Variant.ORIGINAL)
    assert math.dist(res.next_waypoint, rock[0].position) > 0.9 + 0.3


def test_turn_delay_blocks_a_candidate_the_obstacle_reaches_while_own_ship_turns():
    # own ship heads north at (8, 0); every step towards the target needs a turn of 90-180 deg,
    # during which a vessel coming from the east at 0.3 m/s sweeps over the current node
    crosser = (Obstacle("c", 8.0, 3.0, 0.0, -0.3, 0.8),)
    inp = PlannerInput(WS, own_at(START, 0.0), START, TARGET, crosser, step_dt_s=5.0)
    thesis = step(inp, P, Variant.ORIGINAL).next_waypoint
    delayed = step(inp, nf_params(turn_rate_rps=0.25), Variant.ORIGINAL).next_waypoint
    assert thesis == pytest.approx((7.0, -1.0)) and delayed != pytest.approx(thesis)
    # the chosen step: own ship stays at the node for |turn| / 0.25 s, then runs the leg at 0.2 m/s
    turn = abs(wrap_pi(math.atan2(delayed[1], delayed[0] - 8.0)))
    wait, run = turn / 0.25, math.dist(delayed, START) / 0.2
    for k in range(101):
        t = (wait + run) * k / 100
        s = max(0.0, (t - wait) / run)
        own_p = (8.0 + s * (delayed[0] - 8.0), s * delayed[1])
        assert math.dist(own_p, crosser[0].predicted(t).position) > 0.8


# --- the fast paths of the step agree with the reference code they replace ----------------------


def _random_near(rng: np.random.Generator, k: int, spread: float = 3.0) -> np.ndarray:
    """``(5, k)`` near obstacles relative to the node: some still, some inside the node's circle."""
    near = np.vstack(
        (
            rng.normal(0.0, spread, (2, k)),
            rng.choice([0.0, 0.05, 0.3], (2, k)) * rng.normal(0.0, 1.0, (2, k)),
            rng.uniform(0.3, 2.5, (1, k)),
        )
    )
    near[:, : k // 5] *= [[0.1], [0.1], [1.0], [1.0], [1.0]]  # a few with the node inside
    return near


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 8, 9, 16, 17, 40])
def test_turning_clearance_equals_the_reference_check(k):
    from guidance_service.planners import navigation_function as nf

    rng = np.random.default_rng(k)
    rows = row_table(5, 0.2, 0.2, 4)
    ring = rows.ring
    tau, dt = 5.0, 5.0
    for _ in range(20):
        near = _random_near(rng, k, spread=rng.choice([0.5, 2.0, 5.0]))
        qq = near[0] * near[0] + near[1] * near[1]
        cols = nf._distance_columns(near[0], near[1])
        d0 = ring.feat4 @ cols
        turn = nf._turn_angles(ring, rng.uniform(-math.pi, math.pi))
        ref_hit, ref_conf = nf._clearance_delayed(ring, turn / 0.25, d0, near, qq, dt, tau, True, 2.0)
        p = nf._width(k)
        d0_rows = np.zeros((rows.index.shape[0], p))
        d0_rows[:, :k] = d0[rows.index]
        with np.errstate(divide="ignore", invalid="ignore"):  # as in step (the node's row: 0 / 0)
            hit, conf = nf._clearance_turning(
                *nf_reference.row_tiles(rows, tau, p),
                turn[rows.index] / 0.25,
                d0_rows,
                near,
                qq,
                dt,
                2.0,
                True,
            )
        assert np.array_equal(hit[:-1], ref_hit[rows.index][:-1])  # the node's own flag is not used
        assert np.array_equal(conf, ref_conf[rows.index])


def test_near_bound_drops_only_obstacles_that_cannot_count(monkeypatch):
    from guidance_service.planners import navigation_function as nf

    rng = np.random.default_rng(7)
    scenes = []
    for _ in range(40):
        n = int(rng.integers(1, 60))
        obs = tuple(
            Obstacle(f"o{j}", *rng.normal((8.0, 0.0), 4.0), *rng.normal(0.0, 0.3, 2), rng.uniform(0.0, 2.0))
            for j in range(n)
        )
        own = own_at(START, rng.uniform(-math.pi, math.pi))
        scenes.append(PlannerInput(WS, own, START, TARGET, obs, step_dt_s=5.0))
    results = [step(inp, NavigationFunctionParams(), v) for inp in scenes for v in Variant]
    monkeypatch.setattr(nf, "_near", lambda obs, q2, *a: np.arange(q2.shape[0]))  # every obstacle
    assert results == [step(inp, NavigationFunctionParams(), v) for inp in scenes for v in Variant]


def test_logs_in_place_by_runs_equal_the_logs_of_every_row():

    rng = np.random.default_rng(5)
    for min_step in (0, 2, 4, 5):
        rows = row_table(5, 0.2, 0.2, min_step)
        d2 = rng.uniform(0.1, 100.0, (rows.ring.dn.shape[0], nf_reference.MANY + 77))
        want = np.log(d2).sum(axis=1)[rows.index]
        assert np.array_equal(nf_reference.log_sums(d2.copy(), rows), want)


def test_batched_colregs_rules_equal_the_single_rules():
    from guidance_service.planners import colregs_filter as production
    from tests.oracles import colregs_reference as cf

    rng = np.random.default_rng(11)
    dn = rng.uniform(-1.5, 1.5, 57)
    de = rng.uniform(-1.5, 1.5, 57)
    lines = [tuple(rng.normal(0.0, 3.0, 2)) for _ in range(6)] + [(1.0, 0.0)]
    columns = [[a for a, _ in lines], [b for _, b in lines], [1e-9 * math.hypot(*x) for x in lines]]
    rows = cf._starboard_rows(columns, dn, de)
    assert np.array_equal(cf._starboard_rows([c[:1] for c in columns], dn, de), rows[:1])
    for line, row in zip(lines, rows, strict=True):
        assert np.array_equal(row, cf.starboard_of_line(*line, dn, de))
    assert cf._row_bits(rows) == [cf.mask_bits(r) for r in rows]
    assert np.array_equal(cf.bits_mask(cf.mask_bits(rows[0]), 57), rows[0])
    origin = (0.3, -0.2)
    bows, states = [], []
    for _ in range(30):
        state = (*rng.normal(0.0, 1.5, 2), *rng.normal(0.0, 0.3, 2), 0.5)
        speed = math.hypot(state[2], state[3])
        if cf._bow_row(origin[0], origin[1], state, speed, 2.0, bows) >= 0:
            states.append((state, speed))
    assert len(states) > 3
    removed = cf._ahead_of_bow_rows(bows, dn, de, 5.0)
    for (state, _speed), row in zip(states, removed, strict=True):
        obs = Obstacle("b", state[0], state[1], state[2], state[3], state[4])
        assert np.array_equal(~row, production.not_ahead_of_bow(origin, dn, de, obs, 5.0, 2.0))
    one = cf._ahead_of_bow_rows(bows[:1], dn, de, 5.0)  # the plain-float path
    assert np.array_equal(one, removed[:1])


@given(
    st.floats(-30.0, 30.0, allow_nan=False),
    st.floats(-30.0, 30.0, allow_nan=False),
    st.sampled_from([((20.0, 20.0), (100, 100)), ((12.0, 30.0), (37, 90)), ((5.0, 5.0), (7, 3))]),
)
def test_workspace_snap_is_nearest_node_and_node_bit_for_bit(north, east, grid):
    from guidance_service.world import Workspace

    ws = Workspace(size_m=grid[0], cells=grid[1], center_m=(1.5, -2.0))
    i, j = ws.nearest_node(north, east)
    assert ws.snap(north, east) == (i, j, *ws.node(i, j))


# --- Rule 17(b): when the stand-on vessel acts, and how (colregs_filter, shared with the SF) ---


def test_stand_on_act_time_is_the_turn_then_the_cpa_growth():
    from guidance_service.planners.colregs_filter import stand_on_act_time_s

    turn = math.radians(30.0)
    # turn / rate + (clearance - cpa) / (2 u sin(turn / 2)), by hand: 3 s + 1.0 / (0.5 sin 15 deg)
    want = 3.0 + 1.0 / (2.0 * 0.25 * math.sin(math.radians(15.0)))
    assert stand_on_act_time_s(0.2, 1.2, 0.25, turn, math.radians(10.0)) == pytest.approx(want, rel=1e-12)
    assert stand_on_act_time_s(0.2, 1.2, 0.25, turn, 0.0) == pytest.approx(want - 3.0, rel=1e-12)
    assert stand_on_act_time_s(1.5, 1.2, 0.25, turn, 0.0) == 0.0  # already clear: no time needed
    assert stand_on_act_time_s(0.2, 1.2, 0.0, turn, 0.0) == math.inf  # stopped: act at once


@pytest.mark.parametrize(
    ("cpa", "tcpa", "cap", "acts"),
    [
        # need = lead 4 s + 3 s turn + (1.2 - 0.2) / (0.5 sin 15 deg) = 14.727 s; x margin 1.3 = 19.146 s
        (0.2, 19.1, 30.0, True),
        (0.2, 19.2, 30.0, False),  # earlier than the action needs: stand on (17(a))
        (0.2, 19.1, 19.0, False),  # the cap bounds the time whatever the need
        (0.2, 18.9, 19.0, True),
        (0.2, -0.1, 30.0, False),  # past the CPA
        (1.19, 5.0, 30.0, True),
        (1.2, 5.0, 30.0, False),  # CPA at the clearance: no risk to act on
    ],
)
def test_stand_on_acts_on_both_sides_of_the_thresholds(cpa, tcpa, cap, acts):
    from guidance_service.planners.colregs_filter import stand_on_acts

    turn, rate = math.radians(30.0), math.radians(10.0)
    assert stand_on_acts(cpa, tcpa, 1.2, 0.25, turn, rate, 1.3, cap, 4.0) is acts


@pytest.mark.parametrize(
    ("cpa", "tcpa", "range_m", "acts"),
    [
        # inside the 17(a) window (range <= 2.43 m): act as soon as the CPA is below the clearance,
        # also earlier than the timing rule (19.146 s) and beyond its cap (19 s)
        (0.2, 25.0, 2.43, True),
        (1.19, 40.0, 1.0, True),
        (1.2, 25.0, 1.0, False),  # the give-way vessel has acted: keep course
        (0.2, -0.1, 1.0, False),  # past the CPA
        # beyond it: keep course and speed until the timing rule (17(a)(i)), then act (17(b))
        (0.2, 25.0, 2.44, False),
        (0.2, 19.2, 5.0, False),
        (0.2, 18.9, 5.0, True),
    ],
)
def test_stand_on_acts_readily_inside_the_rule_17a_window_only(cpa, tcpa, range_m, acts):
    from guidance_service.planners.colregs_filter import stand_on_acts

    turn, rate = math.radians(30.0), math.radians(10.0)
    assert stand_on_acts(cpa, tcpa, 1.2, 0.25, turn, rate, 1.3, 19.0, 4.0, range_m, 2.43) is acts


def test_must_act_scales_the_rule_17a_window_with_the_radius():
    """The window is ``stand_on.hold_range_factor`` (3: the evaluator's 3000 m over the 1000 m safe
    distance the standard set's radius stands for) times the obstacle's radius."""
    from guidance_service.planners.colregs_filter import must_act

    own = own_at(START, math.pi)
    far = Obstacle("g", START[0] - 2.5, START[1] - 0.1, 0.0, 0.001, 0.81)
    enc = dataclasses.replace(
        encounter(own, far, Situation.CROSSING, Role.STAND_ON), cpa_m=0.3, tcpa_s=60.0, distance_m=2.42
    )
    cp = ColregsFilterParams()
    assert cp.stand_on.hold_range_factor == 3.0
    assert must_act(enc, 0.81, 0.25, cp)  # 2.42 m <= 3 x 0.81 m
    assert not must_act(dataclasses.replace(enc, distance_m=2.44), 0.81, 0.25, cp)
    off = dataclasses.replace(cp, stand_on=dataclasses.replace(cp.stand_on, hold_range_factor=0.0))
    assert not must_act(enc, 0.81, 0.25, off)  # no window: the timing rule (TCPA 60 s) holds it


@given(
    st.floats(-math.pi, math.pi),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(math.radians(5.0), math.radians(85.0)),
)
@settings(max_examples=200, deadline=None)
def test_turn_away_keeps_exactly_the_headings_out_of_the_track(course, on, oe, turn):
    """turn_away_side picks the side of the other's course line own ship is on; turn_away keeps the
    candidates heading at least ``turn`` off the other's course towards that side."""
    from guidance_service.planners.colregs_filter import turn_away, turn_away_side

    speed = 0.4
    other = (on, oe, speed * math.cos(course), speed * math.sin(course), 0.8)
    side = turn_away_side(0.0, 0.0, other, speed)
    # own ship (the origin) relative to the line: + to starboard of the other's course
    lateral = -math.sin(course) * (0.0 - on) + math.cos(course) * (0.0 - oe)
    assert side == (-1.0 if lateral < 0.0 else 1.0)
    ang = np.linspace(-math.pi, math.pi, 721)[:-1]
    dn, de = np.cos(ang), np.sin(ang)
    keep = turn_away(math.cos(course), math.sin(course), side, math.sin(turn), dn, de)
    off = np.array([wrap_pi(a - course) for a in ang]) * side  # angle off its course, + = away side
    clear = (off >= turn + 1e-6) & (off <= math.pi - turn - 1e-6)
    near = (np.abs(off - turn) < 1e-6) | (np.abs(off - (math.pi - turn)) < 1e-6)
    assert np.array_equal(keep[~near], clear[~near])


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_overtaken_stand_on_moves_out_of_the_track_to_starboard(method):
    """A faster vessel comes up dead astern on a collision course: the stand-on own ship (Rule 17(b))
    moves out of its track, to starboard, at least the turn-away angle, never to port."""

    own = own_at(START, math.pi)  # heading south
    obs = (Obstacle("o", START[0] + 3.5, START[1], -0.38, 0.0, 0.8),)  # 3.5 m astern, 0.38 m/s south
    enc = encounter(own, obs[0], Situation.OVERTAKEN, Role.STAND_ON)
    assert enc.cpa_m < 0.01 and 0.0 < enc.tcpa_s < 20.0
    inp = PlannerInput(WS, own, START, TARGET, obs, (enc,), 0.0, 5.0)
    if method == "nf":
        res = step(inp, P, Variant.COLREGS)
        turn_deg = P.colregs.stand_on.turn_deg
    else:
        sp = sf.StreamFunctionParams()
        res = sf.step(inp, sp, Variant.COLREGS)
        turn_deg = sp.stand_on.turn_deg
    assert res.candidates > 0
    assert any("Rule 17(b) stand-on acts" in n for n in res.notes) or method == "sf"
    d = sub(res.next_waypoint, START)
    turn = wrap_pi(math.atan2(d[1], d[0]) - math.pi)  # + = starboard (west when heading south)
    assert turn >= math.radians(turn_deg) - 1e-9, res.notes  # off its course = off own course here


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_crossing_stand_on_acts_with_a_substantial_starboard_alteration(method):
    """A give-way vessel on the port bow that does not act (CPA 0, inside the Rule 17(a) window):
    the stand-on own ship turns at least ``stand_on.turn_deg`` to starboard of its course (Rule
    17(b), readily apparent), the rule removing candidates; with ``crossing_turn`` off only the
    17(c) rule (no port turn) holds."""
    own = own_at(START, math.pi)  # heading south: starboard is west (east < 0)
    g = Obstacle("g", START[0] - 2.0, START[1] + 2.0, 0.0, -0.2, 0.81)  # 2.8 m off the port bow, going west
    enc = encounter(own, g, Situation.CROSSING, Role.STAND_ON)
    assert enc.relative_bearing_rad < 0.0 and enc.cpa_m < 0.3 and enc.distance_m < 3.0 * 0.81 * 1.2
    target = (-8.0, 2.0)  # to port of the course: the unconstrained step would turn to port
    inp = PlannerInput(WS, own, START, target, (g,), (enc,), 0.0, 5.0)

    def turn_of(crossing_turn: bool) -> tuple[float, tuple[str, ...]]:
        if method == "nf":
            so = dataclasses.replace(P.colregs.stand_on, crossing_turn=crossing_turn)
            prm = dataclasses.replace(P, colregs=dataclasses.replace(P.colregs, stand_on=so))
            res = step(inp, prm, Variant.COLREGS)
        else:
            sp = sf.StreamFunctionParams()
            so = dataclasses.replace(sp.stand_on, crossing_turn=crossing_turn)
            sp = dataclasses.replace(sp, stand_on=so)
            res = sf.step(inp, sp, Variant.COLREGS)
        d = sub(res.next_waypoint, START)
        return wrap_pi(math.atan2(d[1], d[0]) - math.pi), res.notes  # + = starboard

    turn, notes = turn_of(True)
    assert turn >= math.radians(P.colregs.stand_on.turn_deg) - 1e-9, notes
    assert any("Rule 17(b) substantial starboard alteration removed" in n for n in notes), notes
    plain, notes = turn_of(False)
    assert not any("substantial starboard" in n for n in notes)
    assert plain >= -1e-9  # 17(c): never to port


def test_renamed_stand_on_keys_fail_naming_the_new_key():
    """The stand-on action's keys moved into one record (StandOnParams) for both planners; the old
    flat keys are rejected with the new key named, and the new keys set it."""
    with pytest.raises(
        ParamError, match=r"nf\.colregs\.stand_on_turn_deg: renamed: use nf\.colregs\.stand_on\.turn_deg"
    ):
        from_mapping(NavigationFunctionParams, {"colregs": {"stand_on_turn_deg": 20.0}}, "nf")
    with pytest.raises(ParamError, match=r"sf\.stand_on_tcpa_s: renamed: use sf\.stand_on\.act_tcpa_s"):
        from_mapping(sf.StreamFunctionParams, {"stand_on_tcpa_s": 10.0}, "sf")
    p = from_mapping(NavigationFunctionParams, {"colregs": {"stand_on": {"turn_deg": 20.0}}}, "nf")
    q = from_mapping(sf.StreamFunctionParams, {"stand_on": {"act_margin": 1.5}}, "sf")
    assert p.colregs.stand_on.turn_deg == 20.0 and q.stand_on.act_margin == 1.5
    assert type(p.colregs.stand_on) is type(q.stand_on)
