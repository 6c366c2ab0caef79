"""Optimal control points of a degree-7 segment: the QP of thesis eqs. (5.36)-(5.44) (Knædal 2020).

Of the segment ``Q_0..Q_7`` from the current waypoint to the next, ``Q_0..Q_3`` are fixed by
the C3 join (5.33) and ``Q_7`` is the waypoint, so only ``Q_4, Q_5, Q_6`` are free. They are
written in a path frame (5.36) with origin at the start waypoint, ``x'`` along the leg
(``start -> end``, length ``L``) and ``y'`` to starboard of it; one coordinate of each of the
three points is decided (``chi``, 3 variables), the other is fixed at its pragmatic value (5.34).
The objective (5.37) ``J = int_0^1 |B'(s)|^2 ds`` is evaluated exactly:
``B'(s) = sum_i b_i^6(s) D_i`` with ``D_i = 7 (Q_{i+1} - Q_i)`` (5.32), and the Gram matrix of
the degree-6 Bernstein basis is ``int_0^1 b_i^6 b_j^6 ds = C(6,i) C(6,j) / (13 C(12,i+j))``,
so per coordinate ``J = c^T H c`` with ``H = 49 Delta^T Gram Delta`` (``Delta`` the 7x8
difference matrix, ``c`` the 8 coordinates). With ``c = c_0 + E chi`` the QP is
``min 1/2 chi^T P chi + q^T chi`` with constant ``P = 2 E^T H E`` (precomputed, the same for
both modes) and ``q = 2 E^T H c_0``; the constant ``c_0^T H c_0`` plus the fixed coordinate's
energy completes ``J`` (:meth:`SegmentQp.objective`).

Two readings of "the y-coordinates of the control points" are implemented (``qp_mode``):

* ``longitudinal`` (default, the thesis as printed). The thesis' frame has its *y*-axis along
  the leg (``alpha = atan2(dx, dy)`` is the angle of that axis), so its ``chi`` are the along-leg
  coordinates: this is the only reading under which (5.38) ``0 <= chi_1 <= ... <= y_7`` and the
  ``y_7`` terms of (5.40)-(5.44) mean anything (laterally ``y_7 = 0``, and (5.38) would force
  ``chi = 0``). ``Q_4..Q_6`` stay on the leg line (lateral 0, as in (5.34)) and the QP chooses
  where along it. The segment then ends tangent to the leg, like the pragmatic one.
* ``lateral`` (the reading of the project's task). The along-leg coordinates of ``Q_4..Q_6`` are
  fixed at the pragmatic offsets ``L - delta, L - delta/mu0, L - delta/(2 mu0)`` and the QP
  chooses their lateral offsets, so a segment may reach its waypoint at an angle.

=====================  ===========================================================================
thesis                 here, and why
=====================  ===========================================================================
(5.35)/(5.36) angles   (5.35) writes ``atan2(dy, dx)`` (NED bearing, clockwise from north) and
                       (5.36) ``alpha = atan2(dx, dy) = pi/2 - psi`` (the leg's angle from the
                       east axis: the rotation that lays the *y*-axis of Fig. 5.14 along the leg).
                       Both describe the same frame; we use one rotation, by the bearing ``psi``
                       of (5.35), through :func:`frames.ned_to_body`: ``x'`` along the leg,
                       ``y'`` to starboard. The thesis' ``y`` is our ``x'``.
(5.37) objective       Exact quadratic form (Gram matrix above), no quadrature. It is an energy,
                       not the arc length: see "what holds" below.
(5.38) ordering        longitudinal: as printed, ``0 <= chi_1 <= chi_2 <= chi_3 <= L`` and
                       ``L <= x'_1' <= x'_2' <= x'_3'`` for the next segment's ``Q_1'..Q_3'``
                       (rows 1, 2, 9, 10 of (5.43); of the bounds of (5.42) only ``chi_1 >= 0``
                       is not implied by the other rows and is kept, as row 11). lateral: the
                       along-leg order holds by construction (``mu0 > 1``, ``delta < L``);
                       "arranged in order" becomes a monotone lateral sequence
                       ``y'(Q_3) >= chi_1 >= chi_2 >= chi_3 >= 0 >= y'(Q_1') >= y'(Q_2') >=
                       y'(Q_3')`` (sign-flipped if ``Q_3`` is to port): the control polygon
                       closes on the leg line and crosses it at the waypoint without zig-zag.
(5.39)/(5.40) corridor longitudinal: ``x'(Q_j') <= L + zeta/2``, ``j = 1..3`` (how far the next
                       segment runs on past the waypoint before turning). (5.40a) is printed with
                       ``+y_7``; from (5.39a) with ``x'(Q_1') = 2L - chi_3`` it is
                       ``-chi_3 <= -L + zeta/2`` (b_3 of (5.44) corrected; (5.40b,c) are right).
                       lateral: ``|y'(Q_4..Q_6)| <= zeta/2`` and ``|y'(Q_j')| <= zeta/2`` (with
                       the ordering only ``chi_1`` and ``y'(Q_3')`` can bind).
(5.41) curvature       Intent: ``Q_1'..Q_3'`` at least ``epsilon`` past the waypoint, so the next
                       segment's start speed ``7|Q_1' - Q_0'|`` stays away from 0. From
                       ``x'(Q_2') = chi_2 - 4 chi_3 + 4L`` and
                       ``x'(Q_3') = -chi_1 + 6 chi_2 - 12 chi_3 + 8L``: (5.41b) is
                       ``-chi_2 + 4 chi_3 <= 3L - epsilon`` and (5.41c)
                       ``chi_1 - 6 chi_2 + 12 chi_3 <= 7L - epsilon`` (printed ``-3y_7 - eps``
                       and ``-7y_7 + eps``: b_7, b_8 of (5.44) corrected; (5.41a) is right).
                       lateral: the along-leg offsets are fixed, so (5.41) is the check
                       ``delta/(2 mu0) >= epsilon``; if it fails the QP is infeasible. (There
                       is no further curvature bound in lateral mode.)
(5.43) A               Consistent with (5.38)-(5.41) as derived; used as printed (longitudinal),
                       plus row 11 ``-chi_1 <= 0``.
(5.44) b               Entries 3, 7, 8 corrected as above.
=====================  ===========================================================================

What holds (and what does not). For the same previous segment, if the pragmatic points (5.34)
satisfy the constraints -- always in lateral mode (``chi = 0``), and in longitudinal mode when
``epsilon <= delta/(2 mu0)`` and ``delta <= zeta/2`` (true for the defaults on legs >= 0.4 m) --
then ``J_qp <= J_pragmatic``, and by Cauchy-Schwarz the arc length satisfies
``len_qp <= sqrt(J_qp) <= sqrt(J_pragmatic)``. The arc length itself is *not* guaranteed to
shrink: ``J`` also rewards a uniform parametric speed. On 1600 random segments (legs 0.5-2 m,
turns up to 120 deg, same previous segment) the QP lowered ``J`` by 5.1 % (longitudinal) and
0.2 % (lateral) on average, yet the QP segment was longer than the pragmatic one in 85 % and
82 % of the cases, by at most 1.7 cm. Over a whole path the greedy, segment-by-segment QP also
changes the next segment's start ``Q_1'..Q_3'`` (longitudinal: it moves ``Q_6`` away from the
waypoint, so the next segment overshoots further), so whole paths are not ordered either: over
1500 random 6-leg sequences the QP path was the longer one in 100 % (longitudinal, +4.2 % on
average) and 69 % (lateral, +0.7 %) of the cases. The thesis' "minimises the path length"
therefore holds only for the energy ``J`` of each segment given its predecessor.

When the QP is infeasible, the solver raises or returns nothing, a non-finite vector or one
violating the constraints by more than ``qp_tol_m``, the pragmatic points are used and
:class:`SegmentResult` says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import comb

import daqp
import numpy as np
import qpsolvers

from guidance_service.frames import bearing_rad, body_to_ned
from guidance_service.paths.bezier import BezierCurve, Point
from guidance_service.paths.params import PathParams
from guidance_service.paths.pragmatic import N_POINTS, check_join, leg_length


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def bernstein_gram(n: int) -> np.ndarray:
    """``int_0^1 b_i^n(s) b_j^n(s) ds = C(n,i) C(n,j) / ((2n+1) C(2n, i+j))`` for ``i, j = 0..n``."""
    return np.array(
        [
            [comb(n, i) * comb(n, j) / ((2 * n + 1) * comb(2 * n, i + j)) for j in range(n + 1)]
            for i in range(n + 1)
        ]
    )


def energy_matrix(n: int = 7) -> np.ndarray:
    """``H`` with ``int_0^1 |B'(s)|^2 ds = c_n^T H c_n + c_e^T H c_e`` for a degree-``n`` curve."""
    diff = np.zeros((n, n + 1))
    for i in range(n):
        diff[i, i] = -1.0
        diff[i, i + 1] = 1.0
    return float(n * n) * diff.T @ bernstein_gram(n - 1) @ diff


