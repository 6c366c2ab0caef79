"""The compiled stream-function kernels (_sf_kernels) equal the numpy reference functions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.planners import _sf_kernels as k
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import PlannerInput, Variant
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays
from tests.oracles import sf_reference

WS = Workspace()
P = sf.StreamFunctionParams()
RTOL = 1e-12


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=RTOL, atol=RTOL, equal_nan=True))


def _kernel_arrays(inp: PlannerInput, params: sf.StreamFunctionParams, cv: np.ndarray | None = None):
    """The kernels' ring, keep, cost, admissible, dist_t, n_blocked, low_flow (as ``step`` calls them)."""
    xc, yc = inp.current_waypoint
    xt, yt = inp.target
    ws = inp.workspace
    n_r = params.n_r
    dx, dy = ws.d_x, ws.d_y
    dt_s = inp.step_dt_s
    v_impl = n_r * min(dx, dy) / dt_s if dt_s > 0.0 else math.inf
    arr = k.readonly(sf.obstacle_arrays(inp.obstacles)) if len(inp.obstacles) else sf._NO_OBSTACLES
    ic, jc = ws.nearest_node(xc, yc)
    node_n, node_e = ws.node(ic, jc)
    off = sf._ring_points(n_r, dx, dy)
    m = off.shape[0]
    zw, sv, aux = np.empty((m, 2)), np.empty((m, 2)), np.zeros((4, m))
    zc, zt = complex(xc, yc), complex(xt, yt)
    course = inp.own.course_rad
    turn_on = params.turn_rate_rps > 0.0 or params.turn_weight > 0.0
    lim = (n_r * math.hypot(dx, dy) + abs(zc - complex(node_n, node_e))) + params.clearance_m
    prune = params.prune and len(inp.obstacles) > sf._PRUNE_MIN
    keep = k.prepare(
        off, arr, zw, sv, aux, node_n, node_e, xc, yc, math.cos(course), math.sin(course), v_impl,
        turn_on, params.turn_rate_rps, dt_s, prune, params.influence_factor * params.circle_factor, lim,
    )  # fmt: skip
    sink = params.sink_at(abs(zc - zt))
    if cv is None:
        cv = np.linspace(-0.3, 0.3, keep.size)
    dz = zc - zt
    dw = -sink / dz if dz != 0 else complex(math.inf, 0.0)
    cost, adm, dist_t = np.empty(m), np.empty(m, dtype=bool), np.empty(m)
    cf2, lf2 = sf._radius_squares(params.circle_factor, params.influence_factor)
    n_blocked, low_flow = k.evaluate(
        arr, keep, cv, zw, sv, aux, cost, adm, dist_t, xc, yc, xt, yt, sink, dw.real, dw.imag, cf2, lf2,
        params.clearance_m, params.dynamic_component, turn_on and params.turn_weight > 0.0,
        params.turn_rate_rps > 0.0, dt_s, params.gamma2, params.turn_weight, params.stagnation_speed_frac,
        params.downstream_only,
    )  # fmt: skip
    return zw, sv, aux, keep, cv, cost, adm, dist_t, n_blocked, low_flow


