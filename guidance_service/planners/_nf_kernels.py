"""Compiled (numba) kernels of the navigation-function step's candidate x obstacle math.

* :func:`prepare`: the rows' turn angles, their squared distances to the obstacles, the target
  and the workspace centre (``|o|^2 - 2 o.q + |q|^2`` in OpenBLAS dgemm's FMA order), the near
  obstacles, the candidate checks of step 2 (turn delay or not, swept segment or arrival
  point: blocked and in conflict) and the grid bounds;
* :func:`log_u`: ``log U`` (5.1)-(5.3) at the rows from the logs of those squares;
* :func:`finish`: the cost (5.7), the free rows and ``stuck``;
* :func:`next_sq`: the squared distances to the obstacles predicted ``step_dt_s`` ahead (delta U
  of (5.4));
* :func:`select`: the argmin of the cost plus turn penalty (first in row-major order);
* :func:`colregs_rules`: the decision module's rules on the rows.

The oracle is ``tests/oracles/nf_reference.py`` (numpy), which ``tests/test_nf_kernels.py``
holds them to. Conventions (one signature per kernel, pure, ``error_model="numpy"``) and
:func:`warm_up`: ``docs/planners.md``.
"""

from __future__ import annotations

import math

import numpy as np

from guidance_service.planners._kernel_math import JIT, pairwise
from guidance_service.planners._kernel_math import fma as _fma
from guidance_service.planners._nf_rows import row_table

_jit = JIT
_LOGE2 = 0.693147180559945309417232121458176568


@_jit
def _dot4(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float, b3: float) -> float:
    """One element of a ``(M, 4) @ (4, N)`` product as OpenBLAS' dgemm computes it (N >= 2)."""
    return _fma(a3, b3, _fma(a2, b2, _fma(a1, b1, a0 * b0)))


@_jit
def _logaddexp0(y: float) -> float:
    """``np.logaddexp(0.0, y)`` (numpy's npy_logaddexp)."""
    if y == 0.0:
        return _LOGE2
    tmp = 0.0 - y
    if tmp > 0.0:
        return math.log1p(math.exp(-tmp))
    if tmp <= 0.0:
        return y + math.log1p(math.exp(tmp))
    return tmp  # NaN