ENERGY_H = _readonly(energy_matrix(7))
_FREE = [4, 5, 6]
_FIXED = [0, 1, 2, 3, 7]
# Arrays handed to the solver stay writeable (daqp's Cython interface requires it); the solvers
# do not modify them (tests/test_paths.py checks this).
QP_P = 2.0 * ENERGY_H[np.ix_(_FREE, _FREE)]  # Hessian of 1/2 chi^T P chi, both modes
_QP_QF = _readonly(2.0 * ENERGY_H[np.ix_(_FREE, _FIXED)])  # q = _QP_QF @ c_0[fixed]
# The same as plain floats for Q_1, Q_2, Q_3, Q_7 (Q_0 is the frame origin): rows of q.
_QF_ROWS = tuple(tuple(float(v) for v in row[1:]) for row in _QP_QF)


# Longitudinal mode: A of (5.43) as printed (rows 1..10), b of (5.44) corrected (see docstring).
# The bounds of (5.42), 0 <= chi_i <= L, follow from rows 1, 2, 6 and chi_1 >= 0 (row 11), so
# they are not passed separately (fewer constraints, and the solver call is cheaper).
_G_LONG = np.array(
    [
        [1.0, -1.0, 0.0],  # 1  chi_1 <= chi_2                 (5.38)
        [0.0, 1.0, -1.0],  # 2  chi_2 <= chi_3                 (5.38)
        [0.0, 0.0, -1.0],  # 3  x'(Q_1') <= L + zeta/2         (5.39a)/(5.40a)
        [0.0, 1.0, -4.0],  # 4  x'(Q_2') <= L + zeta/2         (5.40b)
        [-1.0, 6.0, -12.0],  # 5  x'(Q_3') <= L + zeta/2       (5.40c)
        [0.0, 0.0, 1.0],  # 6  x'(Q_1') >= L + epsilon         (5.41a)
        [0.0, -1.0, 4.0],  # 7  x'(Q_2') >= L + epsilon        (5.41b)
        [1.0, -6.0, 12.0],  # 8  x'(Q_3') >= L + epsilon       (5.41c)
        [0.0, -1.0, 3.0],  # 9  x'(Q_1') <= x'(Q_2')           (5.38)
        [1.0, -5.0, 8.0],  # 10 x'(Q_2') <= x'(Q_3')           (5.38)
        [-1.0, 0.0, 0.0],  # 11 chi_1 >= 0                     (5.38)/(5.42)
    ]
)
# Lateral mode, in z = sign * chi (sign = side of Q_3): ordering and corridor rows; the chain
# z_1 >= z_2 >= z_3 >= 0 makes the rows for z_1 the only upper bounds needed.
_G_LAT = np.array(
    [
        [-1.0, 1.0, 0.0],  # z_2 <= z_1
        [0.0, -1.0, 1.0],  # z_3 <= z_2
        [0.0, 0.0, -1.0],  # z_3 >= 0, i.e. y'(Q_1') = -z_3 <= 0 = y'(Q_7)
        [0.0, 1.0, -3.0],  # y'(Q_2') <= y'(Q_1')   (y'(Q_1') = -z_3, y'(Q_2') = z_2 - 4 z_3)
        [-1.0, 5.0, -8.0],  # y'(Q_3') <= y'(Q_2')  (y'(Q_3') = -z_1 + 6 z_2 - 12 z_3)
        [1.0, 0.0, 0.0],  # z_1 <= min(|y'(Q_3)|, zeta/2)  (ordering after Q_3; corridor)
        [1.0, -6.0, 12.0],  # -y'(Q_3') <= zeta/2   (corridor)
    ]
)

