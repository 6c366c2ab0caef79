"""Stepwise Bézier path generation: C3 join (5.33)-(5.35), control-point QP (5.36)-(5.44), Path."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.frames import body_to_ned, ned_to_body
from guidance_service.params import ParamError, from_mapping
from guidance_service.paths import optimal
from guidance_service.paths.bezier import BezierCurve
from guidance_service.paths.optimal import build_segment_qp, segment_energy, solve_segment_qp
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path, plan_segment
from guidance_service.paths.pragmatic import c3_join, pragmatic_points, straight_points

DEFAULT = PathParams()
LONGITUDINAL = dataclasses.replace(DEFAULT, qp_mode="longitudinal")
LATERAL = dataclasses.replace(DEFAULT, qp_mode="lateral")
PRAGMATIC = dataclasses.replace(DEFAULT, method="pragmatic")
ALL_PARAMS = [LONGITUDINAL, LATERAL, PRAGMATIC]
ALL_IDS = ["qp-longitudinal", "qp-lateral", "pragmatic"]
TOL = 1e-6  # accepted constraint violation (m), = PathParams.qp_tol_m

GL_X, GL_W = np.polynomial.legendre.leggauss(10)  # exact for degree <= 19 (|B'|^2 has degree 12)

ZIGZAG = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.2, 1.5), (0.5, 2.5), (1.6, 2.2)]


@st.composite
def waypoint_sequences(draw, min_legs: int = 2, max_legs: int = 5):
    """Legs 0.5-2 m long, turns of up to 120 deg between consecutive legs."""
    n = draw(st.integers(min_legs, max_legs))
    north = draw(st.floats(-2.0, 2.0))
    east = draw(st.floats(-2.0, 2.0))
    heading = draw(st.floats(-math.pi, math.pi))
    wps = [(north, east)]
    for k in range(n):
        if k:
            heading += math.radians(draw(st.floats(-120.0, 120.0)))
        d = draw(st.floats(0.5, 2.0))
        dn, de = body_to_ned(d, 0.0, heading)
        north, east = north + dn, east + de
        wps.append((north, east))
    return wps


def flat(pts) -> list[float]:
    return [float(v) for p in pts for v in p]


def quad_energy(curve: BezierCurve) -> float:
    """``int_0^1 |B'(s)|^2 ds`` by 10-point Gauss-Legendre quadrature."""
    total = 0.0
    for x, w in zip(GL_X, GL_W, strict=True):
        dn, de = curve.derivative(0.5 * (x + 1.0), 1)
        total += 0.5 * w * (dn * dn + de * de)
    return total


def to_frame(p, origin, heading):
    return ned_to_body(p[0] - origin[0], p[1] - origin[1], heading)


def leg_frame(seg: BezierCurve):
    start, end = seg.points[0], seg.points[7]
    return start, math.atan2(end[1] - start[1], end[0] - start[0]), math.dist(start, end)


def assert_c3_joints(path: Path, tol: float = 1e-9) -> None:
    for k in range(path.n_segments - 1):
        a, b = path.segments[k], path.segments[k + 1]
        for order in range(4):
            da, db = a.derivative(1.0, order), b.derivative(0.0, order)
            assert abs(da[0] - db[0]) <= tol, (k, order, da, db)
            assert abs(da[1] - db[1]) <= tol, (k, order, da, db)


# --- C3 join (5.33) and the pragmatic approach (5.34)-(5.35) ------------------------------------


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=8, max_size=8))
def test_c3_join_matches_derivatives_0_to_3_at_the_joint(prev):
    q = c3_join(prev)
    nxt = BezierCurve((*q, (1.0, 2.0), (3.0, -1.0), (0.5, 0.5), (4.0, 4.0)))
    a = BezierCurve(prev)
    for order in range(4):
        da, db = a.derivative(1.0, order), nxt.derivative(0.0, order)
        assert da == pytest.approx(db, abs=1e-9 * max(1.0, abs(da[0]), abs(da[1])))


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=8, max_size=8))
def test_c3_join_solves_the_thesis_matrix_system_5_33(prev):
    p4, p5, p6, p7 = (np.array(p) for p in prev[4:])
    q1, q2, q3 = (np.array(p) for p in c3_join(prev)[1:])
    assert q1 == pytest.approx(2 * p7 - p6, abs=1e-12)
    assert -2 * q1 + q2 == pytest.approx(-2 * p6 + p5, abs=1e-9)
    assert 3 * q1 - 3 * q2 + q3 == pytest.approx(2 * p7 - 3 * p6 + 3 * p5 - p4, abs=1e-9)


