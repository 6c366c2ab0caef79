"""Stepwise path of consecutive degree-7 Bézier segments (thesis sections 3.2.2 and 5.3).

:func:`plan_segment` adds one leg at a time, as the planners choose one waypoint at a time:
the first leg is a straight line, every later one joins the previous segment C3 (5.33) with
QP-optimal (5.36)-(5.44) or pragmatic (5.34) interior points.

:class:`Path` is an immutable chain of segments with a global path variable
``sigma in [0, n_segments]``: segment ``k`` covers ``[k, k+1]`` with local ``s = sigma - k``.
Since ``d sigma = d s``, the s-derivatives of a segment are the sigma-derivatives of the path,
and at an integer joint both segments agree to C3, so eqs. (3.1)-(3.2) are continuous in sigma.
At a joint ``sigma = k`` the sample is taken from segment ``k`` at ``s = 0`` (and from the
last segment at ``s = 1`` for ``sigma = n_segments``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from guidance_service.paths.bezier import (
    BezierCurve,
    PathSample,
    Point,
    curve7_from_floats,
    horner,
    sample_from_derivatives,
)
from guidance_service.paths.optimal import SegmentResult, optimal_segment
from guidance_service.paths.params import PathParams
from guidance_service.paths.pragmatic import leg_length, pragmatic_points, straight_points


def plan_segment(prev: BezierCurve | None, start: Point, end: Point, params: PathParams) -> SegmentResult:
    """The next segment ``start -> end``; ``prev`` is the segment it continues (``None``: first).

    With ``prev``, ``start`` must be its end point (within ``params.join_tol_m``, else
    ``ValueError``) and the new segment starts exactly there. ``params.method`` selects the QP
    (with pragmatic fallback, reported in the result) or the pragmatic approach.
    """
    # the control points built here are Python floats (a segment's points, floats of the waypoints),
    # so the curves skip the constructor's conversion (bezier.curve7_from_floats, the same curve)
    if prev is None:
        leg_length(start, end, params)
        return SegmentResult(curve7_from_floats(straight_points(start, end)), False, None, "none")
    if prev.degree != 7:
        raise ValueError(f"the previous segment must have degree 7, got {prev.degree}")
    if params.method == "pragmatic":
        curve = curve7_from_floats(pragmatic_points(prev.points, start, end, params))
        return SegmentResult(curve, False, None, "none")
    return optimal_segment(prev.points, start, end, params, curve7_from_floats)


_JOINT_TOL_M = 1e-9

Coeffs = tuple[tuple[float, ...], ...]


def _fsum_chain7(
    x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, x6: float, x7: float
) -> Coeffs:
    """Power-basis coefficients (5.28)/(5.30) of one coordinate of a degree-7 segment, each the
    exactly rounded sum (:func:`math.fsum`) of the products ``b_ij P_j`` over the non-zero
    ``b_ij = (-1)^(i-j) C(7,i) C(i,j)``, and the coefficients of its first three derivatives
    (``i * c_i``). ``math.fsum`` of the one term ``x0`` is ``0.0 + x0`` (exact; a zero sum is
    +0.0 either way); ``1.0 * x``, ``-1.0 * x``, ``1 * c`` and ``i * c`` are written ``x``, ``-x``,
    ``c`` and ``float(i) * c`` (exact, the same bits)."""
    fsum = math.fsum
    c1 = fsum((-7.0 * x0, 7.0 * x1))
    c2 = fsum((21.0 * x0, -42.0 * x1, 21.0 * x2))
    c3 = fsum((-35.0 * x0, 105.0 * x1, -105.0 * x2, 35.0 * x3))
    c4 = fsum((35.0 * x0, -140.0 * x1, 210.0 * x2, -140.0 * x3, 35.0 * x4))
    c5 = fsum((-21.0 * x0, 105.0 * x1, -210.0 * x2, 210.0 * x3, -105.0 * x4, 21.0 * x5))
    c6 = fsum((7.0 * x0, -42.0 * x1, 105.0 * x2, -140.0 * x3, 105.0 * x4, -42.0 * x5, 7.0 * x6))
    c7 = fsum((-x0, 7.0 * x1, -21.0 * x2, 35.0 * x3, -35.0 * x4, 21.0 * x5, -7.0 * x6, x7))
    e2, e3, e4, e5, e6, e7 = 2.0 * c2, 3.0 * c3, 4.0 * c4, 5.0 * c5, 6.0 * c6, 7.0 * c7
    f3, f4, f5, f6, f7 = 2.0 * e3, 3.0 * e4, 4.0 * e5, 5.0 * e6, 6.0 * e7
    return (
        (0.0 + x0, c1, c2, c3, c4, c5, c6, c7),
        (c1, e2, e3, e4, e5, e6, e7),
        (e2, f3, f4, f5, f6, f7),
        (f3, 2.0 * f4, 3.0 * f5, 4.0 * f6, 5.0 * f7),
    )


def _power_coefficients(seg: BezierCurve) -> tuple[Coeffs, Coeffs]:
    """Power-basis coefficients (5.28)/(5.30) of ``x, x^s, x^ss, x^sss`` and the same for ``y``
    (each coefficient an exactly rounded sum, :func:`math.fsum`)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3), (x4, y4), (x5, y5), (x6, y6), (x7, y7) = seg.points
    return _fsum_chain7(x0, x1, x2, x3, x4, x5, x6, x7), _fsum_chain7(y0, y1, y2, y3, y4, y5, y6, y7)