_G_LONG_ROWS = tuple(tuple(float(v) for v in row) for row in _G_LONG)
_G_LAT_ROWS = tuple(tuple(float(v) for v in row) for row in _G_LAT)

# daqp's own form of ``G x <= h``: ``blower <= G x <= h`` with ``blower = -1e30`` and every row an
# inequality (sense 0), the arrays qpsolvers' daqp interface builds per call, built once here
# (daqp reads them and does not write them: tests/test_paths.py checks this).
_DAQP_LOWER = {id(g): np.full(g.shape[0], -1e30) for g in (_G_LONG, _G_LAT)}
_DAQP_SENSE = {id(g): np.zeros(g.shape[0], dtype=np.intc) for g in (_G_LONG, _G_LAT)}


# max_i (G_i . x - h_i) for the two G above, written out. Against the generic
# ``g0 * x0 + g1 * x1 + g2 * x2 - h_i`` only the exact steps are left out (``0.0 * x`` terms,
# ``1.0 * x`` as ``x``, ``-1.0 * x`` as ``-x``), which can change a row only in the sign of a zero
# result: the maximum has the same value, and a violation (> qp_tol_m > 0) the same bits.
def _violation_long(
    x0: float, x1: float, x2: float, h0: float, h1: float, h2: float, h3: float, h4: float, h5: float,
    h6: float, h7: float, h8: float, h9: float, h10: float,
) -> float:  # fmt: skip
    return max(
        x0 - x1 - h0,
        x1 - x2 - h1,
        -x2 - h2,
        x1 + -4.0 * x2 - h3,
        -x0 + 6.0 * x1 + -12.0 * x2 - h4,
        x2 - h5,
        -x1 + 4.0 * x2 - h6,
        x0 + -6.0 * x1 + 12.0 * x2 - h7,
        -x1 + 3.0 * x2 - h8,
        x0 + -5.0 * x1 + 8.0 * x2 - h9,
        -x0 - h10,
    )