def test_first_segment_is_a_straight_line_with_evenly_spaced_points():
    res = plan_segment(None, (1.0, 2.0), (1.6, 2.8), DEFAULT)
    assert not res.used_qp and res.fallback_reason is None and res.solver == "none"
    pts = res.curve.points
    for i, p in enumerate(pts):
        assert p == pytest.approx((1.0 + 0.6 * i / 7, 2.0 + 0.8 * i / 7), abs=1e-12)
    heading = math.atan2(0.8, 0.6)
    for s in np.linspace(0.0, 1.0, 11):
        smp = res.curve.sample(float(s))
        assert smp.heading_rad == pytest.approx(heading, abs=1e-12)
        assert math.hypot(*smp.d1[:2]) == pytest.approx(1.0, abs=1e-12)  # uniform speed |B'| = L
        assert smp.d2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert res.curve.length() == pytest.approx(1.0, abs=1e-12)


def test_pragmatic_points_lie_on_the_new_leg_at_delta_offsets_5_34():
    prev = straight_points((0.0, 0.0), (1.0, 0.0))
    pts = pragmatic_points(prev, (1.0, 0.0), (1.0, 2.0), DEFAULT)
    d, mu = DEFAULT.delta_m, DEFAULT.mu0
    assert pts[0] == (1.0, 0.0) and pts[7] == (1.0, 2.0)
    assert pts[4] == pytest.approx((1.0, 2.0 - d))
    assert pts[5] == pytest.approx((1.0, 2.0 - d / mu))
    assert pts[6] == pytest.approx((1.0, 2.0 - d / (2 * mu)))
    assert flat(pts[1:4]) == pytest.approx(flat([(1 + 1 / 7, 0.0), (1 + 2 / 7, 0.0), (1 + 3 / 7, 0.0)]))


def test_pragmatic_join_mirrors_approach_points_onto_the_next_leg():
    prev = pragmatic_points(straight_points((0, 0), (1, 0)), (1.0, 0.0), (1.0, 1.0), DEFAULT)
    q = c3_join(prev)
    d, mu = DEFAULT.delta_m, DEFAULT.mu0
    assert [p[1] - 1.0 for p in q[1:]] == pytest.approx([d / (2 * mu), d / mu, d])
    assert [p[0] for p in q[1:]] == pytest.approx([1.0, 1.0, 1.0])


def test_delta_is_capped_on_short_legs():
    prev = straight_points((0.0, 0.0), (1.0, 0.0))
    pts = pragmatic_points(prev, (1.0, 0.0), (1.0, 0.3), DEFAULT)
    d = DEFAULT.delta_max_fraction * 0.3
    assert pts[4] == pytest.approx((1.0, 0.3 - d))
    assert 0.0 < pts[4][1] < pts[5][1] < pts[6][1] < 0.3


def test_longitudinal_constraint_rows_are_the_thesis_matrix_5_43():
    a_t = np.array(
        [
            [1, 0, 0, 0, -1, 0, 0, 1, 0, 1],
            [-1, 1, 0, 1, 6, 0, -1, -6, -1, -5],
            [0, -1, -1, -4, -12, 1, 4, 12, 3, 8],
        ],
        dtype=float,
    )
    assert np.array_equal(optimal._G_LONG[:10], a_t.T)
    assert np.array_equal(optimal._G_LONG[10], [-1.0, 0.0, 0.0])  # chi_1 >= 0 of (5.38)


# --- exact objective (5.37) ----------------------------------------------------------------------