@_jit
def prepare(
    feat: np.ndarray,
    index: np.ndarray,
    di: np.ndarray,
    dj: np.ndarray,
    rel: np.ndarray,
    i0: int,
    j0: int,
    nx: int,
    ny: int,
    cos_c: float,
    sin_c: float,
    dt: float,
    tau: float,
    turn_rate: float,
    clearance: float,
    conflict_m: float,
    conflict: bool,
    default_radius: float,
    horizon: float,
    reach: float,
    r0: float,
    has_r0: bool,
    delayed: bool,
    swept: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, bool]:
    """The rows' checks and squared distances for one step (the oracle step up to the logs).

    ``feat``, ``index``, ``di``, ``dj``: the ring features, the rows' ring positions (the current
    node last) and the ring's grid offsets; ``rel``: ``(5, N + 2)`` obstacle north, east relative
    to the node, v_north, v_east, radius (0: ``default_radius``), then the target and the
    workspace centre (relative). Returns ``sq`` ``(M + 1, N + 2)``: the rows' squared distances to
    the obstacles and the target, and in the last column ``max(r0^2 - |c - p|^2, 0)`` (1 without
    ``r0``: ``log`` gives 0); ``free`` (in the grid and not blocked; the node row False); the
    rows' conflict flags (all False without ``conflict``), ``|turn|``, ``|p - p_t|``, whether
    the node is inside an obstacle and whether any row is in conflict.

    ``delayed`` (``turn_rate > 0`` and ``tau > 0``): own ship first turns for ``|turn| /
    turn_rate``, else it runs at once; ``swept``: the segment is checked (with the turn), else
    only the arrival point (``_clearance_delayed`` / ``_clearance`` of the oracle)."""
    m1 = index.shape[0]
    n = rel.shape[1] - 2
    w = n + 2
    turn = np.empty(m1)
    for i in range(m1):
        r = index[i]
        length = feat[r, 6]
        safe = length if length > 0.0 else 1.0
        cos_t = (cos_c * feat[r, 0] + sin_c * feat[r, 1]) / safe
        if cos_t < -1.0:
            cos_t = -1.0
        if cos_t > 1.0:
            cos_t = 1.0
        turn[i] = 0.0 if length == 0.0 else math.acos(cos_t)
    # columns of the product: -2 q_n, -2 q_e, |q|^2 (the 1 of the fourth column is implicit)
    c0 = np.empty(w)
    c1 = np.empty(w)
    c2 = np.empty(w)
    rad = np.empty(n)
    pc_inside = False
    for j in range(w):
        qn = rel[0, j]
        qe = rel[1, j]
        c0[j] = qn * -2.0
        c1[j] = qe * -2.0
        c2[j] = qn * qn + qe * qe
        if j < n:
            rj = rel[4, j]
            if rj <= 0.0:
                rj = default_radius
            rad[j] = rj
            if c2[j] <= rj * rj:
                pc_inside = True
    sq = np.empty((m1, w))
    dist_t = np.empty(m1)
    for i in range(m1):
        r = index[i]
        a0 = feat[r, 0]
        a1 = feat[r, 1]
        a3 = feat[r, 3]
        for j in range(w):
            sq[i, j] = _dot4(a0, a1, 1.0, a3, c0[j], c1[j], c2[j], 1.0)
        dist_t[i] = math.sqrt(sq[i, n])
        if has_r0:
            b = r0 * r0 - sq[i, n + 1]
            sq[i, n + 1] = 0.0 if b < 0.0 else b
        else:
            sq[i, n + 1] = 1.0
    free = np.zeros(m1, dtype=np.bool_)
    for i in range(m1 - 1):
        r = index[i]
        ii = di[r] + i0
        jj = dj[r] + j0
        free[i] = ii >= 0 and ii <= nx and jj >= 0 and jj <= ny
    in_conflict = np.zeros(m1, dtype=np.bool_)
    # the near obstacles (_near) and their table (_obstacle_table)
    near = np.empty(n, dtype=np.int64)
    k = 0
    for j in range(n):
        lim = max(rad[j] + clearance, conflict_m)
        lim += reach
        lim += math.hypot(rel[2, j], rel[3, j]) * horizon
        lim *= 1.0 + 1e-9
        lim += 1e-6
        if c2[j] <= lim * lim:
            near[k] = j
            k += 1
    if k == 0:
        return sq, free, in_conflict, turn, dist_t, pc_inside, False
    tcp = np.empty(k)
    w2 = np.empty(k)
    inside = np.empty(k, dtype=np.bool_)
    cr2 = conflict_m * conflict_m if conflict else -math.inf
    clear = True
    for t in range(k):
        j = near[t]
        a = rel[0, j]
        b = rel[1, j]
        c = rel[2, j]
        d = rel[3, j]
        wr = rad[j] + clearance if clearance > 0.0 else rad[j]
        vv = c * c + d * d
        tc = 0.0
        if vv > 0.0:
            tc = -(a * c + b * d) / vv
            if tc < 0.0:  # max(t, 0.0), NaN kept as numpy's maximum keeps it
                tc = 0.0
        tcp[t] = tc
        w2[t] = wr * wr
        inside[t] = c2[j] <= w2[t]
        if clear:
            xn = a + c * tc
            xe = b + d * tc
            if xn * xn + xe * xe <= w2[t] * (1.0 + 1e-6) + 1e-9 * c2[j]:
                clear = False
    for i in range(m1):
        r = index[i]
        on = feat[r, 0]
        oe = feat[r, 1]
        run = tau * feat[r, 6]
        dl = turn[i] / turn_rate if delayed else 0.0
        hit = False
        conf = False
        for t in range(k):
            j = near[t]
            qn = rel[0, j]
            qe = rel[1, j]
            vn = rel[2, j]
            ve = rel[3, j]
            xn = (on - qn) - vn * dt
            xe = (oe - qe) - ve * dt
            d1 = xn * xn + xe * xe
            pn = vn * dl + qn
            pe = ve * dl + qe
            en = on - vn * run
            ee = oe - ve * run
            if swept and not inside[t]:
                e2 = en * en + ee * ee
                num = pn * en + pe * ee
                s = num / e2 if e2 > 0.0 else 0.0
                s = max(s, 0.0)
                s = min(s, 1.0)
                an = pn - en * s
                ae = pe - ee * s
                m2 = an * an + ae * ae
                if not clear and delayed:
                    t1 = min(tcp[t], dl)
                    yn = t1 * vn + qn
                    ye = t1 * ve + qe
                    m2 = min(yn * yn + ye * ye, m2)
            else:  # the arrival point only (no swept check, or the node inside the obstacle)
                an = pn - en
                ae = pe - ee
                m2 = an * an + ae * ae
            d01 = min(sq[i, j], d1)
            if min(d01, m2) <= w2[t]:
                hit = True
            if d01 <= cr2:
                conf = True
        if hit:
            free[i] = False
        in_conflict[i] = conf
    free[m1 - 1] = False
    any_conflict = False
    for i in range(m1):
        if in_conflict[i]:
            any_conflict = True
    return sq, free, in_conflict, turn, dist_t, pc_inside, any_conflict