def _violation_lat(
    x0: float,
    x1: float,
    x2: float,
    h0: float,
    h1: float,
    h2: float,
    h3: float,
    h4: float,
    h5: float,
    h6: float,
) -> float:
    return max(
        -x0 + x1 - h0,
        -x1 + x2 - h1,
        -x2 - h2,
        x1 + -3.0 * x2 - h3,
        -x0 + 5.0 * x1 + -8.0 * x2 - h4,
        x0 - h5,
        x0 + -6.0 * x1 + 12.0 * x2 - h6,
    )


@dataclass(frozen=True, slots=True)
class SegmentResult:
    """A planned segment. ``used_qp`` is false for the first (straight) segment, the pragmatic
    method and every fallback; ``fallback_reason`` is set only when a QP was attempted and its
    answer was not used; ``solver`` names the qpsolvers back end tried, or ``"none"``."""

    curve: BezierCurve
    used_qp: bool
    fallback_reason: str | None
    solver: str


@dataclass(frozen=True, slots=True)
class SegmentQp:
    """The QP of one segment in the path frame, plus what is needed to map ``chi`` back to NED.

    ``points`` are the pragmatic control points (5.33)-(5.35) (the fallback); ``along`` and
    ``lateral`` are their path-frame coordinates. The solver variable is ``z = sign * chi``
    (``sign`` is 1 in longitudinal mode).
    """

    problem: qpsolvers.Problem
    mode: str
    points: tuple[Point, ...]
    heading_rad: float
    leg_m: float
    sign: float
    along: tuple[float, ...]
    lateral: tuple[float, ...]
    rows: tuple[tuple[float, float, float], ...]  # G of ``problem`` as plain floats
    bounds: tuple[float, ...]  # h of ``problem`` as plain floats
    infeasible_reason: str | None = None

    def control_points(self, z: Sequence[float]) -> tuple[Point, ...]:
        """NED control points for solver variable ``z``: ``Q_0..Q_3`` and ``Q_7`` unchanged."""
        on, oe = self.points[0]
        out = list(self.points)
        for k in range(3):
            if self.mode == "longitudinal":
                a, lat = float(z[k]), self.lateral[4 + k]
            else:
                a, lat = self.along[4 + k], self.sign * float(z[k])
            dn, de = body_to_ned(a, lat, self.heading_rad)
            out[4 + k] = (on + dn, oe + de)
        return tuple(out)

    def objective(self, z: Sequence[float]) -> float:
        """``J`` of (5.37) at ``z``: ``1/2 z^T P z + q^T z`` plus the constant part."""
        zz = np.asarray(z, dtype=float)
        free = self.along if self.mode == "longitudinal" else self.lateral
        other = self.lateral if self.mode == "longitudinal" else self.along
        c0 = np.array(free)
        c0[_FREE] = 0.0
        const = float(c0 @ ENERGY_H @ c0) + float(np.array(other) @ ENERGY_H @ np.array(other))
        return float(0.5 * zz @ QP_P @ zz + self.problem.q @ zz) + const