def test_bernstein_gram_matches_quadrature():
    gram = optimal.bernstein_gram(6)
    from guidance_service.paths.bezier import bernstein

    for i in range(7):
        for j in range(7):
            num = sum(
                0.5 * w * bernstein(6, i, 0.5 * (x + 1)) * bernstein(6, j, 0.5 * (x + 1))
                for x, w in zip(GL_X, GL_W, strict=True)
            )
            assert gram[i, j] == pytest.approx(num, rel=1e-12)


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=8, max_size=8))
def test_segment_energy_equals_quadrature_of_squared_speed(pts):
    curve = BezierCurve(pts)
    assert segment_energy(pts) == pytest.approx(quad_energy(curve), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("params", [LONGITUDINAL, LATERAL], ids=["longitudinal", "lateral"])
@settings(max_examples=60)
@given(wps=waypoint_sequences(min_legs=2, max_legs=3))
def test_qp_objective_equals_quadrature_of_the_solution_curve(params, wps):
    first = plan_segment(None, wps[0], wps[1], params).curve
    qp = build_segment_qp(first.points, first.points[7], wps[2], params)
    z, reason = solve_segment_qp(qp, params)
    assert reason is None
    curve = BezierCurve(qp.control_points(z))
    ref = quad_energy(curve)
    assert qp.objective(z) == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert segment_energy(curve.points) == pytest.approx(ref, rel=1e-9, abs=1e-9)


# --- continuity of whole paths -------------------------------------------------------------------


@pytest.mark.parametrize("params", ALL_PARAMS, ids=ALL_IDS)
def test_fixed_zigzag_path_is_c3_at_every_joint(params):
    path, fallbacks = Path.from_waypoints(ZIGZAG, params)
    assert fallbacks == 0
    assert path.n_segments == len(ZIGZAG) - 1
    assert_c3_joints(path)
    if params.method == "qp":
        for k in (1, 2):
            assert plan_segment(path.segments[k - 1], ZIGZAG[k], ZIGZAG[k + 1], params).used_qp


@pytest.mark.parametrize("params", ALL_PARAMS, ids=ALL_IDS)
@settings(max_examples=60)
@given(wps=waypoint_sequences())
def test_random_paths_are_c3_at_every_joint_and_pass_through_the_waypoints(params, wps):
    path, fallbacks = Path.from_waypoints(wps, params)
    assert fallbacks == 0  # the defaults keep the pragmatic points feasible on legs >= 0.4 m
    assert_c3_joints(path)
    for k, wp in enumerate(wps):
        assert path.position(float(k)) == pytest.approx(wp, abs=1e-9)
    assert flat(path.segments[0].points) == pytest.approx(flat(straight_points(wps[0], wps[1])), abs=1e-12)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=ALL_IDS)
@settings(max_examples=40)
@given(wps=waypoint_sequences())
def test_path_tangent_never_vanishes(params, wps):
    path, _ = Path.from_waypoints(wps, params)
    for sigma in np.linspace(0.0, path.end_sigma, 40 * path.n_segments + 1):
        smp = path.sample(float(sigma))
        assert math.hypot(smp.d1[0], smp.d1[1]) > 1e-3


# --- QP constraints at the solution ----------------------------------------------------------------


@settings(max_examples=80)
@given(wps=waypoint_sequences(min_legs=2, max_legs=4))
def test_longitudinal_qp_solution_satisfies_ordering_corridor_and_curvature(wps):
    p = LONGITUDINAL
    half, eps = p.corridor_width_m / 2, p.curvature_eps_m
    path, _ = Path.from_waypoints(wps, p)
    for k in range(1, path.n_segments):
        seg = path.segments[k]
        res = plan_segment(path.segments[k - 1], wps[k], wps[k + 1], p)
        assert res.used_qp and res.curve.points == seg.points
        origin, heading, length = leg_frame(seg)
        xs = [to_frame(seg.points[i], origin, heading) for i in (4, 5, 6)]
        nxt = [to_frame(q, origin, heading) for q in c3_join(seg.points)[1:]]
        along = [x for x, _ in xs] + [length] + [x for x, _ in nxt]
        # (5.38): 0 <= x4 <= x5 <= x6 <= L <= x1' <= x2' <= x3'
        assert along[0] >= -TOL
        assert all(b - a >= -TOL for a, b in itertools.pairwise(along))
        # (5.39) corridor and (5.41) curvature on the next segment's first control points
        for x, _ in nxt:
            assert length + eps - TOL <= x <= length + half + TOL
        # Q4..Q6 stay on the leg line (5.34): the segment ends tangent to the leg
        assert all(abs(y) <= 1e-9 for _, y in xs + nxt)


