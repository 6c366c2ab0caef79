"""The compiled navigation-function step (guidance_service.planners._nf_kernels) against the numpy
reference step (tests/oracles/nf_reference.step_reference): floats to 1e-12 relative, flags, counts,
notes and the chosen waypoint exactly."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.planners import _nf_kernels as nfk
from guidance_service.planners import navigation_function as nf
from guidance_service.planners._nf_rows import row_table
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays
from tests.oracles import nf_reference

_WS = Workspace()
_PARAMS = nf.NavigationFunctionParams()
_KINDS = [
    (Situation.CROSSING, Role.GIVE_WAY),
    (Situation.HEAD_ON, Role.GIVE_WAY),
    (Situation.CROSSING, Role.STAND_ON),
    (Situation.OVERTAKING, Role.GIVE_WAY),
]


def _both(
    inp: PlannerInput, params: nf.NavigationFunctionParams, variant: Variant
) -> tuple[PlannerStep, PlannerStep]:
    cur = (float(inp.current_waypoint[0]), float(inp.current_waypoint[1]))
    tgt = (float(inp.target[0]), float(inp.target[1]))
    dt = float(inp.step_dt_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        got = nf._step_compiled(inp, params, variant, cur, tgt, dt)
        want = nf_reference.step_reference(inp, params, variant, cur, tgt, dt)
    return got, want


def _assert_same(got: PlannerStep, want: PlannerStep) -> None:
    assert got.next_waypoint == want.next_waypoint
    assert got.reached == want.reached
    assert got.stuck == want.stuck
    assert got.candidates == want.candidates
    assert got.notes == want.notes
    assert got.cost == pytest.approx(want.cost, rel=1e-12, abs=0.0)


def _scene(rng: np.random.Generator, n: int, spread: float, moving: bool) -> list[Obstacle]:
    out = []
    for k in range(n):
        v = rng.uniform(-0.3, 0.3, 2) if moving else (0.0, 0.0)
        r = 0.0 if rng.random() < 0.2 else rng.uniform(0.2, 1.5)
        pn, pe = rng.uniform(-spread, spread, 2)
        out.append(Obstacle(f"o{k}", float(pn), float(pe), float(v[0]), float(v[1]), float(r)))
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.sampled_from([0, 1, 2, 5, 17, 40, 130, 300]),
    moving=st.booleans(),
    arrays=st.booleans(),
    variant=st.sampled_from([Variant.COLREGS, Variant.ORIGINAL]),
    n_enc=st.integers(0, 4),
)
def test_compiled_step_equals_reference(
    seed: int, n: int, moving: bool, arrays: bool, variant: Variant, n_enc: int
) -> None:
    rng = np.random.default_rng(seed)
    cur = (float(rng.uniform(-9.5, 9.5)), float(rng.uniform(-9.5, 9.5)))
    tgt = (float(rng.uniform(-9.5, 9.5)), float(rng.uniform(-9.5, 9.5)))
    obs = _scene(rng, n, 6.0 if n < 40 else 12.0, moving)
    for j in range(min(3, n)):  # some obstacles close to the node
        o = obs[j]
        obs[j] = Obstacle(o.id, cur[0] + rng.uniform(-2.5, 2.5), cur[1] + rng.uniform(-2.5, 2.5),
                          o.velocity_north_mps, o.velocity_east_mps, o.radius_m)  # fmt: skip
    encs = []
    index = []
    for j in range(min(n_enc, n)):
        sit, role = _KINDS[j % 4]
        o = obs[j]
        d = math.dist(cur, (o.north_m, o.east_m))
        encs.append(Encounter(o.id, sit, role, "", Side.AHEAD, d, 0.1 * (-1) ** j, 0.0, 0.0, 1.0, 5.0, True))
        index.append(j)
    own = OwnShip(cur[0], cur[1], float(rng.uniform(-math.pi, math.pi)), 0.2, 0.0)
    inp = PlannerInput(
        _WS, own, cur, tgt, ObstacleArrays.of(obs) if arrays else tuple(obs), tuple(encs), 0.0,
        float(rng.uniform(0.5, 8.0)), tuple(index) if arrays else (),
    )  # fmt: skip
    _assert_same(*_both(inp, _PARAMS, variant))


@pytest.mark.parametrize("variant", [Variant.COLREGS, Variant.ORIGINAL])
def test_edge_cases(variant: Variant) -> None:
    own = OwnShip(0.0, 0.0, 0.3, 0.2, 0.0)
    cases = [
        # own node inside an obstacle (the arrival point only for it)
        [Obstacle("a", 0.2, -0.1, 0.1, 0.0, 1.0), Obstacle("b", 3.0, 1.0, 0.0, -0.1, 0.5)],
        # a candidate exactly on a keep-out circle (r + clearance = 1.0, candidate (2.0, 0) at 1.0)
        [Obstacle("c", 3.0, 0.0, 0.0, 0.0, 0.5)],
        # zero velocities, point contacts (default radius), an obstacle on the target
        [Obstacle("d", 1.0, 1.0, 0.0, 0.0, 0.0), Obstacle("e", -8.0, 0.0, 0.0, 0.0, 0.5)],
        [],
    ]
    for obs in cases:
        for tgt in ((-8.0, 0.0), (1.0, 0.5)):  # far; within range (the target check)
            inp = PlannerInput(_WS, own, (0.0, 0.0), tgt, tuple(obs), step_dt_s=5.0)
            _assert_same(*_both(inp, _PARAMS, variant))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.sampled_from([0, 1, 2, 5, 17, 40]),
    moving=st.booleans(),
    variant=st.sampled_from([Variant.COLREGS, Variant.ORIGINAL]),
    turn_rate=st.sampled_from([0.0, 0.25]),
    swept=st.booleans(),
    dt=st.sampled_from([0.0, 0.7, 5.0]),
    near_target=st.booleans(),
)
def test_other_settings_in_the_kernels_equal_reference(
    seed: int, n: int, moving: bool, variant: Variant, turn_rate: float, swept: bool, dt: float,
    near_target: bool,
) -> None:  # fmt: skip
    """No turn delay (turn_rate 0 or step_dt 0), no swept check: the kernels give the oracle's step."""
    rng = np.random.default_rng(seed)
    cur = (float(rng.uniform(-9.5, 9.5)), float(rng.uniform(-9.5, 9.5)))
    off = rng.uniform(-0.9, 0.9, 2) if near_target else rng.uniform(-9.5, 9.5, 2) - cur
    tgt = (float(np.clip(cur[0] + off[0], -9.9, 9.9)), float(np.clip(cur[1] + off[1], -9.9, 9.9)))
    obs = _scene(rng, n, 6.0, moving)
    for j in range(min(3, n)):  # some obstacles close to the node
        o = obs[j]
        obs[j] = Obstacle(o.id, cur[0] + rng.uniform(-2.5, 2.5), cur[1] + rng.uniform(-2.5, 2.5),
                          o.velocity_north_mps, o.velocity_east_mps, o.radius_m)  # fmt: skip
    encs = tuple(
        Encounter(o.id, *_KINDS[j % 4], "", Side.AHEAD, 3.0, 0.1 * (-1) ** j, 0.0, 0.0, 1.0, 5.0, True)
        for j, o in enumerate(obs[: min(2, n)])
    )
    params = dataclasses.replace(_PARAMS, turn_rate_rps=turn_rate, swept_check=swept)
    own = OwnShip(cur[0], cur[1], float(rng.uniform(-math.pi, math.pi)), 0.2, 0.0)
    inp = PlannerInput(_WS, own, cur, tgt, tuple(obs), encs, 0.0, dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = nf_reference.step_reference(inp, params, variant, cur, tgt, dt)
    _assert_same(nf.step(inp, params, variant), want)


def test_no_swept_check_takes_a_leg_across_an_obstacle_the_arrival_check_allows() -> None:
    # an obstacle between the node and the target: the swept check blocks the target, the
    # arrival check alone takes it (both in the kernels, as the oracle)
    inp = PlannerInput(_WS, OwnShip(0.0, 0.0, 0.0, 0.2, 0.0), (0.0, 0.0), (0.8, 0.0),
                       (Obstacle("a", 0.4, 0.0, 0.0, 0.0, 0.1),), step_dt_s=5.0)  # fmt: skip
    for swept, reached in ((True, False), (False, True)):
        params = dataclasses.replace(_PARAMS, swept_check=swept, clearance_m=0.0)
        got = nf.step(inp, params)
        assert got.reached is reached
        with np.errstate(divide="ignore", invalid="ignore"):
            _assert_same(
                got, nf_reference.step_reference(inp, params, Variant.COLREGS, (0.0, 0.0), (0.8, 0.0), 5.0)
            )


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([0, 1, 3, 8, 50, 129, 400]))
def test_log_u_equals_reference_potential(seed: int, n: int) -> None:
    """log U at the rows (kernels: dgemm-order squared distances, numpy log, pairwise sums) vs the
    plain-difference reference _log_u, away from obstacles (where the product's rounding is
    ~1e-16 |q|^2)."""
    rng = np.random.default_rng(seed)
    rows = row_table(5, 0.2, 0.2, 4)
    ring = rows.ring
    rel = np.zeros((5, n + 2))
    rel[0, :n] = rng.choice([-1.0, 1.0], n) * rng.uniform(1.5, 8.0, n)
    rel[1, :n] = rng.uniform(-8.0, 8.0, n)
    rel[4, :n] = rng.uniform(0.1, 0.4, n)
    rel[:2, n] = rng.uniform(-9.0, 9.0, 2)  # target
    rel[:2, n + 1] = rng.uniform(-1.0, 1.0, 2)  # workspace centre
    r0 = 15.0
    sq, *_ = nfk.prepare(ring.feat, rows.index, ring.di, ring.dj, rel, 50, 50, 100, 100, 1.0, 0.0, 1.0,
                         0.1, 0.25, 0.5, 2.0, True, 1.5, 5.0, ring.reach_m, r0, True, True, True)  # fmt: skip
    np.log(sq, out=sq)
    lu = nfk.log_u(sq, n, np.empty(sq.shape[0]), True, 1.6)
    want = nf._log_u(rows.dn, rows.de, tuple(rel[:2, n]), rel[0, :n], rel[1, :n], rel[4, :n] ** 2,
                     tuple(rel[:2, n + 1]), r0, 1.6)  # fmt: skip
    np.testing.assert_allclose(lu, want, rtol=1e-12, atol=1e-13)


