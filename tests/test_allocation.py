"""Thrust allocation: rectangular configuration (section 6.2.1), pseudo-inverse (6.2.2), QP."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.allocation import qp as qp_module
from guidance_service.allocation.configuration import TUNNEL_ANGLE_RAD, build_configuration, tau_from_forces
from guidance_service.allocation.qp import (
    QpAllocator,
    QpAllocatorParams,
    attainable_tau_facets,
    max_generalised_forces,
    polygon_constraints,
)
from guidance_service.allocation.rectangular import RectangularAllocator
from guidance_service.allocation.result import AllocationResult
from guidance_service.params import CSE1_THRUSTERS, ThrusterLayout, ThrusterParams

CONFIG = build_configuration()
QP = QpAllocator()
PINV = RectangularAllocator()
B = CONFIG.B_array
G, H = polygon_constraints(CONFIG, CSE1_THRUSTERS.polygon_sides)
F1 = F2 = 1.03
F3 = 2.629
SIDES = CSE1_THRUSTERS.polygon_sides
APOTHEM = math.cos(math.pi / SIDES)
PARAMS = QpAllocatorParams()
W = np.array([PARAMS.weight_surge, PARAMS.weight_sway, PARAMS.weight_yaw])

unit = st.floats(-1.0, 1.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
radius = st.floats(0.0, 1.0, allow_nan=False)


def polygon_radius(theta: float) -> float:
    """Distance from the centre to the inscribed unit polygon's boundary in direction theta."""
    phi = (theta % (2 * math.pi / SIDES)) - math.pi / SIDES  # angle from the nearest edge normal
    return APOTHEM / math.cos(phi)


def forces_inside_polygon(r1, a1, r2, a2, s3, shrink=0.95) -> np.ndarray:
    rad1 = shrink * F1 * r1 * polygon_radius(a1)
    rad2 = shrink * F2 * r2 * polygon_radius(a2)
    return np.array(
        [rad1 * math.cos(a1), rad1 * math.sin(a1), rad2 * math.cos(a2), rad2 * math.sin(a2), shrink * F3 * s3]
    )


def assert_within_limits(res: AllocationResult) -> None:
    f = res.forces_n
    assert math.hypot(f[0], f[1]) <= F1 * (1 + 1e-12)
    assert math.hypot(f[2], f[3]) <= F2 * (1 + 1e-12)
    assert abs(f[4]) <= F3 * (1 + 1e-12)
    assert 0.0 <= res.u[0] <= 1.0 and 0.0 <= res.u[1] <= 1.0 and -1.0 <= res.u[2] <= 1.0
    assert all(math.isfinite(x) for x in (*f, *res.u, *res.angles_rad, *res.tau_achieved))


def weighted_objective(tau, f) -> float:
    e = np.asarray(tau) - B @ np.asarray(f)
    return float(W @ (e * e) + PARAMS.force_regularisation * np.asarray(f) @ np.asarray(f))


def clip_to_polygon(f) -> np.ndarray:
    """Scale each VSP force radially into its polygon, clamp the tunnel (a feasible point)."""
    out = np.array(f, dtype=float)
    for (i, j), fmax in (((0, 1), F1), ((2, 3), F2)):
        theta = math.atan2(out[j], out[i])
        lim = fmax * polygon_radius(theta)
        mag = math.hypot(out[i], out[j])
        if mag > lim:
            out[[i, j]] *= lim / mag
    out[4] = min(max(out[4], -F3), F3)
    return out


# ---- configuration (Table 6.1) ------------------------------------------------------------


def test_configuration_matrix_matches_table_6_1() -> None:
    expected = [
        [1, 0, 1, 0, 0],
        [0, 1, 0, 1, 1],
        [0.055, -0.4574, -0.055, -0.4574, 0.3875],  # -l1y, l1x, -l2y, l2x, l3x
    ]
    np.testing.assert_array_equal(CONFIG.B_array, expected)
    np.testing.assert_array_equal(np.diag(CONFIG.K_array), [1.03, 1.03, 1.03, 1.03, 2.629])
    assert CONFIG.columns == ((0, 1), (2, 3), (4,))
    assert CONFIG.kinds == ("vsp", "vsp", "tunnel")