def segment_energy(points: Sequence[Point]) -> float:
    """Exact ``int_0^1 |B'(s)|^2 ds`` of a degree-7 segment from its control points (5.37)."""
    if len(points) != 8:
        raise ValueError(f"expected 8 control points, got {len(points)}")
    cn = np.array([p[0] for p in points], dtype=float)
    ce = np.array([p[1] for p in points], dtype=float)
    return float(cn @ ENERGY_H @ cn + ce @ ENERGY_H @ ce)


def _setup(prev: Sequence[Point], start: Point, end: Point, params: PathParams) -> tuple:
    """The fields of :class:`SegmentQp` (in order; the problem as its ``(q, G, h)``), then
    ``cos psi, sin psi``: :func:`build_segment_qp` without the dataclasses, for :func:`optimal_segment`."""
    # check_join, c3_join (5.33), leg_length and approach_offsets (5.34), written out (the same
    # operations); the helpers themselves run only to raise their errors
    if len(prev) != N_POINTS:
        check_join(prev, start, params)
    p7 = prev[7]
    if not math.hypot(float(start[0]) - p7[0], float(start[1]) - p7[1]) <= params.join_tol_m:
        check_join(prev, start, params)
    (p4n, p4e), (p5n, p5e), (p6n, p6e), (p7n, p7e) = prev[4], prev[5], prev[6], p7
    q0 = (p7n, p7e)
    q1n, q1e = 2.0 * p7n - p6n, 2.0 * p7e - p6e
    q2n, q2e = 4.0 * p7n - 4.0 * p6n + p5n, 4.0 * p7e - 4.0 * p6e + p5e
    q3n, q3e = 8.0 * p7n - 12.0 * p6n + 6.0 * p5n - p4n, 8.0 * p7e - 12.0 * p6e + 6.0 * p5e - p4e
    on, oe = p7n, p7e
    en, ee = float(end[0]), float(end[1])
    length = math.hypot(en - float(on), ee - float(oe))
    if not (length >= params.min_leg_m and math.isfinite(length)):  # a finite length: finite points
        length = leg_length(q0, end, params)
    psi = bearing_rad(on, oe, en, ee)  # (5.35)
    d4 = params.effective_delta(length)
    mu0 = params.mu0
    d5, d6 = d4 / mu0, d4 / (2.0 * mu0)
    un, ue = (en - on) / length, (ee - oe) / length
    pts = (
        q0,
        (q1n, q1e),
        (q2n, q2e),
        (q3n, q3e),
        (en - d4 * un, ee - d4 * ue),
        (en - d5 * un, ee - d5 * ue),
        (en - d6 * un, ee - d6 * ue),
        (en, ee),
    )
    # frames.ned_to_body of Q_1..Q_3 relative to Q_0, written out with one cos/sin of psi
    c, s = math.cos(psi), math.sin(psi)
    n1, e1 = q1n - on, q1e - oe
    n2, e2 = q2n - on, q2e - oe
    n3, e3 = q3n - on, q3e - oe
    a1, l1 = c * n1 + s * e1, -s * n1 + c * e1
    a2, l2 = c * n2 + s * e2, -s * n2 + c * e2
    a3, l3 = c * n3 + s * e3, -s * n3 + c * e3
    along = (0.0, a1, a2, a3, length - d4, length - d5, length - d6, length)  # Q4..Q6 on the leg (5.34)
    lateral = (0.0, l1, l2, l3, 0.0, 0.0, 0.0, 0.0)
    half = 0.5 * params.corridor_width_m
    eps = params.curvature_eps_m
    reason = None
    mode = params.qp_mode
    # q = 2 E^T H c_0 for c_0 = (0, c1, c2, c3, 0, 0, 0, c7) (``_QP_QF @ c_0[fixed]`` by _QF_ROWS); q and h
    # are views of one array (one numpy call), as the solver wants them: float64, contiguous
    (r0, r1, r2, r3), (t0, t1, t2, t3), (u0, u1, u2, u3) = _QF_ROWS
    if mode == "longitudinal":
        sign = 1.0
        L = length
        h4, h5, h6 = half - L, half - 3.0 * L, half - 7.0 * L  # (5.40), b_3 corrected
        h7, h8, h9 = L - eps, 3.0 * L - eps, 7.0 * L - eps  # (5.41), b_7 and b_8 corrected
        h10, h11 = 2.0 * L, 4.0 * L  # (5.38), with rows 1, 2 (0, 0) and row 11 (0)
        h = (0.0, 0.0, h4, h5, h6, h7, h8, h9, h10, h11, 0.0)
        qh = np.array(
            (
                r0 * a1 + r1 * a2 + r2 * a3 + r3 * L,
                t0 * a1 + t1 * a2 + t2 * a3 + t3 * L,
                u0 * a1 + u1 * a2 + u2 * a3 + u3 * L,
                0.0,
                0.0,
                h4,
                h5,
                h6,
                h7,
                h8,
                h9,
                h10,
                h11,
                0.0,
            )
        )
        g = _G_LONG
        rows = _G_LONG_ROWS
    elif mode == "lateral":
        sign = -1.0 if l3 < 0.0 else 1.0
        z1, z2, z3 = sign * l1, sign * l2, sign * l3
        h = (0.0, 0.0, 0.0, 0.0, 0.0, min(abs(l3), half), half)
        qh = np.array(
            (
                r0 * z1 + r1 * z2 + r2 * z3 + r3 * 0.0,
                t0 * z1 + t1 * z2 + t2 * z3 + t3 * 0.0,
                u0 * z1 + u1 * z2 + u2 * z3 + u3 * 0.0,
                *h,
            )
        )
        g = _G_LAT
        rows = _G_LAT_ROWS
        if d6 < eps:
            reason = f"infeasible: Q_1' only {d6:.3g} m past the waypoint < curvature_eps_m={eps} (5.41)"
    else:
        raise ValueError(f"unknown qp_mode {mode!r}")
    return (qh[:3], g, qh[3:]), mode, pts, psi, length, sign, along, lateral, rows, h, reason, c, s


