"""Bézier curves with derivatives, eqs. (5.28)-(5.32), and the desired pose of eqs. (3.2), (6.2)-(6.4).

A :class:`BezierCurve` is immutable. At construction it converts its control points to the
power basis of eq. (5.28) (coefficients ``b_ij`` of eq. (5.30)), so position and the first three
derivatives are Horner evaluations on plain floats: fast enough for a 100 Hz control loop.
Each power coefficient ``sum_j b_ij P_j`` is the plain left-to-right float sum
``0.0 + b_i0 P_0 + b_i1 P_1 + ...`` (what the builtin ``sum`` computes on CPython 3.11); for
degree 7, the degree of every path segment, the sums are written out (the same operations, in
the same order, without the loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from math import comb

Point = tuple[float, float]


def power_basis_matrix(n: int) -> list[list[float]]:
    """Lower-triangular matrix of eq. (5.30): ``b_ij = (-1)^(i-j) n! / (i!(n-i)! j!(i-j)!)``.

    Row ``i`` holds the coefficients of ``s^i``: ``B(s) = sum_i s^i sum_j b_ij P_j``.
    """
    dense = [[0.0] * (n + 1) for _ in range(n + 1)]
    for i, row in enumerate(_power_basis_rows(n)):
        for j, b in row:
            dense[i][j] = b
    return dense


@lru_cache(maxsize=16)
def _power_basis_rows(n: int) -> tuple[tuple[tuple[int, float], ...], ...]:
    """Non-zero entries ``(j, b_ij)`` of each row of (5.30): a constant table per degree."""
    return tuple(
        tuple((j, float((-1) ** (i - j) * comb(n, i) * comb(i, j))) for j in range(i + 1))
        for i in range(n + 1)
    )


def bernstein(n: int, i: int, s: float) -> float:
    """Bernstein basis polynomial ``b_i^n(s)`` of eq. (5.29)."""
    return comb(n, i) * s**i * (1.0 - s) ** (n - i)


def horner(c: tuple[float, ...], s: float) -> float:
    """``sum_i c_i s^i`` by Horner's rule from ``acc = 0.0``; for the lengths of a degree-7 curve
    and its derivatives (8..5 coefficients) the loop is written out, the same operations."""
    n = len(c)
    if n == 8:
        a0, a1, a2, a3, a4, a5, a6, a7 = c
        return ((((((((0.0 * s + a7) * s + a6) * s + a5) * s + a4) * s + a3) * s + a2) * s + a1) * s) + a0
    if n == 7:
        a0, a1, a2, a3, a4, a5, a6 = c
        return (((((((0.0 * s + a6) * s + a5) * s + a4) * s + a3) * s + a2) * s + a1) * s) + a0
    if n == 6:
        a0, a1, a2, a3, a4, a5 = c
        return ((((((0.0 * s + a5) * s + a4) * s + a3) * s + a2) * s + a1) * s) + a0
    if n == 5:
        a0, a1, a2, a3, a4 = c
        return (((((0.0 * s + a4) * s + a3) * s + a2) * s + a1) * s) + a0
    acc = 0.0
    for a in reversed(c):
        acc = acc * s + a
    return acc


def _derive(c: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(i * c[i] for i in range(1, len(c))) or (0.0,)


@dataclass(frozen=True, slots=True)
class PathSample:
    """Desired pose ``eta_d(s)`` and its s-derivatives (eqs. (3.2), (6.2)-(6.4)).

    ``d1``/``d2``/``d3`` hold ``(x^s, y^s, psi^s)``-style tuples; the heading entry of ``d3``
    is not used by the controller and is set to 0.
    """

    s: float
    north_m: float
    east_m: float
    heading_rad: float
    d1: tuple[float, float, float]
    d2: tuple[float, float, float]
    d3: tuple[float, float]

    @property
    def eta(self) -> tuple[float, float, float]:
        """``eta_d(s) = [x_d, y_d, psi_d]``."""
        return (self.north_m, self.east_m, self.heading_rad)


@dataclass(frozen=True, slots=True)
class BezierCurve:
    """Bézier curve of degree ``n = len(points) - 1`` in the NED plane, ``s in [0, 1]``."""

    points: tuple[Point, ...]
    _cx: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _cy: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _dcx: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)
    _dcy: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = tuple((float(p[0]), float(p[1])) for p in self.points)
        if len(pts) < 2:
            raise ValueError("a Bézier curve needs at least two control points")
        if not all(math.isfinite(v) for p in pts for v in p):
            raise ValueError("Bézier control points must be finite")
        object.__setattr__(self, "points", pts)
        _set_coefficients(self, pts)

    @property
    def degree(self) -> int:
        return len(self.points) - 1

    def position(self, s: float) -> Point:
        """``B(s)``, eq. (5.28)."""
        return horner(self._cx, s), horner(self._cy, s)

    def derivative(self, s: float, order: int = 1) -> Point:
        """``d^k B / ds^k`` for ``k = order`` in 0..3 (eqs. (5.31)-(5.32) applied k times)."""
        return horner(self._dcx[order], s), horner(self._dcy[order], s)

    def derivative_points(self, order: int = 1) -> tuple[Point, ...]:
        """Control points of the ``order``-th derivative curve (degree ``n - order``), eq. (5.32)."""
        pts = list(self.points)
        for _ in range(order):
            n = len(pts) - 1
            if n == 0:
                return ((0.0, 0.0),)
            pts = [(n * (pts[i + 1][0] - pts[i][0]), n * (pts[i + 1][1] - pts[i][1])) for i in range(n)]
        return tuple(pts)

    def sample(self, s: float) -> PathSample:
        """Desired pose and its s-derivatives at ``s``: eqs. (3.2), (6.3) and (6.4)."""
        cx, cy = self._dcx, self._dcy
        x = horner(cx[0], s)
        y = horner(cy[0], s)
        xs = horner(cx[1], s)
        ys = horner(cy[1], s)
        xss = horner(cx[2], s)
        yss = horner(cy[2], s)
        xsss = horner(cx[3], s)
        ysss = horner(cy[3], s)
        return sample_from_derivatives(s, x, y, xs, ys, xss, yss, xsss, ysss)

    def length(self, samples: int = 64) -> float:
        """Arc length by Gauss-Legendre quadrature of ``|B'(s)|`` over ``samples`` panels."""
        g = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)
        total = 0.0
        h = 1.0 / samples
        for k in range(samples):
            for gi in g:
                dx, dy = self.derivative((k + gi) * h, 1)
                total += 0.5 * h * math.hypot(dx, dy)
        return total