def test_configuration_is_built_from_any_layout() -> None:
    layout = ThrusterLayout(
        thrusters=(
            ThrusterParams("stern_tunnel", "tunnel", -0.5, 0.0, 1.0),
            ThrusterParams("vsp", "vsp", 0.1, 0.2, 2.0),
            ThrusterParams("bow_tunnel", "tunnel", 0.6, 0.0, 1.5),
        )
    )
    c = build_configuration(layout)
    np.testing.assert_array_equal(c.B_array, [[0, 1, 0, 0], [1, 0, 1, 1], [-0.5, -0.2, 0.1, 0.6]])
    assert c.k == (1.0, 2.0, 2.0, 1.5)
    assert c.columns == ((0,), (1, 2), (3,))


@settings(deadline=None, derandomize=True)
@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=5, max_size=5))
def test_tau_from_forces_is_B_f(f) -> None:
    np.testing.assert_allclose(CONFIG.tau_from_forces(f), B @ np.array(f), atol=1e-12)
    np.testing.assert_allclose(tau_from_forces(f), B @ np.array(f), atol=1e-12)
    u = np.array(f) / np.array(CONFIG.k)
    np.testing.assert_allclose(CONFIG.tau_from_u(u), B @ CONFIG.K_array @ u, atol=1e-12)


def test_tau_from_forces_rejects_wrong_length() -> None:
    with pytest.raises(ValueError, match="expected 5"):
        CONFIG.tau_from_forces([1.0, 2.0])


def test_angles_follow_bow_zero_clockwise_positive_convention() -> None:
    # VSP1 towards the bow, VSP2 to starboard-ahead (clockwise +45 deg), tunnel to port
    angles, u = CONFIG.setpoints([0.5, 0.0, 0.3, 0.3, -1.0])
    assert angles[0] == 0.0
    assert angles[1] == pytest.approx(math.pi / 4)
    assert angles[2] == TUNNEL_ANGLE_RAD == math.pi / 2
    assert u == pytest.approx((0.5 / 1.03, math.hypot(0.3, 0.3) / 1.03, -1.0 / 2.629))
    angles, _ = CONFIG.setpoints([-0.5, -1e-300, 0.0, -0.2, 0.0])
    assert angles[0] == pytest.approx(-math.pi)  # astern
    assert angles[1] == pytest.approx(-math.pi / 2)  # to port: counter-clockwise, negative


@settings(deadline=None, derandomize=True)
@given(angle, st.floats(0.01, 1.0))
def test_vsp_angle_is_atan2_of_force_components(a, mag) -> None:
    fx, fy = mag * math.cos(a), mag * math.sin(a)
    angles, u = CONFIG.setpoints([fx, fy, 0.0, 0.0, 0.0])
    assert angles[0] == pytest.approx(math.atan2(fy, fx))
    assert u[0] == pytest.approx(mag / F1)


# ---- pseudo-inverse (6.2.2) --------------------------------------------------------------


def test_pinv_is_the_thesis_formula() -> None:
    thesis = B.T @ np.linalg.inv(B @ B.T)
    np.testing.assert_allclose(np.array(PINV.b_pinv), thesis, atol=1e-14)


@settings(deadline=None, derandomize=True)
@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-0.2, 0.2))
def test_pinv_reproduces_tau_when_unsaturated(X, Y, N) -> None:
    res = PINV.allocate((X, Y, N))
    if res.saturated:
        return
    u_rect = np.array(res.forces_n) / np.array(CONFIG.k)
    np.testing.assert_allclose(B @ CONFIG.K_array @ u_rect, [X, Y, N], atol=1e-12)
    np.testing.assert_allclose(res.tau_error, 0.0, atol=1e-12)
    assert res.solver == "pinv" and not res.fallback


def test_pinv_flags_and_clips_saturation() -> None:
    res = PINV.allocate((10.0, 0.0, 0.0))
    assert res.saturated
    assert_within_limits(res)
    assert res.u[0] == pytest.approx(1.0) and res.u[1] == pytest.approx(1.0)
    np.testing.assert_allclose(res.tau_achieved, B @ np.array(res.forces_n), atol=1e-12)
    assert res.tau_achieved[0] == pytest.approx(2.06)


# ---- QP allocation -------------------------------------------------------------------------