@_jit
def log_u(logsq: np.ndarray, n: int, base: np.ndarray, with_terms: bool, kappa: float) -> np.ndarray:
    """``log U`` (5.1)-(5.3) at the rows of ``logsq`` (the logs of the squared distances to the
    ``n`` obstacles in its first ``n`` columns: ``sum_i log beta_i`` by numpy's pairwise sum).
    With ``with_terms`` the columns ``n`` and ``n + 1`` hold the logs of ``gamma`` and of
    ``beta_0`` (:func:`prepare`), and ``base`` is filled with ``log beta_0 - kappa log gamma``;
    otherwise ``base`` is that (from an earlier call). The current node's value (last row) is
    not set to 0 here (the caller does, for a node inside an obstacle)."""
    m1 = logsq.shape[0]
    out = np.empty(m1)
    for i in range(m1):
        row = logsq[i]
        if with_terms:
            base[i] = row[n + 1] - kappa * row[n]
        out[i] = _logaddexp0(pairwise(row, n) + base[i]) / -kappa
    return out


@_jit
def finish(
    exp_lu: np.ndarray, dist_t: np.ndarray, gamma1: float, free: np.ndarray
) -> tuple[np.ndarray, int, bool]:
    """The cost (5.7) ``f = U + gamma_1 |p - p_t|`` of the rows; ``free`` loses the NaN rows.
    Returns ``f``, the number of free rows and ``stuck`` (no free row below the current node's
    cost, the last row)."""
    m1 = exp_lu.shape[0]
    f = np.empty(m1)
    for i in range(m1):
        f[i] = exp_lu[i] + gamma1 * dist_t[i]
    f_pc = f[m1 - 1]
    count = 0
    low = math.inf
    for i in range(m1):
        if free[i]:
            if f[i] == f[i]:
                count += 1
                if f[i] < low:
                    low = f[i]
            else:
                free[i] = False
    return f, count, low >= f_pc


@_jit
def next_sq(
    feat: np.ndarray, index: np.ndarray, rel: np.ndarray, dt: float, default_radius: float
) -> tuple[np.ndarray, bool]:
    """The rows' squared distances to the ``N`` obstacles of ``rel`` (:func:`prepare`) predicted
    ``dt`` ahead (the bits of ``ring.feat4 @ cols``: dgemm's FMA chain, dgemv's order for one
    obstacle), and whether the current node is inside one of them then."""
    m1 = index.shape[0]
    n = rel.shape[1] - 2
    c0 = np.empty(n)
    c1 = np.empty(n)
    c2 = np.empty(n)
    inside = False
    for j in range(n):
        qn = rel[0, j] + rel[2, j] * dt
        qe = rel[1, j] + rel[3, j] * dt
        c0[j] = qn * -2.0
        c1[j] = qe * -2.0
        c2[j] = qn * qn + qe * qe
        rj = rel[4, j]
        if rj <= 0.0:
            rj = default_radius
        if c2[j] <= rj * rj:
            inside = True
    sq = np.empty((m1, n))
    for i in range(m1):
        r = index[i]
        a0 = feat[r, 0]
        a1 = feat[r, 1]
        a3 = feat[r, 3]
        if n == 1:  # a (M, 4) @ (4, 1) product is OpenBLAS' dgemv: two partial sums
            sq[i, 0] = (a0 * c0[0] + c2[0]) + (a1 * c1[0] + a3)
            continue
        for j in range(n):
            sq[i, j] = _dot4(a0, a1, 1.0, a3, c0[j], c1[j], c2[j], 1.0)
    return sq, inside