@settings(max_examples=80)
@given(wps=waypoint_sequences(min_legs=2, max_legs=4))
def test_lateral_qp_solution_satisfies_ordering_and_corridor(wps):
    p = LATERAL
    half = p.corridor_width_m / 2
    path, _ = Path.from_waypoints(wps, p)
    for k in range(1, path.n_segments):
        seg = path.segments[k]
        assert plan_segment(path.segments[k - 1], wps[k], wps[k + 1], p).used_qp
        origin, heading, length = leg_frame(seg)
        pts = [to_frame(q, origin, heading) for q in seg.points[3:]]
        nxt = [to_frame(q, origin, heading) for q in c3_join(seg.points)[1:]]
        lat = [y for _, y in pts + nxt]  # Q3, Q4, Q5, Q6, Q7, Q1', Q2', Q3'
        sign = -1.0 if lat[0] < 0 else 1.0
        assert all(sign * (a - b) >= -TOL for a, b in itertools.pairwise(lat)), lat
        assert all(abs(y) <= half + TOL for y in lat[1:])
        # along-leg coordinates fixed at the pragmatic offsets, ordered
        d = p.effective_delta(length)
        offs = [d, d / p.mu0, d / (2 * p.mu0)]
        assert [x for x, _ in pts[1:4]] == pytest.approx([length - o for o in offs], abs=1e-9)
        assert [x for x, _ in nxt] == pytest.approx([length + o for o in offs[::-1]], abs=1e-9)


# --- QP versus pragmatic: what holds ---------------------------------------------------------------


@pytest.mark.parametrize("params", [LONGITUDINAL, LATERAL], ids=["longitudinal", "lateral"])
@settings(max_examples=80)
@given(wps=waypoint_sequences(min_legs=2, max_legs=4))
def test_qp_energy_and_length_bound_not_above_pragmatic_for_the_same_previous_segment(params, wps):
    """``J_qp <= J_prag`` and ``len_qp <= sqrt(J_qp) <= sqrt(J_prag)`` (Cauchy-Schwarz)."""
    path, _ = Path.from_waypoints(wps, params)
    for k in range(1, path.n_segments):
        prev = path.segments[k - 1]
        qp = plan_segment(prev, wps[k], wps[k + 1], params)
        prag = plan_segment(prev, wps[k], wps[k + 1], dataclasses.replace(params, method="pragmatic"))
        j_qp, j_prag = segment_energy(qp.curve.points), segment_energy(prag.curve.points)
        assert qp.used_qp
        assert j_qp <= j_prag + 1e-9
        assert qp.curve.length(256) <= math.sqrt(j_qp) + 1e-9


@pytest.mark.parametrize("params", [LONGITUDINAL, LATERAL], ids=["longitudinal", "lateral"])
def test_qp_arc_length_is_not_guaranteed_below_pragmatic(params):
    """The documented counterexample: lower ``J``, yet a (slightly) longer segment."""
    first = plan_segment(None, (0.0, 0.0), (1.0, 0.0), params).curve
    qp = plan_segment(first, (1.0, 0.0), (1.0, 1.0), params)
    prag = plan_segment(first, (1.0, 0.0), (1.0, 1.0), dataclasses.replace(params, method="pragmatic"))
    assert qp.used_qp
    assert segment_energy(qp.curve.points) < segment_energy(prag.curve.points)
    assert qp.curve.length(256) > prag.curve.length(256)


def test_daqp_and_quadprog_give_the_same_segment():
    first = plan_segment(None, (0.0, 0.0), (1.0, 0.0), DEFAULT).curve
    for mode in ("longitudinal", "lateral"):
        a = plan_segment(first, (1.0, 0.0), (1.3, 1.1), dataclasses.replace(DEFAULT, qp_mode=mode))
        b = plan_segment(
            first, (1.0, 0.0), (1.3, 1.1), dataclasses.replace(DEFAULT, qp_mode=mode, qp_solver="quadprog")
        )
        assert a.used_qp and b.used_qp and a.solver == "daqp" and b.solver == "quadprog"
        assert flat(a.curve.points) == pytest.approx(flat(b.curve.points), abs=1e-7)


def test_solver_inputs_are_not_modified_by_solves():
    saved = [a.copy() for a in (optimal.QP_P, optimal._G_LONG, optimal._G_LAT)]
    for solver in ("daqp", "quadprog"):
        for mode in ("longitudinal", "lateral"):
            Path.from_waypoints(ZIGZAG, dataclasses.replace(DEFAULT, qp_mode=mode, qp_solver=solver))
    for a, b in zip(saved, (optimal.QP_P, optimal._G_LONG, optimal._G_LAT), strict=True):
        assert np.array_equal(a, b)