def _reference_arrays(inp: PlannerInput, params: sf.StreamFunctionParams, cv: np.ndarray):
    """The same quantities from the numpy functions (the body of ``sf_reference.step_reference``)."""
    xc, yc = inp.current_waypoint
    ws = inp.workspace
    n_r = params.n_r
    dx, dy = ws.d_x, ws.d_y
    dt_s = inp.step_dt_s
    v_impl = n_r * min(dx, dy) / dt_s if dt_s > 0.0 else math.inf
    zc, zt = complex(xc, yc), complex(*inp.target)
    ic, jc = ws.nearest_node(xc, yc)
    z_node = complex(*ws.node(ic, jc))
    _, _, off = sf._ring_geometry(n_r, dx, dy)
    z_all = off + z_node
    z_all[-1] = zc
    zw = z_all[:-1]
    step_vec = zw - zc
    step_len = np.abs(step_vec)
    t_w = step_len / v_impl
    course = inp.own.course_rad
    heading = complex(math.cos(course), math.sin(course))
    cos_t = (step_vec * heading.conjugate()).real / np.maximum(step_len, sf._TINY)
    turn = np.arccos(np.minimum(np.maximum(cos_t, -1.0), 1.0))
    delay = turn / params.turn_rate_rps
    t_max = max(float((t_w + delay).max()), dt_s)
    n_obs = len(inp.obstacles)
    arr = sf.obstacle_arrays(inp.obstacles) if n_obs else np.zeros((0, 5))
    if params.prune and n_obs > sf._PRUNE_MIN:
        keep = sf_reference.reach_keep(arr, zc, params, n_r * math.hypot(dx, dy) + abs(zc - z_node), t_max)
    else:
        keep = np.arange(n_obs)
    sink = params.sink_at(abs(zc - zt))
    d_psi = sf._sink_difference(zw, zc, zt, sink)
    if keep.size:
        field = sf.build_field(inp.obstacles, inp.target, cv, params, keep, arr)
        d = z_all[:, None] - field.b
        terms, r2, e = sf._terms(d, field, sink)
        psi = terms.sum(axis=1)
        d_psi += psi[:-1]
        d_psi -= psi[-1]
        blocked = sf_reference.blocked_candidates(
            step_vec, t_w, field, d[-1], r2[-1], r2[:-1], 0.0, t_max, dt_s, delay
        )
        inv, r2c = e[-1].conj(), r2[-1]
    else:
        field = sf.build_field((), inp.target, (), params, None, np.zeros((0, 5)))
        blocked = np.zeros(zw.shape, dtype=bool)
        inv = r2c = np.zeros(0)
    dist_t = np.abs(zw - zt)
    cost = np.abs(d_psi) + params.gamma2 * dist_t + params.turn_weight * turn
    flow = sf._flow(zc, zt, field, sink, inv, r2c)
    low_flow = abs(flow) < params.stagnation_speed_frac * sink / max(abs(zc - zt), 1e-9)
    adm = ~blocked
    if params.downstream_only and not low_flow:
        ahead = ((step_vec * flow.conjugate()).real >= 0.0) & adm
        if np.count_nonzero(ahead):
            adm = ahead
    return zw, step_vec, step_len, t_w, turn, delay, keep, cost, adm, dist_t, int(blocked.sum()), low_flow


def _check(inp: PlannerInput, params: sf.StreamFunctionParams = P) -> None:
    zw, sv, aux, keep, cv, cost, adm, dist_t, n_blocked, low_flow = _kernel_arrays(inp, params)
    ref = _reference_arrays(inp, params, cv)
    assert np.array_equal(zw.view(complex)[:, 0], ref[0])
    assert np.array_equal(sv.view(complex)[:, 0], ref[1])
    for row, want in zip(aux, ref[2:6], strict=True):
        assert _close(row, want)
    assert np.array_equal(keep, ref[6])
    assert _close(cost, ref[7])
    assert np.array_equal(adm, ref[8])
    assert _close(dist_t, ref[9])
    assert (n_blocked, low_flow) == (ref[10], ref[11])