@_jit
def select(
    allowed: np.ndarray, f: np.ndarray, turn: np.ndarray, turn_weight: float
) -> tuple[int, int, float]:
    """``argmin`` of ``f + turn_weight turn`` (``f`` alone at weight 0) over the allowed rows (the
    first on ties; 0 when none is finite, as numpy's argmin of all inf), the number of allowed
    rows and ``f`` there."""
    best = 0
    low = math.inf
    count = 0
    for i in range(f.shape[0]):
        if allowed[i]:
            count += 1
            v = f[i] + turn_weight * turn[i] if turn_weight > 0.0 else f[i]
            if v < low:
                low = v
                best = i
    return best, count, f[best]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel with the production types (call
    once at start-up; the ring tables read-only, as the planner passes them)."""
    rows = row_table(1, 1.0, 1.0, 1)
    ring = rows.ring
    rel = np.array([[2.0, 0.5, 3.0, 0.0], [0.0, 1.5, 3.0, 0.0], [0.1, 0.0, 0.0, 0.0],
                    [0.0, -0.1, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0]])  # fmt: skip
    sq, free, _conflict, turn, dist_t, _inside, _any = prepare(
        ring.feat, rows.index, ring.di, ring.dj, rel, 1, 1, 2, 2, 1.0, 0.0, 1.0, 0.5, 0.25, 0.5,
        2.0, True, 1.5, 5.0, 1.5, 10.0, True, True, True,
    )  # fmt: skip
    np.log(sq, out=sq)
    base = np.empty(sq.shape[0])
    lu = log_u(sq, 2, base, True, 1.6)
    f, _, _ = finish(np.exp(lu), dist_t, 0.05, free)
    sq_n, _ = next_sq(ring.feat, rows.index, rel, 1.0, 1.5)
    np.log(sq_n, out=sq_n)
    log_u(sq_n, 2, base, False, 1.6)
    select(free | True, f, turn, 0.03)
    values = np.array([[1.0, 0.5, -0.1, 0.0, 0.5], [2.0, -1.0, 0.0, 0.1, 0.5]])
    values.flags.writeable = False  # as ObstacleArrays.values
    enc = np.array(
        [
            [1.0, 5.0, 2.0, 1.0, 0.1, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.6],
            [3.0, 3.0, 2.5, 3.0, -0.1, 1.0, 2.0, 1.0, 0.0, math.nan, math.nan, 0.0],
        ]
    )
    colregs_rules(ring.feat, rows.index, free, enc, values, 0.0, 0.0, 1.0, 0.0, 1.0, 1.5, 0.01, 2.5,
                  0.5, 0.99, True, 0.98)  # fmt: skip


#: :func:`colregs_rules` event codes: the two notes, then the rules (their names in
#: ``navigation_function._RULE_NAMES``)
(ACTS, SUSPENDED, R14_LOS, R15_LOS, R15_BOW, R13_BOW, R13_LOS, R17C_PORT, R17A_CONE, R17B_AWAY, R8D_ONSET,
 R8B_SUBST, R17B_STBD) = range(13)  # fmt: skip


@_jit
def colregs_rules(
    feat: np.ndarray,
    index: np.ndarray,
    allowed: np.ndarray,
    enc: np.ndarray,
    values: np.ndarray,
    o_n0: float,
    o_e0: float,
    cos_c: float,
    sin_c: float,
    horizon: float,
    reach: float,
    min_speed: float,
    safety: float,
    sin_turn: float,
    cone_limit: float,
    los_overtaking: bool,
    cos_band: float,
) -> tuple[int, np.ndarray, int]:
    """The decision module's rules (reference: ``tests/oracles/colregs_reference.colregs_filter_bits``)
    for the rows ``index`` of the ring features
    ``feat`` (candidates ``(dn, de) = feat[r, 0:2]``, ``|offset| = feat[r, 6]``): the acted-on
    encounters as rows of ``enc`` (kind: 0 head-on, 1 crossing give-way, 2 overtaking, 3
    stand-on, 4 no rule; TCPA, distance, CPA, relative bearing, the obstacle's row in
    ``values``, the ``(N, 5)`` ObstacleArrays table; for a stand-on row the Rule 17(b) decision
    made by ``colregs_filter.stand_on_acts`` (0 stand on, 1 act, 2 act and turn away from the
    other's track, 3 act and turn to starboard of the onset course) and the turn-away direction,
    the side times the other's unit course (3: the onset course's unit vector); the cosine and
    sine of own course at the onset of the encounter's duty, ``nan`` without one: then the head-on
    and crossing give-way rows also keep no candidate to port of it (``R8D_ONSET``) and the stand-on
    cone is about it while own course is within ``acos(cos_band)`` of it; the give-way alteration
    still required from it, ``R8B_SUBST``: at least that angle to starboard, ``< 0``: its magnitude
    to either side, 0: none), applied most urgent first (a stable sort on the same keys), each rule
    that would empty ``allowed`` skipped. ``allowed`` is narrowed in place; returns the number kept
    and the events ``(encounter row, code, value)`` that make notes (``value``: candidates removed,
    or -1 when skipped), in order, and their count. The same arithmetic element by element;
    ``math.hypot`` (speed, line-of-sight length) is libm's here, Python's there (equal or 1 ulp
    apart)."""
    n = index.shape[0]
    k = enc.shape[0]
    kept = 0
    for r in range(n):
        if allowed[r]:
            kept += 1
    events = np.zeros((4 * k + 1, 3), dtype=np.int64)
    ne = 0
    # the order: (stand-on, TCPA (past: inf), distance), stable (insertion sort, Python's tuple <)
    order = np.arange(k)
    tk = np.empty(k)
    for i in range(k):
        tk[i] = enc[i, 1] if enc[i, 1] >= 0.0 else math.inf
    for a in range(1, k):
        x = order[a]
        b = a - 1
        while b >= 0:
            y = order[b]
            sx = 1 if enc[x, 0] == 3.0 else 0
            sy = 1 if enc[y, 0] == 3.0 else 0
            if sx != sy:
                lt = sx < sy
            elif tk[x] != tk[y]:
                lt = tk[x] < tk[y]
            elif enc[x, 2] != enc[y, 2]:
                lt = enc[x, 2] < enc[y, 2]
            else:
                lt = False
            if not lt:
                break
            order[b + 1] = y
            b -= 1
        order[b + 1] = x
    giving_way = False
    for i in range(k):
        if enc[i, 0] <= 2.0 and enc[i, 3] < safety:
            giving_way = True
    rule = np.empty(n, dtype=np.bool_)
    plan = np.empty(4, dtype=np.int64)
    for a in range(k):
        i = order[a]
        kind = enc[i, 0]
        st = values[int(enc[i, 5])]
        o_n = st[0]
        o_e = st[1]
        o_vn = st[2]
        o_ve = st[3]
        los_n = (o_n + o_vn * horizon) - o_n0
        los_e = (o_e + o_ve * horizon) - o_e0
        forward = los_n * cos_c + los_e * sin_c > 0.0
        np_ = 0  # the rules of this encounter, in order
        # own course at the onset of the duty (columns 9, 10: cos, sin; nan: no duty): the
        # reference of the keep-course cone and the no-port rules
        onset = enc[i, 9] == enc[i, 9]
        cos_r = enc[i, 9] if onset else cos_c
        sin_r = enc[i, 10] if onset else sin_c
        # the keep-course cone: about the onset course while own course is within the band of it
        # (drift corrected), else about own course (an action taken is kept)
        near = onset and cos_c * cos_r + sin_c * sin_r >= cos_band
        cos_k = cos_r if near else cos_c
        sin_k = sin_r if near else sin_c
        if kind == 0.0:
            if forward:
                plan[0] = R14_LOS
                np_ = 1
            if onset:
                plan[np_] = R8D_ONSET
                np_ += 1
            if onset and enc[i, 11] != 0.0:
                plan[np_] = R8B_SUBST
                np_ += 1
        elif kind == 1.0:
            if forward:
                plan[np_] = R15_LOS
                np_ += 1
            if math.hypot(o_vn, o_ve) >= min_speed:
                plan[np_] = R15_BOW
                np_ += 1
            if onset:
                plan[np_] = R8D_ONSET
                np_ += 1
            if onset and enc[i, 11] != 0.0:
                plan[np_] = R8B_SUBST
                np_ += 1
        elif kind == 2.0:
            if math.hypot(o_vn, o_ve) >= min_speed:
                plan[np_] = R13_BOW
                np_ += 1
            if forward and los_overtaking:
                plan[np_] = R13_LOS
                np_ += 1
            if onset and enc[i, 11] != 0.0:
                plan[np_] = R8B_SUBST
                np_ += 1
        elif kind == 3.0:
            if enc[i, 6] > 0.0:  # Rule 17(b), decided by the caller
                events[ne, 0] = i
                events[ne, 1] = ACTS
                ne += 1
                if enc[i, 4] < 0.0:
                    plan[0] = R17C_PORT
                    np_ = 1
                if enc[i, 6] > 2.0:
                    plan[np_] = R17B_STBD
                    np_ += 1
                elif enc[i, 6] > 1.0:
                    plan[np_] = R17B_AWAY
                    np_ += 1
            elif giving_way:
                events[ne, 0] = i
                events[ne, 1] = SUSPENDED
                ne += 1
            else:
                plan[0] = R17A_CONE
                np_ = 1
        for p in range(np_):
            code = plan[p]
            if code == R14_LOS or code == R15_LOS or code == R13_LOS:  # noqa: SIM109 (numba)
                thr = 1e-9 * math.hypot(los_n, los_e)
                for r in range(n):
                    q = index[r]
                    rule[r] = los_n * feat[q, 1] - los_e * feat[q, 0] > thr
            elif code == R15_BOW or code == R13_BOW:  # noqa: SIM109
                speed = math.hypot(o_vn, o_ve)
                un = o_vn / speed
                ue = o_ve / speed
                rn0 = o_n0 - o_n
                re0 = o_e0 - o_e
                c0 = un * re0 - ue * rn0
                if abs(c0) > reach or not (c0 > 0.0 or c0 < 0.0):  # keeps every candidate
                    if not kept:
                        events[ne, 0] = i
                        events[ne, 1] = code
                        events[ne, 2] = -1
                        ne += 1
                    continue
                sign = 1.0 if c0 > 0.0 else -1.0
                for r in range(n):
                    q = index[r]
                    dn = feat[q, 0]
                    de = feat[q, 1]
                    c1 = c0 + (un * de - ue * dn)
                    removed = False
                    if c1 * sign <= 0.0:
                        s = c0 / (c0 - c1)
                        if s < 0.0:
                            s = 0.0
                        if s > 1.0:
                            s = 1.0
                        along = un * (rn0 + s * dn) + ue * (re0 + s * de) - s * speed * horizon
                        removed = along > 0.0
                    rule[r] = not removed
            elif code == R17B_AWAY or code == R17B_STBD:  # noqa: SIM109 (numba): colregs_filter.turn_away
                wn = enc[i, 7]
                we = enc[i, 8]
                for r in range(n):
                    q = index[r]
                    rule[r] = wn * feat[q, 1] - we * feat[q, 0] >= sin_turn * feat[q, 6] - 1e-9
            elif code == R8D_ONSET:
                for r in range(n):
                    q = index[r]
                    rule[r] = cos_r * feat[q, 1] - sin_r * feat[q, 0] >= -1e-9 * feat[q, 6]
            elif code == R8B_SUBST:  # at least |alt| off the onset course (alt < 0: either side)
                alt = enc[i, 11]
                sin_a = math.sin(abs(alt))
                for r in range(n):
                    q = index[r]
                    cross = cos_r * feat[q, 1] - sin_r * feat[q, 0]
                    if alt < 0.0:
                        cross = abs(cross)
                    rule[r] = cross >= sin_a * feat[q, 6] - 1e-9
            elif code == R17C_PORT:
                for r in range(n):
                    q = index[r]
                    rule[r] = cos_c * feat[q, 1] - sin_c * feat[q, 0] >= -1e-9 * feat[q, 6]
            else:  # Rule 17(a): the cone, widened to the best-aligned allowed candidate
                lim = cone_limit
                mx = -math.inf
                for r in range(n):
                    if allowed[r]:
                        q = index[r]
                        length = feat[q, 6]
                        c = (cos_k * feat[q, 0] + sin_k * feat[q, 1]) / (length if length > 0.0 else 1.0)
                        if c > mx:
                            mx = c
                if kept and mx < lim:
                    lim = mx
                for r in range(n):
                    q = index[r]
                    length = feat[q, 6]
                    c = (cos_k * feat[q, 0] + sin_k * feat[q, 1]) / (length if length > 0.0 else 1.0)
                    rule[r] = c >= lim - 1e-12
            cnt = 0
            for r in range(n):
                if allowed[r] and rule[r]:
                    cnt += 1
            if not cnt:
                events[ne, 0] = i
                events[ne, 1] = code
                events[ne, 2] = -1
                ne += 1
                continue
            if cnt < kept:
                events[ne, 0] = i
                events[ne, 1] = code
                events[ne, 2] = kept - cnt
                ne += 1
            for r in range(n):
                allowed[r] = allowed[r] and rule[r]
            kept = cnt
    return kept, events, ne
