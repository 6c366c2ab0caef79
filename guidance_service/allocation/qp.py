"""Saturation-aware thrust allocation by quadratic programming (extends section 6.2).

The thesis allocates with the unconstrained pseudo-inverse (section 6.2.2), which ignores the
limits ``|f_i| <= F_i,max`` of Table 6.1. Here the rectangular forces ``f`` of section 6.2.1
are constrained to the feasible set

* VSP ``i``: ``(f_ix, f_iy)`` inside the regular ``n``-gon inscribed in the circle of radius
  ``F_max`` (``n = layout.polygon_sides``), vertices at angles ``2 pi k / n`` (so for ``n``
  divisible by 4 the pure surge/sway forces ``F_max`` are reachable): half-planes
  ``cos(t_k) f_x + sin(t_k) f_y <= F_max cos(pi/n)``, ``t_k = (2k + 1) pi / n``;
* tunnel ``i``: ``-F_max <= f_i <= F_max``; fixed propeller ``i``: ``-F_rev <= f_i <= F_max``;

written ``G f <= h`` and built once at construction.

Two stages, so that a feasible command is reproduced exactly:

1. **Exact, minimum force.** ``min |f|^2  s.t.  B f = tau, G f <= h``. The equality is
   eliminated by substitution ``f = B^+ tau + Z z`` with ``Z`` an orthonormal basis of the
   null space of B, so the QP is ``min 0.5 |z|^2  s.t.  (G Z) z <= h - (G B^+) tau`` in
   ``n_f - 3`` variables (2 for CSE1); only the right-hand side changes per call. Because
   ``B^+ tau`` is orthogonal to the null space, this is exactly the minimum-norm solution,
   i.e. it equals the thesis' pseudo-inverse whenever that one is within the limits, and
   ``B f = tau`` holds to rounding (~1e-15).
2. **Closest achievable tau** (only if stage 1 is infeasible).
   ``min sum_j w_j e_j^2 + eps |f|^2  s.t.  e = tau - B f, G f <= h`` with ``e`` eliminated,
   i.e. ``P = 2 (B^T W B + eps I)``, ``q = -2 B^T W tau``. The default weights
   ``w_N = w_Y = 1000 w_X`` give priority to the yaw moment and sway force over surge: a
   surge demand beyond the thrusters' capacity is given up first, so heading and cross-track
   control survive saturation (what the manoeuvring controller of section 6.1 needs to stay
   on the path); the ``eps`` term only makes the solution unique.

Which stage runs is decided without a solver call: the attainable set ``{B f : G f <= h}``
is a polytope whose facets are computed once (:func:`attainable_tau_facets`), so feasibility
of ``tau`` is one 3-column matrix-vector product. Feasible commands whose pseudo-inverse
forces already lie inside the polygons need no QP at all (``z = 0`` is optimal). Stage 2 is a
weighted compromise, not a strict lexicographic priority: with the defaults, the sway and yaw
errors are about 1e-3 of the surge error when only surge is infeasible.

A rank-deficient layout (the Otter: two fixed propellers, no sway force) cannot produce every
``tau``. The part of ``tau`` outside the range of B (for the Otter: the sway force Y) is not
actuated: it is dropped before both stages (``tau_a = B B^+ tau``), so the result reproduces X
and N exactly when they are within the limits, ``tau_achieved`` has no Y, ``tau_error`` carries
the requested Y, and ``saturated`` refers to the actuated components only.

If the QP solver fails (an exception or no solution), the clipped pseudo-inverse of
:mod:`guidance_service.allocation.rectangular` is returned with ``fallback=True``.

:class:`QpAllocatorParams` lives here (not in an ``allocation/params.py``) to keep this
package's files to those it was given.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import daqp
import numpy as np
import qpsolvers
from scipy.optimize import linprog

from guidance_service.allocation.configuration import ThrusterConfiguration, build_configuration
from guidance_service.allocation.rectangular import RectangularAllocator, check_tau, result_from_forces
from guidance_service.allocation.result import AllocationResult
from guidance_service.params import CSE1_THRUSTERS, ThrusterLayout, field_spec

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class QpAllocatorParams:
    """Tuning of :class:`QpAllocator` (stage-2 priority weights and regularisation)."""

    solver: str = field_spec("daqp", doc="qpsolvers solver name")
    weight_surge: float = field_spec(1.0, lo=0.0, lo_open=True, unit="1/N^2", doc="w_X")
    weight_sway: float = field_spec(1000.0, lo=0.0, lo_open=True, unit="1/N^2", doc="w_Y")
    weight_yaw: float = field_spec(1000.0, lo=0.0, lo_open=True, unit="1/(N m)^2", doc="w_N")
    force_regularisation: float = field_spec(
        1e-6, lo=0.0, lo_open=True, hi=1.0, unit="1/N^2", doc="eps on |f|^2 in stage 2"
    )
    primal_tol: float = field_spec(
        1e-10, lo=0.0, lo_open=True, hi=1e-3, doc="daqp primal feasibility tolerance"
    )
    feasibility_tol: float = field_spec(
        1e-9,
        lo=0.0,
        hi=1e-3,
        doc="distance outside the attainable set below which tau is still tried exactly",
    )


def polygon_constraints(config: ThrusterConfiguration, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """``(G, h)`` with ``G f <= h`` the inscribed-polygon VSP limits and the tunnel and fixed limits."""
    if sides < 3:
        raise ValueError(f"polygon needs at least 3 sides, got {sides}")
    n_f = config.n_forces
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    apothem = math.cos(math.pi / sides)
    thetas = [(2 * k + 1) * math.pi / sides for k in range(sides)]
    rev = config.reverse_force_n or config.max_force_n
    for cols, kind, fmax, frev in zip(config.columns, config.kinds, config.max_force_n, rev, strict=True):
        if kind == "vsp":
            for t in thetas:
                row = np.zeros(n_f)
                row[cols[0]] = math.cos(t)
                row[cols[1]] = math.sin(t)
                rows.append(row)
                rhs.append(fmax * apothem)
        else:
            for sign, limit in ((1.0, fmax), (-1.0, frev)):
                row = np.zeros(n_f)
                row[cols[0]] = sign
                rows.append(row)
                rhs.append(limit)
    return np.array(rows), np.array(rhs)


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only contiguous copy (for arrays used only in numpy arithmetic)."""
    a = np.array(a, dtype=float, order="C")
    a.flags.writeable = False
    return a