# --- fallbacks -------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_fallback_used_and_counted_when_corridor_is_narrower_than_curvature_bound(solver):
    # zeta/2 < epsilon: no x'(Q_1') can satisfy (5.39) and (5.41)
    p = dataclasses.replace(LONGITUDINAL, corridor_width_m=0.05, qp_solver=solver)
    path, fallbacks = Path.from_waypoints(ZIGZAG, p)
    assert fallbacks == len(ZIGZAG) - 2  # every segment but the first (straight) one
    prag, _ = Path.from_waypoints(ZIGZAG, PRAGMATIC)
    assert [s.points for s in path.segments] == [s.points for s in prag.segments]
    res = plan_segment(path.segments[0], ZIGZAG[1], ZIGZAG[2], p)
    assert not res.used_qp and res.solver == solver and "infeasible" in res.fallback_reason
    assert_c3_joints(path)


def test_lateral_fallback_when_curvature_clearance_is_unattainable():
    p = dataclasses.replace(LATERAL, curvature_eps_m=0.2)  # > delta/(2 mu0) = 0.1
    path, fallbacks = Path.from_waypoints(ZIGZAG, p)
    assert fallbacks == len(ZIGZAG) - 2
    res = plan_segment(path.segments[0], ZIGZAG[1], ZIGZAG[2], p)
    assert not res.used_qp and "(5.41)" in res.fallback_reason


def test_lateral_qp_stays_feasible_with_a_tiny_corridor():
    path, fallbacks = Path.from_waypoints(ZIGZAG, dataclasses.replace(LATERAL, corridor_width_m=1e-4))
    assert fallbacks == 0
    prag, _ = Path.from_waypoints(ZIGZAG, PRAGMATIC)
    for a, b in zip(path.segments, prag.segments, strict=True):
        assert flat(a.points) == pytest.approx(flat(b.points), abs=1e-4)


@pytest.mark.parametrize(
    ("behaviour", "reason"),
    [("raise", "solver error"), ("nan", "non-finite"), ("none", "infeasible"), ("bad", "violates")],
)
def test_fallback_when_the_solver_fails(monkeypatch, behaviour, reason):
    def fake(problem, solver=None, **kw):
        if behaviour == "raise":
            raise RuntimeError("boom")
        sol = qpsolvers.Solution(problem)
        sol.found = behaviour != "none"
        sol.x = {"nan": np.full(3, np.nan), "none": None, "bad": np.full(3, -1.0)}[behaviour]
        return sol

    def fake_daqp(H, f, A, bupper, blower, sense):
        if behaviour == "raise":
            raise RuntimeError("boom")
        x = {"nan": np.full(3, np.nan), "none": np.zeros(3), "bad": np.full(3, -1.0)}[behaviour]
        return x, 0.0, -1 if behaviour == "none" else 1, {}

    monkeypatch.setattr(optimal.qpsolvers, "solve_problem", fake)  # quadprog goes through qpsolvers
    monkeypatch.setattr(optimal.daqp, "solve", fake_daqp)  # daqp is called directly
    for solver in ("daqp", "quadprog"):
        params = dataclasses.replace(LONGITUDINAL, qp_solver=solver)
        path, fallbacks = Path.from_waypoints(ZIGZAG, params)
        assert fallbacks == len(ZIGZAG) - 2
        res = plan_segment(path.segments[0], ZIGZAG[1], ZIGZAG[2], params)
        assert not res.used_qp and reason in res.fallback_reason
        assert_c3_joints(path)


def _oracle_segment(prev, start, end, params):
    """The segment through ``qpsolvers.solve_problem`` (the former production path): control points
    and the reason it fell back, or None."""
    qp = build_segment_qp(prev.points, start, end, params)
    if qp.infeasible_reason is not None:
        return qp.points, qp.infeasible_reason
    sol = qpsolvers.solve_problem(qp.problem, solver=params.qp_solver)
    if not sol.found or sol.x is None:
        return qp.points, "infeasible"
    viol = float(np.max(qp.problem.G @ sol.x - qp.problem.h))
    if not np.isfinite(sol.x).all() or viol > params.qp_tol_m:
        return qp.points, "violates"
    return qp.control_points(sol.x), None


