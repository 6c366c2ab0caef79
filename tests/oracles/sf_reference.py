"""The stream-function step on numpy (the oracle of the compiled kernels of
``guidance_service.planners._sf_kernels``): the same decisions as
:func:`guidance_service.planners.stream_function.step`, written with the numpy field functions of
the planner module; ``tests/test_sf_kernels.py`` holds the production step and kernels to it.
"""

from __future__ import annotations

import math

import numpy as np

from guidance_service.planners.base import PlannerInput, PlannerStep, Variant
from guidance_service.planners.stream_function import (
    _PRUNE_MIN,
    _TINY,
    ObstacleField,
    StreamFunctionParams,
    _check_input,
    _colregs_rules,
    _flow,
    _ring_geometry,
    _sink_difference,
    _strengths_for,
    _stuck_check,
    _terms,
    build_field,
    obstacle_arrays,
)


def step_reference(
    inp: PlannerInput, params: StreamFunctionParams, variant: Variant = Variant.COLREGS
) -> PlannerStep:
    """:func:`step` on the numpy functions (the reference of the compiled kernels)."""
    xc, yc = inp.current_waypoint
    xt, yt = inp.target
    dt_s = inp.step_dt_s
    isfinite = math.isfinite
    if not (isfinite(xc) and isfinite(yc) and isfinite(xt) and isfinite(yt) and isfinite(dt_s)) or dt_s < 0.0:
        _check_input(inp)  # raises
    ws = inp.workspace
    zc = complex(xc, yc)
    zt = complex(xt, yt)
    n_r = params.n_r
    (size_x, size_y), (cells_x, cells_y) = ws.size_m, ws.cells
    dx, dy = size_x / cells_x, size_y / cells_y  # Workspace.d_x, d_y
    v_impl = n_r * min(dx, dy) / dt_s if dt_s > 0.0 else math.inf
    obstacles = inp.obstacles
    n_obs = len(obstacles)
    arr = obstacle_arrays(obstacles) if n_obs else None

    # (5.27): the target is within the ring
    if max(abs(xc - xt) / dx, abs(yc - yt) / dy) < n_r:  # Workspace.chebyshev_cells
        if arr is not None:
            field = build_field(inp.obstacles, inp.target, np.zeros(n_obs), params, None, arr)
            d0 = zc - field.b
            seg = np.array([zt - zc])
            t_seg = np.abs(seg) / v_impl
            r2c = (d0 * d0.conj()).real
            if blocked_candidates(seg, t_seg, field, d0, r2c, None, float(abs(seg[0])), float(t_seg[0]), 0.0)[
                0
            ]:
                return PlannerStep(
                    inp.current_waypoint, False, math.inf, 0, True, ("(5.27): target blocked",)
                )
        return PlannerStep((xt, yt), True, 0.0, 1, False, ("(5.27): target within n_r",))

    # candidate ring around the snapped current waypoint (5.26)
    ic, jc, node_n, node_e = ws.snap(xc, yc)
    di, dj, off = _ring_geometry(n_r, dx, dy)
    z_node = complex(node_n, node_e)
    z_all = off + z_node  # the ring and, last, the current waypoint
    z_all[-1] = zc
    zw = z_all[:-1]
    notes: tuple[str, ...] = ()
    if ic < n_r or jc < n_r or ic + n_r > cells_x or jc + n_r > cells_y:
        ii = di + ic
        jj = dj + jc
        ok = (ii >= 0) & (ii <= cells_x) & (jj >= 0) & (jj <= cells_y)
        notes += (f"{int(ok.size - np.count_nonzero(ok))} candidates outside the workspace",)
        zw = zw[ok]
        if zw.size == 0:  # a grid smaller than the ring
            return PlannerStep(inp.current_waypoint, False, math.inf, 0, True, (*notes, "no candidate"))
        z_all = np.append(zw, zc)
    step_vec = zw - zc
    step_len = np.abs(step_vec)
    t_w = step_len / v_impl
    turn = None
    delay = None
    course = inp.own.course_rad
    if params.turn_rate_rps > 0.0 or params.turn_weight > 0.0:
        heading = complex(math.cos(course), math.sin(course))
        cos_t = (step_vec * heading.conjugate()).real / np.maximum(step_len, _TINY)
        turn = np.arccos(np.minimum(np.maximum(cos_t, -1.0), 1.0))  # = clip (cos_t is finite)
        if params.turn_rate_rps > 0.0:  # a turn of |a| before the leg takes |a| / turn_rate
            delay = turn / params.turn_rate_rps
    reach_w = float(step_len.max())
    t_max = max(float((t_w if delay is None else t_w + delay).max()), inp.step_dt_s)

    # pruning (one vectorised distance check), then the field of the kept obstacles
    if arr is None:
        keep = np.zeros(0, dtype=np.intp)
    elif params.prune and n_obs > _PRUNE_MIN:
        reach = n_r * math.hypot(dx, dy) + abs(zc - z_node)
        keep = reach_keep(arr, zc, params, reach, t_max)
    else:
        keep = np.arange(n_obs)
    sink = params.sink_at(abs(zc - zt))
    cv, vnotes = _strengths_for(inp, params, variant, keep, sink)
    notes = vnotes + notes

    d_psi = _sink_difference(zw, zc, zt, sink)
    if keep.size:
        field = build_field(inp.obstacles, inp.target, cv, params, keep, arr)
        d = z_all[:, None] - field.b
        terms, r2, e = _terms(d, field, sink)
        psi = terms.sum(axis=1)
        d_psi += psi[:-1]
        d_psi -= psi[-1]
        d0 = d[-1]
        r2c = r2[-1]
        inv = e[-1].conj()
        blocked = blocked_candidates(
            step_vec, t_w, field, d0, r2c, r2[:-1], reach_w, t_max, inp.step_dt_s, delay
        )
        n_blocked = int(np.count_nonzero(blocked))
        if n_blocked:
            notes += (f"{n_blocked} candidates blocked by obstacles",)
        admissible = ~blocked
    else:
        field = build_field((), inp.target, (), params, None, np.zeros((0, 5)))
        inv = r2c = np.zeros(0)
        admissible = np.ones(zw.shape, dtype=bool)

    dist_t = np.abs(zw - zt)
    cost = np.abs(d_psi)
    cost += params.gamma2 * dist_t
    if turn is not None and params.turn_weight > 0.0:
        cost += params.turn_weight * turn
    flow = _flow(zc, zt, field, sink, inv, r2c)
    speed_ref = sink / max(abs(zc - zt), 1e-9)
    low_flow = abs(flow) < params.stagnation_speed_frac * speed_ref
    if params.downstream_only and not low_flow:
        ahead = (step_vec * flow.conjugate()).real >= 0.0
        ahead &= admissible
        if np.count_nonzero(ahead):
            admissible = ahead
    if variant == Variant.COLREGS and inp.encounters:
        admissible, snotes = _colregs_rules(inp, params, step_vec, admissible, course)
        notes += snotes
    n_adm = int(np.count_nonzero(admissible))
    if n_adm == 0:
        return PlannerStep(
            inp.current_waypoint, False, math.inf, 0, True, (*notes, "no admissible candidate")
        )
    cost[~admissible] = np.inf
    k = int(np.argmin(cost))
    best = zw[k]
    nxt = (float(best.real), float(best.imag))

    stuck, notes = _stuck_check(inp, params, nxt, float(dist_t[k]), abs(zc - zt), course, low_flow, notes)
    return PlannerStep(nxt, False, float(cost[k]), n_adm, stuck, notes)


