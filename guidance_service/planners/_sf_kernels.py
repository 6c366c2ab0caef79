"""Compiled (numba) kernels of the stream-function step's candidate x obstacle math.

* :func:`prepare`: the candidate ring (points, steps, lengths, times, turn angles and delays)
  and the pruning of the obstacles;
* :func:`evaluate`: the field constants of the kept obstacles, the stream differences of
  (5.25)/(5.26), the blocked test, the cost, the flow at the current waypoint and the
  downstream filter;
* :func:`choose`: the number of admissible candidates and the cheapest of them;
* :func:`segment_blocked`: the swept check of the leg to the target within the ring (5.27).

The oracle is ``tests/oracles/sf_reference.py`` (numpy), which ``tests/test_sf_kernels.py``
holds them to. Conventions and :func:`warm_up`: ``docs/planners.md``.
"""

from __future__ import annotations

import math

import numpy as np

from guidance_service.planners._kernel_math import JIT, pairwise
from guidance_service.planners._kernel_math import fma as _fma

_TINY = 1e-18
#: the circle-theorem clamp ``a <= 0.9 |b - z_t|``, squared
_CLAMP2 = 0.9 * 0.9

_jit = JIT


@_jit
def _cmul(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    """numpy's complex product ``a b`` (SIMD loop: ``fma(ar, br, -(ai bi))``, ``fma(ar, bi, ai br)``);
    a real operand is the complex ``(x, 0)`` (numpy casts it)."""
    return _fma(ar, br, -(ai * bi)), _fma(ar, bi, ai * br)


@_jit
def _cabs(re: float, im: float) -> float:
    """numpy's complex absolute value (SIMD loop: ``larger sqrt(1 + (smaller/larger)^2)``)."""
    re = abs(re)
    im = abs(im)
    if re == math.inf:
        im = math.inf
    if im == math.inf:
        re = math.inf
    if re != re:
        im = math.nan
    if im != im:
        re = math.nan
    larger = re if re > im else im
    smaller = im if im < re else re
    if re != re or im != im:
        larger = math.nan
        smaller = math.nan
    ratio = 0.0 if larger == 0.0 or smaller == math.inf else smaller / larger
    return math.sqrt(_fma(ratio, ratio, 1.0)) * larger


@_jit
def _abs2(re: float, im: float) -> float:
    """``(z * conj(z)).real`` as numpy computes it."""
    return _fma(re, re, -(im * (-im)))


@_jit
def _pairwise_c_block(re: np.ndarray, im: np.ndarray, lo: int, n: int) -> tuple[float, float]:
    """numpy's pairwise summation of ``n <= 64`` complex numbers (4 complex accumulators)."""
    if n < 4:
        sr = 0.0
        si = 0.0
        for i in range(n):
            sr += re[lo + i]
            si += im[lo + i]
        return sr, si
    a0 = re[lo]
    b0 = im[lo]
    a1 = re[lo + 1]
    b1 = im[lo + 1]
    a2 = re[lo + 2]
    b2 = im[lo + 2]
    a3 = re[lo + 3]
    b3 = im[lo + 3]
    i = 4
    end = n - (n % 4)
    while i < end:
        j = lo + i
        a0 += re[j]
        b0 += im[j]
        a1 += re[j + 1]
        b1 += im[j + 1]
        a2 += re[j + 2]
        b2 += im[j + 2]
        a3 += re[j + 3]
        b3 += im[j + 3]
        i += 4
    sr = (a0 + a1) + (a2 + a3)
    si = (b0 + b1) + (b2 + b3)
    while i < n:
        sr += re[lo + i]
        si += im[lo + i]
        i += 1
    return sr, si


@_jit
def _pairwise_c(re: np.ndarray, im: np.ndarray, n: int) -> tuple[float, float]:
    """``np.add.reduce`` of the complex numbers ``re[:n] + i im[:n]`` (pairwise, as numpy: blocks
    of <= 64 numbers, split at ``n`` doubles rounded down to a multiple of 8)."""
    if n <= 64:
        sr, si = _pairwise_c_block(re, im, 0, n)
        return 0.0 + sr, 0.0 + si
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    phase = np.zeros(64, dtype=np.int64)
    left_r = np.empty(64)
    left_i = np.empty(64)
    top = 0
    los[0] = 0
    ns[0] = n
    while True:
        lo = los[top]
        nn = ns[top]
        if nn > 64:
            phase[top] = 1
            h = nn - nn % 8  # doubles: 2 nn / 2, rounded down to a multiple of 8
            los[top + 1] = lo
            ns[top + 1] = h // 2
            top += 1
            continue
        rr, ri = _pairwise_c_block(re, im, lo, nn)
        top -= 1
        while top >= 0 and phase[top] == 2:
            rr = left_r[top] + rr
            ri = left_i[top] + ri
            top -= 1
        if top < 0:
            return 0.0 + rr, 0.0 + ri
        left_r[top] = rr
        left_i[top] = ri
        phase[top] = 2
        h = (ns[top] - ns[top] % 8) // 2
        los[top + 1] = los[top] + h
        ns[top + 1] = ns[top] - h
        top += 1


@_jit
def _py_cdiv(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    """CPython's complex quotient ``a / b`` (``_Py_c_quot``)."""
    abr = -br if br < 0.0 else br
    abi = -bi if bi < 0.0 else bi
    if abr >= abi:
        if abr == 0.0:
            return math.nan, math.nan  # CPython raises ZeroDivisionError
        ratio = bi / br
        denom = br + bi * ratio
        return (ar + ai * ratio) / denom, (ai - ar * ratio) / denom
    if abi >= abr:
        ratio = br / bi
        denom = br * ratio + bi
        return (ar * ratio + ai) / denom, (ai * ratio - ar) / denom
    return math.nan, math.nan


@_jit
def _np_cdiv(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    """numpy's complex quotient ``a / b`` (``CDOUBLE_divide``: Smith's method, reciprocal scale)."""
    abr = abs(br)
    abi = abs(bi)
    if abr >= abi:
        if abr == 0.0 and abi == 0.0:
            return ar / abr, ai / abr
        rat = bi / br
        scl = 1.0 / (br + bi * rat)
        return (ar + ai * rat) * scl, (ai - ar * rat) * scl
    rat = br / bi
    scl = 1.0 / (bi + br * rat)
    return (ar * rat + ai) * scl, (ai * rat - ar) * scl


@_jit
def prepare(
    off: np.ndarray,
    arr: np.ndarray,
    zw: np.ndarray,
    sv: np.ndarray,
    aux: np.ndarray,
    node_n: float,
    node_e: float,
    zc_n: float,
    zc_e: float,
    cos_h: float,
    sin_h: float,
    v_impl: float,
    turn_on: bool,
    turn_rate: float,
    dt_s: float,
    prune: bool,
    lf: float,
    lim_m: float,
) -> np.ndarray:
    """Candidate ring and obstacle pruning; returns the indices of the kept obstacles.

    ``off`` ``(M, 2)`` ring offsets; fills ``zw`` (candidates ``off + node``) and ``sv`` (steps
    ``zw - zc``), both ``(M, 2)`` (views as complex), and ``aux`` ``(4, M)``: step length, step
    time ``len / v_impl``, turn angle ``acos(clip(cos))`` from own course and turn delay
    ``turn / turn_rate`` (rows 2-3 only with ``turn_on``; row 3 only with ``turn_rate > 0``).
    ``prune``: keep obstacle ``i`` iff ``|b - zc| - (|v| t_max + lf r) <= lim_m`` with
    ``t_max = max(max(t_w (+ delay)), dt_s)`` (``_reach_keep``); else all obstacles.
    """
    m = off.shape[0]
    t_max = -math.inf
    for j in range(m):
        wn = off[j, 0] + node_n
        we = off[j, 1] + node_e
        zw[j, 0] = wn
        zw[j, 1] = we
        sn = wn - zc_n
        se = we - zc_e
        sv[j, 0] = sn
        sv[j, 1] = se
        ln = _cabs(sn, se)
        aux[0, j] = ln
        tw = ln / v_impl
        aux[1, j] = tw
        tt = tw
        if turn_on:
            cos_t = _cmul(sn, se, cos_h, -sin_h)[0] / (ln if ln >= _TINY or ln != ln else _TINY)
            turn = math.acos(min(max(cos_t, -1.0), 1.0))
            aux[2, j] = turn
            if turn_rate > 0.0:
                dl = turn / turn_rate
                aux[3, j] = dl
                tt = tw + dl
        if j == 0 or tt > t_max or tt != tt:
            t_max = tt
    if dt_s > t_max:
        t_max = dt_s
    n = arr.shape[0]
    keep = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        if prune:
            dist = _cabs(arr[i, 0] - zc_n, arr[i, 1] - zc_e)
            lim = _cabs(arr[i, 2], arr[i, 3]) * t_max + lf * arr[i, 4]
            if not (dist - lim <= lim_m):
                continue
        keep[k] = i
        k += 1
    return keep[:k].copy()


@_jit
def evaluate(
    arr: np.ndarray,
    keep: np.ndarray,
    cv: np.ndarray,
    zw: np.ndarray,
    sv: np.ndarray,
    aux: np.ndarray,
    cost: np.ndarray,
    adm: np.ndarray,
    dist_t: np.ndarray,
    zc_n: float,
    zc_e: float,
    zt_n: float,
    zt_e: float,
    sink: float,
    dw_n: float,
    dw_e: float,
    cf2: float,
    lf2: float,
    clearance: float,
    dynamic: bool,
    turn_on: bool,
    delay_on: bool,
    dt_pred: float,
    gamma2: float,
    turn_weight: float,
    stag_frac: float,
    downstream: bool,
) -> tuple[int, bool]:
    """Costs, admissibility and the stuck test's flow check of one step; returns
    ``(n_blocked, low_flow)``.

    ``arr[keep]`` are the obstacles, ``cv`` their vortex strengths; ``zw``/``sv``/``aux`` from
    :func:`prepare`. Fills ``cost`` (``|psi_v(p_w) - psi_v(p_c)| + gamma2 |p_w - p_t|
    (+ turn_weight turn)``), ``adm`` (not blocked, then downstream-filtered unless that leaves
    none or ``low_flow``) and ``dist_t`` (``|p_w - p_t|``). ``(dw_n, dw_e)`` is the sink part of
    ``dw/dz`` at ``zc`` (``-C / (zc - z_t)``, CPython's quotient).
    """
    m = zw.shape[0]
    kk = keep.shape[0]
    # field constants (build_field)
    bn = np.empty(kk)
    be = np.empty(kk)
    vn = np.zeros(kk)
    ve = np.zeros(kk)
    a2 = np.empty(kk)
    l2 = np.empty(kk)
    kp2 = np.empty(kk)
    qn = np.empty(kk)
    qi = np.empty(kk)
    pcn = np.zeros(kk)
    pci = np.zeros(kk)
    cvl = np.empty(kk)
    moving = False
    vortex = False
    for i in range(kk):
        o = keep[i]
        if dynamic and (arr[o, 2] != 0.0 or arr[o, 3] != 0.0):
            moving = True
        if cv[i] != 0.0:
            vortex = True
    for i in range(kk):
        o = keep[i]
        b_n = arr[o, 0]
        b_e = arr[o, 1]
        bn[i] = b_n
        be[i] = b_e
        rad = arr[o, 4]
        btn = b_n - zt_n
        bte = b_e - zt_e
        d2 = _abs2(btn, bte)
        aa = rad * (cf2 * rad)
        c2 = d2 * _CLAMP2
        if not (aa <= c2) and aa == aa:  # np.minimum (nan propagates)
            aa = c2
        a2[i] = aa
        ll = rad * (lf2 * rad)
        l2[i] = ll
        if clearance == 0.0:
            kp2[i] = rad * rad
        else:
            rc = rad + clearance
            kp2[i] = rc * rc
        if d2 == 0.0:  # an obstacle centred on the target: no circle term
            btn = 1.0
            bte = 0.0
        q_n, q_i = _np_cdiv(aa, 0.0, btn, bte)
        qn[i] = q_n
        qi[i] = q_i
        if vortex:
            cvl[i] = cv[i] * math.log(max(ll, _TINY))
        else:
            cvl[i] = cv[i]
        if moving:
            v_n = arr[o, 2]
            v_e = arr[o, 3]
            vn[i] = v_n
            ve[i] = v_e
            pcn[i], pci[i] = _cmul(v_n, -v_e, aa, 0.0)
    # stream terms at the candidates and, last, the current waypoint (_terms)
    terms = np.empty(kk)
    r2 = np.empty((m + 1, kk))
    psi = np.empty(m + 1)
    inv_n = np.empty(kk)
    inv_e = np.empty(kk)
    for j in range(m + 1):
        if j < m:
            z_n = zw[j, 0]
            z_e = zw[j, 1]
        else:
            z_n = zc_n
            z_e = zc_e
        for i in range(kk):
            dn = z_n - bn[i]
            de = z_e - be[i]
            rr = _abs2(dn, de)
            if not (rr >= _TINY) and rr == rr:
                rr = _TINY
            r2[j, i] = rr
            if rr > l2[i] and j < m:  # c_i = 0: the term is 0 (nothing else needs e here)
                terms[i] = 0.0
                continue
            scl = 1.0 / (rr + 0.0 * 0.0)
            en = (dn + de * 0.0) * scl
            ei = (de - dn * 0.0) * scl
            if j == m:
                inv_n[i] = en
                inv_e[i] = -ei
            if rr > l2[i]:
                terms[i] = 0.0
                continue
            rn, ri = _cmul(qn[i], qi[i], en, ei)
            rn += 1.0
            ri += 0.0
            t = math.atan2(ri, rn) * sink
            if moving:
                t += _cmul(pcn[i], pci[i], en, ei)[1]
            if vortex and cv[i] != 0.0:  # C_vi = 0 adds only a signed zero (the cost is |.|)
                t += cv[i] * math.log(rr)
                t -= cvl[i]
            terms[i] = t
        psi[j] = pairwise(terms, kk)
    # sink difference, cost (_sink_difference, step)
    dcn = zc_n - zt_n
    dce = -(zc_e - zt_e)
    for j in range(m):
        an = zw[j, 0] - zt_n
        ae = zw[j, 1] - zt_e
        rel_n, rel_i = _cmul(an, ae, dcn, dce)
        d_psi = math.atan2(rel_i, rel_n) * (-sink)
        d_psi += psi[j]
        d_psi -= psi[m]
        dt = _cabs(an, ae)
        dist_t[j] = dt
        c = abs(d_psi)
        c += gamma2 * dt
        if turn_on:
            c += turn_weight * aux[2, j]
        cost[j] = c
    # blocked candidates (_blocked)
    turning = delay_on and moving
    predicted = moving and dt_pred > 0.0
    n_blocked = 0
    for j in range(m):
        s_n = sv[j, 0]
        s_e = sv[j, 1]
        tw = aux[1, j]
        dl = aux[3, j]
        hit = False
        for i in range(kk):
            d0n = zc_n - bn[i]
            d0e = zc_e - be[i]
            v_n = vn[i]
            v_e = ve[i]
            if moving:
                xn, xe = _cmul(v_n, v_e, tw, 0.0)
                wn = s_n - xn
                we = s_e - xe
            else:
                wn = s_n
                we = s_e
            ww = _abs2(wn, we)
            if not (ww >= _TINY) and ww == ww:
                ww = _TINY
            if turning:
                xn, xe = _cmul(v_n, v_e, dl, 0.0)
                stn = d0n - xn
                ste = d0e - xe
            else:
                stn = d0n
                ste = d0e
            s = _cmul(wn, we, stn, -ste)[0] / ww
            if not (s <= 0.0) and s == s:
                s = 0.0
            if not (s >= -1.0) and s == s:
                s = -1.0
            xn, xe = _cmul(wn, we, s, 0.0)
            mn = stn - xn
            me = ste - xe
            k2 = kp2[i]
            if _abs2(mn, me) < k2:
                hit = True
                break
            if turning:
                vv = _abs2(v_n, v_e)
                if not (vv >= _TINY) and vv == vv:
                    vv = _TINY
                t1 = _cmul(d0n, d0e, v_n, -v_e)[0] / vv
                if not (t1 >= 0.0) and t1 == t1:
                    t1 = 0.0
                if not (t1 <= dl) and t1 == t1:
                    t1 = dl
                xn, xe = _cmul(v_n, v_e, t1, 0.0)
                if _abs2(d0n - xn, d0e - xe) < k2:
                    hit = True
                    break
            if predicted:
                xn, xe = _cmul(v_n, v_e, dt_pred, 0.0)
                if _abs2((s_n + d0n) - xn, (s_e + d0e) - xe) < k2:
                    hit = True
                    break
            r2c = r2[m, i]
            lim = a2[i] if r2c >= a2[i] else k2
            if r2[j, i] < lim:
                hit = True
                break
        adm[j] = not hit
        if hit:
            n_blocked += 1
    # flow at the current waypoint (_flow)
    fn = dw_n
    fe = dw_e
    if kk <= 4:  # the planner's plain complex arithmetic (CPython)
        for i in range(kk):
            r2c = r2[m, i]
            if not (r2c <= l2[i] and r2c > _TINY):
                continue
            i_n = inv_n[i]
            i_e = inv_e[i]
            # dw += sink * i - sink / (zc - zt*)
            an = sink * i_n - 0.0 * i_e
            ae = sink * i_e + 0.0 * i_n
            qn_, qe_ = _py_cdiv(sink, 0.0, zc_n - (bn[i] - qn[i]), zc_e - (be[i] + qi[i]))
            fn = fn + (an - qn_)
            fe = fe + (ae - qe_)
            # dw += conj(pc) * i * i + 2j * cv * i
            p_n = pcn[i]
            p_e = -pci[i]
            x_n = p_n * i_n - p_e * i_e
            x_e = p_n * i_e + p_e * i_n
            y_n = x_n * i_n - x_e * i_e
            y_e = x_n * i_e + x_e * i_n
            c = cv[i]
            g_n = 0.0 * c - 2.0 * 0.0
            g_e = 0.0 * 0.0 + 2.0 * c
            h_n = g_n * i_n - g_e * i_e
            h_e = g_n * i_e + g_e * i_n
            fn = fn + (y_n + h_n)
            fe = fe + (y_e + h_e)
    else:  # the vectorised form (numpy complex arithmetic, pairwise sum of the active terms)
        sre = np.empty(kk)
        sim = np.empty(kk)
        na = 0
        for i in range(kk):
            r2c = r2[m, i]
            if not (r2c <= l2[i] and r2c > _TINY):
                continue
            i_n = inv_n[i]
            i_e = inv_e[i]
            s_n, s_e = _cmul(sink, 0.0, i_n, i_e)
            qn_, qe_ = _np_cdiv(sink, 0.0, zc_n - (bn[i] - qn[i]), zc_e - (be[i] + qi[i]))
            s_n -= qn_
            s_e -= qe_
            if moving:
                x_n, x_e = _cmul(pcn[i], -pci[i], i_n, i_e)
                x_n, x_e = _cmul(x_n, x_e, i_n, i_e)
                s_n += x_n
                s_e += x_e
            if vortex:
                g_n, g_e = _cmul(0.0, 2.0, cv[i], 0.0)
                g_n, g_e = _cmul(g_n, g_e, i_n, i_e)
                s_n += g_n
                s_e += g_e
            sre[na] = s_n
            sim[na] = s_e
            na += 1
        tr, ti = _pairwise_c(sre, sim, na)
        fn = fn + tr
        fe = fe + ti
    fe = -fe  # flow = conj(dw/dz)
    dz = math.hypot(zc_n - zt_n, zc_e - zt_e)
    speed_ref = sink / max(dz, 1e-9)
    low_flow = math.hypot(fn, fe) < stag_frac * speed_ref
    if downstream and not low_flow:
        n_ahead = 0
        for j in range(m):
            if adm[j] and _cmul(sv[j, 0], sv[j, 1], fn, -fe)[0] >= 0.0:
                n_ahead += 1
        if n_ahead:
            for j in range(m):
                adm[j] = adm[j] and _cmul(sv[j, 0], sv[j, 1], fn, -fe)[0] >= 0.0
    return n_blocked, low_flow


@_jit
def segment_blocked(
    arr: np.ndarray,
    zc_n: float,
    zc_e: float,
    s_n: float,
    s_e: float,
    v_impl: float,
    clearance: float,
    dynamic: bool,
) -> bool:
    """Whether the straight segment ``(s_n, s_e)`` from ``zc``, sailed at ``v_impl``, comes within
    the keep-out radius ``r + clearance`` of an obstacle of ``arr`` moving at constant velocity
    (check (i) of ``_blocked`` for one segment: no turn, no predicted or circle check; the
    target check of (5.27))."""
    n = arr.shape[0]
    moving = False
    if dynamic:
        for i in range(n):
            if arr[i, 2] != 0.0 or arr[i, 3] != 0.0:
                moving = True
    t_seg = _cabs(s_n, s_e) / v_impl
    for i in range(n):
        rad = arr[i, 4]
        if clearance == 0.0:
            k2 = rad * rad
        else:
            rc = rad + clearance
            k2 = rc * rc
        d0n = zc_n - arr[i, 0]
        d0e = zc_e - arr[i, 1]
        if moving:
            xn, xe = _cmul(arr[i, 2], arr[i, 3], t_seg, 0.0)
            wn = s_n - xn
            we = s_e - xe
        else:
            wn = s_n
            we = s_e
        ww = _abs2(wn, we)
        if not (ww >= _TINY) and ww == ww:
            ww = _TINY
        s = _cmul(wn, we, d0n, -d0e)[0] / ww
        if not (s <= 0.0) and s == s:
            s = 0.0
        if not (s >= -1.0) and s == s:
            s = -1.0
        xn, xe = _cmul(wn, we, s, 0.0)
        if _abs2(d0n - xn, d0e - xe) < k2:
            return True
    return False


@_jit
def choose(cost: np.ndarray, adm: np.ndarray) -> tuple[int, int]:
    """``(k, n_adm)``: ``np.argmin`` of ``cost`` with the inadmissible candidates at ``inf`` (the
    first of equal minima, the first NaN if there is one; 0 if none is admissible) and the
    number of admissible candidates."""
    n_adm = 0
    best = 0
    bv = math.inf
    nan_at = -1
    for j in range(cost.shape[0]):
        if adm[j]:
            n_adm += 1
            v = cost[j]
            if v != v:
                if nan_at < 0:
                    nan_at = j
            elif v < bv:
                best = j
                bv = v
    return (nan_at if nan_at >= 0 else best), n_adm


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` as a read-only array (a view if it is writeable): the one type of ``arr``."""
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)
    return a


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel with the production types."""
    off = readonly(np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]))
    arr = readonly(np.array([[0.5, 0.5, 0.1, 0.0, 0.2], [3.0, -2.0, 0.0, 0.1, 0.3]]))
    m = off.shape[0]
    zw = np.empty((m, 2))
    sv = np.empty((m, 2))
    aux = np.zeros((4, m))
    keep = prepare(off, arr, zw, sv, aux, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, True, 0.25, 1.0, True, 7.0, 1.0)
    cv = np.zeros(keep.shape[0])
    cost = np.empty(m)
    adm = np.empty(m, dtype=np.bool_)
    dist_t = np.empty(m)
    evaluate(
        arr, keep, cv, zw, sv, aux, cost, adm, dist_t, 0.0, 0.0, -5.0, 0.0, 1.0, -0.2, 0.0,
        1.96, 49.0, 0.3, True, True, True, 1.0, 0.2, 0.1, 0.05, True,
    )  # fmt: skip
    choose(cost, adm)
    segment_blocked(arr, 0.0, 0.0, 1.0, 0.5, 1.0, 0.3, True)