@settings(max_examples=150, deadline=None)
@given(
    wps=waypoint_sequences(),
    end=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    mode=st.sampled_from(["longitudinal", "lateral"]),
)
def test_direct_daqp_call_equals_the_qpsolvers_path(wps, end, mode):
    """The daqp fast path (constant bound and sense arrays, no qpsolvers) gives the segment the
    ``qpsolvers.solve_problem`` path gives, to 1e-9 m, and falls back in the same cases."""
    params = dataclasses.replace(DEFAULT, qp_mode=mode)
    path, _ = Path.from_waypoints(wps, params)
    prev, start = path.segments[-1], path.end_point
    end = (start[0] + end[0], start[1] + end[1])
    if math.dist(start, end) < params.min_leg_m:
        return
    fast = plan_segment(prev, start, end, params)
    points, reason = _oracle_segment(prev, start, end, params)
    assert fast.used_qp == (reason is None), (fast.fallback_reason, reason)
    assert flat(fast.curve.points) == pytest.approx(flat(points), abs=1e-9, rel=0.0)
    z, why = solve_segment_qp(build_segment_qp(prev.points, start, end, params), params)
    assert (z is None) == (reason is not None), (why, reason)


def test_daqp_bound_and_sense_arrays_are_not_modified_by_solves():
    saved = {k: (optimal._DAQP_LOWER[k].copy(), optimal._DAQP_SENSE[k].copy()) for k in optimal._DAQP_LOWER}
    for mode in ("longitudinal", "lateral"):
        Path.from_waypoints(ZIGZAG, dataclasses.replace(DEFAULT, qp_mode=mode))
    for k, (lower, sense) in saved.items():
        assert np.array_equal(lower, optimal._DAQP_LOWER[k]) and np.array_equal(sense, optimal._DAQP_SENSE[k])


# --- Path ------------------------------------------------------------------------------------------


@settings(max_examples=40)
@given(wps=waypoint_sequences())
def test_path_sample_is_continuous_across_joints(wps):
    path, _ = Path.from_waypoints(wps, DEFAULT)
    h = 1e-7
    for k in range(1, path.n_segments):
        at, before, after = path.sample(float(k)), path.sample(k - h), path.sample(k + h)
        assert at.s == k and path.segment_index(float(k)) == k
        for smp in (before, after):
            assert smp.north_m == pytest.approx(at.north_m, abs=1e-5)
            assert smp.east_m == pytest.approx(at.east_m, abs=1e-5)
            assert math.cos(smp.heading_rad - at.heading_rad) == pytest.approx(1.0, abs=1e-8)
            assert smp.d1 == pytest.approx(at.d1, abs=1e-3)
            assert smp.d2 == pytest.approx(at.d2, abs=1e-1)
        # the joint sample equals the previous segment's end to rounding
        end = path.segments[k - 1].sample(1.0)
        assert (end.north_m, end.east_m) == pytest.approx((at.north_m, at.east_m), abs=1e-9)
        assert end.d1 == pytest.approx(at.d1, rel=1e-9, abs=1e-9)
        assert end.d2 == pytest.approx(at.d2, rel=1e-9, abs=1e-9)
        assert end.d3 == pytest.approx(at.d3, rel=1e-9, abs=1e-9)


def test_path_sample_uses_global_sigma_and_local_segment_parameter():
    path, _ = Path.from_waypoints(ZIGZAG, DEFAULT)
    smp = path.sample(2.25)
    ref = path.segments[2].sample(0.25)
    assert smp.s == 2.25
    assert (smp.north_m, smp.east_m, smp.heading_rad) == pytest.approx(
        (ref.north_m, ref.east_m, ref.heading_rad), abs=1e-12
    )
    assert [*smp.d1, *smp.d2, *smp.d3] == pytest.approx([*ref.d1, *ref.d2, *ref.d3], rel=1e-12, abs=1e-9)
    assert path.segment_index(2.25) == 2


def test_path_sample_clamps_outside_the_range_and_rejects_nan():
    path, _ = Path.from_waypoints(ZIGZAG, DEFAULT)
    assert path.end_sigma == 5.0 and path.n_segments == 5
    lo, hi = path.sample(-3.0), path.sample(7.5)
    assert lo.s == 0.0 and (lo.north_m, lo.east_m) == pytest.approx(ZIGZAG[0])
    assert hi.s == 5.0 and (hi.north_m, hi.east_m) == pytest.approx(ZIGZAG[-1])
    assert hi.d1 == pytest.approx(path.segments[-1].sample(1.0).d1, rel=1e-12, abs=1e-12)
    assert path.segment_index(-1.0) == 0 and path.segment_index(5.0) == 4 and path.segment_index(9.0) == 4
    with pytest.raises(ValueError, match="NaN"):
        path.sample(float("nan"))
    with pytest.raises(ValueError, match="NaN"):
        path.segment_index(float("nan"))