def _sum_chain(
    rows: tuple[tuple[tuple[int, float], ...], ...], v: list[float]
) -> tuple[tuple[float, ...], ...]:
    """Power coefficients of one coordinate (any degree) and of its first three derivatives."""
    c = tuple(sum(b * v[j] for j, b in row) for row in rows)
    chain = [c]
    for _ in range(3):
        chain.append(_derive(chain[-1]))
    return tuple(chain)


def _sum_chain7(
    x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, x6: float, x7: float
) -> tuple[tuple[float, ...], ...]:
    """:func:`_sum_chain` for degree 7, written out: the same products and left-to-right sums of
    (5.30) (row ``i``: ``b_ij = (-1)^(i-j) C(7,i) C(i,j)``) and ``i * c_i`` for the derivatives
    (``1.0 * x``, ``-1.0 * x``, ``1 * c`` and ``i * c`` are written ``x``, ``-x``, ``c`` and
    ``float(i) * c``: exact, the same bits)."""
    c1 = 0.0 + -7.0 * x0 + 7.0 * x1
    c2 = 0.0 + 21.0 * x0 + -42.0 * x1 + 21.0 * x2
    c3 = 0.0 + -35.0 * x0 + 105.0 * x1 + -105.0 * x2 + 35.0 * x3
    c4 = 0.0 + 35.0 * x0 + -140.0 * x1 + 210.0 * x2 + -140.0 * x3 + 35.0 * x4
    c5 = 0.0 + -21.0 * x0 + 105.0 * x1 + -210.0 * x2 + 210.0 * x3 + -105.0 * x4 + 21.0 * x5
    c6 = 0.0 + 7.0 * x0 + -42.0 * x1 + 105.0 * x2 + -140.0 * x3 + 105.0 * x4 + -42.0 * x5 + 7.0 * x6
    c7 = 0.0 + -x0 + 7.0 * x1 + -21.0 * x2 + 35.0 * x3 + -35.0 * x4 + 21.0 * x5 + -7.0 * x6 + x7
    e2, e3, e4, e5, e6, e7 = 2.0 * c2, 3.0 * c3, 4.0 * c4, 5.0 * c5, 6.0 * c6, 7.0 * c7
    f3, f4, f5, f6, f7 = 2.0 * e3, 3.0 * e4, 4.0 * e5, 5.0 * e6, 6.0 * e7
    return (
        (0.0 + x0, c1, c2, c3, c4, c5, c6, c7),
        (c1, e2, e3, e4, e5, e6, e7),
        (e2, f3, f4, f5, f6, f7),
        (f3, 2.0 * f4, 3.0 * f5, 4.0 * f6, 5.0 * f7),
    )