@settings(max_examples=200, deadline=None, derandomize=True)
@given(radius, angle, radius, angle, unit)
def test_qp_reproduces_feasible_tau_exactly(r1, a1, r2, a2, s3) -> None:
    tau = tuple(B @ forces_inside_polygon(r1, a1, r2, a2, s3))
    res = QP.allocate(tau)
    assert not res.saturated and not res.fallback
    np.testing.assert_allclose(res.tau_achieved, tau, atol=1e-9)
    assert_within_limits(res)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(radius, angle, radius, angle, unit)
def test_qp_uses_minimum_force_among_exact_solutions(r1, a1, r2, a2, s3) -> None:
    tau = B @ forces_inside_polygon(r1, a1, r2, a2, s3)
    res = QP.allocate(tuple(tau))
    # independent reference: the equality-constrained QP solved by quadprog in the full 5 variables
    ref = qpsolvers.solve_qp(np.eye(5), np.zeros(5), G, H, B, tau, solver="quadprog")
    assert ref is not None
    assert np.dot(res.forces_n, res.forces_n) == pytest.approx(float(ref @ ref), rel=1e-7, abs=1e-12)
    np.testing.assert_allclose(res.forces_n, ref, atol=1e-6)


@settings(deadline=None, derandomize=True)
@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-0.2, 0.2))
def test_qp_equals_pinv_when_pinv_is_within_limits(X, Y, N) -> None:
    p = PINV.allocate((X, Y, N))
    q = QP.allocate((X, Y, N))
    if np.all(G @ np.array(p.forces_n) <= H):
        np.testing.assert_allclose(q.forces_n, p.forces_n, atol=1e-12)
        assert q.solver == "qp:min-norm"


def test_qp_solves_a_qp_when_pinv_is_outside_the_limits_but_tau_is_feasible() -> None:
    # both VSPs full ahead and the tunnel full to starboard (99.9 %): feasible, pinv saturates
    tau = tuple(B @ (0.999 * np.array([F1, 0.0, F2, 0.0, F3])))
    assert PINV.allocate(tau).saturated
    res = QP.allocate(tau)
    assert res.solver == "qp:daqp" and not res.saturated
    np.testing.assert_allclose(res.tau_achieved, tau, atol=1e-9)
    assert_within_limits(res)


def test_qp_solves_a_qp_when_pinv_is_between_polygon_and_circle() -> None:
    tau = (0.0, 0.98 * max_generalised_forces()[1], 0.0)
    p = PINV.allocate(tau)
    assert not p.saturated and np.any(G @ np.array(p.forces_n) > H)
    res = QP.allocate(tau)
    assert res.solver == "qp:daqp" and not res.saturated
    np.testing.assert_allclose(res.tau_achieved, tau, atol=1e-9)


@pytest.mark.parametrize("tau", [(10.0, 0.5, 0.2), (-10.0, -0.3, 0.1), (6.0, 1.0, -0.4), (3.0, 2.0, 0.5)])
def test_qp_gives_yaw_and_sway_priority_over_surge_when_infeasible(tau) -> None:
    res = QP.allocate(tau)
    assert res.saturated and not res.fallback
    assert res.solver == "qp:daqp+slack"
    assert_within_limits(res)
    eX, eY, eN = (abs(e) for e in res.tau_error)
    assert eY < 0.01 * eX and eN < 0.01 * eX
    assert eY < 0.01 and eN < 0.01
    # surge is pushed as far as the VSPs allow in the commanded direction
    assert math.copysign(1.0, res.tau_achieved[0]) == math.copysign(1.0, tau[0])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-8, 8), st.floats(-8, 8), st.floats(-3, 3))
def test_qp_respects_thruster_limits_and_outputs_are_finite(X, Y, N) -> None:
    res = QP.allocate((X, Y, N))
    assert_within_limits(res)
    assert np.all(G @ np.array(res.forces_n) <= H + 1e-9)
    np.testing.assert_allclose(res.tau_achieved, B @ np.array(res.forces_n), atol=1e-12)
    assert res.saturated == (max(abs(e) for e in res.tau_error) > 1e-9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-8, 8), st.floats(-8, 8), st.floats(-3, 3))