def test_pairwise_sum_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    for n in (0, 1, 7, 8, 9, 127, 128, 129, 255, 256, 257, 1000, 1003, 5000):
        a = rng.uniform(-1.0, 1.0, n)
        assert nfk.pairwise(a, n) == np.add.reduce(a)
        d2 = rng.uniform(0.1, 10.0, (3, n + 2))
        want = np.log(d2[:, :n]).sum(axis=1)
        got = [nfk.pairwise(np.log(d2[i]), n) for i in range(3)]
        assert got == want.tolist()


def test_warm_up_runs() -> None:
    nfk.warm_up()


_ALL_KINDS = [(s, r) for s in Situation for r in Role]


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(_ALL_KINDS),
            st.booleans(),  # risk
            st.floats(-3.0, 3.0),  # cpa (negative: below every safety distance)
            st.floats(-10.0, 40.0),  # tcpa
            st.floats(-2.0, 2.0),  # relative bearing
            st.floats(-6.0, 6.0),
            st.floats(-6.0, 6.0),
            st.sampled_from([0.0, 0.005, 0.1, -0.2]),
            st.sampled_from([0.0, 0.1, -0.15]),
            st.sampled_from([1.0, 2.0, 2.0, 5.0]),  # distance (ties)
            st.sampled_from([math.nan, math.nan, 0.0, 1.2, -2.5]),  # onset course of a duty
            st.sampled_from([0.0, 0.0, 0.6, -0.6, 0.3]),  # give-way alteration still required
        ),
        max_size=12,
    ),
    st.floats(-math.pi, math.pi),
    st.sampled_from(["starboard", "either"]),
    st.integers(0, 2**73 - 1),
    st.sampled_from([0.0, 2.5, 5.0]),
)
def test_colregs_compiled_equals_filter_bits(encs, course, side, mask_bits, dt):
    """The kernel of the COLREGs rules (navigation_function._colregs_compiled) against
    colregs_filter_bits: the same allowed set and notes, for every situation/role, moving and
    still obstacles, ties in the order, empty and full starting sets."""
    from tests.oracles import colregs_reference as cf

    cp = cf.ColregsFilterParams(overtaking_side=side)
    rows = row_table(5, _WS.d_x, _WS.d_y, 4)
    m1 = rows.dn.shape[0]
    allowed = np.array([(mask_bits >> i) & 1 for i in range(m1)], dtype=bool)
    allowed[-1] = False
    obstacles = [Obstacle(f"o{j}", e[5], e[6], e[7], e[8], 0.5) for j, e in enumerate(encs)]
    arrays = ObstacleArrays.of(obstacles)
    encounters = tuple(
        Encounter(f"o{j}", s, r, "", Side.AHEAD, e[9], e[4], 0.0, 0.0, e[2], e[3], e[1])
        for j, e in enumerate(encs)
        for s, r in (e[0],)
    )
    inp = PlannerInput(_WS, OwnShip(0.0, 0.0, course, 0.0, 0.0), (0.0, 0.0), (5.0, 0.0), arrays,
                       encounters, 0.0, dt, tuple(range(len(encs))))  # fmt: skip
    pc = (0.3, -0.2)
    active, positions = cf.acted_on_positions(encounters, inp.encounter_index)
    onsets = tuple(e[10] for e in encs)
    alts = tuple(e[11] for e in encs)
    acted = [onsets[k] for k in positions]
    acted_alts = [alts[k] for k in positions]
    want_bits, want_notes = cf.colregs_filter_bits(
        pc, rows.dn, rows.de, course, active, arrays.states(positions), dt, cp, cf.mask_bits(allowed),
        rows.ring.reach_sq_m, 0.0, acted, acted_alts,
    )  # fmt: skip
    got = allowed.copy()
    notes: list[str] = []
    index = inp.encounter_index
    nf._colregs_compiled(
        encounters, index, 0.0, arrays.values, pc, course, dt, cp, rows, got, notes, onsets, alts
    )
    assert notes == want_notes
    assert np.array_equal(got, cf.bits_mask(want_bits, m1))
