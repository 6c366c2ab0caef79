"""The navigation-function step on numpy (the oracle of the compiled kernels of
``guidance_service.planners._nf_kernels``): the step of section 5.1.3 as
:func:`guidance_service.planners.navigation_function.step` takes it, written with numpy matrix
products and the planner module's numpy check functions; ``tests/test_nf_kernels.py`` holds the
production step to it (floats to 1e-12 relative; flags, counts, notes and waypoints exactly).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from guidance_service.planners._nf_rows import Rows, single_ring
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant, encounter_states
from guidance_service.planners.colregs_filter import acted_on
from guidance_service.planners.navigation_function import (
    NavigationFunctionParams,
    _clearance,
    _clearance_delayed,
    _clearance_turning,
    _delta_u_rules,
    _distance_columns,
    _frame,
    _near,
    _relative_columns,
    _tiles,
    _turn_angles,
    _width,
    boundary_radius_m,
)
from guidance_service.world.obstacles import ObstacleArrays
from tests.oracles.colregs_reference import acted_on_positions, bits_mask, colregs_filter_bits, mask_bits

#: from this many obstacles on, the step's logs are taken in place in the matrix product
MANY = 128


def step_reference(
    inp: PlannerInput,
    params: NavigationFunctionParams,
    variant: Variant,
    cur: tuple[float, float],
    target: tuple[float, float],
    dt: float,
) -> PlannerStep:
    """The step in the frame of the current node ``p_c``. All squared distances of candidate
    ``c = p_c + o`` to points ``q`` (obstacles, target, workspace centre, relative to ``p_c``) are
    ``|o|^2 - 2 o.q + |q|^2``: one matrix product of the cached offset features with per-point
    columns, instead of elementwise differences over candidates x obstacles.

    Only the rows a step can choose are evaluated further (:func:`row_table`: Chebyshev distance
    ``>= min_step_cells``, in row-major order, so ties still go to the first in row-major order)
    and the current node (last): the other rows can never be allowed, so their checks, potential
    and rules cannot change the choice, the counts or the notes."""
    ws = inp.workspace
    n_r = params.n_r
    size, cells = ws.size_m, ws.cells
    nx, ny = cells
    dx, dy, i0, j0, pc, rows = _frame(ws, cur, params)
    ring = rows.ring
    m = rows.dn.shape[0] - 1  # rows 0..m-1: candidates; row m: the current node
    if i0 < n_r or j0 < n_r or i0 + n_r > nx or j0 + n_r > ny:  # near the edge of the grid
        ii = rows.di + i0
        jj = rows.dj + j0
        free = (ii >= 0) & (ii <= nx) & (jj >= 0) & (jj <= ny)
    else:
        free = np.ones(m + 1, dtype=bool)
    # own ship runs a straight n_r-cell step in step_dt_s (speed n_r min(d_x, d_y) / step_dt_s)
    tau = dt / (n_r * min(dx, dy))

    rel = _relative_columns(inp.obstacles, pc, (target, ws.center_m))
    n_obs = rel.shape[1] - 2
    obs = rel[:, :n_obs]
    radius = obs[4]
    radius[radius <= 0.0] = params.obstacle_radius_m
    # columns: obstacles now, target, workspace centre (relative to p_c)
    cols = _distance_columns(rel[0], rel[1])
    q2 = cols[2, :n_obs]
    tn, te = float(rel[0, -2]), float(rel[1, -2])
    r2 = radius * radius
    pc_inside = np.count_nonzero(q2 <= r2) > 0
    if n_obs:  # near obstacles: those that may reach a candidate's leg within the step
        near = _near(obs, q2, params, ring.reach_m, max(dt, ring.reach_m * tau + (
            math.pi / params.turn_rate_rps if params.turn_rate_rps else 0.0)))  # fmt: skip
    else:
        near = np.empty(0, dtype=np.intp)
    k = near.shape[0]
    course = inp.own.course_rad
    delayed = params.turn_rate_rps > 0.0 and tau > 0.0
    turning = delayed and params.swept_check  # the default: _clearance_turning
    sq = ring.feat4 @ cols  # (ring rows, n_obs + 2) squared distances
    in_conflict = np.zeros(m + 1, dtype=bool)
    notes: list[str] = []
    near_obs = obs[:, near]
    if params.clearance_m > 0.0:  # keep-out circles r_i + clearance for the candidate checks
        near_obs[4] += params.clearance_m
    turn = _turn_angles(rows, course) if (delayed or params.turn_weight > 0.0) else None
    if turning and k:  # near obstacles padded to _width(k) columns with a finite one (the target)
        near_pad = near.tolist() + [n_obs] * (_width(k) - k)

    if max(abs(tn) / dx, abs(te) / dy) <= n_r + 1e-9:  # the target within range: take it if clear
        t_ring = single_ring(tn, te)
        t_d0 = t_ring.feat4 @ cols[:, near]
        if turning and k:
            t_pad = np.zeros((1, len(near_pad)))
            t_pad[:, :k] = t_d0
            t_delay = _turn_angles(t_ring, course) / params.turn_rate_rps
            t_o2, t_run2 = _tiles(t_ring.dn, t_ring.de, tau * t_ring.feat[:, 6], t_pad.shape[1])
            t_blocked, _ = _clearance_turning(t_o2, t_run2, t_delay, t_pad, near_obs, q2[near], dt, None)
        elif delayed:
            t_delay = _turn_angles(t_ring, course) / params.turn_rate_rps
            t_blocked, _ = _clearance_delayed(
                t_ring, t_delay, t_d0, near_obs, q2[near], dt, tau, params.swept_check, None
            )
        else:
            t_blocked, _ = _clearance(t_ring, t_d0, near_obs, q2[near], dt, tau, params.swept_check, None)
        if not t_blocked[0]:
            return PlannerStep(target, True, 0.0, 1, False, ("target within range",))
        notes.append("target within range but blocked")
    if k:
        conflict_m = params.conflict_range_m if variant is Variant.COLREGS else None
        if turning and turn is not None:  # a turn of |a| before the leg takes |a| / turn_rate
            blocked, conflict = _clearance_turning(
                *row_tiles(rows, tau, len(near_pad)), turn / params.turn_rate_rps,
                sq[rows.index[:, None], near_pad], near_obs, q2[near], dt, conflict_m, True,
            )  # fmt: skip
        else:  # the other settings: the reference checks over the whole ring, then the rows
            if delayed:
                blocked, conflict = _clearance_delayed(
                    ring, _turn_angles(ring, course) / params.turn_rate_rps, sq[:, near], near_obs,
                    q2[near], dt, tau, params.swept_check, conflict_m,
                )  # fmt: skip
            else:
                blocked, conflict = _clearance(
                    ring, sq[:, near], near_obs, q2[near], dt, tau, params.swept_check, conflict_m
                )
            blocked = blocked[rows.index]
            if conflict is not None:
                conflict = conflict[rows.index]
        free &= ~blocked
        if conflict is not None:
            in_conflict = conflict
    free[m] = False

    # (5.1) at the current time for every row (rows inside obstacles are not free)
    if n_obs < MANY:  # the rows evaluated as one array (m + 1, n_obs + 2)
        sq = sq.take(rows.index, axis=0)
        g = sq[:, n_obs]
        b0 = sq[:, n_obs + 1]
    else:  # in place in the product (see log_sums)
        g = sq[rows.index, n_obs]
        b0 = sq[rows.index, n_obs + 1]
    lg = np.log(g)
    if params.boundary == "circumscribed":  # boundary_radius_m, inline
        r0 = 0.5 * math.hypot(size[0], size[1]) + math.hypot(dx, dy)
    else:
        r0 = boundary_radius_m(ws, params)
    lb0 = np.log(np.maximum(r0 * r0 - b0, 0.0)) if r0 is not None else 0.0
    klg = params.kappa * lg
    d2 = sq[:, :n_obs]
    sums = np.log(d2, out=d2).sum(axis=1) if n_obs < MANY else log_sums(d2, rows)
    lu_cur = np.logaddexp(0.0, sums + (lb0 - klg)) / -params.kappa
    if pc_inside:
        lu_cur[m] = 0.0
    f = np.exp(lu_cur) + params.gamma1 * np.sqrt(g)
    f_pc = float(f[m])
    free &= f == f  # never pick a NaN row (only reachable through rounding at a degenerate node)
    if not np.count_nonzero(free):
        return PlannerStep(pc, False, f_pc, 0, True, (*notes, "no collision-free candidate"))
    stuck = bool(np.minimum.reduce(f[free]) >= f_pc)
    allowed = free

    if variant is Variant.COLREGS:
        if inp.encounters:
            obstacles = inp.obstacles
            if len(inp.encounter_index) == len(inp.encounters) and isinstance(obstacles, ObstacleArrays):
                active, positions = acted_on_positions(inp.encounters, inp.encounter_index)
                states = obstacles.states(positions)
            else:
                active, states = encounter_states(inp, acted_on)
            if active:
                bits, rule_notes = colregs_filter_bits(
                    pc, rows.dn, rows.de, course, active, states, dt, params.colregs, mask_bits(allowed),
                    ring.reach_sq_m,
                )  # fmt: skip
                allowed = bits_mask(bits, m + 1)
                notes.extend(rule_notes)
        if dt > 0.0 and np.count_nonzero(in_conflict):
            cols_n = _distance_columns(obs[0] + obs[2] * dt, obs[1] + obs[3] * dt)
            lu_next = np.logaddexp(0.0, log_sums(ring.feat4 @ cols_n, rows) + (lb0 - klg)) / -params.kappa
            if pc_inside or np.count_nonzero(cols_n[2] <= r2):
                lu_next[m] = 0.0
            allowed = _delta_u_rules(lu_cur, lu_next, in_conflict, allowed, notes)

    f_sel = f + params.turn_weight * turn if turn is not None and params.turn_weight > 0.0 else f
    best = int(np.where(allowed, f_sel, np.inf).argmin())
    if stuck:
        notes.append("no candidate improves on the current node (local minimum or saddle)")
    nxt = (float(rows.dn[best] + pc[0]), float(rows.de[best] + pc[1]))
    return PlannerStep(nxt, False, float(f[best]), np.count_nonzero(allowed), stuck, tuple(notes))


def log_sums(d2: np.ndarray, rows: Rows) -> np.ndarray:
    """``sum_i log d2[r, i]`` for the ring rows ``r`` of ``rows.index``, the log taken in place on
    ``d2`` (ring rows x points; the squared distances are not needed any more). With few points
    every ring row is taken (one call); with many only the runs of rows evaluated, and no second
    (rows x points) array: a large temporary leaves the next step's matrix product writing to
    memory out of cache, which costs more than the logs saved."""
    if d2.shape[1] < MANY or len(rows.runs) == 1:
        return np.log(d2, out=d2).sum(axis=1)[rows.index]
    sums = np.empty(d2.shape[0])
    for a, b in rows.runs:
        part = d2[a:b]
        np.log(part, out=part).sum(axis=1, out=sums[a:b])
    return sums[rows.index]


@lru_cache(maxsize=64)
def row_tiles(rows: Rows, tau: float, p: int) -> tuple[np.ndarray, np.ndarray]:
    """The ring rows' offsets ``(2, M p)`` and run times ``tau |offset|`` (twice, ``(2, M p)``),
    each repeated ``p`` times (the flat layout of ``_clearance_turning``; read-only)."""
    return _tiles(rows.dn, rows.de, tau * rows.length, p)