def _obstacles(rng: np.random.Generator, n: int, spread: float, static: bool) -> tuple[Obstacle, ...]:
    pos = rng.uniform(-spread, spread, (n, 2))
    vel = np.zeros((n, 2)) if static else rng.uniform(-0.3, 0.3, (n, 2))
    rad = rng.uniform(0.2, 1.5, n)
    return tuple(
        Obstacle(f"o{i}", float(p[0]), float(p[1]), float(v[0]), float(v[1]), float(r))
        for i, (p, v, r) in enumerate(zip(pos, vel, rad, strict=True))
    )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.sampled_from([0, 1, 2, 4, 5, 9, 30, 140]),
    static=st.booleans(),
    dt=st.sampled_from([0.0, 0.5, 5.0]),
    course=st.floats(-math.pi, math.pi),
    spread=st.sampled_from([3.0, 9.0, 40.0]),
)
def test_kernels_equal_numpy_reference(seed, n, static, dt, course, spread):
    rng = np.random.default_rng(seed)
    xc, yc = rng.uniform(-6.0, 6.0, 2)
    own = OwnShip(float(xc), float(yc), course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    obs = _obstacles(rng, n, spread, static)
    _check(PlannerInput(WS, own, (float(xc), float(yc)), (-8.0, 0.5), obs, (), 0.0, dt))


def test_edge_cases_equal_numpy_reference():
    own = OwnShip(2.0, 0.0, math.pi, -0.2, 0.0)
    # own node inside an obstacle; an obstacle whose keep-out circle passes exactly through a ring node
    inside = Obstacle("in", 2.1, 0.1, 0.1, -0.05, 1.0)
    r = 1.0 - P.clearance_m  # keep-out radius r + clearance = 1.0: the ring node (3.0, 0.0) is on it
    boundary = Obstacle("edge", 4.0, 0.0, 0.0, 0.0, r)
    centred = Obstacle("target", -8.0, 0.5, 0.0, 0.0, 0.5)  # centred on the target
    still = Obstacle("still", 0.0, 1.0, 0.0, 0.0, 0.5)  # zero velocity
    for obs in [(inside,), (boundary,), (centred,), (still,), (inside, boundary, centred, still, still)]:
        for dt in (0.0, 5.0):
            _check(PlannerInput(WS, own, (2.0, 0.0), (-8.0, 0.5), obs, (), 0.0, dt))
    params = dataclasses.replace(P, clearance_m=0.0, dynamic_component=False, downstream_only=False)
    _check(PlannerInput(WS, own, (2.0, 0.0), (-8.0, 0.5), (inside, boundary), (), 0.0, 5.0), params)


def _encounter(oid: str, sit: Situation, role: Role, cpa: float, bearing: float) -> Encounter:
    return Encounter(oid, sit, role, "", Side.AHEAD, 6.0, bearing, 0.0, math.pi, cpa, 10.0, True)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.sampled_from([0, 1, 3, 12, 60]), dt=st.sampled_from([0.0, 5.0]))