def _check_segment(k: int, seg: BezierCurve, prev: BezierCurve | None) -> None:
    if not isinstance(seg, BezierCurve) or len(seg.points) != 8:
        raise ValueError(f"segment {k} must be a degree-7 BezierCurve")
    if prev is not None:
        a, b = prev.points[-1], seg.points[0]
        if not math.hypot(a[0] - b[0], a[1] - b[1]) <= _JOINT_TOL_M:
            raise ValueError(f"segment {k} starts at {b!r}, not at the previous end {a!r}")


@dataclass(frozen=True, slots=True)
class Path:
    """Consecutive degree-7 segments; global path variable ``sigma in [0, n_segments]``.

    The constructor checks that each segment starts where the previous one ends (C0, to 1e-9 m);
    C1-C3 at the joints come from :func:`plan_segment` (the C3 join (5.33)).
    """

    segments: tuple[BezierCurve, ...]
    _coeffs: tuple[tuple[Coeffs, Coeffs], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        segs = tuple(self.segments)
        if not segs:
            raise ValueError("a path needs at least one segment")
        for k, seg in enumerate(segs):
            _check_segment(k, seg, segs[k - 1] if k else None)
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "_coeffs", tuple(_power_coefficients(seg) for seg in segs))

    @classmethod
    def from_waypoints(cls, waypoints: Sequence[Point], params: PathParams) -> tuple[Path, int]:
        """Plan through ``waypoints`` one leg at a time; returns the path and the number of QP fallbacks."""
        if len(waypoints) < 2:
            raise ValueError(f"a path needs at least two waypoints, got {len(waypoints)}")
        segs: list[BezierCurve] = []
        fallbacks = 0
        prev: BezierCurve | None = None
        for a, b in itertools.pairwise(waypoints):
            res = plan_segment(prev, prev.points[-1] if prev is not None else a, b, params)
            fallbacks += res.fallback_reason is not None
            segs.append(res.curve)
            prev = res.curve
        return cls(tuple(segs)), fallbacks

    def append(self, segment: BezierCurve | SegmentResult) -> Path:
        """A new path with ``segment`` added (it must start at this path's end).

        Only the new segment is checked and converted; the others' coefficients are reused.
        """
        curve = segment.curve if isinstance(segment, SegmentResult) else segment
        _check_segment(len(self.segments), curve, self.segments[-1])
        new = object.__new__(Path)
        object.__setattr__(new, "segments", (*self.segments, curve))
        object.__setattr__(new, "_coeffs", (*self._coeffs, _power_coefficients(curve)))
        return new

    def extend(self, end: Point, params: PathParams) -> tuple[Path, SegmentResult]:
        """Plan the next leg from this path's end to ``end``; returns the new path and the result."""
        last = self.segments[-1]
        res = plan_segment(last, last.points[-1], end, params)
        return self.append(res.curve), res

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def end_sigma(self) -> float:
        """The path variable at the end, ``float(n_segments)``."""
        return float(len(self.segments))

    @property
    def last(self) -> BezierCurve:
        return self.segments[-1]

    @property
    def start_point(self) -> Point:
        return self.segments[0].points[0]

    @property
    def end_point(self) -> Point:
        return self.segments[-1].points[-1]

    def segment_index(self, sigma: float) -> int:
        """Index ``k`` of the segment holding ``sigma`` (clamped to ``0..n_segments-1``)."""
        n = len(self.segments)
        if sigma != sigma:
            raise ValueError("sigma is NaN")
        if sigma <= 0.0:
            return 0
        if sigma >= n:
            return n - 1
        return int(sigma)

    def sample(self, sigma: float) -> PathSample:
        """``eta_d`` and its sigma-derivatives at ``sigma`` (eqs. (3.1), (3.2), (6.3), (6.4)).

        ``sigma`` is clamped to ``[0, n_segments]``: outside it the pose and derivatives at the
        nearer end are returned (the path is not extrapolated). The sample's ``s`` is the clamped
        global ``sigma``. ``ValueError`` for NaN. Evaluates power-basis coefficients precomputed
        at construction (plain floats), the same polynomials as ``segments[k].sample``.
        """
        n = len(self.segments)
        if sigma > 0.0:
            if sigma < n:
                k = int(sigma)
                s = sigma - k
            else:
                k = n - 1
                s = 1.0
                sigma = float(n)
        elif sigma == sigma:
            k = 0
            s = 0.0
            sigma = 0.0
        else:
            raise ValueError("sigma is NaN")
        cx, cy = self._coeffs[k]
        return sample_from_derivatives(
            sigma,
            horner(cx[0], s),
            horner(cy[0], s),
            horner(cx[1], s),
            horner(cy[1], s),
            horner(cx[2], s),
            horner(cy[2], s),
            horner(cx[3], s),
            horner(cy[3], s),
        )

    def first_derivative(self, sigma: float) -> tuple[float, float, float]:
        """``(x^s, y^s, psi^s)`` at ``sigma``: the ``d1`` of :meth:`sample` (same clamping, same
        floats, eq. (6.3)) without building the whole sample."""
        n = len(self.segments)
        if sigma > 0.0:
            if sigma < n:
                k = int(sigma)
                s = sigma - k
            else:
                k = n - 1
                s = 1.0
        elif sigma == sigma:
            k = 0
            s = 0.0
        else:
            raise ValueError("sigma is NaN")
        (_, (a1, a2, a3, a4, a5, a6, a7), (b2, b3, b4, b5, b6, b7), _), cy = self._coeffs[k]
        _, (c1, c2, c3, c4, c5, c6, c7), (d2, d3, d4, d5, d6, d7), _ = cy
        # Horner, written out (the arrival-time estimate calls this 8 times a step): the loop's
        # first step 0.0 * s + a is a itself, as no coefficient is -0.0 (math.fsum gives +0.0)
        xs = (((((a7 * s + a6) * s + a5) * s + a4) * s + a3) * s + a2) * s + a1
        ys = (((((c7 * s + c6) * s + c5) * s + c4) * s + c3) * s + c2) * s + c1
        q = xs * xs + ys * ys
        if q > 1e-18:
            xss = ((((b7 * s + b6) * s + b5) * s + b4) * s + b3) * s + b2
            yss = ((((d7 * s + d6) * s + d5) * s + d4) * s + d3) * s + d2
            return xs, ys, (xs * yss - ys * xss) / q
        return xs, ys, 0.0

    def position(self, sigma: float) -> Point:
        """``p_d(sigma)`` of (3.1) (clamped like :meth:`sample`)."""
        k = self.segment_index(sigma)
        s = min(max(sigma - k, 0.0), 1.0)
        return self.segments[k].position(s)

    def length(self, samples_per_segment: int = 64) -> float:
        """Arc length: sum of the segments' Gauss-Legendre lengths."""
        return math.fsum(seg.length(samples_per_segment) for seg in self.segments)