def blocked_candidates(
    step_vec: np.ndarray,
    t_w: np.ndarray,
    field: ObstacleField,
    d0: np.ndarray,
    r2c: np.ndarray,
    r2w: np.ndarray | None,
    reach: float,
    t_max: float,
    dt_pred: float,
    delay: np.ndarray | None = None,
) -> np.ndarray:
    """Candidates blocked by an obstacle.

    A candidate is blocked if (i) the straight segment to it comes within the keep-out radius
    ``r + clearance``: relative position ``rel(s) = d0 + s (step - v t_w)``, ``s in [0, 1]``,
    ``d0 = zc - b``, minimum over ``s``; (ii) it lies inside the keep-out circle now or at
    ``dt_pred`` (the runner's ``step_dt_s``); (iii) it lies inside ``|z - b| < a`` while ``zc``
    is outside that circle (``r2w`` = the candidates' ``|z - b|^2``; (ii) and (iii) are skipped
    when it is None). With ``delay`` (per candidate, seconds: own ship turning first, almost
    stopped) own ship stays at ``zc`` for ``delay`` while the obstacle moves
    (``rel(t) = d0 - v t``), and (i) starts from ``d0 - v delay``. The relative positions of
    all checks are stacked and their squared distances compared with ``(r + clearance)^2`` in
    one operation. (``reach`` and ``t_max``, the longest step and step time, are unused: every
    obstacle of ``field`` is checked.)
    """
    v, keep2 = field.v, field.keep2
    moving = field.moving
    n, k = step_vec.shape[0], d0.shape[0]
    turning = delay is not None and moving
    predicted = r2w is not None and moving and dt_pred > 0.0
    rel = np.empty((1 + turning + predicted, n, k), dtype=complex)
    if moving:
        w = v * t_w[:, None]
        np.subtract(step_vec[:, None], w, out=w)
    else:
        w = step_vec[:, None]
    ww = (w * w.conj()).real
    np.maximum(ww, _TINY, out=ww)
    start = d0 - v * delay[:, None] if turning else d0
    s = (w * start.conj()).real  # = -(w conj(-start)): s' = -s
    s /= ww
    np.minimum(s, 0.0, out=s)
    np.maximum(s, -1.0, out=s)
    m = rel[0]
    np.multiply(w, s, out=m)
    np.subtract(start, m, out=m)  # d0 + s' (step - v t_w), s' in [0, 1]
    if turning:  # the turn: own ship at zc, the obstacle moving
        vv = (v * v.conj()).real
        np.maximum(vv, _TINY, out=vv)
        t1 = (d0 * v.conj()).real
        t1 /= vv
        np.maximum(t1, 0.0, out=t1)
        m1 = rel[1]
        np.minimum(t1, delay[:, None], out=m1.real)
        m1.imag = 0.0
        np.multiply(v, m1, out=m1)
        np.subtract(d0, m1, out=m1)
    if predicted:
        pred = rel[-1]
        np.add(step_vec[:, None], d0, out=pred)
        pred -= v * dt_pred  # candidate - predicted centre
    r2 = (rel * rel.conj()).real
    hit = r2 < keep2
    if r2w is None:
        return hit.any(axis=(0, 2))
    hit = hit.any(axis=0)
    hit |= r2w < np.where(r2c >= field.a2, field.a2, keep2)  # (iii), else (ii) now
    return hit.any(axis=1)


def reach_keep(
    arr: np.ndarray, zc: complex, params: StreamFunctionParams, reach_m: float, t_max: float
) -> np.ndarray:
    """Indices of the obstacles that can influence the ring (pruning, one vectorised check).

    Kept if ``|p_c - b| <= l_i + |v| T_max + clearance + reach`` (``l_i >= a >= r``): a superset
    of both the influence range of every ring point and the swept keep-out check.
    """
    bv = arr[:, :4].view(complex)
    dist = np.abs(bv[:, 0] - zc)
    lim = np.abs(bv[:, 1])
    lim *= t_max
    lim += (params.influence_factor * params.circle_factor) * arr[:, 4]
    dist -= lim
    return np.flatnonzero(dist <= reach_m + params.clearance_m)
