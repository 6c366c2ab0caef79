"""Stepwise waypoint planner on the navigation function of thesis section 5.1.

Potential (5.1)-(5.3), computed in log space::

    U(p) = gamma / (gamma^kappa + prod_{i=0..N_o} beta_i(p))^(1/kappa),   gamma = |p - p_t|^2
    log U = log gamma - (1/kappa) log(gamma^kappa + prod_i beta_i)
          = -(1/kappa) logaddexp(0, sum_i log beta_i - kappa log gamma)

so the product over hundreds or thousands of obstacles (or ``gamma^kappa`` with the recommended
``kappa ~ N_o``) never overflows float64. ``beta_i = |p - p_i|^2`` outside obstacle ``i`` and 0
on or inside its circle of radius ``r_i`` (5.2), so there ``log beta_i = -inf`` and ``U = 1``
exactly; ``U = 0`` at the target (``log U = -inf``). When both hold (a target inside an
obstacle) the obstacle wins: ``U = 1``. ``U`` is always in [0, 1].

Boundary term (5.3): ``beta_0 = r_0^2 - |p - c|^2`` about the workspace centre ``c``. The thesis
only says "r_0 is the radius of the workspace"; for the square grid we take by default
(``boundary = "circumscribed"``) the circumradius plus one cell diagonal, so every grid node,
corners included, lies strictly inside the boundary ball and no node is pinned at ``U = 1``.
``"inscribed"`` (half the shorter side: the corners get ``U = 1``) and ``"none"`` (no
``beta_0``) are available.

Step (section 5.1.3), per call:

1. Snap the current waypoint to its nearest grid node ``p_c``.
2. Candidate set (5.6): the ``(2 n_r + 1)^2 - 1`` nodes with Chebyshev grid distance
   ``<= n_r`` from ``p_c``, minus ``p_c`` itself, nodes off the grid, and nodes on/inside an
   obstacle at the current time or at the next time (obstacles predicted ``step_dt_s`` ahead at
   constant velocity), or at own ship's arrival there. Own ship is taken to run at
   ``n_r min(d_x, d_y) / step_dt_s`` (a straight n_r-cell step takes ``step_dt_s``, the
   convention of the stream-function planner too), so a candidate at distance ``l`` is reached
   after ``l / (n_r min(d_x, d_y)) step_dt_s``. With ``swept_check`` (default) a candidate whose
   straight segment meets an obstacle during that run is removed as well (unless ``p_c`` is
   already inside that obstacle: then only the endpoint checks apply, so own ship can escape).

   Additions to (5.6) (each off at 0, the thesis' set): the checks use the keep-out radius
   ``r_i + clearance_m`` (default 0.5 m: the Bezier path bulges past the straight legs at the C3
   joins and the vessel lags it; (5.2) keeps r_i); with ``turn_rate_rps`` own ship first turns
   from its course onto the leg, nearly stopped, for ``|turn| / turn_rate_rps`` seconds (the
   speed assignment caps the path speed at ``r_max / |curvature|``, so a sharp corner is run
   almost on the spot), and the obstacles' motion over that wait is checked against ``p_c``
   before the run starts; candidates closer than ``min_step_cells`` (Chebyshev) are dropped
   (default 4: a leg much shorter than the previous one makes a cusp at the C3 join (5.33),
   whose first three control points reach up to 0.5 m past the joint).
3. Target: when the target is within Chebyshev ``n_r`` of ``p_c`` and passes the same obstacle
   checks, it is chosen (``reached = True``), whatever the COLREGs rules say.
4. ``Variant.COLREGS`` only: the decision module
   (the rules of :mod:`~guidance_service.planners.colregs_filter`, the generalised
   Algorithm 2, driven by ``PlannerInput.encounters``), then the delta U conditions of (5.6),
   with delta U of (5.4) over ``step_dt_s``. R is measured from the obstacle centre, as in
   (5.6) (``|p - p_i| <= R``; with Table 7.3, R = 2 m against r_i = 1.5 m)::

     (i)  a candidate within R of an obstacle (its current or predicted centre) is kept only if
          delta U(p_w) <= 0 (the set-builder reading of (5.6), and "choosing a next waypoint
          with delta U < 0" of section 5.1.2: the obstacle moves away from that point, i.e. the
          point is behind it);
     (ii) when p_c itself is within R of an obstacle (the text's reading of (5.6)), every
          candidate must have delta U(p_w) <= delta U(p_c).

   The set-builder condition ``{delta U(p_w) <= delta U(p)}`` read literally ("for all p") would
   leave only the argmin of delta U and make (5.7) moot, so it is read as (i)+(ii). The
   COLREGs rules are applied first; each rule or condition that would empty the set is skipped
   and noted in ``PlannerStep.notes`` (so the set is never empty). The sign test (i) compares
   ``log U`` exactly; (ii) compares ``delta U`` scaled by the largest ``U`` of the step, so it
   keeps its meaning when ``U`` itself underflows.
5. Cost (5.7): ``f = U_current(p_w) + gamma_1 |p_w - p_t|``, plus (an addition; 0 = the
   thesis) ``turn_weight |turn(p_w)|``, the angle between own course and the leg to ``p_w``:
   without it the cost is nearly flat across neighbouring ring cells and the choice zig-zags,
   which costs path length and speed (every corner is slowed by the yaw-rate limit). The
   minimiser is the next waypoint (first in row-major order on ties). ``PlannerStep.cost`` is its
   (5.7) ``f`` without the penalty (0 when the target is taken) and ``PlannerStep.candidates`` the
   size of the final candidate set.

``Variant.ORIGINAL`` (the baseline of Figs. 8.5-8.14) skips step 4: pure (5.7) over the
collision-free candidate set of step 2.

``stuck`` is set when no collision-free candidate has a lower (5.7) cost than ``p_c`` (a local
minimum or saddle of ``f`` on the grid; the COLREGs/delta U restrictions do not count, they may
legitimately pick a costlier waypoint). If no candidate is collision-free at all the current
node is returned with ``stuck = True``.

Obstacle radius: ``Obstacle.radius_m`` is r_i (size plus margin, Tables 7.3-7.4);
``obstacle_radius_m`` (Table 7.3's 1.5 m) replaces it only for point contacts (radius 0).

Implementation: the candidate x obstacle math runs in the numba kernels of
:mod:`~guidance_service.planners._nf_kernels` for every setting (``docs/planners.md``);
:func:`potential`, :func:`log_potential` and :func:`potential_grid` evaluate (5.1) by plain
differences (plots, tests).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.params.schema import ParamError, field_spec
from guidance_service.planners import _nf_kernels as _nfk
from guidance_service.planners._nf_rows import Ring, Rows, row_table, single_ring
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant
from guidance_service.planners.colregs_filter import (
    ColregsFilterParams,
    acted_on,
    must_act,
    narrow_mask,
    turn_away_side,
)
from guidance_service.planners.registry import Registration, register
from guidance_service.world import Obstacle, Workspace
from guidance_service.world.obstacles import ObstacleArrays, obstacle_values

#: Table 7.3 kappa for thesis scenarios 1-8.
TABLE_7_3_KAPPA = (1.6, 1.6, 2.2, 2.2, 3.8, 3.8, 4.8, 5.4)


@dataclass(frozen=True, slots=True)
class NavigationFunctionParams:
    """Tuning of the navigation-function planner (Table 7.3 defaults)."""

    kappa: float = field_spec(
        1.6,
        lo=0.0,
        lo_open=True,
        hi=10_000.0,
        doc="kappa of (5.1); Table 7.3: 1.6, 1.6, 2.2, 2.2, 3.8, 3.8, 4.8, 5.4 for scenarios 1-8",
    )
    gamma1: float = field_spec(0.05, lo=0.0, hi=1000.0, unit="1/m", doc="gamma_1 of (5.7)")
    n_h: int = field_spec(
        5, lo=0, hi=10_000, doc="n_h of (5.5); only for the literal algorithm2_head_on_flag"
    )
    n_r: int = field_spec(5, lo=1, hi=100, doc="n_r of (5.6): candidate range, grid cells (Chebyshev)")
    min_step_cells: int = field_spec(
        4,
        lo=0,
        hi=100,
        doc="candidates closer than this (Chebyshev cells) are dropped from (5.6): legs shorter than "
        "~2 delta make a cusp at the C3 join (5.33); 0 or 1 = the thesis",
    )
    conflict_range_m: float = field_spec(
        2.0, lo=0.0, unit="m", doc="R of (5.6): conflict range about an obstacle centre"
    )
    obstacle_radius_m: float = field_spec(
        1.5, lo=0.0, unit="m", doc="r_i of (5.2) for obstacles whose radius_m is 0 (point contacts)"
    )
    boundary: str = field_spec(
        "circumscribed",
        choices=("circumscribed", "inscribed", "none"),
        doc="r_0 of (5.3): circumradius + one cell diagonal, half the shorter side, or no beta_0",
    )
    swept_check: bool = field_spec(True, doc="also drop candidates whose segment meets an obstacle")
    clearance_m: float = field_spec(
        0.5,
        lo=0.0,
        hi=100.0,
        unit="m",
        doc="extra margin on r_i when excluding candidates (not in (5.2)): the Bezier path bulges "
        "past the straight legs and the vessel lags the path",
    )
    turn_rate_rps: float = field_spec(
        0.25,
        lo=0.0,
        hi=10.0,
        unit="rad/s",
        doc="own ship reaches a candidate |turn| / turn_rate later (it slows down in the turn, the "
        "controller's yaw-rate limit); 0 = straight run at the step speed (the thesis)",
    )
    turn_weight: float = field_spec(
        0.01,
        lo=0.0,
        hi=100.0,
        unit="1/rad",
        doc="heading-change penalty added to (5.7): turn_weight * |turn| (rad) from own course; "
        "0 = the thesis",
    )
    colregs: ColregsFilterParams = field_spec(ColregsFilterParams(), doc="decision module tuning")

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if not (math.isfinite(self.kappa) and self.kappa > 0.0):
            raise ParamError("kappa", f"must be > 0, got {self.kappa!r}")
        if not (math.isfinite(self.gamma1) and self.gamma1 >= 0.0):
            raise ParamError("gamma1", f"must be >= 0, got {self.gamma1!r}")
        if not (math.isfinite(self.turn_weight) and self.turn_weight >= 0.0):
            raise ParamError("turn_weight", f"must be >= 0, got {self.turn_weight!r}")
        if self.n_r < 1:
            raise ParamError("n_r", f"must be >= 1, got {self.n_r!r}")
        for key in ("conflict_range_m", "obstacle_radius_m", "clearance_m"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParamError(key, f"must be >= 0, got {v!r}")
        if self.boundary not in ("circumscribed", "inscribed", "none"):
            raise ParamError("boundary", f"must be circumscribed, inscribed or none; got {self.boundary!r}")


# --- potential (5.1)-(5.4) ----------------------------------------------------------------------


def boundary_radius_m(workspace: Workspace, params: NavigationFunctionParams) -> float | None:
    """``r_0`` of (5.3) for this workspace, or ``None`` without a boundary term."""
    if params.boundary == "circumscribed":
        return workspace.circumradius_m + math.hypot(workspace.d_x, workspace.d_y)
    if params.boundary == "inscribed":
        return 0.5 * min(workspace.size_m)
    return None


def _obstacle_columns(obstacles: Sequence[Obstacle], default_radius_m: float) -> np.ndarray:
    """``(5, N)``: north, east, v_north, v_east, r_i (``default_radius_m`` where radius is 0)."""
    arr = np.array(
        [
            [o.north_m for o in obstacles],
            [o.east_m for o in obstacles],
            [o.velocity_north_mps for o in obstacles],
            [o.velocity_east_mps for o in obstacles],
            [o.radius_m for o in obstacles],
        ],
        dtype=float,
    ).reshape(5, len(obstacles))
    r = arr[4]
    r[r <= 0.0] = default_radius_m
    return arr


def _log_u(
    pn: np.ndarray,
    pe: np.ndarray,
    target: tuple[float, float],
    on: np.ndarray,
    oe: np.ndarray,
    r2: np.ndarray,
    center: tuple[float, float],
    r0: float | None,
    kappa: float,
) -> np.ndarray:
    """``log U`` (5.1)-(5.3) at the points ``(pn, pe)`` (shape (M,)) for obstacles ``(on, oe)``
    with squared radii ``r2`` (shape (N,)), by plain differences (the reference path)."""
    m = pn.shape[0]
    gn = pn - target[0]
    ge = pe - target[1]
    g = gn * gn + ge * ge
    lg = np.log(g, out=np.full(m, -np.inf), where=g > 0.0)
    if r0 is not None:
        bn = pn - center[0]
        be = pe - center[1]
        b0 = r0 * r0 - (bn * bn + be * be)
        s = np.log(b0, out=np.full(m, -np.inf), where=b0 > 0.0)  # (5.3)
    else:
        s = np.zeros(m)
    if on.shape[0]:
        dn = pn[:, None] - on
        de = pe[:, None] - oe
        d2 = dn * dn + de * de
        s = s + np.log(d2, out=np.full(d2.shape, -np.inf), where=d2 > r2).sum(axis=1)  # (5.2)
    with np.errstate(invalid="ignore"):  # -inf - (-inf) at a target inside an obstacle, fixed below
        out = np.logaddexp(0.0, s - kappa * lg) / -kappa
    return np.where(s == -np.inf, 0.0, out)


def _prepare(
    obstacles: Sequence[Obstacle], params: NavigationFunctionParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arr = _obstacle_columns(obstacles, params.obstacle_radius_m)
    return arr[0], arr[1], arr[4] * arr[4]


def _check_point(name: str, p: tuple[float, float]) -> tuple[float, float]:
    if len(p) != 2 or not (math.isfinite(p[0]) and math.isfinite(p[1])):
        raise ValueError(f"{name} must be two finite numbers (north, east), got {p!r}")
    return (float(p[0]), float(p[1]))


def log_potential(
    p: tuple[float, float],
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    params: NavigationFunctionParams,
) -> float:
    """``log U(p)`` of (5.1)-(5.3): 0 on/inside an obstacle, ``-inf`` at the target."""
    p = _check_point("p", p)
    target = _check_point("target", target)
    on, oe, r2 = _prepare(obstacles, params)
    out = _log_u(
        np.array([p[0]]), np.array([p[1]]), target, on, oe, r2,
        workspace.center_m, boundary_radius_m(workspace, params), params.kappa,
    )  # fmt: skip
    return float(out[0])


def potential(
    p: tuple[float, float],
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    params: NavigationFunctionParams,
) -> float:
    """``U(p)`` of (5.1)-(5.3), in [0, 1]: 1 on/inside an obstacle, 0 at the target."""
    return math.exp(log_potential(p, target, obstacles, workspace, params))


def delta_potential(
    p: tuple[float, float],
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    params: NavigationFunctionParams,
    dt_s: float,
) -> float:
    """``delta U(p) = U_next(p) - U_current(p)`` of (5.4), obstacles predicted ``dt_s`` ahead.

    In float64 this is 0 where ``U`` underflows (many obstacles); the planner compares
    ``log U`` instead, which keeps the sign."""
    if not math.isfinite(dt_s):
        raise ValueError(f"dt_s must be finite, got {dt_s!r}")
    nxt = [o.predicted(dt_s) for o in obstacles]
    return potential(p, target, nxt, workspace, params) - potential(p, target, obstacles, workspace, params)


def log_potential_grid(
    points_north: np.ndarray,
    points_east: np.ndarray,
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    params: NavigationFunctionParams,
    chunk_elements: int = 1 << 20,
) -> np.ndarray:
    """``log U`` at every point of the broadcast of ``points_north`` and ``points_east``.

    Evaluated in chunks of about ``chunk_elements`` point-obstacle pairs to bound memory.
    """
    target = _check_point("target", target)
    pn, pe = np.broadcast_arrays(np.asarray(points_north, float), np.asarray(points_east, float))
    shape = pn.shape
    pn = pn.ravel()
    pe = pe.ravel()
    if not (np.isfinite(pn).all() and np.isfinite(pe).all()):
        raise ValueError("points must be finite")
    on, oe, r2 = _prepare(obstacles, params)
    r0 = boundary_radius_m(workspace, params)
    chunk = max(1, chunk_elements // max(1, on.shape[0]))
    out = np.empty(pn.shape[0])
    for a in range(0, pn.shape[0], chunk):
        b = a + chunk
        out[a:b] = _log_u(pn[a:b], pe[a:b], target, on, oe, r2, workspace.center_m, r0, params.kappa)
    return out.reshape(shape)


def potential_grid(
    points_north: np.ndarray,
    points_east: np.ndarray,
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    params: NavigationFunctionParams,
) -> np.ndarray:
    """``U`` (5.1) at every point of the broadcast of the inputs (for plots: e.g. a meshgrid)."""
    return np.exp(log_potential_grid(points_north, points_east, target, obstacles, workspace, params))


# --- the planner step ---------------------------------------------------------------------------


def _near(
    obs: np.ndarray, q2: np.ndarray, params: NavigationFunctionParams, reach_m: float, horizon_s: float
) -> np.ndarray:
    """Positions of the obstacles (``obs`` columns as :func:`_relative_columns`, ``q2`` their
    squared distances to the current node) that can block or conflict with a candidate: own ship
    stays within ``reach_m`` of the node and an obstacle moves ``|v| horizon_s`` at most, so one
    farther than ``max(r_i + clearance_m, R) + reach_m + |v_i| horizon_s`` from the node never
    comes within its keep-out radius or R of own ship (the bound is widened by 1e-9 relative +
    1 um, far above the rounding of the checks, so it drops only obstacles that cannot count)."""
    lim = np.maximum(obs[4] + params.clearance_m, params.conflict_range_m)
    lim += reach_m
    lim += np.hypot(obs[2], obs[3]) * horizon_s
    lim *= 1.0 + 1e-9
    lim += 1e-6
    return np.flatnonzero(q2 <= lim * lim)


def _distance_columns(qn: np.ndarray, qe: np.ndarray) -> np.ndarray:
    """``(4, K)`` columns with ``feat4 @ cols = |offset - q|^2`` for points ``q`` relative to the
    current node: ``|o|^2 - 2 o.q + |q|^2``."""
    cols = np.empty((4, qn.shape[0]))
    np.multiply(qn, -2.0, out=cols[0])
    np.multiply(qe, -2.0, out=cols[1])
    np.add(qn * qn, qe * qe, out=cols[2])
    cols[3] = 1.0
    return cols


def _relative_columns(
    obstacles: Sequence[Obstacle], pc: tuple[float, float], extra: tuple[tuple[float, float], ...]
) -> np.ndarray:
    """``(5, N + len(extra))``: obstacle north, east relative to ``pc``, v_north, v_east, radius;
    then the ``extra`` points (relative, zero velocity and radius)."""
    pn, pe = pc
    if isinstance(obstacles, ObstacleArrays):  # the same differences, on the columns
        v = obstacles.values
        n = v.shape[0]
        arr = np.zeros((5, n + len(extra)))
        np.subtract(v[:, 0], pn, out=arr[0, :n])
        np.subtract(v[:, 1], pe, out=arr[1, :n])
        arr[2:, :n] = v[:, 2:].T
        for k, x in enumerate(extra):
            arr[0, n + k] = x[0] - pn
            arr[1, n + k] = x[1] - pe
        return arr
    z = [0.0] * len(extra)
    arr = np.array(
        [
            [o.north_m - pn for o in obstacles] + [x[0] - pn for x in extra],
            [o.east_m - pe for o in obstacles] + [x[1] - pe for x in extra],
            [o.velocity_north_mps for o in obstacles] + z,
            [o.velocity_east_mps for o in obstacles] + z,
            [o.radius_m for o in obstacles] + z,
        ],
        dtype=float,
    )
    return arr.reshape(5, len(obstacles) + len(extra))


def _motion_columns(near: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """``(7, 3K)`` columns for the ring features ``[dn, de, 1, l^2, l dn, l de, l]`` giving, per
    obstacle ``q`` (relative to the current node) with velocity ``v``: ``|offset - q1|^2`` with
    ``q1 = q + v dt``; ``e.e = l^2 (1 + tau^2 |v|^2) - 2 tau l (offset.v)``; and
    ``q.e = q.offset - tau l (q.v)``. Built from Python floats for a few obstacles (fewer numpy
    calls), with numpy for many; both give the same numbers."""
    k = near.shape[1]
    if k > 16:
        qn, qe, vn, ve = near[0], near[1], near[2], near[3]
        q1n = qn + vn * dt
        q1e = qe + ve * dt
        z = np.zeros(k)
        return np.concatenate(
            [
                np.concatenate(row)
                for row in (
                    (-2.0 * q1n, z, qn),
                    (-2.0 * q1e, z, qe),
                    (q1n * q1n + q1e * q1e, z, z),
                    (z + 1.0, 1.0 + (tau * tau) * (vn * vn + ve * ve), z),
                    (z, (-2.0 * tau) * vn, z),
                    (z, (-2.0 * tau) * ve, z),
                    (z, z, -tau * (qn * vn + qe * ve)),
                )
            ]
        ).reshape(7, 3 * k)
    qn, qe, vn, ve = near[:4].tolist()
    q1 = [(a + c * dt, b + d * dt) for a, b, c, d in zip(qn, qe, vn, ve, strict=True)]
    z = [0.0] * k
    tt = tau * tau
    return np.array(
        [
            [-2.0 * a for a, _ in q1] + z + qn,
            [-2.0 * b for _, b in q1] + z + qe,
            [a * a + b * b for a, b in q1] + z + z,
            [1.0] * k + [1.0 + tt * (c * c + d * d) for c, d in zip(vn, ve, strict=True)] + z,
            z + [-2.0 * tau * c for c in vn] + z,
            z + [-2.0 * tau * d for d in ve] + z,
            z + z + [-tau * (a * c + b * d) for a, b, c, d in zip(qn, qe, vn, ve, strict=True)],
        ]
    )


#: up to this many near obstacles the per-obstacle table of :func:`_clearance_turning` is built
#: from Python floats (fewer numpy calls); numpy beyond (the same values)
_FEW_NEAR = 16


def _width(k: int) -> int:
    """Obstacle columns of :func:`_clearance_turning` for ``k`` obstacles: 1, 2, 4, 8 or a multiple
    of 8 (a row's flags are then one 8-, 16-, 32- or 64-bit word, or several 64-bit words)."""
    if k <= 8:
        return 1 if k <= 1 else 2 if k == 2 else 4 if k <= 4 else 8
    return (k + 7) & ~7


_WORD = {1: np.uint8, 2: np.uint16, 4: np.uint32, 8: np.uint64}


def _any_rows(flags: np.ndarray, m: int, p: int) -> np.ndarray:
    """Per row, whether any of its ``p`` (:func:`_width`) flags in the flat ``(m * p,)`` boolean
    array is set: each row's bytes read as one word (``p`` <= 8) or ``p / 8`` 64-bit words."""
    if p <= 8:
        return flags.view(_WORD[p]) != 0
    return flags.view(np.uint64).reshape(m, p >> 3).any(axis=1)


def _tiles(on: np.ndarray, oe: np.ndarray, run: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``(2, M p)`` and run times ``(2, M p)`` of ``M`` rows, each repeated ``p`` times
    (the flat layout of :func:`_clearance_turning`; read-only)."""
    out = np.array([on, oe, run, run]).repeat(p, axis=1)
    out.flags.writeable = False
    return out[0:2], out[2:4]


#: a column of :func:`_obstacle_table` past the obstacles
_PAD_COLUMN = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -math.inf, -math.inf, 0.0, 0.0)


def _obstacle_table(
    near: np.ndarray, qq: np.ndarray, dt: float, conflict_m: float | None, p: int
) -> tuple[np.ndarray, bool]:
    """``(10, p)`` per near obstacle (``near``: north, east relative to the node, v_north,
    v_east, keep-out radius; ``qq`` its squared distance to the node): q (2), v (2), v dt (2),
    ``r^2``, the conflict threshold ``R^2`` and ``max(t_cpa, 0)`` twice, ``t_cpa = -(q.v) /
    |v|^2`` (0 without motion) being when the obstacle passes closest to the node. The columns
    past the obstacles: a point at the node with thresholds -inf (never blocks, never conflicts).

    Also whether every obstacle's track passes the node clearly outside its keep-out radius
    (``|q + v max(t_cpa, 0)|^2 > r^2`` with a margin of 1e-6 relative + 1e-9 ``|q|^2``, far above
    the rounding): then no turn delay can bring one within it (the closest approach over any
    ``[0, t1]`` is at least that), and the turn check of :func:`_clearance_turning` is skipped."""
    k = near.shape[1]
    cr2 = conflict_m * conflict_m if conflict_m is not None else -math.inf
    if k <= _FEW_NEAR:
        columns = []
        clear = True
        for a, b, c, d, w, z in zip(*near.tolist(), qq.tolist(), strict=True):
            vv = c * c + d * d
            t = max(-(a * c + b * d) / vv, 0.0) if vv > 0.0 else 0.0
            w2 = w * w
            if clear and (a + c * t) ** 2 + (b + d * t) ** 2 <= w2 * (1.0 + 1e-6) + 1e-9 * z:
                clear = False
            columns.append((a, b, c, d, c * dt, d * dt, w2, cr2, t, t))
        columns += [_PAD_COLUMN] * (p - k)
        return np.array(columns).T, clear
    qn, qe, vn, ve, r = near
    vv = vn * vn + ve * ve
    t_cpa = np.where(vv > 0.0, -(qn * vn + qe * ve) / np.where(vv > 0.0, vv, 1.0), 0.0)
    tab = np.empty((10, p))
    tab[:, k:] = np.array(_PAD_COLUMN)[:, None]
    tab[0:4, :k] = near[0:4]
    np.multiply(near[2:4], dt, out=tab[4:6, :k])
    np.multiply(r, r, out=tab[6, :k])
    tab[7, :k] = cr2
    tcp = np.maximum(t_cpa, 0.0, out=tab[8, :k])
    tab[9, :k] = tcp
    closest = (qn + vn * tcp) ** 2 + (qe + ve * tcp) ** 2
    clear = bool((closest > tab[6, :k] * (1.0 + 1e-6) + 1e-9 * qq).all())
    return tab, clear


def _clearance_turning(
    o2: np.ndarray,
    run2: np.ndarray,
    delay_s: np.ndarray,
    d0: np.ndarray,
    near: np.ndarray,
    qq: np.ndarray,
    dt: float,
    conflict_m: float | None,
    node_last: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`_clearance_delayed` with ``swept`` for ``M`` rows given by their offsets and run
    times ``tau |offset|`` (``o2``, ``run2``: :func:`_tiles`) and turn delays ``delay_s``;
    ``d0`` are the rows' squared distances to the obstacles ``near`` now, ``(M, P)`` with ``P =
    _width(K)`` (any finite values past the ``K`` obstacles).

    The same arithmetic element by element, on flat ``M * P`` arrays (row-major: row, obstacle;
    north and east stacked) in which the per-row and the per-obstacle values are repeated once,
    so every operation is elementwise on equal shapes (numpy's fast path) instead of
    broadcasting rows against obstacles; the padding obstacles never block nor conflict, and the
    per-row "any" over the obstacles reads each row's ``P`` flags as words (:func:`_any_rows`).
    With ``node_last`` the last row is the current node (offset 0): its ``blocked`` flag is not
    computed exactly (the caller never uses it), only its ``in_conflict``."""
    m = delay_s.shape[0]
    k = near.shape[1]
    p = d0.shape[1]
    f = m * p
    per_obstacle, clear = _obstacle_table(near, qq, dt, conflict_m, p)
    c = 8 if clear else 10  # without the turn check no max(t_cpa, 0)
    tab = np.empty((c, m, p))
    tab[...] = per_obstacle[:c, None, :]
    tab = tab.reshape(c, f)
    q2, v2, vdt2, r2, cr2 = tab[0:2], tab[2:4], tab[4:6], tab[6], tab[7]
    dl2 = np.empty((2, m, p))
    dl2[...] = delay_s[:, None]
    dl2 = dl2.reshape(2, f)
    # d1 = (on - qn - vn dt)^2 + (oe - qe - ve dt)^2
    x = o2 - q2
    x -= vdt2
    x *= x
    d1 = x[0] + x[1]
    # the obstacles relative to own ship at the end of the turn, and their displacement over the run
    pos = v2 * dl2
    pos += q2  # qn + vn dl
    disp = v2 * run2
    np.subtract(o2, disp, out=disp)  # on - vn run
    sq = disp * disp
    e2 = sq[0] + sq[1]
    np.multiply(pos, disp, out=sq)
    num = sq[0] + sq[1]
    exact = f - p if node_last else f  # the node's row has e2 = 0; its s is not used
    if np.count_nonzero(e2[:exact]) == exact:
        s = num / e2
    else:  # no displacement over the run: s = 0
        s = np.divide(num, e2, out=np.zeros(f), where=e2 > 0.0)
    np.maximum(s, 0.0, out=s)
    np.minimum(s, 1.0, out=s)
    np.multiply(disp, s, out=sq)
    np.subtract(pos, sq, out=sq)
    sq *= sq
    m2 = sq[0] + sq[1]
    if not clear:  # closest approach to the node during the turn: t1 = min(max(t_cpa, 0), dl)
        y = np.minimum(tab[8:10], dl2)
        y *= v2
        y += q2
        y *= y
        np.minimum(y[0] + y[1], m2, out=m2)
    inside = qq <= near[4] * near[4]
    if np.count_nonzero(inside):  # only the arrival point for an obstacle the node is inside
        pos -= disp
        pos *= pos
        ins = np.zeros(p, dtype=bool)
        ins[:k] = inside
        m2 = np.where(np.tile(ins, m), pos[0] + pos[1], m2)
    d01 = np.minimum(d0.reshape(f), d1)
    hit = _any_rows(np.minimum(d01, m2) <= r2, m, p)
    if conflict_m is None:
        return hit, None
    return hit, _any_rows(d01 <= cr2, m, p)


def _clearance(
    ring: Ring,
    d0: np.ndarray,
    near: np.ndarray,
    qq: np.ndarray,
    dt: float,
    tau: float,
    swept: bool,
    conflict_m: float | None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """``(blocked, in_conflict)`` of the ring rows against the obstacles ``near`` (``(5, K)``
    rows: north, east relative to the current node, v_north, v_east, r); ``d0`` are the rows'
    squared distances to them now, ``qq`` their squared distances to the current node.

    ``blocked``: on/inside an obstacle now or after ``dt``, or (``swept``) the segment from the
    current node meets an obstacle while own ship runs it in ``tau |offset|`` seconds and the
    obstacle moves at constant velocity; for an obstacle the current node is already inside, and
    without ``swept``, only the arrival point is checked (so own ship can escape).
    ``in_conflict`` (``None`` without ``conflict_m``): within ``conflict_m`` (R of (5.6)) of an
    obstacle centre now or after ``dt``.

    With ``q`` the obstacle and ``e = offset - v tau |offset|`` the relative displacement over the
    run, ``|rel(s)|^2 = |q|^2 - 2 s q.e + s^2 e.e`` (``s in [0, 1]``), where ``e.e`` and ``q.e``
    are products of the ring features with per-obstacle columns.
    """
    k = near.shape[1]
    prod = ring.feat @ _motion_columns(near, dt, tau)
    d1 = prod[:, :k]
    ee = prod[:, k : 2 * k]
    qe_ = prod[:, 2 * k :]
    r = near[4]
    r2 = r * r
    if swept:
        # s* in [0, 1]; fmax maps the nan of e = 0 (rel constant, |q| > r: no hit) to 0
        s = np.minimum(np.fmax(qe_ / ee, 0.0), 1.0)
        inside = qq <= r2
        if np.count_nonzero(inside):
            s[:, inside] = 1.0
        m2 = qq - s * (2.0 * qe_ - s * ee)
    else:
        m2 = qq - 2.0 * qe_ + ee  # the arrival point
    d01 = np.minimum(d0, d1)
    hit = (np.minimum(d01, m2) <= r2).any(axis=1)
    if conflict_m is None:
        return hit, None
    return hit, (d01 <= conflict_m * conflict_m).any(axis=1)


def _clearance_delayed(
    ring: Ring,
    delay_s: np.ndarray,
    d0: np.ndarray,
    near: np.ndarray,
    qq: np.ndarray,
    dt: float,
    tau: float,
    swept: bool,
    conflict_m: float | None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`_clearance` when own ship first turns: it stays at the current node for
    ``delay_s`` (per row; a sharp turn slows the vessel almost to a stop), then runs the straight
    segment in ``tau |offset|`` seconds. Checked: the obstacles' tracks over the turn against the
    node, then the run as in :func:`_clearance` from where the obstacles are after the turn
    (elementwise, rows x obstacles); the arrival point only for an obstacle the node is inside."""
    qn, qe, vn, ve, r = near[0], near[1], near[2], near[3], near[4]
    r2 = r * r
    on = ring.dn[:, None]
    oe = ring.de[:, None]
    run = (tau * ring.feat[:, 6])[:, None]
    dl = delay_s[:, None]
    d1 = (on - qn - vn * dt) ** 2 + (oe - qe - ve * dt) ** 2
    # the obstacles relative to own ship at the end of the turn, and their displacement over the run
    pn = qn + vn * dl
    pe = qe + ve * dl
    en = on - vn * run
    ee = oe - ve * run
    if swept:
        vv = vn * vn + ve * ve
        # clip(x, lo, hi) as minimum(maximum(x, lo), hi): the same values (nothing here is NaN)
        t_cpa = np.where(vv > 0.0, -(qn * vn + qe * ve) / np.where(vv > 0.0, vv, 1.0), 0.0)
        t1 = np.minimum(np.maximum(t_cpa, 0.0), dl)
        m1 = (qn + vn * t1) ** 2 + (qe + ve * t1) ** 2
        e2 = en * en + ee * ee
        s = np.divide(pn * en + pe * ee, e2, out=np.zeros_like(e2), where=e2 > 0.0)
        np.maximum(s, 0.0, out=s)
        np.minimum(s, 1.0, out=s)
        m2 = np.minimum(m1, (pn - s * en) ** 2 + (pe - s * ee) ** 2)
        inside = qq <= r2
        if np.count_nonzero(inside):
            arrive = (pn - en) ** 2 + (pe - ee) ** 2
            m2 = np.where(inside, arrive, m2)
    else:
        m2 = (pn - en) ** 2 + (pe - ee) ** 2  # the arrival point
    d01 = np.minimum(d0, d1)
    hit = (np.minimum(d01, m2) <= r2).any(axis=1)
    if conflict_m is None:
        return hit, None
    return hit, (d01 <= conflict_m * conflict_m).any(axis=1)


def step(
    inp: PlannerInput,
    params: NavigationFunctionParams,
    variant: Variant = Variant.COLREGS,
) -> PlannerStep:
    """Choose the next waypoint (section 5.1.3; see the module docstring for the exact rules)."""
    ws = inp.workspace
    cur = _check_point("current_waypoint", inp.current_waypoint)
    target = _check_point("target", inp.target)
    if not ws.contains(*target):
        raise ValueError(f"target {target} lies outside the workspace")
    dt = float(inp.step_dt_s)
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f"step_dt_s must be finite and >= 0, got {inp.step_dt_s!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return _step_compiled(inp, params, variant, cur, target, dt)


def _frame(
    ws: Workspace, cur: tuple[float, float], params: NavigationFunctionParams
) -> tuple[float, float, int, int, tuple[float, float], Rows]:
    """The step's grid frame: ``(d_x, d_y, i0, j0, p_c, rows)`` with ``p_c`` the node nearest
    to the current waypoint and ``rows`` the candidate rows of :func:`row_table`."""
    size, cells = ws.size_m, ws.cells
    dx = size[0] / cells[0]  # Workspace.d_x, d_y
    dy = size[1] / cells[1]
    i0, j0, pc_n, pc_e = ws.snap(*cur)
    return dx, dy, i0, j0, (pc_n, pc_e), row_table(params.n_r, dx, dy, params.min_step_cells)


def _target_blocked(
    rel: np.ndarray,
    n_obs: int,
    tn: float,
    te: float,
    course: float,
    dt: float,
    tau: float,
    delayed: bool,
    horizon: float,
    reach_m: float,
    params: NavigationFunctionParams,
) -> bool:
    """Whether the leg to the target (offset ``(tn, te)`` from the node) fails the candidate checks
    of step 2 (the same checks as a ring row: :func:`_clearance_turning`, :func:`_clearance_delayed`
    or :func:`_clearance` for the settings)."""
    obs = rel[:, :n_obs]
    radius = obs[4]
    radius[radius <= 0.0] = params.obstacle_radius_m
    cols = _distance_columns(rel[0], rel[1])
    q2 = cols[2, :n_obs]
    near = _near(obs, q2, params, reach_m, horizon) if n_obs else np.empty(0, dtype=np.intp)
    k = near.shape[0]
    near_obs = obs[:, near]
    if params.clearance_m > 0.0:
        near_obs[4] += params.clearance_m
    t_ring = single_ring(tn, te)
    t_d0 = t_ring.feat4 @ cols[:, near]
    swept = params.swept_check
    if delayed and swept and k:
        t_delay = _turn_angles(t_ring, course) / params.turn_rate_rps
        t_pad = np.zeros((1, _width(k)))
        t_pad[:, :k] = t_d0
        t_o2, t_run2 = _tiles(t_ring.dn, t_ring.de, tau * t_ring.feat[:, 6], t_pad.shape[1])
        blocked, _ = _clearance_turning(t_o2, t_run2, t_delay, t_pad, near_obs, q2[near], dt, None)
    elif delayed:
        t_delay = _turn_angles(t_ring, course) / params.turn_rate_rps
        blocked, _ = _clearance_delayed(t_ring, t_delay, t_d0, near_obs, q2[near], dt, tau, swept, None)
    else:
        blocked, _ = _clearance(t_ring, t_d0, near_obs, q2[near], dt, tau, swept, None)
    return bool(blocked[0])


def _step_compiled(
    inp: PlannerInput,
    params: NavigationFunctionParams,
    variant: Variant,
    cur: tuple[float, float],
    target: tuple[float, float],
    dt: float,
) -> PlannerStep:
    """The step (module docstring) with the candidate x obstacle math in the kernels of
    :mod:`~guidance_service.planners._nf_kernels`; the target check, the COLREGs notes and the
    delta U conditions in Python."""
    ws = inp.workspace
    n_r = params.n_r
    size, cells = ws.size_m, ws.cells
    nx, ny = cells
    dx, dy, i0, j0, pc, rows = _frame(ws, cur, params)
    ring = rows.ring
    m = rows.dn.shape[0] - 1  # rows 0..m-1: candidates; row m: the current node
    tau = dt / (n_r * min(dx, dy))
    rel = _relative_columns(inp.obstacles, pc, (target, ws.center_m))
    n_obs = rel.shape[1] - 2
    tn, te = float(rel[0, -2]), float(rel[1, -2])
    notes: list[str] = []
    course = inp.own.course_rad
    delayed = params.turn_rate_rps > 0.0 and tau > 0.0
    horizon = max(dt, ring.reach_m * tau + (math.pi / params.turn_rate_rps if params.turn_rate_rps else 0.0))
    if max(abs(tn) / dx, abs(te) / dy) <= n_r + 1e-9:  # the target within range: take it if clear
        if not _target_blocked(rel, n_obs, tn, te, course, dt, tau, delayed, horizon, ring.reach_m, params):
            return PlannerStep(target, True, 0.0, 1, False, ("target within range",))
        notes.append("target within range but blocked")
    if params.boundary == "circumscribed":  # boundary_radius_m, inline
        r0: float | None = 0.5 * math.hypot(size[0], size[1]) + math.hypot(dx, dy)
    else:
        r0 = boundary_radius_m(ws, params)
    colregs = variant is Variant.COLREGS
    sq, free, in_conflict, turn, dist_t, pc_inside, any_conflict = _nfk.prepare(
        ring.feat, rows.index, ring.di, ring.dj, rel, i0, j0, nx, ny, math.cos(course), math.sin(course),
        dt, tau, params.turn_rate_rps, params.clearance_m, params.conflict_range_m, colregs,
        params.obstacle_radius_m, horizon, ring.reach_m, 0.0 if r0 is None else r0, r0 is not None,
        delayed, params.swept_check,
    )  # fmt: skip
    np.log(sq, out=sq)
    base = np.empty(m + 1)
    lu_cur = _nfk.log_u(sq, n_obs, base, True, params.kappa)
    if pc_inside:
        lu_cur[m] = 0.0
    f, n_free, stuck = _nfk.finish(np.exp(lu_cur), dist_t, params.gamma1, free)
    if not n_free:
        return PlannerStep(pc, False, float(f[m]), 0, True, (*notes, "no collision-free candidate"))
    allowed = free

    if colregs:
        if inp.encounters:
            encs, index, onsets, alts, values = _encounter_rows(inp, notes)
            cp, speed = params.colregs, inp.own.speed_mps
            _colregs_compiled(
                encs, index, speed, values, pc, course, dt, cp, rows, allowed, notes, onsets, alts
            )
        if any_conflict and dt > 0.0:
            sq_n, inside_n = _nfk.next_sq(ring.feat, rows.index, rel, dt, params.obstacle_radius_m)
            np.log(sq_n, out=sq_n)
            lu_next = _nfk.log_u(sq_n, n_obs, base, False, params.kappa)
            if pc_inside or inside_n:
                lu_next[m] = 0.0
            allowed = _delta_u_rules(lu_cur, lu_next, in_conflict, allowed, notes)

    best, count, f_best = _nfk.select(allowed, f, turn, params.turn_weight)
    if stuck:
        notes.append("no candidate improves on the current node (local minimum or saddle)")
    return PlannerStep(
        (rows.dn_list[best] + pc[0], rows.de_list[best] + pc[1]), False, f_best, count, stuck, tuple(notes)
    )


#: the notes of :func:`_nfk.colregs_rules`' rule codes
_RULE_NAMES = {
    _nfk.R14_LOS: "Rule 14 starboard of line of sight",
    _nfk.R15_LOS: "Rule 15 starboard of line of sight",
    _nfk.R15_BOW: "Rule 15 not ahead of bow",
    _nfk.R13_BOW: "Rule 13 not ahead of bow",
    _nfk.R13_LOS: "Rule 13 starboard of line of sight",
    _nfk.R17C_PORT: "Rule 17(c) no port turn",
    _nfk.R17A_CONE: "Rule 17(a) keep course",
    _nfk.R17B_AWAY: "Rule 17(b) turn away from its track",
    _nfk.R8D_ONSET: "Rule 8(d) no port of the onset course until past and clear",
    _nfk.R8B_SUBST: "Rule 8(b) substantial alteration from the onset course",
    _nfk.R17B_STBD: "Rule 17(b) substantial starboard alteration",
}


def _encounter_kinds() -> dict[tuple[Situation, Role], int]:
    """``(situation, role)`` -> the rule kind of :func:`_nfk.colregs_rules` (0 head-on, 1 crossing
    give-way, 2 overtaking, 3 stand-on, 4 none)."""
    out = {}
    for sit in Situation:
        for role in Role:
            if sit is Situation.HEAD_ON:
                kind = 0
            elif sit is Situation.CROSSING and role is Role.GIVE_WAY:
                kind = 1
            elif sit is Situation.OVERTAKING:
                kind = 2
            elif sit is Situation.OVERTAKEN or (sit is Situation.CROSSING and role is Role.STAND_ON):
                kind = 3
            else:
                kind = 4
            out[sit, role] = kind
    return out


_KINDS = _encounter_kinds()
_SIT_NONE = Situation.NONE
_ROLE_NONE = Role.NONE


def _encounter_rows(
    inp: PlannerInput, notes: list[str]
) -> tuple[Sequence[Encounter], Sequence[int], Sequence[float], Sequence[float], np.ndarray]:
    """The encounters, their obstacles' rows and the ``(N, 5)`` obstacle table for
    :func:`_colregs_compiled`: ``encounter_index`` into ``ObstacleArrays.values`` when given, else
    the obstacles' columns with each encounter's obstacle looked up by id (the last with that id;
    an acted-on encounter without an obstacle is noted and ignored)."""
    encounters = inp.encounters
    obstacles = inp.obstacles
    index = inp.encounter_index
    onsets = inp.onset_courses
    alts = inp.alterations
    if len(index) == len(encounters):
        return encounters, index, onsets, alts, obstacle_values(obstacles)
    ids = {o.id: k for k, o in enumerate(obstacles)}
    kept: list[Encounter] = []
    rows: list[int] = []
    kept_onsets: list[float] = []
    kept_alts: list[float] = []
    for j, e in enumerate(encounters):
        k = ids.get(e.obstacle_id)
        if k is not None:
            kept.append(e)
            rows.append(k)
            if onsets:
                kept_onsets.append(onsets[j])
            if alts:
                kept_alts.append(alts[j])
        elif acted_on(e):
            notes.append(f"{e.obstacle_id}: encounter without obstacle, ignored")
    return kept, rows, kept_onsets, kept_alts, obstacle_values(obstacles)


def _colregs_compiled(
    encounters: Sequence[Encounter],
    encounter_index: Sequence[int],
    own_speed: float,
    values: np.ndarray,
    pc: tuple[float, float],
    course: float,
    dt: float,
    cp: ColregsFilterParams,
    rows: Rows,
    allowed: np.ndarray,
    notes: list[str],
    onset_courses: Sequence[float] = (),
    alterations: Sequence[float] = (),
) -> None:
    """The COLREGs rules (module docstring) over the acted-on encounters (:func:`acted_on`) whose
    obstacles are the rows ``encounter_index`` of ``values`` (the ``(N, 5)`` obstacle table), in
    the kernel :func:`_nfk.colregs_rules`: ``allowed`` narrowed in place, the notes appended.
    The one implementation of the decision module's rules (``tests/oracles/colregs_reference.py``
    is its reference)."""
    kinds = _KINDS
    flat: list[float] = []
    active: list[Encounter] = []
    min_speed = max(cp.min_course_speed_mps, 1e-9)
    nan = math.nan
    onsets = onset_courses if onset_courses else itertools.repeat(nan)
    alts = alterations if alterations else itertools.repeat(0.0)
    for e, k, onset, alt in zip(encounters, encounter_index, onsets, alts, strict=False):
        sit = e.situation
        if sit is not _SIT_NONE:
            role = e.role
            if role is not _ROLE_NONE or e.risk:  # acted_on(e)
                active.append(e)
                kind = kinds[sit, role]
                act, wn, we = 0.0, 0.0, 0.0
                if kind == 3:  # stand-on: Rule 17(b) and its turn-away direction, decided here
                    st = values[k]
                    if must_act(e, float(st[4]), own_speed, cp, dt):
                        act = 1.0
                        speed = math.hypot(st[2], st[3])
                        if sit is Situation.OVERTAKEN and speed >= min_speed:
                            side = turn_away_side(pc[0], pc[1], st.tolist(), speed)
                            act, wn, we = 2.0, side * (st[2] / speed), side * (st[3] / speed)
                        elif sit is Situation.CROSSING and cp.stand_on.crossing_turn:  # starboard, onset
                            ref = course if onset != onset else onset
                            act, wn, we = 3.0, math.cos(ref), math.sin(ref)
                oc, os_ = (nan, nan) if onset != onset else (math.cos(onset), math.sin(onset))
                row = (
                    kind,
                    e.tcpa_s,
                    e.distance_m,
                    e.cpa_m,
                    e.relative_bearing_rad,
                    k,
                    act,
                    wn,
                    we,
                    oc,
                    os_,
                    alt,
                )
                flat += row
    if not active:
        return
    if not values.flags.c_contiguous or values.flags.writeable:  # the one signature: C-contiguous, read-only
        values = np.ascontiguousarray(values)
        values.flags.writeable = False
    _, events, ne = _nfk.colregs_rules(
        rows.ring.feat, rows.index, allowed, np.array(flat).reshape(len(active), 12), values, pc[0], pc[1],
        math.cos(course), math.sin(course), dt, rows.ring.reach_sq_m, min_speed,
        cp.safety_cpa_m, math.sin(math.radians(cp.stand_on.turn_deg)), math.cos(cp.stand_on_half_angle_rad),
        cp.overtaking_side == "starboard", math.cos(math.radians(cp.stand_on.band_deg)),
    )  # fmt: skip
    if not ne:
        return
    names = _RULE_NAMES
    giving: str | None = None
    for i, code, value in events[:ne].tolist():
        oid = active[i].obstacle_id
        if code == _nfk.ACTS:
            notes.append(f"{oid}: Rule 17(b) stand-on acts (cpa {active[i].cpa_m:.2f} m)")
        elif code == _nfk.SUSPENDED:
            if giving is None:
                safety = cp.safety_cpa_m
                giving = ", ".join(
                    e.obstacle_id for e in active if kinds[e.situation, e.role] <= 2 and e.cpa_m < safety
                )
            notes.append(f"{oid}: Rule 17(a) suspended, giving way to {giving}")
        elif value < 0:
            notes.append(f"{oid}: {names[code]} would remove all candidates, skipped")
        else:
            notes.append(f"{oid}: {names[code]} removed {value}")


def _turn_angles(ring: Ring, course_rad: float) -> np.ndarray:
    """``|turn|`` (rad, in [0, pi]) from ``course_rad`` to each ring offset; 0 for the current node."""
    cos_t = (math.cos(course_rad) * ring.dn + math.sin(course_rad) * ring.de) / ring.safe_len
    np.maximum(cos_t, -1.0, out=cos_t)  # clip (cos_t is finite)
    np.minimum(cos_t, 1.0, out=cos_t)
    out = np.arccos(cos_t, out=cos_t)
    out[ring.origin] = 0.0
    return out


def _delta_u_rules(
    lu_cur: np.ndarray,
    lu_next: np.ndarray,
    in_conflict: np.ndarray,
    allowed: np.ndarray,
    notes: list[str],
) -> np.ndarray:
    """The delta U conditions (i) and (ii) of (5.6) (module docstring). The last row is the
    current node; ``allowed`` is False there."""
    # (i) candidates within R of an obstacle: delta U <= 0, exactly as log U_next <= log U_cur
    allowed = narrow_mask(
        allowed, ~in_conflict | (lu_next <= lu_cur), "(5.6) delta U <= 0 near obstacles", notes
    )
    # (ii) current node within R: delta U(p_w) <= delta U(p_c), scaled to stay representable
    if in_conflict[-1]:
        ref = float(np.maximum.reduce(np.maximum(lu_cur, lu_next)[allowed]))
        ref = max(ref, float(lu_cur[-1]), float(lu_next[-1]))
        if not math.isfinite(ref):
            ref = 0.0
        du = np.exp(lu_next - ref) - np.exp(lu_cur - ref)
        allowed = narrow_mask(allowed, du <= du[-1], "(5.6) delta U <= delta U(p_c)", notes)
    return allowed


def _step_original(inp: PlannerInput, params: NavigationFunctionParams) -> PlannerStep:
    return step(inp, params, Variant.ORIGINAL)


def _step_colregs(inp: PlannerInput, params: NavigationFunctionParams) -> PlannerStep:
    return step(inp, params, Variant.COLREGS)


register(
    Registration(
        "nf", "nf", NavigationFunctionParams, "nf", _step_colregs, ("sf", "straight"), column="NF", order=0
    )
)
register(
    Registration(
        "nf-original",
        "nf",
        NavigationFunctionParams,
        "nf",
        _step_original,
        ("sf-original", "straight"),
        order=2,
    )
)