def build_segment_qp(prev: Sequence[Point], start: Point, end: Point, params: PathParams) -> SegmentQp:
    """Set up the QP (5.42) for the segment ``start -> end`` after the segment ``prev``."""
    (q, g, h_arr), *rest = _setup(prev, start, end, params)[:11]
    return SegmentQp(qpsolvers.Problem(QP_P, q, g, h_arr), *rest)


def _solve_qp(q: np.ndarray, g: np.ndarray, h: np.ndarray, solver: str) -> tuple[np.ndarray | None, bool]:
    """``min 1/2 z^T QP_P z + q^T z  s.t.  g z <= h``: ``(z, found)``; exceptions propagate.

    daqp is called directly with its constant bound and sense arrays (the call qpsolvers makes,
    without its per-call checks and conversions: the same solver input, the same bits out); any
    other back end goes through ``qpsolvers.solve_problem``.
    """
    if solver == "daqp":
        lower, sense = _DAQP_LOWER.get(id(g)), _DAQP_SENSE.get(id(g))
        if lower is None or sense is None:  # a G other than the two above
            lower, sense = np.full(g.shape[0], -1e30), np.zeros(g.shape[0], dtype=np.intc)
        x, _, exitflag, _ = daqp.solve(QP_P, q, g, h, lower, sense)
        return (x, True) if exitflag > 0 else (None, False)
    sol = qpsolvers.solve_problem(qpsolvers.Problem(QP_P, q, g, h), solver=solver)
    return sol.x, bool(sol.found)