def _solver_array(a: np.ndarray) -> np.ndarray:
    """A private contiguous copy handed to the solver.

    daqp's Cython interface rejects read-only buffers; it does not modify its inputs (checked
    by the tests), and these arrays are never exposed, so the allocator stays immutable.
    """
    return np.array(a, dtype=float, order="C")


def polygon_vertices(config: ThrusterConfiguration, sides: int) -> list[np.ndarray]:
    """Per thruster, the vertices of its feasible force set as generalised forces ``B_i f_i``."""
    B = config.B_array
    out: list[np.ndarray] = []
    rev = config.reverse_force_n or config.max_force_n
    for cols, kind, fmax, frev in zip(config.columns, config.kinds, config.max_force_n, rev, strict=True):
        if kind == "vsp":
            ang = 2.0 * math.pi * np.arange(sides) / sides
            pts = fmax * np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (sides, 2)
            out.append(pts @ B[:, list(cols)].T)
        else:
            out.append(np.array([[fmax], [-frev]]) @ B[:, list(cols)].T)
    return out


def attainable_tau_facets(config: ThrusterConfiguration, sides: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Facets ``(A, b)`` of the attainable set ``{B f : G f <= h}``: ``A tau + b <= 0`` inside.

    The set is the Minkowski sum of the thrusters' images (polygons and segments), whose
    convex hull is taken with Qhull (unit normals, so ``A tau + b`` is a distance). Returns
    None when the set is not 3-dimensional (a rank-deficient layout).
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.zeros((1, 3))
    for verts in polygon_vertices(config, sides):
        pts = (pts[:, None, :] + verts[None, :, :]).reshape(-1, 3)
        pts = np.unique(np.round(pts, 12), axis=0)
        with contextlib.suppress(QhullError, ValueError):  # still flat: keep all points
            pts = pts[ConvexHull(pts).vertices]
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return None
    eq = np.unique(np.round(hull.equations, 12), axis=0)
    return eq[:, :3].copy(), eq[:, 3].copy()


@dataclass(frozen=True, slots=True)
class QpAllocator:
    """Two-stage QP allocation (see module docstring). Immutable; ``allocate`` is pure.

    Per call: the command is first tested against the precomputed facets of the attainable
    set (:func:`attainable_tau_facets`). Feasible: if the pseudo-inverse forces are within the
    polygons they are the stage-1 optimum (``solver="qp:min-norm"``, no QP needed), otherwise
    stage 1 is solved (``"qp:<solver>"``). Infeasible (beyond ``feasibility_tol``): stage 2
    directly (``"qp:<solver>+slack"``, ``saturated=True``).
    """

    layout: ThrusterLayout = field(default=CSE1_THRUSTERS)
    params: QpAllocatorParams = field(default_factory=QpAllocatorParams)
    config: ThrusterConfiguration = field(init=False, repr=False)
    _pinv: RectangularAllocator = field(init=False, repr=False)
    _b_pinv: np.ndarray = field(init=False, repr=False)  # n_f x 3
    _range: np.ndarray | None = field(init=False, repr=False)  # B B^+ (3 x 3) when rank(B) < 3
    _null: np.ndarray = field(init=False, repr=False)  # n_f x n_z
    _ams_a: np.ndarray | None = field(init=False, repr=False)
    _ams_b: np.ndarray | None = field(init=False, repr=False)
    _p1: np.ndarray = field(init=False, repr=False)
    _q1: np.ndarray = field(init=False, repr=False)
    _g1: np.ndarray = field(init=False, repr=False)
    _h1: np.ndarray = field(init=False, repr=False)
    _gb1: np.ndarray = field(init=False, repr=False)  # G B^+ for the rows that depend on z
    _fixed_h: np.ndarray = field(init=False, repr=False)  # rows independent of z
    _fixed_gb: np.ndarray = field(init=False, repr=False)
    _p2: np.ndarray = field(init=False, repr=False)
    _q2: np.ndarray = field(init=False, repr=False)  # q = _q2 @ tau
    _g2: np.ndarray = field(init=False, repr=False)
    _h2: np.ndarray = field(init=False, repr=False)
    _lower1: np.ndarray = field(init=False, repr=False)  # daqp's blower and sense of stage 1
    _sense1: np.ndarray = field(init=False, repr=False)
    _lower2: np.ndarray = field(init=False, repr=False)  # and of stage 2
    _sense2: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = self.params
        if p.solver not in qpsolvers.available_solvers:
            raise ValueError(f"QP solver {p.solver!r} not available (have {qpsolvers.available_solvers})")
        config = build_configuration(self.layout)
        B = config.B_array
        n_f = config.n_forces
        G, h = polygon_constraints(config, self.layout.polygon_sides)
        _, s, vt = np.linalg.svd(B)
        rank = int(np.sum(s > 1e-12 * max(1.0, float(s[0]))))
        Z = vt[rank:].T
        Bp = np.linalg.pinv(B)
        GZ = G @ Z
        GB = G @ Bp
        # constraint rows that do not depend on z are checked directly (none for CSE1)
        keep = np.linalg.norm(GZ, axis=1) > 1e-12 if Z.shape[1] else np.zeros(G.shape[0], dtype=bool)
        facets = attainable_tau_facets(config, self.layout.polygon_sides) if rank == 3 else None
        W = np.diag([p.weight_surge, p.weight_sway, p.weight_yaw])
        setters = {
            "config": config,
            "_pinv": RectangularAllocator(self.layout),
            "_b_pinv": _frozen(Bp),
            "_range": None if rank == 3 else _frozen(B @ Bp),
            "_null": _frozen(Z),
            "_ams_a": None if facets is None else _frozen(facets[0]),
            "_ams_b": None if facets is None else _frozen(facets[1]),
            "_p1": _solver_array(np.eye(Z.shape[1])),
            "_q1": _solver_array(np.zeros(Z.shape[1])),
            "_g1": _solver_array(GZ[keep]),
            "_h1": _frozen(h[keep]),
            "_gb1": _frozen(GB[keep]),
            "_fixed_h": _frozen(h[~keep]),
            "_fixed_gb": _frozen(GB[~keep]),
            "_p2": _solver_array(2.0 * (B.T @ W @ B + p.force_regularisation * np.eye(n_f))),
            "_q2": _frozen(-2.0 * B.T @ W),
            "_g2": _solver_array(G),
            "_h2": _solver_array(h),
            "_lower1": np.full(int(keep.sum()), -1e30),
            "_sense1": np.zeros(int(keep.sum()), dtype=np.intc),
            "_lower2": np.full(G.shape[0], -1e30),
            "_sense2": np.zeros(G.shape[0], dtype=np.intc),
        }
        for name, value in setters.items():
            object.__setattr__(self, name, value)

    def feasibility_margin(self, tau: Vec3) -> float | None:
        """Largest facet violation ``max(A tau + b)`` of the attainable set (<= 0: feasible).

        None when the layout has no 3-D attainable set.
        """
        if self._ams_a is None or self._ams_b is None:
            return None
        return float(np.max(self._ams_a @ np.array(check_tau(tau)) + self._ams_b))

    def _solve(
        self, p: np.ndarray, q: np.ndarray, g: np.ndarray, h: np.ndarray, lower: np.ndarray, sense: np.ndarray
    ) -> np.ndarray | None:
        """``min 1/2 x^T p x + q^T x  s.t.  g x <= h``, or None if the solver fails.

        daqp is called directly with the constant ``lower`` (-1e30) and ``sense`` (all
        inequalities) arrays: the input qpsolvers' daqp interface builds per call, without its
        checks and conversions (the same bits out). Other back ends go through qpsolvers.
        """
        try:
            if self.params.solver == "daqp":
                x, _, exitflag, _ = daqp.solve(p, q, g, h, lower, sense, primal_tol=self.params.primal_tol)
                found = exitflag > 0
            else:
                sol = qpsolvers.solve_problem(qpsolvers.Problem(p, q, g, h), solver=self.params.solver)
                x, found = sol.x, sol.found
        except Exception:  # a solver error must not take the vessel down: fall back
            return None
        if not found or x is None or not np.isfinite(x).all():
            return None
        return x

    def _exact(self, t: np.ndarray) -> tuple[np.ndarray | None, bool]:
        """Stage 1: ``(f, used_qp)``, f the minimum-norm forces with ``B f = tau`` in the limits."""
        f0 = self._b_pinv @ t
        if self._fixed_h.size and np.min(self._fixed_h - self._fixed_gb @ t) < -self.params.primal_tol:
            return None, False
        h = self._h1 - self._gb1 @ t
        if h.size == 0 or h.min() >= 0.0:
            return f0, False  # z = 0 is feasible, hence optimal
        if self._null.shape[1] == 0:
            return None, False
        z = self._solve(self._p1, self._q1, self._g1, h, self._lower1, self._sense1)
        if z is None:
            return None, True
        return f0 + self._null @ z, True

    def allocate(self, tau: Vec3) -> AllocationResult:
        """Allocate ``tau = (X, Y, N)`` within the thruster limits (two stages, module docstring)."""
        X, Y, N = check_tau(tau)
        t = np.array((X, Y, N))
        if self._range is not None:  # drop what the layout cannot actuate (module docstring)
            t = self._range @ t
        f: np.ndarray | None = None
        name = self.params.solver
        solver = f"qp:{name}"
        a = self._ams_a
        if a is None or float((a @ t + self._ams_b).max()) <= self.params.feasibility_tol:
            f, used_qp = self._exact(t)
            if not used_qp:
                solver = "qp:min-norm"
        saturated = f is None
        if f is None:
            solver = f"qp:{name}+slack"
            f = self._solve(self._p2, self._q2 @ t, self._g2, self._h2, self._lower2, self._sense2)
            if f is None:
                return self._pinv.allocate((X, Y, N), solver="pinv-fallback", fallback=True)
        # remove solver-tolerance excursions outside the circles (|f| <= F_max exactly)
        forces, _ = self.config.clip_forces(f.tolist())
        return result_from_forces(self.config, (X, Y, N), forces, saturated, solver)


def max_generalised_forces(layout: ThrusterLayout = CSE1_THRUSTERS) -> Vec3:
    """Largest pure surge force, pure sway force and pure yaw moment ``(X_max, Y_max, N_max)``.

    Each is the LP ``max t  s.t.  B f = t e_j, G f <= h`` over the same polygon limits as
    :class:`QpAllocator`, evaluated in both directions; the smaller magnitude is returned so
    that ``+-1`` of a normalised command (MANUAL_CONTROL) is achievable both ways; 0 for an axis
    the layout does not actuate (the Otter's Y).
    """
    config = build_configuration(layout)
    B = config.B_array
    G, h = polygon_constraints(config, layout.polygon_sides)
    n_f = config.n_forces
    out: list[float] = []
    for j in range(3):
        best = math.inf
        for sign in (1.0, -1.0):
            e = np.zeros(3)
            e[j] = sign
            c = np.zeros(n_f + 1)
            c[-1] = -1.0
            a_eq = np.hstack([B, -e[:, None]])
            a_ub = np.hstack([G, np.zeros((G.shape[0], 1))])
            res = linprog(
                c,
                A_ub=a_ub,
                b_ub=h,
                A_eq=a_eq,
                b_eq=np.zeros(3),
                bounds=[(None, None)] * n_f + [(0.0, None)],
                method="highs",
            )
            if res.status != 0:
                raise ValueError(f"max_generalised_forces: LP failed for axis {j}: {res.message}")
            best = min(best, float(res.x[-1]))
        out.append(max(0.0, best))
    return (out[0], out[1], out[2])
