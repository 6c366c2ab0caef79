"""Stream-function planner (thesis section 5.2) and the automatic COLREGs vortex choice."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.frames import angle_diff, bearing_rad
from guidance_service.params import ParamError, from_mapping
from guidance_service.planners.base import PlannerInput, Variant
from guidance_service.planners.colregs_filter import not_ahead_of_bow
from guidance_service.planners.stream_function import (
    StreamFunctionParams,
    build_field,
    flow_velocity,
    obstacle_stream,
    ring_offsets,
    step,
    stream_difference,
    stream_grid,
    strengths,
)
from guidance_service.planners.vortex import astern_sign, choose_vortex, starboard_sign, vortex_strengths
from guidance_service.world import Obstacle, OwnShip, Workspace
from tests.oracles import sf_reference

WS = Workspace()  # 20 m basin, 100 x 100 cells, d = 0.2 m
P = StreamFunctionParams()
START, TARGET, SPEED = (8.0, 0.0), (-8.0, 0.0), 0.2
# "Everything within range": the pure circle theorem of (5.19), no thresholding, no motion.
WIDE = StreamFunctionParams(influence_factor=100.0, dynamic_component=False)


def _own(p: tuple[float, float], course: float, speed: float = SPEED) -> OwnShip:
    return OwnShip(p[0], p[1], course, speed * math.cos(course), speed * math.sin(course))


def _encounter(own: OwnShip, o: Obstacle, situation: Situation, role: Role, risk_m: float = 4.0) -> Encounter:
    """A minimal assessment (CPA/TCPA under constant velocities) with a given situation."""
    rn, re = o.north_m - own.north_m, o.east_m - own.east_m
    vn, ve = o.velocity_north_mps - own.velocity_north_mps, o.velocity_east_mps - own.velocity_east_mps
    vv = vn * vn + ve * ve
    tcpa = -(rn * vn + re * ve) / vv if vv > 0 else 0.0
    cpa = math.hypot(rn + vn * max(tcpa, 0.0), re + ve * max(tcpa, 0.0))
    rb = angle_diff(bearing_rad(own.north_m, own.east_m, o.north_m, o.east_m), own.course_rad)
    side = Side.AHEAD if abs(rb) < 0.1 else (Side.STARBOARD if rb > 0 else Side.PORT)
    risk = cpa < risk_m and tcpa >= 0.0
    return Encounter(o.id, situation, role, "", side, math.hypot(rn, re), rb, 0.0, 0.0, cpa, tcpa, risk)


def _rollout(
    obstacles: list[Obstacle],
    situation: Situation,
    role: Role,
    start: tuple[float, float] = START,
    target: tuple[float, float] = TARGET,
    params: StreamFunctionParams = P,
    variant: Variant = Variant.COLREGS,
    max_steps: int = 80,
) -> dict:
    """Waypoint-to-waypoint rollout at constant speed (no vessel dynamics).

    Returns whether the target was reached, the path length, the smallest clearance
    ``|own - obstacle| - radius`` sampled along every segment (obstacles moving meanwhile), the
    relative bearing of the first obstacle at its closest approach and whether own ship ever
    crossed the first obstacle's track line ahead of it.
    """
    p = start
    course = bearing_rad(*start, *target)
    own = _own(p, course)
    t = 0.0
    length = 0.0
    clear = math.inf
    first = obstacles[0]
    first_d, first_side, crossed_ahead = math.inf, 0.0, False
    prev_cross = None
    reached = False
    dt_plan = params.n_r * WS.d_x / SPEED
    for _ in range(max_steps):
        obs = tuple(o.predicted(t) for o in obstacles)
        encs = tuple(_encounter(own, o, situation, role) for o in obs)
        res = step(PlannerInput(WS, own, p, target, obs, encs, t, dt_plan), params, variant)
        q = res.next_waypoint
        seg = math.hypot(q[0] - p[0], q[1] - p[1])
        dt = seg / SPEED if seg > 0 else dt_plan
        heading = bearing_rad(*p, *q) if seg > 0 else own.course_rad
        for k in range(21):
            f = k / 20
            x, y = p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])
            for o0 in obstacles:
                o = o0.predicted(t + f * dt)
                clear = min(clear, math.hypot(x - o.north_m, y - o.east_m) - o.radius_m)
            o = first.predicted(t + f * dt)
            d = math.hypot(x - o.north_m, y - o.east_m)
            if d < first_d:
                first_d = d
                first_side = angle_diff(bearing_rad(x, y, o.north_m, o.east_m), heading)
            if first.speed_mps > 0:
                cross = first.velocity_north_mps * (y - first.east_m) - first.velocity_east_mps * (
                    x - first.north_m
                )
                if prev_cross is not None and (prev_cross > 0) != (cross > 0):
                    along = (x - o.north_m) * first.velocity_north_mps + (
                        y - o.east_m
                    ) * first.velocity_east_mps
                    crossed_ahead |= along > 0
                prev_cross = cross
        length += seg
        t += dt
        if seg > 0:
            own = _own(q, heading)
        p = q
        if res.reached:
            reached = True
            break
    return {"reached": reached, "length": length, "clear": clear, "side": first_side, "ahead": crossed_ahead}


def _rotate(o: Obstacle, th: float) -> Obstacle:
    c, s = math.cos(th), math.sin(th)
    return Obstacle(
        o.id,
        c * o.north_m - s * o.east_m,
        s * o.north_m + c * o.east_m,
        c * o.velocity_north_mps - s * o.velocity_east_mps,
        s * o.velocity_north_mps + c * o.velocity_east_mps,
        o.radius_m,
    )


def _input(own_p, obstacles=(), encounters=(), target=TARGET, course=math.pi, dt=5.0, ws=WS) -> PlannerInput:
    return PlannerInput(ws, _own(own_p, course), own_p, target, tuple(obstacles), tuple(encounters), 0.0, dt)


# --- the stream function ---------------------------------------------------------------------------


def _psi_519(z: np.ndarray, b: complex, a: float, zt: complex, c: float) -> np.ndarray:
    """Reference: Im of the circle theorem (5.19) with f(z) = -C ln(z - z_t), principal logs."""

    def f(x):
        return -c * np.log(x - zt)

    w = f(z) + np.conj(f(np.conj(a * a / (z - b) + np.conj(b))))
    return w.imag


def _assert_equal_mod_2pi_c(x: np.ndarray, y: np.ndarray, c: float) -> None:
    k = (x - y) / (2 * math.pi * c)
    assert np.allclose(k, np.round(k), atol=1e-9)


def test_circle_theorem_stream_is_constant_on_the_obstacle_boundary():
    obs = Obstacle("s", 1.0, 2.0, radius_m=1.5)
    a = WIDE.circle_radius(obs.radius_m)
    c = 2.0
    field = build_field([obs], TARGET, [0.0], WIDE)
    th = np.linspace(0, 2 * math.pi, 73)
    boundary = complex(1.0, 2.0) + a * np.exp(1j * th)
    diff = stream_difference(boundary[0], boundary, TARGET, field, c)
    assert np.max(np.abs(diff)) < 1e-9
    # (5.19) itself: the same boundary is a streamline (its values agree up to the 2 pi C cut)
    ref = _psi_519(boundary, complex(1.0, 2.0), a, complex(*TARGET), c)
    _assert_equal_mod_2pi_c(ref - ref[0], np.zeros_like(ref), c)


def test_boundary_stays_a_streamline_with_a_vortex():
    obs = Obstacle("s", 1.0, 2.0, radius_m=1.5)
    a = WIDE.circle_radius(obs.radius_m)
    field = build_field([obs], TARGET, [0.3], WIDE)
    boundary = complex(1.0, 2.0) + a * np.exp(1j * np.linspace(0, 2 * math.pi, 37))
    assert np.max(np.abs(stream_difference(boundary[0], boundary, TARGET, field, 1.5))) < 1e-9


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    bn=st.floats(-5, 5),
    be=st.floats(-5, 5),
    tn=st.floats(-9, 9),
    te=st.floats(-9, 9),
    r=st.floats(0.3, 1.5),
    c=st.floats(0.2, 4.0),
    seed=st.integers(0, 10_000),
)
def test_stream_differences_match_the_circle_theorem_519(bn, be, tn, te, r, c, seed):
    b, zt = complex(bn, be), complex(tn, te)
    a = WIDE.circle_radius(r)
    if abs(b - zt) < 1.2 * a:
        return  # the theorem needs the target sink outside the circle (the planner clamps a)
    field = build_field([Obstacle("s", bn, be, radius_m=r)], (tn, te), [0.0], WIDE)
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * math.pi, 20)
    dist = a * rng.uniform(1.0, 6.0, 20)
    z = b + dist * np.exp(1j * ang)
    z = z[np.abs(z - zt) > 1e-3]
    mine = stream_difference(z[0], z, (tn, te), field, c)
    ref = _psi_519(z, b, a, zt, c)
    _assert_equal_mod_2pi_c(mine, ref - ref[0], c)


def test_matches_5_21_for_a_target_at_the_origin():
    xo, yo, r = 3.0, 1.0, 1.0
    a = WIDE.circle_radius(r)
    c = 1.0
    x, y = np.array([6.0, 5.0, -2.0, 1.0, 4.0]), np.array([0.5, -2.0, 3.0, -4.0, 3.5])
    r2 = (x - xo) ** 2 + (y - yo) ** 2
    psi_521 = -c * np.arctan2(y, x) + c * np.arctan2(a * a * (y - yo) / r2 + yo, a * a * (x - xo) / r2 + xo)
    field = build_field([Obstacle("s", xo, yo, radius_m=r)], (0.0, 0.0), [0.0], WIDE)
    z = x + 1j * y
    _assert_equal_mod_2pi_c(stream_difference(z[0], z, (0.0, 0.0), field, c), psi_521 - psi_521[0], c)


def test_no_2pi_jump_across_the_ray_behind_the_target():
    # the sink's arg jumps by 2 pi on the ray from the target pointing south (bearing pi) when the
    # target is at the origin; points just either side of it differ only a little
    field = build_field([], (0.0, 0.0), [], P)
    zc = complex(-6.0, 0.2)
    zw = np.array([complex(-5.0, -0.2), complex(-5.0, -1.0), complex(-7.0, -0.2)])
    diff = stream_difference(zc, zw, (0.0, 0.0), field, 2.0)
    raw = -2.0 * (np.arctan2(zw.imag, zw.real) - math.atan2(zc.imag, zc.real))
    assert np.all(np.abs(raw) > 10.0)  # what a naive difference of atan2 values would give
    assert np.all(np.abs(diff) < 0.5)
    assert diff == pytest.approx(-2.0 * np.angle(zw / zc))


def test_step_on_the_branch_cut_heads_straight_for_the_target():
    res = step(_input((-6.0, 0.0), target=(0.0, 0.0), course=0.0), P)
    assert res.next_waypoint == pytest.approx((-5.0, 0.0))
    assert res.cost == pytest.approx(P.gamma2 * 5.0, abs=1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    n=st.floats(-6, 6),
    e=st.floats(-6, 6),
    vn=st.floats(-0.2, 0.2),
    ve=st.floats(-0.2, 0.2),
    cv=st.floats(-0.5, 0.5),
    ang=st.floats(0, 2 * math.pi),
    rr=st.floats(1.1, 4.0),
)
def test_flow_velocity_is_the_curl_of_the_stream_function(n, e, vn, ve, cv, ang, rr):
    params = StreamFunctionParams(influence_factor=100.0)
    obs = Obstacle("s", n, e, vn, ve, 1.0)
    target = (-8.0, 1.0)
    if math.hypot(n - target[0], e - target[1]) < 3.0:
        return
    field = build_field([obs], target, [cv], params)
    z = complex(n, e) + rr * params.circle_radius(1.0) * complex(math.cos(ang), math.sin(ang))
    if abs(z - complex(*target)) < 0.5:
        return
    h = 1e-6
    pts = np.array([z + h, z - h, z + 1j * h, z - 1j * h])
    d = stream_difference(z, pts, target, field, 1.7)
    dpsi_dx = (d[0] - d[1]) / (2 * h)
    dpsi_dy = (d[2] - d[3]) / (2 * h)
    vel = flow_velocity(z, target, field, 1.7)  # v_x = dpsi/dy, v_y = -dpsi/dx (5.13)
    assert vel.real == pytest.approx(dpsi_dy, rel=1e-4, abs=1e-6)
    assert vel.imag == pytest.approx(-dpsi_dx, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize("n", [1, 3, 6, 12])
def test_flow_velocity_matches_the_stream_function_with_many_obstacles(n):
    rng = np.random.default_rng(n)
    obstacles = [
        Obstacle(f"o{k}", *rng.uniform(-7, 7, 2), *rng.uniform(-0.15, 0.15, 2), rng.uniform(0.3, 0.8))
        for k in range(n)
    ]
    field = build_field(obstacles, TARGET, rng.uniform(-0.3, 0.3, n), P)
    h = 1e-6
    for z in (complex(8.0, 0.0), complex(3.0, -6.5), complex(-4.0, 7.0)):
        pts = np.array([z + h, z - h, z + 1j * h, z - 1j * h])
        d = stream_difference(z, pts, TARGET, field, 2.5)
        vel = flow_velocity(z, TARGET, field, 2.5)
        assert vel.real == pytest.approx((d[2] - d[3]) / (2 * h), rel=1e-4, abs=1e-6)
        assert vel.imag == pytest.approx(-(d[0] - d[1]) / (2 * h), rel=1e-4, abs=1e-6)


def test_obstacle_terms_vanish_beyond_the_influence_range():
    obs = Obstacle("s", 0.0, 0.0, 0.1, 0.05, 1.5)
    field = build_field([obs], TARGET, [0.2], P)
    l_i = P.influence_range(1.5)
    z = np.array([l_i * 1.001, 1j * l_i * 1.01, -(l_i + 3.0)])
    assert np.all(obstacle_stream(z, field, 2.0) == 0.0)
    assert np.all(obstacle_stream(np.array([0.8 * l_i, 2.5j]), field, 2.0) != 0.0)


def test_stream_grid_has_the_grid_shape_and_matches_stream_differences():
    obstacles = [Obstacle("a", 1.0, 1.0, 0.05, 0.0, 1.5), Obstacle("b", -3.0, -3.0, radius_m=1.0)]
    psi = stream_grid(WS, TARGET, obstacles, P, (0.1, -0.2), sink_strength=2.0)
    assert psi.shape == (101, 101) and np.all(np.isfinite(psi))
    field = build_field(obstacles, TARGET, (0.1, -0.2), P)
    i0, j0 = WS.nearest_node(8.0, 0.0)
    nodes = [(90, 60), (70, 20), (55, 95), (95, 5)]
    z = np.array([complex(*WS.node(i, j)) for i, j in nodes])
    diff = stream_difference(complex(*WS.node(i0, j0)), z, TARGET, field, 2.0)
    assert [psi[i, j] - psi[i0, j0] for i, j in nodes] == pytest.approx(diff, abs=1e-9)


# --- waypoint choice (5.26)-(5.27) ------------------------------------------------------------------


@pytest.mark.parametrize("n_r", [1, 2, 5, 7])
def test_candidate_ring_has_8_n_r_cells_on_the_chebyshev_square(n_r):
    di, dj = ring_offsets(n_r)
    cells = set(zip(di.tolist(), dj.tolist(), strict=True))
    assert len(di) == len(cells) == 8 * n_r
    assert all(max(abs(i), abs(j)) == n_r for i, j in cells)


def test_all_ring_cells_are_candidates_away_from_edges_and_obstacles():
    params = StreamFunctionParams(downstream_only=False)
    res = step(_input((2.0, 1.0)), params)
    assert res.candidates == 8 * params.n_r and not res.reached
    assert WS.chebyshev_cells((2.0, 1.0), res.next_waypoint) == pytest.approx(params.n_r)


def test_candidates_outside_the_workspace_are_dropped():
    params = StreamFunctionParams(downstream_only=False)
    res = step(_input((10.0, 10.0), target=(0.0, 0.0), course=math.radians(225)), params)
    assert res.candidates == 2 * params.n_r + 1
    assert WS.contains(*res.next_waypoint)


def test_free_water_step_goes_straight_to_the_target():
    res = step(_input(START), P)
    assert res.next_waypoint == pytest.approx((7.0, 0.0))
    assert not res.stuck


@pytest.mark.parametrize(
    ("current", "reached"),
    [
        ((-7.2, 0.0), True),
        ((-7.2, 0.6), True),
        ((-7.0, 0.0), False),
        ((-8.0, 1.0), False),
        ((-8.0, 0.8), True),
    ],
)
def test_target_within_n_r_cells_becomes_the_next_waypoint_5_27(current, reached):
    res = step(_input(current), P)
    assert res.reached is reached
    if reached:
        assert res.next_waypoint == TARGET
    else:
        assert WS.chebyshev_cells(current, res.next_waypoint) == pytest.approx(P.n_r)


def test_5_27_uses_cells_not_metres_on_an_anisotropic_grid():
    ws = Workspace(size_m=(20.0, 10.0), cells=(100, 100))  # d_x = 0.2, d_y = 0.1
    inp = PlannerInput(ws, _own((0.0, 0.45), 0.0), (0.0, 0.45), (0.0, 0.0), ())
    assert step(inp, P).reached  # 4.5 east cells < 5
    inp = PlannerInput(ws, _own((0.0, 0.5), 0.0), (0.0, 0.5), (0.0, 0.0), ())
    assert not step(inp, P).reached  # exactly 5 cells


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    n=st.floats(-8.0, 8.0),
    e=st.floats(-8.0, 8.0),
    vn=st.floats(-0.3, 0.3),
    ve=st.floats(-0.3, 0.3),
    r=st.floats(0.3, 2.0),
)
def test_chosen_waypoint_is_never_inside_an_obstacle_now_or_after_the_step(n, e, vn, ve, r):
    cur = (2.0, 0.0)
    obs = Obstacle("o", n, e, vn, ve, r)
    if math.hypot(cur[0] - n, cur[1] - e) <= r:
        return  # the vessel is already inside
    res = step(_input(cur, [obs], dt=5.0), P)
    q = res.next_waypoint
    if q == cur:
        assert res.stuck  # held in place: no admissible candidate
        return
    for later in (obs, obs.predicted(5.0)):  # the candidate itself, now and after step_dt_s
        assert math.hypot(q[0] - later.north_m, q[1] - later.east_m) >= r - 1e-9
    travel = 5.0 * math.hypot(q[0] - cur[0], q[1] - cur[1]) / (P.n_r * WS.d_x)
    for f in np.linspace(0.0, 1.0, 11):
        later = obs.predicted(f * travel)
        x, y = cur[0] + f * (q[0] - cur[0]), cur[1] + f * (q[1] - cur[1])
        assert math.hypot(x - later.north_m, y - later.east_m) >= r - 1e-9
    assert WS.contains(*q)


def test_stuck_at_a_stagnation_point_in_front_of_a_large_obstacle():
    # a = 1.4 * 5 = 7: the front stagnation point of the static circle is (7, 0)
    res = step(_input((7.0, 0.0), [Obstacle("big", 0.0, 0.0, radius_m=5.0)]), P)
    assert res.stuck and "stagnation point" in res.notes


def test_boxed_in_vessel_holds_position_and_is_stuck():
    ring = [
        Obstacle(
            f"b{k}", 8.0 + 1.6 * math.cos(k * math.pi / 4), 1.6 * math.sin(k * math.pi / 4), radius_m=0.9
        )
        for k in range(8)
    ]
    res = step(_input(START, ring), P)
    assert res.stuck and res.next_waypoint == START and res.candidates == 0


def test_progressing_step_is_not_stuck():
    res = step(_input((3.0, 0.0), [Obstacle("s", 0.0, 0.0, radius_m=1.5)]), P)
    assert not res.stuck


# --- vortex signs (vortex.py) -----------------------------------------------------------------------


def test_positive_vortex_circulates_counterclockwise_seen_from_above():
    """psi = C_v ln|z - b|^2: at the point north of b the flow goes west for C_v > 0."""
    field = build_field([Obstacle("v", 0.0, 0.0, radius_m=0.01)], (-1e6, 0.0), [0.1], WIDE)
    vel = flow_velocity(complex(1.0, 0.0), (-1e6, 0.0), field, 1e-12)
    assert vel.real == pytest.approx(0.0, abs=1e-9) and vel.imag == pytest.approx(-0.2)
    vel = flow_velocity(complex(0.0, 1.0), (-1e6, 0.0), field, 1e-12)  # east of b: north
    assert vel.real == pytest.approx(0.2) and vel.imag == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(course=st.floats(0.0, 2 * math.pi), rel=st.floats(-1.2, 1.2), dist=st.floats(2.0, 10.0))
def test_positive_vortex_pushes_an_approaching_vessel_to_its_starboard(course, rel, dist):
    own = _own((0.0, 0.0), course)
    brg = course + rel  # obstacle within +-69 deg of the bow
    obs = Obstacle("o", dist * math.cos(brg), dist * math.sin(brg), radius_m=0.1)
    field = build_field([obs], (-1e6, 0.0), [0.1], WIDE)
    vel = flow_velocity(complex(0.0, 0.0), (-1e6, 0.0), field, 1e-12)
    starboard = (-math.sin(course), math.cos(course))
    push = vel.real * starboard[0] + vel.imag * starboard[1]
    assert push > 0.0
    assert starboard_sign(own, obs) == 1.0


def test_astern_sign_moves_the_streamlines_behind_the_obstacle():
    own = _own((5.0, 0.0), math.pi)
    assert astern_sign(own, Obstacle("e", 0.0, -3.0, 0.0, 0.12)) == 1.0  # moving east: pass west
    assert astern_sign(own, Obstacle("w", 0.0, 3.0, 0.0, -0.12)) == -1.0  # moving west: pass east
    assert astern_sign(own, Obstacle("s", 0.0, 0.0)) is None
    assert astern_sign(own, Obstacle("h", 0.0, 0.0, 0.1, 0.0)) is None  # along the line of sight


def _enc(situation, role, cpa=0.3, tcpa=20.0, side=Side.AHEAD, risk=True, rb=0.0, oid="o"):
    return Encounter(oid, situation, role, "", side, 5.0, rb, 0.0, 0.0, cpa, tcpa, risk)


def test_no_vortex_for_static_riskless_or_unassessed_obstacles():
    own = _own(START, math.pi)
    static = Obstacle("o", 3.0, 0.0)
    moving = Obstacle("o", 3.0, 0.0, 0.1, 0.0)
    head_on = _enc(Situation.HEAD_ON, Role.GIVE_WAY)
    assert choose_vortex(own, static, head_on, P, TARGET, 3.0).strength == 0.0
    assert choose_vortex(own, moving, None, P, TARGET, 3.0).strength == 0.0
    no_risk = _enc(Situation.HEAD_ON, Role.NONE, risk=False)
    assert choose_vortex(own, moving, no_risk, P, TARGET, 3.0).strength == 0.0


def test_established_encounter_keeps_its_vortex_after_the_risk_is_gone():
    # the assessment keeps the role (sticky) until past and clear: keep avoiding meanwhile
    own = _own(START, math.pi)
    moving = Obstacle("o", 3.0, 0.0, 0.1, 0.0)
    risky = choose_vortex(own, moving, _enc(Situation.HEAD_ON, Role.GIVE_WAY), P, TARGET, 3.0)
    sticky = choose_vortex(own, moving, _enc(Situation.HEAD_ON, Role.GIVE_WAY, risk=False), P, TARGET, 3.0)
    assert sticky.strength != 0.0 and math.copysign(1.0, sticky.strength) == math.copysign(
        1.0, risky.strength
    )


def test_stand_on_keeps_course_until_rule_17b_then_turns_to_starboard():
    own = _own(START, math.pi)
    port_crosser = Obstacle("o", 4.0, 4.0, 0.0, -0.15)  # on own port bow, crossing to starboard
    far = _enc(Situation.CROSSING, Role.STAND_ON, cpa=3.0, side=Side.PORT)
    assert choose_vortex(own, port_crosser, far, P, TARGET, 3.0).strength == 0.0
    close = _enc(Situation.CROSSING, Role.STAND_ON, cpa=0.5, tcpa=15.0, side=Side.PORT)
    choice = choose_vortex(own, port_crosser, close, P, TARGET, 3.0)
    assert choice.strength > 0.0 and "17(b)" in choice.reason  # starboard, never to port
    late = _enc(Situation.CROSSING, Role.STAND_ON, cpa=0.5, tcpa=100.0, side=Side.PORT)
    assert choose_vortex(own, port_crosser, late, P, TARGET, 3.0).strength == 0.0


@settings(max_examples=50, deadline=None, derandomize=True)
@given(course=st.floats(0.0, 2 * math.pi), rel=st.floats(-math.pi, -0.05), dist=st.floats(2.0, 8.0))
def test_rule_17b_action_never_turns_to_port_for_a_vessel_on_the_port_side(course, rel, dist):
    own = _own((0.0, 0.0), course)
    brg = course + rel
    obs = Obstacle("o", dist * math.cos(brg), dist * math.sin(brg), 0.1, 0.0)
    enc = _enc(Situation.CROSSING, Role.STAND_ON, cpa=0.2, tcpa=10.0, side=Side.PORT, rb=rel)
    cv = choose_vortex(own, obs, enc, P, TARGET, 3.0).strength
    field = build_field([obs], (-1e6, 0.0), [cv], WIDE)
    vel = flow_velocity(complex(0.0, 0.0), (-1e6, 0.0), field, 1e-12)
    push = -vel.real * math.sin(course) + vel.imag * math.cos(course)
    assert cv != 0.0 and push >= -1e-12


def test_overtaking_keeps_the_side_own_ship_is_on():
    own = _own(START, math.pi)
    slow = Obstacle("o", 4.0, 0.0, -0.05, 0.0)
    port_bow = _enc(Situation.OVERTAKING, Role.GIVE_WAY, side=Side.PORT, rb=-0.1)
    stbd_bow = _enc(Situation.OVERTAKING, Role.GIVE_WAY, side=Side.STARBOARD, rb=0.1)
    assert choose_vortex(own, slow, port_bow, P, TARGET, 3.0).strength > 0.0
    assert choose_vortex(own, slow, stbd_bow, P, TARGET, 3.0).strength < 0.0


def test_vortex_magnitude_is_clipped_multiples_of_the_critical_circulation():
    own = _own(START, math.pi)
    obs = Obstacle("o", 0.0, 0.0, 0.1, 0.0, 1.5)
    a = P.circle_radius(1.5)
    critical = 3.0 * a / 8.0
    for cpa in (0.0, 0.5, 2.0, 50.0):
        cv = choose_vortex(own, obs, _enc(Situation.HEAD_ON, Role.GIVE_WAY, cpa=cpa), P, TARGET, 3.0).strength
        assert P.vortex_min * critical - 1e-12 <= cv <= P.vortex_max * critical + 1e-12
    near = choose_vortex(own, obs, _enc(Situation.HEAD_ON, Role.GIVE_WAY, cpa=0.0), P, TARGET, 3.0)
    wide = choose_vortex(own, obs, _enc(Situation.HEAD_ON, Role.GIVE_WAY, cpa=3.0), P, TARGET, 3.0)
    assert near.strength > wide.strength > 0.0


def test_table_7_4_override_replaces_the_automatic_choice_obstacle_by_obstacle():
    own = _own(START, math.pi)
    obstacles = [Obstacle("a", 3.0, 0.0, 0.1, 0.0), Obstacle("b", 2.0, 0.0, 0.1, 0.0)]
    encs = [_enc(Situation.HEAD_ON, Role.GIVE_WAY, oid="a"), _enc(Situation.HEAD_ON, Role.GIVE_WAY, oid="b")]
    auto = vortex_strengths(own, obstacles, encs, P, TARGET, 3.0)
    over = vortex_strengths(own, obstacles, encs, StreamFunctionParams(vortex=(-0.1,)), TARGET, 3.0)
    assert over[0].strength == -0.1 and over[0].reason == "override"
    assert over[1] == auto[1] and auto[0].strength > 0.0


# --- variants ---------------------------------------------------------------------------------------


def test_original_variant_has_no_vortex_terms():
    own = _own(START, math.pi)
    obs = [Obstacle("h", 2.0, 0.0, 0.1, 0.0)]
    encs = [_encounter(own, obs[0], Situation.HEAD_ON, Role.GIVE_WAY)]
    inp = _input(START, obs, encs)
    assert strengths(own, obs, encs, TARGET, P, Variant.ORIGINAL) == (0.0,)
    assert strengths(own, obs, encs, TARGET, P)[0] > 0.0
    original = step(inp, StreamFunctionParams(vortex=(0.3,)), Variant.ORIGINAL)
    zero = step(inp, StreamFunctionParams(vortex=(0.0,)), Variant.COLREGS)
    assert original.next_waypoint == zero.next_waypoint and original.cost == pytest.approx(zero.cost)
    assert not any("vortex" in n for n in original.notes)
    assert any("vortex" in n for n in step(inp, P).notes)


# --- rollouts in the 20 m basin ---------------------------------------------------------------------

HEAD_ON = Obstacle("h", -6.0, 0.0, 0.1, 0.0, 1.5)
CROSSING = Obstacle("c", 0.0, -5.5, 0.0, 0.12, 1.5)  # from own starboard, collision course
OVERTAKEN = Obstacle("o", 3.0, 0.2, -0.06, 0.0, 1.5)
STRAIGHT = 16.0


@pytest.mark.parametrize(
    ("obstacle", "situation"),
    [(HEAD_ON, Situation.HEAD_ON), (CROSSING, Situation.CROSSING), (OVERTAKEN, Situation.OVERTAKING)],
)
def test_rollout_reaches_the_target_without_entering_the_obstacle(obstacle, situation):
    r = _rollout([obstacle], situation, Role.GIVE_WAY)
    assert r["reached"] and r["clear"] > 0.0
    assert STRAIGHT < r["length"] < 1.35 * STRAIGHT


@pytest.mark.parametrize("deg", [0, 45, 90, 135, 180, 270])
def test_head_on_scene_in_any_orientation_passes_port_to_port(deg):
    th = math.radians(deg)
    start = (8.0 * math.cos(th), 8.0 * math.sin(th))
    r = _rollout([_rotate(HEAD_ON, th)], Situation.HEAD_ON, Role.GIVE_WAY, start, (-start[0], -start[1]))
    assert r["reached"] and r["clear"] > 0.0
    assert r["side"] < 0.0  # the other vessel is on own port side at the closest approach


@pytest.mark.parametrize("deg", [0, 60, 90, 180, 300])
def test_crossing_give_way_passes_astern(deg):
    th = math.radians(deg)
    start = (8.0 * math.cos(th), 8.0 * math.sin(th))
    r = _rollout([_rotate(CROSSING, th)], Situation.CROSSING, Role.GIVE_WAY, start, (-start[0], -start[1]))
    assert r["reached"] and r["clear"] > 0.0
    assert not r["ahead"]  # never crossed the other vessel's track ahead of it


def test_original_variant_crosses_ahead_where_the_vortex_passes_astern():
    colregs = _rollout([CROSSING], Situation.CROSSING, Role.GIVE_WAY)
    original = _rollout([CROSSING], Situation.CROSSING, Role.GIVE_WAY, variant=Variant.ORIGINAL)
    assert not colregs["ahead"] and original["ahead"]


# --- pruning ----------------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), n_far=st.integers(10, 60))
def test_pruning_gives_the_same_choice_as_no_pruning(seed, n_far):
    rng = np.random.default_rng(seed)
    near = [Obstacle("h", 2.0, 0.3, 0.1, 0.0), Obstacle("c", 4.0, -4.0, 0.0, 0.12)]
    own = _own((6.0, 0.0), math.pi)
    far = []
    for k in range(n_far):
        ang = rng.uniform(0, 2 * math.pi)
        r = rng.uniform(0.3, 1.5)
        dist = P.influence_range(r) + 2.0 + rng.uniform(0.0, 50.0)  # beyond l_i + one step
        vn, ve = rng.uniform(-0.05, 0.05, 2)
        far.append(Obstacle(f"f{k}", 6.0 + dist * math.cos(ang), dist * math.sin(ang), vn, ve, r))
    obstacles = near + far
    encs = [_encounter(own, o, Situation.HEAD_ON, Role.GIVE_WAY) for o in obstacles]
    inp = PlannerInput(WS, own, (6.0, 0.0), TARGET, tuple(obstacles), tuple(encs), 0.0, 5.0)
    pruned = step(inp, P)
    full = step(inp, StreamFunctionParams(prune=False))
    only_near = step(PlannerInput(WS, own, (6.0, 0.0), TARGET, tuple(near), tuple(encs[:2]), 0.0, 5.0), P)
    assert pruned.next_waypoint == full.next_waypoint == only_near.next_waypoint
    assert pruned.cost == pytest.approx(full.cost) == pytest.approx(only_near.cost)


# --- parameters and input validation ----------------------------------------------------------------


@pytest.mark.parametrize(
    "vortex",
    [[0.1], [-0.1], [0.05, 0.2, 0.1], [0.1, 0.1, 0.1], [-0.1, 0.15, -0.2], [0.1, -0.1, -0.1, 0.15, 0.2]],
)
def test_table_7_4_vortex_lists_load(vortex):
    p = from_mapping(StreamFunctionParams, {"vortex": vortex}, "planner.sf")
    assert p.vortex == tuple(vortex) and p.gamma2 == 0.2 and p.n_r == 5 and p.R == 2.0 and p.r_i == 1.5


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"gamma2": -1.0}, r"planner\.sf\.gamma2"),
        ({"n_r": 0}, r"planner\.sf\.n_r"),
        ({"vortex": ["x"]}, r"planner\.sf\.vortex\[0\]"),
        ({"circle_factor": 0.5}, r"planner\.sf\.circle_factor"),
        ({"vortex_min": 5.0}, r"planner\.sf\.vortex_min"),
        ({"kappa": 1.0}, r"planner\.sf\.kappa"),
    ],
)
def test_bad_parameters_are_rejected_naming_the_key(data, key):
    with pytest.raises(ParamError, match=key):
        from_mapping(StreamFunctionParams, data, "planner.sf")


@pytest.mark.parametrize(
    "inp",
    [
        PlannerInput(WS, _own(START, math.pi), (math.nan, 0.0), TARGET, ()),
        PlannerInput(WS, _own(START, math.pi), START, (math.inf, 0.0), ()),
        PlannerInput(WS, _own(START, math.pi), START, TARGET, (), step_dt_s=-1.0),
    ],
)
def test_bad_input_raises_value_error(inp):
    with pytest.raises(ValueError, match="stream function"):
        step(inp, P)


# --- additions to (5.26) (defaults of StreamFunctionParams; off = the thesis' rule) ----------------

#: the additions switched off
THESIS_SF = StreamFunctionParams(
    turn_weight=0.0,
    clearance_m=0.0,
    turn_rate_rps=0.0,
    give_way_not_ahead=False,
    stand_on_half_angle_deg=90.0,
)


def _course_turn(p: tuple[float, float], course: float) -> float:
    return abs(angle_diff(bearing_rad(START[0], START[1], p[0], p[1]), course))


@pytest.mark.parametrize("course_deg", [160.0, 200.0])
def test_sf_turn_weight_prefers_the_candidate_closest_to_own_course(course_deg):
    crs = math.radians(course_deg)
    inp = _input(START, course=crs)
    thesis = step(inp, THESIS_SF).next_waypoint
    smooth = step(inp, dataclasses.replace(THESIS_SF, turn_weight=0.5)).next_waypoint
    assert thesis == pytest.approx((7.0, 0.0))
    assert _course_turn(smooth, crs) < _course_turn(thesis, crs)


@pytest.mark.parametrize("course_deg", [170.0, 190.0])
def test_sf_stand_on_keeps_course_until_rule_17b(course_deg):
    crs = math.radians(course_deg)
    own = _own(START, crs)
    port_crosser = Obstacle("p", 0.0, 8.0, 0.0, -0.1, 1.5)  # far: Rule 17(b) does not apply yet
    enc = _encounter(own, port_crosser, Situation.CROSSING, Role.STAND_ON, risk_m=10.0)
    inp = PlannerInput(WS, own, START, TARGET, (port_crosser,), (enc,), 0.0, 5.0)
    free = step(inp, THESIS_SF).next_waypoint
    keep = step(inp, dataclasses.replace(THESIS_SF, stand_on_half_angle_deg=5.0))
    assert free == pytest.approx((7.0, 0.0))  # the flow heads for the target
    assert _course_turn(keep.next_waypoint, crs) < math.radians(5.0)
    assert any("17(a) keep course" in n for n in keep.notes)


def test_sf_stand_on_keep_course_is_suspended_while_giving_way_to_another_vessel():
    own = _own(START, math.radians(190.0))
    port_crosser = Obstacle("p", 0.0, 8.0, 0.0, -0.1, 1.5)
    stbd_crosser = Obstacle("s", 2.0, -6.0, 0.0, 0.15, 1.5)
    encs = (
        _encounter(own, port_crosser, Situation.CROSSING, Role.STAND_ON, risk_m=10.0),
        _encounter(own, stbd_crosser, Situation.CROSSING, Role.GIVE_WAY, risk_m=10.0),
    )
    res = step(PlannerInput(WS, own, START, TARGET, (port_crosser, stbd_crosser), encs, 0.0, 5.0), P)
    assert any("17(a) suspended, giving way to s" in n for n in res.notes)
    assert not any("17(a) keep course" in n for n in res.notes)


def test_sf_give_way_never_crosses_ahead_of_the_stand_on_bow():
    own = _own(START, math.pi)
    crosser = Obstacle("c", 7.5, -3.0, 0.0, 0.3, 0.8)  # from starboard, its course line north = 7.5
    enc = _encounter(own, crosser, Situation.CROSSING, Role.GIVE_WAY)
    inp = PlannerInput(WS, own, START, TARGET, (crosser,), (enc,), 0.0, 5.0)
    no_vortex = dataclasses.replace(THESIS_SF, vortex=(0.0,))

    def ahead(p: tuple[float, float]) -> bool:
        ok = not_ahead_of_bow(START, np.array([p[0] - START[0]]), np.array([p[1] - START[1]]), crosser, 5.0)
        return not bool(ok[0])

    assert ahead(step(inp, no_vortex).next_waypoint)  # the bare flow cuts ahead of its bow
    ruled = step(inp, dataclasses.replace(no_vortex, give_way_not_ahead=True))
    assert not ahead(ruled.next_waypoint)
    assert any("not ahead of bow" in n for n in ruled.notes)


def test_sf_turn_delay_blocks_a_candidate_the_obstacle_reaches_while_own_ship_turns():
    crosser = Obstacle("c", 8.0, 3.0, 0.0, -0.3, 0.8)  # sweeps over the current node from the east
    inp = _input(START, [crosser], course=0.0)  # own ship heads north, away from the target
    thesis = step(inp, THESIS_SF).next_waypoint
    delayed = step(inp, dataclasses.replace(THESIS_SF, turn_rate_rps=0.25)).next_waypoint
    assert _course_turn(thesis, 0.0) > math.radians(120.0)

    def closest(w: tuple[float, float]) -> float:
        """Closest approach with own ship waiting at the node while it turns, then running the leg."""
        wait = _course_turn(w, 0.0) / 0.25
        run = math.dist(w, START) / (P.n_r * WS.d_x / 5.0)
        out = math.inf
        for k in range(201):
            t = (wait + run) * k / 200
            s = max(0.0, (t - wait) / run)
            p = (START[0] + s * (w[0] - START[0]), START[1] + s * (w[1] - START[1]))
            out = min(out, math.dist(p, crosser.predicted(t).position))
        return out

    assert closest(thesis) < 0.8 < closest(delayed)


def test_head_on_vortex_keeps_leaving_the_other_vessel_to_port_when_abeam():
    # the starboard-deflection sign is degenerate abeam; the head-on sign does not flip there
    moving = Obstacle("o", 0.0, 2.0, 0.1, 0.0)
    for own_p in ((3.0, 0.0), (0.0, 0.0), (-0.5, 0.0)):  # ahead-ish, abeam, just past
        own = _own(own_p, math.pi)
        cv = choose_vortex(own, moving, _enc(Situation.HEAD_ON, Role.GIVE_WAY), P, TARGET, 3.0).strength
        assert cv > 0.0


def test_crossing_give_way_vortex_leaves_the_stand_on_vessel_to_port_before_and_after_its_wake():
    crosser = Obstacle("c", 0.0, 0.0, 0.0, 0.12, 1.5)  # heading east, from own starboard side
    for own_p in ((4.0, -1.0), (0.0, -3.0), (-3.0, -2.0)):  # north of its track, abeam, past its wake
        own = _own(own_p, math.pi)
        cv = choose_vortex(own, crosser, _enc(Situation.CROSSING, Role.GIVE_WAY), P, TARGET, 3.0).strength
        assert cv > 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-4.0, 4.0),
    st.floats(-4.0, 4.0),
    st.floats(-math.pi, math.pi),
    st.floats(0.05, 0.6),
    st.sampled_from([Situation.CROSSING, Situation.OVERTAKING]),
)
def test_colregs_bow_rule_equals_the_filter_rule_narrowed(pn, pe, course, speed, situation):
    """The planner's not-ahead-of-bow rule (along-track distance only at the crossing
    candidates, plain floats) keeps exactly the candidates of colregs_filter.not_ahead_of_bow."""
    from guidance_service.planners.stream_function import _colregs_rules

    own = _own(START, math.pi)
    other = Obstacle("x", START[0] + pn, START[1] + pe, speed * math.cos(course), speed * math.sin(course))
    role = Role.GIVE_WAY if situation is Situation.CROSSING else Role.NONE
    enc = _enc(situation, role, cpa=0.3, oid="x")
    inp = PlannerInput(WS, own, START, TARGET, (other,), (enc,), 0.0, 5.0)
    di, dj = ring_offsets(P.n_r)
    step_vec = di * WS.d_x + 1j * (dj * WS.d_y)
    admissible = np.ones(step_vec.shape, dtype=bool)
    admissible[::3] = False
    got, notes = _colregs_rules(inp, P, step_vec, admissible.copy())
    rule = not_ahead_of_bow(START, step_vec.real, step_vec.imag, other, 5.0)
    narrowed = admissible & rule
    expected = narrowed if narrowed.any() else admissible
    assert np.array_equal(got, expected)
    removed = int(admissible.sum() - expected.sum())
    assert bool(removed) == any("removed" in n for n in notes)


_SITUATIONS = list(Situation)
_ROLES = list(Role)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(0, 12),
    course=st.floats(-math.pi, math.pi),
    sink=st.sampled_from([1e-9, 0.4, 3.2]),
)
def test_choice_list_equals_choice(seed, n, course, sink):
    """vortex.choice_list (the batch on plain floats) gives _choice's strengths and reasons bit
    for bit: every situation/role/risk, static obstacles, missing encounters, CPA nan/inf/negative,
    17(b) both ways, the degenerate astern sign."""
    from guidance_service.planners.vortex import _choice, choice_list

    rng = np.random.default_rng(seed)
    own = OwnShip(*(float(v) for v in rng.uniform(-5, 5, 2)), course, 0.2 * math.cos(course), 0.0)
    states, encs = [], []
    for i in range(n):
        pn, pe = (float(v) for v in rng.uniform(-6, 6, 2))
        kind = i % 4
        vn, ve = (0.0, 0.0) if kind == 0 else (float(v) for v in rng.uniform(-0.5, 0.5, 2))
        if kind == 1:  # moving along the line of sight (degenerate astern sign)
            vn, ve = 0.3 * (own.north_m - pn), 0.3 * (own.east_m - pe)
        states.append([pn, pe, vn, ve, float(rng.uniform(0.2, 2.0))])
        cpa = float(rng.choice([math.nan, math.inf, -0.5, 0.0, float(rng.uniform(0, 4))]))
        sit = _SITUATIONS[int(rng.integers(len(_SITUATIONS)))]
        role = _ROLES[int(rng.integers(len(_ROLES)))]
        enc = Encounter(
            f"o{i}", sit, role, "", Side.AHEAD, 5.0, float(rng.uniform(-3, 3)), 0.0, 0.0, cpa,
            float(rng.choice([-1.0, 5.0, 30.0])), bool(rng.integers(2)),
        )  # fmt: skip
        encs.append(None if rng.random() < 0.1 else enc)
    speeds = [math.hypot(s[2], s[3]) for s in states]
    got = choice_list(own, own.course_rad, states, speeds, encs, P, TARGET, sink)
    want = [_choice(own, s, e, P, TARGET, sink) for s, e in zip(states, encs, strict=True)]
    assert len(got) == len(want)
    for (gc, gw), (wc, ww) in zip(got, want, strict=True):
        assert gw == ww
        assert gc == wc and math.copysign(1.0, gc) == math.copysign(1.0, wc)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.sampled_from([1, 4, 12, 40]), dup=st.booleans())
def test_step_one_encounter_pass_equals_the_by_id_path(seed, n, dup):
    """step with ObstacleArrays and encounter_index (one pass for the vortex choice and the
    COLREGs rules) equals the by-id path (_strengths_for / _colregs_rules), also with an
    obstacle listed in two encounters (the last one counts for the vortex)."""
    from guidance_service.world.obstacles import ObstacleArrays

    rng = np.random.default_rng(seed)
    obs = tuple(
        Obstacle(
            f"o{i}",
            *(float(v) for v in rng.uniform(-7, 7, 2)),
            *(float(v) for v in rng.uniform(-0.4, 0.4, 2)),
            float(rng.uniform(0.3, 1.0)),
        )
        for i in range(n)
    )
    arrays = ObstacleArrays.predicted_from(obs, 0.0)
    picked = sorted(rng.choice(n, size=max(1, (2 * n) // 3), replace=False).tolist())
    if dup:
        picked.append(picked[0])
    encs = []
    for i in picked:
        sit = _SITUATIONS[int(rng.integers(len(_SITUATIONS)))]
        role = _ROLES[int(rng.integers(len(_ROLES)))]
        encs.append(
            Encounter(
                obs[i].id,
                sit,
                role,
                "",
                Side.AHEAD,
                5.0,
                float(rng.uniform(-3, 3)),
                0.0,
                0.0,
                float(rng.uniform(0, 3)),
                float(rng.uniform(-2, 25)),
                bool(rng.integers(2)),
            )
        )
    own = _own((float(rng.uniform(-2, 8)), float(rng.uniform(-3, 3))), float(rng.uniform(0, 2 * math.pi)))
    with_index = PlannerInput(
        WS, own, (own.north_m, own.east_m), TARGET, arrays, tuple(encs), 0.0, 5.0, tuple(picked)
    )
    by_id = dataclasses.replace(with_index, encounter_index=())
    for params in (P, dataclasses.replace(P, stand_on_half_angle_deg=30.0)):
        assert step(with_index, params) == step(by_id, params)
        got = step(with_index, params)
        ref = sf_reference.step_reference(with_index, params)
        assert (got.next_waypoint, got.candidates, got.stuck, got.notes) == (
            ref.next_waypoint,
            ref.candidates,
            ref.stuck,
            ref.notes,
        )