def _solve(
    qp: tuple[np.ndarray, np.ndarray, np.ndarray],
    rows: tuple[tuple[float, float, float], ...],
    bounds: tuple[float, ...],
    params: PathParams,
) -> tuple[np.ndarray | None, str | None]:
    """:func:`solve_segment_qp` of a feasible-looking QP given by its parts ``(q, G, h)``."""
    try:
        x, found = _solve_qp(*qp, params.qp_solver)
    except Exception as exc:  # any back-end failure becomes a counted fallback
        return None, f"solver error: {type(exc).__name__}: {exc}"
    if not found or x is None:
        return None, "infeasible (no solution found)"
    if x.shape != (3,):
        return None, f"solution has shape {x.shape}, expected (3,)"
    x0, x1, x2 = x.tolist()
    if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
        return None, "non-finite solution"
    if rows is _G_LONG_ROWS:
        viol = _violation_long(x0, x1, x2, *bounds)
    elif rows is _G_LAT_ROWS:
        viol = _violation_lat(x0, x1, x2, *bounds)
    else:
        viol = max([g0 * x0 + g1 * x1 + g2 * x2 - hi for (g0, g1, g2), hi in zip(rows, bounds, strict=True)])
    if viol > params.qp_tol_m:
        return None, f"solution violates the constraints by {viol:.3g} m"
    return x, None


def solve_segment_qp(qp: SegmentQp, params: PathParams) -> tuple[np.ndarray | None, str | None]:
    """Solve ``qp`` with ``params.qp_solver``: ``(z, None)``, or ``(None, reason)`` on failure."""
    if qp.infeasible_reason is not None:
        return None, qp.infeasible_reason
    pr = qp.problem
    return _solve((pr.q, pr.G, pr.h), qp.rows, qp.bounds, params)


def optimal_segment(
    prev: Sequence[Point],
    start: Point,
    end: Point,
    params: PathParams,
    curve: Callable[[tuple[Point, ...]], BezierCurve] = BezierCurve,
) -> SegmentResult:
    """The segment ``start -> end`` after ``prev`` with QP-optimal ``Q_4..Q_6`` (5.36)-(5.44).

    Falls back to the pragmatic points (5.34) when the QP fails; ``start`` must be ``prev[7]``.
    The curve is built by ``curve`` (``BezierCurve``, or ``bezier.curve7_from_floats`` when
    ``prev`` holds Python floats: a segment's points).
    """
    qp, mode, pts, _, _, sign, along, lateral, rows, h, reason, c, s = _setup(prev, start, end, params)
    z = None
    if reason is None:
        z, reason = _solve(qp, rows, h, params)
    if z is None:
        return SegmentResult(curve(pts), False, reason, params.qp_solver)
    # SegmentQp.control_points (frames.body_to_ned with the same cos/sin), written out
    z0, z1, z2 = z.tolist()
    on, oe = pts[0]
    if mode == "longitudinal":
        a4, a5, a6 = z0, z1, z2
        l4, l5, l6 = lateral[4], lateral[5], lateral[6]
    else:
        a4, a5, a6 = along[4], along[5], along[6]
        l4, l5, l6 = sign * z0, sign * z1, sign * z2
    out = (
        *pts[:4],
        (on + (c * a4 - s * l4), oe + (s * a4 + c * l4)),
        (on + (c * a5 - s * l5), oe + (s * a5 + c * l5)),
        (on + (c * a6 - s * l6), oe + (s * a6 + c * l6)),
        pts[7],
    )
    try:
        seg = curve(out)
    except ValueError:  # cannot happen for finite z; be explicit
        return SegmentResult(curve(pts), False, "non-finite control points", params.qp_solver)
    return SegmentResult(seg, True, None, params.qp_solver)