def test_step_equals_reference_step(seed, n, dt):
    rng = np.random.default_rng(seed)
    obs = _obstacles(rng, n, 9.0, False)
    kinds = [
        (Situation.HEAD_ON, Role.GIVE_WAY),
        (Situation.CROSSING, Role.GIVE_WAY),
        (Situation.CROSSING, Role.STAND_ON),
        (Situation.OVERTAKING, Role.GIVE_WAY),
        (Situation.OVERTAKEN, Role.STAND_ON),
    ]
    encs = tuple(
        _encounter(o.id, *kinds[i % len(kinds)], float(rng.uniform(0.0, 3.0)), float(rng.uniform(-3, 3)))
        for i, o in enumerate(obs[: min(n, 8)])
    )
    xc, yc = (float(v) for v in rng.uniform(-6.0, 6.0, 2))
    course = float(rng.uniform(-math.pi, math.pi))
    own = OwnShip(xc, yc, course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    for obstacles in (obs, ObstacleArrays.predicted_from(obs, 0.0) if n else obs):
        inp = PlannerInput(WS, own, (xc, yc), (-8.0, 0.5), obstacles, encs, 0.0, dt)
        for variant in (Variant.COLREGS, Variant.ORIGINAL):
            got, want = sf.step(inp, P, variant), sf_reference.step_reference(inp, P, variant)
            assert got.next_waypoint == want.next_waypoint
            assert (got.reached, got.candidates, got.stuck, got.notes) == (
                want.reached,
                want.candidates,
                want.stuck,
                want.notes,
            )
            assert got.cost == want.cost or math.isclose(got.cost, want.cost, rel_tol=RTOL)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.sampled_from([1, 2, 5, 20]),
    static=st.booleans(),
    dt=st.sampled_from([0.0, 0.5, 5.0]),
    clearance=st.sampled_from([0.0, 0.3]),
    dynamic=st.booleans(),
)
def test_target_within_the_ring_equals_reference_step(seed, n, static, dt, clearance, dynamic):
    """(5.27) in the kernel (``segment_blocked``): the target taken or held as the numpy step does,
    with obstacles scattered about the segment to the target (some blocking it)."""
    rng = np.random.default_rng(seed)
    target = (float(rng.uniform(-8.0, 8.0)), float(rng.uniform(-8.0, 8.0)))
    cur = (target[0] + float(rng.uniform(-0.95, 0.95)), target[1] + float(rng.uniform(-0.95, 0.95)))
    mid = (0.5 * (target[0] + cur[0]), 0.5 * (target[1] + cur[1]))
    obs = tuple(
        dataclasses.replace(o, north_m=o.north_m + mid[0], east_m=o.east_m + mid[1])
        for o in _obstacles(rng, n, 1.5, static)
    )
    course = float(rng.uniform(-math.pi, math.pi))
    own = OwnShip(*cur, course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    params = dataclasses.replace(P, clearance_m=clearance, dynamic_component=dynamic)
    outcomes = set()
    for obstacles in (obs, ObstacleArrays.predicted_from(obs, 0.0)):
        inp = PlannerInput(WS, own, cur, target, obstacles, (), 0.0, dt)
        for variant in (Variant.COLREGS, Variant.ORIGINAL):
            got, want = sf.step(inp, params, variant), sf_reference.step_reference(inp, params, variant)
            assert got == want
            outcomes.add(got.reached)
    assert len(outcomes) == 1


def test_target_within_the_ring_is_held_when_an_obstacle_sits_on_the_segment():
    inp = PlannerInput(
        WS, OwnShip(0.0, 0.0, 0.0), (0.0, 0.0), (0.8, 0.0), (Obstacle("o", 0.4, 0.0, 0.0, 0.0, 0.2),)
    )
    got = sf.step(inp, P)
    assert got == sf_reference.step_reference(inp, P)
    assert (got.next_waypoint, got.reached, got.stuck, got.notes) == (
        (0.0, 0.0),
        False,
        True,
        ("(5.27): target blocked",),
    )
    clear = dataclasses.replace(inp, obstacles=(Obstacle("o", 0.4, 0.8, 0.0, 0.0, 0.2),))
    assert sf.step(clear, P).reached and sf.step(clear, P).next_waypoint == (0.8, 0.0)


def test_warm_up_compiles_one_signature():
    k.warm_up()
    assert len(k.prepare.signatures) == 1
    assert len(k.evaluate.signatures) == 1
    assert len(k.choose.signatures) == 1
    assert len(k.segment_blocked.signatures) == 1


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.sampled_from([1, 5, 20]))
def test_strengths_through_encounter_index_equal_by_id(seed, n):
    rng = np.random.default_rng(seed)
    obs = ObstacleArrays.predicted_from(_obstacles(rng, n, 9.0, False), 0.0)
    kinds = [
        (Situation.HEAD_ON, Role.GIVE_WAY),
        (Situation.CROSSING, Role.STAND_ON),
        (Situation.NONE, Role.NONE),
    ]
    picked = sorted(rng.choice(n, size=max(1, n // 2), replace=False).tolist())
    encs = tuple(
        _encounter(obs.ids[i], *kinds[j % 3], float(rng.uniform(0.0, 3.0)), float(rng.uniform(-3, 3)))
        for j, i in enumerate(picked)
    )
    own = OwnShip(2.0, 0.0, math.pi, -0.2, 0.0)
    keep = np.arange(0, n, 2, dtype=np.int64)
    with_index = PlannerInput(WS, own, (2.0, 0.0), (-8.0, 0.5), obs, encs, 0.0, 5.0, tuple(picked))
    by_id = dataclasses.replace(with_index, encounter_index=())
    got, want = (sf._strengths_for(i, P, Variant.COLREGS, keep, 1.3) for i in (with_index, by_id))
    assert np.array_equal(got[0], want[0]) and got[1] == want[1]


@settings(max_examples=200, deadline=None)
@given(
    cost=st.lists(
        st.one_of(st.floats(-1.0, 5.0), st.sampled_from([math.inf, math.nan, 0.0, 1.0])),
        min_size=1,
        max_size=48,
    ),
    seed=st.integers(0, 2**31),
)
def test_choose_equals_masked_argmin(cost, seed):
    """choose: np.argmin with the inadmissible candidates at inf (ties: the first; NaN: the
    first NaN) and the admissible count, including none admissible."""
    rng = np.random.default_rng(seed)
    c = np.array(cost, dtype=float)
    adm = rng.random(c.size) < rng.choice([0.0, 0.5, 1.0])
    masked = c.copy()
    masked[~adm] = np.inf
    got_k, got_n = k.choose(c, adm)
    assert got_n == int(np.count_nonzero(adm))
    if got_n:
        assert got_k == int(np.argmin(masked))