def test_path_length_is_the_sum_of_segment_lengths_and_at_least_the_polyline():
    path, _ = Path.from_waypoints(ZIGZAG, DEFAULT)
    assert path.length() == pytest.approx(sum(s.length() for s in path.segments), rel=1e-12)
    assert path.length() >= sum(math.dist(a, b) for a, b in itertools.pairwise(ZIGZAG))


def test_stepwise_extend_and_append_match_from_waypoints():
    full, _ = Path.from_waypoints(ZIGZAG, DEFAULT)
    path = Path((plan_segment(None, ZIGZAG[0], ZIGZAG[1], DEFAULT).curve,))
    for wp in ZIGZAG[2:]:
        before = path
        path, res = path.extend(wp, DEFAULT)
        assert res.used_qp and before.n_segments == path.n_segments - 1  # immutable: a new Path
        assert before.append(res).segments == path.segments
        mid = path.end_sigma - 0.5
        assert before.append(res).sample(mid) == Path(path.segments).sample(mid)
    assert [s.points for s in path.segments] == [s.points for s in full.segments]
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.segments = ()  # type: ignore[misc]


def test_append_rejects_a_segment_that_does_not_start_at_the_end():
    path, _ = Path.from_waypoints(ZIGZAG[:3], DEFAULT)
    stray = BezierCurve(straight_points((5.0, 5.0), (6.0, 5.0)))
    with pytest.raises(ValueError, match="previous end"):
        path.append(stray)
    with pytest.raises(ValueError, match="degree-7"):
        Path((BezierCurve(((0.0, 0.0), (1.0, 0.0))),))
    with pytest.raises(ValueError, match="degree-7"):
        path.append(BezierCurve((path.end_point, (9.0, 9.0))))
    with pytest.raises(ValueError, match="previous end"):
        Path((*path.segments, stray))
    with pytest.raises(ValueError, match="at least one"):
        Path(())


def test_bad_input_raises_value_error():
    first = plan_segment(None, (0.0, 0.0), (1.0, 0.0), DEFAULT).curve
    with pytest.raises(ValueError, match="previous end"):
        plan_segment(first, (0.5, 0.0), (1.0, 1.0), DEFAULT)
    with pytest.raises(ValueError, match="shorter than"):
        plan_segment(first, (1.0, 0.0), (1.0, 0.0), DEFAULT)
    with pytest.raises(ValueError, match="finite"):
        plan_segment(None, (0.0, 0.0), (float("nan"), 1.0), DEFAULT)
    with pytest.raises(ValueError, match="at least two"):
        Path.from_waypoints([(0.0, 0.0)], DEFAULT)
    with pytest.raises(ValueError, match="degree 7"):
        plan_segment(BezierCurve(((0.0, 0.0), (1.0, 0.0))), (1.0, 0.0), (2.0, 0.0), DEFAULT)


def test_params_from_mapping_validates_ranges_and_choices():
    p = from_mapping(PathParams, {"delta_m": 0.3, "qp_mode": "lateral", "qp_solver": "quadprog"}, "paths")
    assert p.delta_m == 0.3 and p.qp_mode == "lateral" and p.qp_solver == "quadprog"
    with pytest.raises(ParamError, match=r"paths\.mu0"):
        from_mapping(PathParams, {"mu0": 1.0}, "paths")
    with pytest.raises(ParamError, match=r"paths\.qp_mode"):
        from_mapping(PathParams, {"qp_mode": "sideways"}, "paths")
    with pytest.raises(ParamError, match=r"paths\.curvature_eps_m"):
        from_mapping(PathParams, {"curvature_eps_m": 0.0}, "paths")
    with pytest.raises(ParamError, match=r"paths\.qp_solver"):
        from_mapping(PathParams, {"qp_solver": "slsqp"}, "paths")


# --- written-out fast paths equal the general forms ------------------------------------------------


def _bits(v):
    """Floats compared bit for bit (``-0.0 != 0.0``), recursively through tuples."""
    if isinstance(v, float):
        return v.hex()
    return tuple(_bits(x) for x in v)