def _set_coefficients(curve: BezierCurve, pts: tuple[Point, ...]) -> None:
    """Fill the power-basis fields of ``curve`` from its (float, finite) control points ``pts``."""
    if len(pts) == 8:
        (x0, y0), (x1, y1), (x2, y2), (x3, y3), (x4, y4), (x5, y5), (x6, y6), (x7, y7) = pts
        dcx = _sum_chain7(x0, x1, x2, x3, x4, x5, x6, x7)
        dcy = _sum_chain7(y0, y1, y2, y3, y4, y5, y6, y7)
    else:
        rows = _power_basis_rows(len(pts) - 1)
        dcx = _sum_chain(rows, [p[0] for p in pts])
        dcy = _sum_chain(rows, [p[1] for p in pts])
    setattr_ = object.__setattr__
    setattr_(curve, "_cx", dcx[0])
    setattr_(curve, "_cy", dcy[0])
    setattr_(curve, "_dcx", dcx)
    setattr_(curve, "_dcy", dcy)


def curve7_from_floats(pts: tuple[Point, ...]) -> BezierCurve:
    """The degree-7 :class:`BezierCurve` with control points ``pts``, for callers whose ``pts`` is
    already a tuple of 8 ``(float, float)`` tuples (the path planners): the constructor's
    conversion is skipped, the result is equal. ``ValueError`` (as the constructor) unless all
    are finite."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3), (x4, y4), (x5, y5), (x6, y6), (x7, y7) = pts
    dcx = _sum_chain7(x0, x1, x2, x3, x4, x5, x6, x7)
    dcy = _sum_chain7(y0, y1, y2, y3, y4, y5, y6, y7)
    # every point enters the last coefficient with a non-zero weight, so a non-finite point makes
    # it non-finite: finite last coefficients prove all points finite (else: look closer)
    if not (math.isfinite(dcx[0][7]) and math.isfinite(dcy[0][7])) and not all(
        math.isfinite(v) for p in pts for v in p
    ):
        raise ValueError("Bézier control points must be finite")
    curve = object.__new__(BezierCurve)
    setattr_ = object.__setattr__
    setattr_(curve, "points", pts)
    setattr_(curve, "_cx", dcx[0])
    setattr_(curve, "_cy", dcy[0])
    setattr_(curve, "_dcx", dcx)
    setattr_(curve, "_dcy", dcy)
    return curve


def sample_from_derivatives(
    s: float,
    x: float,
    y: float,
    xs: float,
    ys: float,
    xss: float,
    yss: float,
    xsss: float = 0.0,
    ysss: float = 0.0,
) -> PathSample:
    """Build a :class:`PathSample` from planar position derivatives, eqs. (3.2), (6.3), (6.4).

    ``psi_d = atan2(y^s, x^s)`` (eq. (3.2) with the quadrant resolved). Where the tangent
    vanishes (a degenerate curve) the heading derivatives are set to zero instead of NaN.
    """
    q = xs * xs + ys * ys
    psi = math.atan2(ys, xs)
    if q > 1e-18:
        cross = xs * yss - ys * xss
        psi_s = cross / q  # (6.3)
        psi_ss = (xs * ysss - ys * xsss) / q - cross * (2.0 * xs * xss + 2.0 * ys * yss) / (q * q)  # (6.4)
    else:
        psi_s = 0.0
        psi_ss = 0.0
    return PathSample(s, x, y, psi, (xs, ys, psi_s), (xss, yss, psi_ss), (xsss, ysss))