def test_qp_never_worse_than_clipped_pinv_in_weighted_tau_error(X, Y, N) -> None:
    tau = (X, Y, N)
    q = QP.allocate(tau)
    p = PINV.allocate(tau)
    # the pinv forces clipped into the polygons are a feasible point of the QP: optimality
    assert weighted_objective(tau, q.forces_n) <= weighted_objective(tau, clip_to_polygon(p.forces_n)) + 1e-9
    # and against the thesis' circle-clipped pinv, up to the polygon's inscription loss (cos(pi/n))
    e_q = np.asarray(q.tau_error)
    e_p = np.asarray(p.tau_error)
    assert W @ (e_q * e_q) <= W @ (e_p * e_p) + 1e-9 or np.sqrt(W @ (e_q * e_q)) <= np.sqrt(
        W @ (e_p * e_p)
    ) + np.sqrt(W.max()) * 2 * (F1 + F2) * (1 - APOTHEM)


def test_qp_result_is_consistent() -> None:
    res = QP.allocate((0.8, -0.4, 0.1))
    angles, u = CONFIG.setpoints(res.forces_n)
    assert res.angles_rad == angles and res.u == u
    assert res.tau_commanded == (0.8, -0.4, 0.1)
    assert res.tau_error == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert res.tau_error_norm == pytest.approx(0.0, abs=1e-12)
    assert len(res.forces_n) == 5 and len(res.u) == 3


def test_qp_with_quadprog_agrees_with_daqp() -> None:
    qp2 = QpAllocator(params=QpAllocatorParams(solver="quadprog"))
    for tau in [(0.0, 4.4, 0.0), (10.0, 0.5, 0.2), (1.0, 1.0, 1.0)]:
        a, b = QP.allocate(tau), qp2.allocate(tau)
        assert b.solver.startswith("qp:quadprog") or b.solver == "qp:min-norm"
        np.testing.assert_allclose(a.forces_n, b.forces_n, atol=1e-6)


def test_qp_falls_back_to_clipped_pinv_when_the_solver_fails(monkeypatch) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    monkeypatch.setattr(qp_module.daqp, "solve", broken)
    res = QP.allocate((10.0, 0.5, 0.2))
    assert res.fallback and res.solver == "pinv-fallback" and res.saturated
    assert res.forces_n == PINV.allocate((10.0, 0.5, 0.2)).forces_n
    assert_within_limits(res)
    # feasible tau with the pinv interior needs no solver at all
    ok = QP.allocate((0.1, 0.1, 0.01))
    assert not ok.fallback and ok.solver == "qp:min-norm"


def test_qp_falls_back_when_the_solver_finds_nothing(monkeypatch) -> None:
    class NotFound:
        found = False
        x = None

    monkeypatch.setattr(qpsolvers, "solve_problem", lambda *a, **k: NotFound())
    monkeypatch.setattr(qp_module.daqp, "solve", lambda *a, **k: (np.zeros(a[1].size), 0.0, -1, {}))
    assert QP.allocate((0.0, 0.0, 1.7)).fallback
    assert QpAllocator(params=QpAllocatorParams(solver="quadprog")).allocate((0.0, 0.0, 1.7)).fallback


def _oracle_allocate(alloc: QpAllocator, tau) -> tuple[tuple[float, ...], str]:
    """:meth:`QpAllocator.allocate` with its QPs solved through ``qpsolvers.solve_problem`` (the
    former production path): the forces and the solver label."""
    t = np.array(tau, dtype=float)
    p = alloc.params
    kw = {"primal_tol": p.primal_tol} if p.solver == "daqp" else {}
    f = None
    label = f"qp:{p.solver}"
    if float((alloc._ams_a @ t + alloc._ams_b).max()) <= p.feasibility_tol:
        h = alloc._h1 - alloc._gb1 @ t
        if h.min() >= 0.0:
            f, label = alloc._b_pinv @ t, "qp:min-norm"
        else:
            sol = qpsolvers.solve_problem(
                qpsolvers.Problem(alloc._p1, alloc._q1, alloc._g1, h), solver=p.solver, **kw
            )
            if sol.found:
                f = alloc._b_pinv @ t + alloc._null @ sol.x
    if f is None:
        label = f"qp:{p.solver}+slack"
        prob = qpsolvers.Problem(alloc._p2, alloc._q2 @ t, alloc._g2, alloc._h2)
        f = qpsolvers.solve_problem(prob, solver=p.solver, **kw).x
    return alloc.config.clip_forces(f.tolist())[0], label