def _curve_bits(c: BezierCurve):
    return _bits((c.points, c._cx, c._cy, c._dcx, c._dcy))


QP_VARIANTS = [
    LONGITUDINAL,
    LATERAL,
    dataclasses.replace(LONGITUDINAL, qp_solver="quadprog"),
    dataclasses.replace(LATERAL, qp_solver="quadprog"),
    dataclasses.replace(LONGITUDINAL, corridor_width_m=0.05),  # infeasible: fallback
]


@pytest.mark.parametrize(
    "params", QP_VARIANTS, ids=["long", "lat", "long-quadprog", "lat-quadprog", "infeasible"]
)
@settings(max_examples=40)
@given(wps=waypoint_sequences(min_legs=2, max_legs=3))
def test_plan_segment_equals_the_public_qp_steps(params, wps):
    # plan_segment writes out SegmentQp.control_points and builds the curve without re-conversion
    first = plan_segment(None, wps[0], wps[1], params).curve
    res = plan_segment(first, first.points[7], wps[2], params)
    qp = build_segment_qp(first.points, first.points[7], wps[2], params)
    z, reason = solve_segment_qp(qp, params)
    ref = BezierCurve(qp.points if z is None else qp.control_points(z))
    assert (res.used_qp, res.fallback_reason) == (z is not None, reason)
    assert _curve_bits(res.curve) == _curve_bits(ref)
    assert _curve_bits(optimal.optimal_segment(first.points, first.points[7], wps[2], params).curve) == (
        _curve_bits(ref)
    )


@pytest.mark.parametrize("params", [DEFAULT, PRAGMATIC], ids=["qp", "pragmatic"])
def test_plan_segment_curves_equal_the_constructor(params):
    first = plan_segment(None, ZIGZAG[0], ZIGZAG[1], params).curve
    assert _curve_bits(first) == _curve_bits(BezierCurve(straight_points(ZIGZAG[0], ZIGZAG[1])))
    res = plan_segment(first, ZIGZAG[1], ZIGZAG[2], params)
    if params.method == "pragmatic":
        ref = BezierCurve(pragmatic_points(first.points, ZIGZAG[1], ZIGZAG[2], params))
        assert _curve_bits(res.curve) == _curve_bits(ref)
    assert all(type(v) is float for p in res.curve.points for v in p)


@settings(max_examples=300)
@given(
    x=st.tuples(*[st.floats(-3.0, 3.0) | st.sampled_from([0.0, -0.0, 1.0]) for _ in range(3)]),
    h=st.lists(st.floats(-3.0, 3.0) | st.just(0.0), min_size=11, max_size=11),
)
def test_written_out_constraint_violation_equals_the_rows(x, h):
    for rows, func in (
        (optimal._G_LONG_ROWS, optimal._violation_long),
        (optimal._G_LAT_ROWS, optimal._violation_lat),
    ):
        hh = h[: len(rows)]
        ref = max(g0 * x[0] + g1 * x[1] + g2 * x[2] - hi for (g0, g1, g2), hi in zip(rows, hh, strict=True))
        got = func(*x, *hh)
        assert got == ref and (ref == 0.0 or got.hex() == ref.hex())
    assert tuple(tuple(r) for r in optimal._G_LONG.tolist()) == optimal._G_LONG_ROWS
    assert tuple(tuple(r) for r in optimal._G_LAT.tolist()) == optimal._G_LAT_ROWS


coord8 = st.floats(-50.0, 50.0) | st.sampled_from([0.0, -0.0, 1e-300, 3.0])


@settings(max_examples=300)
@given(pts=st.lists(st.tuples(coord8, coord8), min_size=8, max_size=8))
def test_path_coefficients_are_the_exact_sums_of_eq_5_30(pts):
    from guidance_service.paths import path as path_mod
    from guidance_service.paths.bezier import _power_basis_rows

    seg = BezierCurve(pts)
    got = path_mod._power_coefficients(seg)
    for axis in range(2):
        v = [p[axis] for p in seg.points]
        c = tuple(math.fsum([b * v[j] for j, b in row]) for row in _power_basis_rows(7))
        chain = [c]
        for _ in range(3):
            chain.append(tuple(i * chain[-1][i] for i in range(1, len(chain[-1]))))
        assert _bits(got[axis]) == _bits(tuple(chain))