@settings(max_examples=300, deadline=None)
@given(
    tau=st.tuples(st.floats(-12.0, 12.0), st.floats(-6.0, 6.0), st.floats(-3.0, 3.0)),
    solver=st.sampled_from(["daqp", "quadprog"]),
)
def test_direct_daqp_call_equals_the_qpsolvers_path(tau, solver):
    """The allocator's daqp fast path (constant bound and sense arrays, no qpsolvers) gives the
    forces of the ``qpsolvers.solve_problem`` path to 1e-9 N, through the same stage."""
    alloc = QP if solver == "daqp" else QUADPROG
    res = alloc.allocate(tau)
    forces, label = _oracle_allocate(alloc, tau)
    assert res.solver == label
    np.testing.assert_allclose(res.forces_n, forces, rtol=0.0, atol=1e-9)


QUADPROG = QpAllocator(params=QpAllocatorParams(solver="quadprog"))


def test_solver_does_not_modify_the_allocators_arrays() -> None:
    qp = QpAllocator()
    names = [n for n in QpAllocator.__slots__ if isinstance(getattr(qp, n, None), np.ndarray)]
    before = {n: getattr(qp, n).copy() for n in names}
    for tau in [(0.5, 0.2, 0.1), (10.0, 0.5, 0.2), (0.0, 4.4, 0.0)]:
        qp.allocate(tau)
    for n in names:
        np.testing.assert_array_equal(getattr(qp, n), before[n])


def test_allocators_are_immutable() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        QP.layout = CSE1_THRUSTERS  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        PINV.layout = CSE1_THRUSTERS  # type: ignore[misc]


@pytest.mark.parametrize("tau", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)])
def test_allocators_reject_non_finite_tau(tau) -> None:
    with pytest.raises(ValueError, match="finite"):
        QP.allocate(tau)
    with pytest.raises(ValueError, match="finite"):
        PINV.allocate(tau)


def test_allocators_reject_wrong_length_tau() -> None:
    with pytest.raises(ValueError, match="3 components"):
        QP.allocate((1.0, 2.0))  # type: ignore[arg-type]


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="not available"):
        QpAllocator(params=QpAllocatorParams(solver="no-such-solver"))


# ---- attainable set and maximum generalised forces ---------------------------------------


def test_max_generalised_forces_of_cse1() -> None:
    X_max, Y_max, N_max = max_generalised_forces()
    assert X_max == pytest.approx(2.0 * 1.03, rel=1e-9)  # both VSPs ahead, polygon vertex at 0 deg
    assert 4.0 < Y_max < 1.03 + 1.03 + 2.629
    assert 1.0 < N_max < 2.0
    for j, tmax in enumerate((X_max, Y_max, N_max)):
        for sign in (1.0, -1.0):
            tau = [0.0, 0.0, 0.0]
            tau[j] = sign * tmax * (1 - 1e-7)
            inside = QP.allocate(tuple(tau))
            assert not inside.saturated
            np.testing.assert_allclose(inside.tau_achieved, tau, atol=1e-9)
            tau[j] = sign * tmax * 1.01
            assert QP.allocate(tuple(tau)).saturated


def test_max_generalised_forces_agree_with_attainable_set_facets() -> None:
    a, b = attainable_tau_facets(CONFIG, SIDES)
    for j, tmax in enumerate(max_generalised_forces()):
        pos = a[:, j] > 1e-12
        assert float(np.min(-b[pos] / a[pos, j])) == pytest.approx(tmax, rel=1e-8)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(radius, angle, radius, angle, unit)
def test_attainable_set_contains_every_feasible_force_image(r1, a1, r2, a2, s3) -> None:
    tau = B @ forces_inside_polygon(r1, a1, r2, a2, s3, shrink=1.0)
    assert QP.feasibility_margin(tuple(tau)) <= 1e-9


def test_rank_deficient_layout_still_allocates() -> None:
    layout = ThrusterLayout(thrusters=(ThrusterParams("bow", "tunnel", 0.4, 0.0, 1.0),))
    qp = QpAllocator(layout)
    assert qp.feasibility_margin((0.0, 0.5, 0.2)) is None
    res = qp.allocate((0.0, 0.5, 0.2))
    assert res.forces_n == (pytest.approx(0.5),)
    big = qp.allocate((0.0, 5.0, 2.0))
    assert big.saturated and abs(big.forces_n[0]) <= 1.0
