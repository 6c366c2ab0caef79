"""Duties that last until past and clear (encounters/duties.py) and the planners' rules on them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.encounters import duties as du
from guidance_service.encounters.duties import Duty, DutyParams, past_and_clear
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.evaluation.geometry import motion
from guidance_service.evaluation.onset import past_and_clear_index, relative
from guidance_service.evaluation.params import EvaluationParams, basin_scale
from guidance_service.planners import navigation_function as nf
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import PlannerInput, Variant
from guidance_service.world import Obstacle, OwnShip, Workspace

P = DutyParams()
Q = DutyParams(substantial_deg=35.0)


def update_duties(previous, encounters, course, t_s, params):
    """:func:`duties.update_duties` without the alterations (tested on their own below)."""
    view = du.update_duties(previous, encounters, course, t_s, params)
    return view.duties, view.encounters, view.onset_courses


def enc(
    sit: Situation = Situation.HEAD_ON,
    role: Role = Role.GIVE_WAY,
    tcpa: float = 10.0,
    bearing_deg: float = 0.0,
    distance: float = 5.0,
    risk: bool = True,
    oid: str = "a",
) -> Encounter:
    return Encounter(
        oid, sit, role, "", Side.AHEAD, distance, math.radians(bearing_deg), 0.0, math.pi, 0.1, tcpa, risk
    )


# --- the memory --------------------------------------------------------------------------------


def test_a_duty_starts_at_the_onset_with_own_course_then():
    duties, planned, onsets = update_duties({}, (enc(),), 0.3, 12.0, P)
    assert duties == {"a": Duty("a", Situation.HEAD_ON, Role.GIVE_WAY, 12.0, 0.3, 0.0, 0.0, 12.0)}
    assert planned == (enc(),) and onsets == (0.3,)


@pytest.mark.parametrize(
    ("e", "why"),
    [
        (enc(risk=False, role=Role.NONE), "no risk"),
        (enc(tcpa=-1.0, role=Role.NONE, risk=False), "not closing"),
        (enc(sit=Situation.NONE, role=Role.NONE), "no situation"),
    ],
)
def test_no_duty_without_a_closing_risk(e, why):
    duties, planned, onsets = update_duties({}, (e,), 0.3, 0.0, P)
    assert duties == {} and planned == (e,) and onsets == (), why


def test_the_onset_course_is_kept_and_the_released_role_restored_until_past_and_clear():
    duties, _, _ = update_duties({}, (enc(),), 0.3, 0.0, P)
    # later: own ship has turned (course 0.9), the assessment released the encounter (no risk,
    # relabelled), the CPA is past but the other is only abeam (90 deg < 112.5): still a duty
    later = enc(sit=Situation.CROSSING, role=Role.NONE, risk=False, tcpa=-2.0, bearing_deg=-90.0)
    duties2, planned, onsets = update_duties(duties, (later,), 0.9, 20.0, P)
    assert duties2["a"].onset_course_rad == 0.3 and duties2["a"].situation is Situation.HEAD_ON
    assert planned[0].situation is Situation.HEAD_ON and planned[0].role is Role.GIVE_WAY
    assert onsets == (0.3,)
    # abaft 112.5 deg with the range opening: past and clear, the encounter passes unchanged
    clear = dataclasses.replace(later, relative_bearing_rad=math.radians(-113.0))
    duties3, planned3, onsets3 = update_duties(duties2, (clear,), 0.9, 30.0, P)
    assert duties3 == {} and planned3 == (clear,) and onsets3 == ()
    # the assessment still holding a role after past and clear: released for the planners
    held = dataclasses.replace(
        clear, situation=Situation.CROSSING, role=Role.STAND_ON, rule="Rule 17", risk=True
    )
    _, planned4, _ = update_duties(duties2, (held,), 0.9, 30.0, P)
    assert planned4 == (dataclasses.replace(held, role=Role.NONE, rule="", risk=False),)


@pytest.mark.parametrize(
    ("tcpa", "bearing", "distance", "clear"),
    [
        (1.0, 170.0, 30.0, False),  # before the CPA: never
        (0.0, 113.0, 5.0, True),
        (-1.0, 112.0, 5.0, False),  # just forward of 22.5 deg abaft the beam
        (-1.0, -112.6, 5.0, True),
        (-1.0, 30.0, 18.1, True),  # beyond the range
        (-1.0, 30.0, 17.9, False),
    ],
)
def test_give_way_past_and_clear_on_both_sides_of_the_thresholds(tcpa, bearing, distance, clear):
    duty = Duty("a", Situation.HEAD_ON, Role.GIVE_WAY, 0.0, 0.0, 0.5)
    assert past_and_clear(duty, enc(tcpa=tcpa, bearing_deg=bearing, distance=distance), P) is clear


def test_a_crossing_give_way_duty_ends_at_the_cpa():
    duty = Duty("a", Situation.CROSSING, Role.GIVE_WAY, 0.0, 0.0, 0.5)
    assert not past_and_clear(duty, enc(sit=Situation.CROSSING, tcpa=0.5, bearing_deg=-60.0), P)
    assert past_and_clear(duty, enc(sit=Situation.CROSSING, tcpa=-0.1, bearing_deg=-60.0), P)


def test_an_overtaking_duty_lasts_while_the_assessment_holds_rule_13d():
    duty = Duty("a", Situation.OVERTAKING, Role.GIVE_WAY, 0.0, 0.0, 0.2)
    e = enc(sit=Situation.OVERTAKING, tcpa=-3.0, bearing_deg=170.0)
    assert not past_and_clear(duty, e, P)
    assert past_and_clear(duty, dataclasses.replace(e, situation=Situation.NONE, role=Role.NONE), P)
    # nor is an overtaking encounter released without a duty
    assert update_duties({}, (e,), 0.0, 0.0, P)[1] == (e,)


def test_substantial_alteration_required_until_held_for_the_window():
    """Rules 8(b), 16: a give-way duty asks for substantial_deg (35) to starboard of the onset
    course (either side overtaking) until own course has been that far off for substantial_hold_s
    (10 s) before the CPA; a 20 deg alteration does not count; stand-on duties ask nothing."""
    need = math.radians(Q.substantial_deg)
    v = du.update_duties({}, (enc(tcpa=30.0),), 0.0, 0.0, Q)
    assert v.alterations == (need,)
    t, duties = 0.0, v.duties
    for course_deg, dt, want in ((20.0, 4.0, need), (36.0, 4.0, need), (36.0, 4.0, need), (36.0, 4.0, 0.0)):
        t += dt
        v = du.update_duties(duties, (enc(tcpa=30.0 - t),), math.radians(course_deg), t, Q)
        duties = v.duties
        assert v.alterations == (want,), (course_deg, t, duties)
    assert duties["a"].altered_s == 12.0
    ot = du.update_duties({}, (enc(sit=Situation.OVERTAKING, tcpa=30.0),), 0.0, 0.0, Q)
    assert ot.alterations == (-need,)  # either side
    so = du.update_duties({}, (enc(sit=Situation.CROSSING, role=Role.STAND_ON),), 0.0, 0.0, Q)
    assert so.alterations == (0.0,)
    after_cpa = du.update_duties(v.duties | {"b": Duty("b", Situation.HEAD_ON, Role.GIVE_WAY, 0.0, 0.0, 0.0)},
                                 (enc(oid="b", tcpa=-1.0, bearing_deg=30.0),), 0.0, 1.0, Q)  # fmt: skip
    assert after_cpa.alterations == (0.0,)
    off = du.update_duties({}, (enc(),), 0.0, 0.0, DutyParams(substantial_deg=0.0))
    assert off.alterations == (0.0,)


def test_a_stand_on_duty_ends_at_the_cpa():
    duty = Duty("a", Situation.CROSSING, Role.STAND_ON, 0.0, 0.0, -0.5)
    assert not past_and_clear(duty, enc(tcpa=0.5, bearing_deg=-20.0), P)
    assert past_and_clear(duty, enc(tcpa=-0.1, bearing_deg=-60.0), P)


def test_a_stand_on_duty_ends_when_the_risk_has_gone():
    """Before its CPA, a stand-on duty ends once the assessment sees no risk (the give-way vessel
    has acted: CPA above the safe distance); the encounter is then handed on released, also at the
    next update (the assessment keeps the label) - so the keep-course cone no longer holds own ship.
    A give-way duty is not ended by the risk going (it lasts until past and clear)."""
    duty = Duty("a", Situation.CROSSING, Role.STAND_ON, 0.0, 0.0, -0.5)
    assert not past_and_clear(duty, enc(Situation.CROSSING, Role.STAND_ON, tcpa=5.0, risk=True), P)
    assert past_and_clear(duty, enc(Situation.CROSSING, Role.STAND_ON, tcpa=5.0, risk=False), P)
    gw = Duty("a", Situation.CROSSING, Role.GIVE_WAY, 0.0, 0.0, 0.5)
    assert not past_and_clear(gw, enc(Situation.CROSSING, Role.GIVE_WAY, tcpa=5.0, risk=False), P)
    so = enc(Situation.CROSSING, Role.STAND_ON, tcpa=5.0, bearing_deg=-40.0)
    duties, planned, _ = update_duties({}, (so,), 0.0, 0.0, P)
    assert "a" in duties and planned[0].role is Role.STAND_ON
    gone = dataclasses.replace(so, risk=False)
    for prev in (duties, {}):
        after, planned, onsets = update_duties(prev, (gone,), 0.0, 1.0, P)
        assert after == {} and onsets == ()
        assert planned[0] == dataclasses.replace(gone, role=Role.NONE, rule="") and not planned[0].risk


def test_a_vessel_no_longer_assessed_has_no_duty_and_disabled_means_none():
    duties, _, _ = update_duties({}, (enc(),), 0.3, 0.0, P)
    assert update_duties(duties, (), 0.3, 1.0, P)[0] == {}
    off = DutyParams(enabled=False)
    assert update_duties(duties, (enc(),), 0.3, 1.0, off) == ({}, (enc(),), ())


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(list(Situation)),
            st.sampled_from(list(Role)),
            st.floats(-20.0, 20.0),
            st.floats(-180.0, 180.0),
            st.booleans(),
        ),
        max_size=5,
    ),
    st.floats(-math.pi, math.pi),
)
def test_duties_property_parallel_and_sticky(rows, course):
    encs = tuple(enc(s, r, t, b, 5.0, k, f"o{i}") for i, (s, r, t, b, k) in enumerate(rows))
    duties, planned, onsets = update_duties({}, encs, course, 0.0, P)
    assert len(planned) == len(encs) and (onsets == () or len(onsets) == len(encs))
    assert set(duties) <= {e.obstacle_id for e in encs}
    for e, p, c in zip(encs, planned, onsets or [math.nan] * len(encs), strict=True):
        if e.obstacle_id in duties:
            assert c == course and p.situation is duties[e.obstacle_id].situation and p.role is not Role.NONE
        elif (
            e.tcpa_s <= 0.0
            and e.situation is not Situation.OVERTAKING
            and (e.role is not Role.NONE or e.risk)
        ) or (e.role is Role.STAND_ON and not e.risk):
            assert p == dataclasses.replace(e, role=Role.NONE, rule="", risk=False) and math.isnan(c)
        else:
            assert p == e and math.isnan(c)
    # a second call with the same geometry keeps every duty (nothing got past and clear)
    again, _, _ = update_duties(duties, encs, course + 1.0, 5.0, P)
    assert again.keys() == duties.keys()
    assert all(again[k].onset_course_rad == d.onset_course_rad for k, d in duties.items())


def test_past_and_clear_is_the_evaluators_on_a_straight_pass():
    """The evaluator's past-and-clear sample on a recorded head-on pass (own ship north at 0.2 m/s,
    the other south 1 m to starboard) is the first at which the instantaneous rule says so."""
    k_l, k_t = basin_scale()
    ep = EvaluationParams().scaled(k_l, k_t)
    assert P.clear_bearing_deg == ep.clear_bearing_deg
    assert P.clear_range_m == pytest.approx(ep.dist(ep.risk_range_m), rel=1e-3)
    t = np.arange(0.0, 60.0, 0.5)
    own_n, own_e = 0.2 * t, np.zeros_like(t)
    tgt_n, tgt_e = 10.0 - 0.2 * t, np.ones_like(t)
    w, f = ep.course_window_s, ep.underway_fraction
    own = motion(t, np.full_like(t, 0.2), np.zeros_like(t), np.zeros_like(t), w, f)
    tgt = motion(t, np.full_like(t, -0.2), np.zeros_like(t), None, w, 0.0)
    rel = relative(own_n, own_e, own, tgt_n, tgt_e, tgt)
    k_cpa = int(np.argmin(rel.distance_m))
    want = past_and_clear_index(rel, k_cpa, ep)
    duty = Duty("a", Situation.HEAD_ON, Role.GIVE_WAY, 0.0, 0.0, 0.0)
    got = []
    for k in range(t.size):
        dn, de = tgt_n[k] - own_n[k], tgt_e[k] - own_e[k]
        tcpa = -(dn * -0.4) / 0.16  # relative velocity (-0.4, 0) north
        e = enc(tcpa=tcpa, bearing_deg=math.degrees(math.atan2(de, dn)), distance=math.hypot(dn, de))
        got.append(past_and_clear(duty, e, P))
    assert got.index(True) == want


# --- the rules on the onset course, both planners ---------------------------------------------

WS = Workspace(size_m=(20.0, 20.0), cells=(40, 40), center_m=(0.0, 0.0))
START = (0.0, 0.0)
TARGET = (8.0, 0.0)


def _head_on_after_the_turn(method: str, onset: float | None):
    """Own ship heading north-west of its onset course (0, north) after a starboard turn came back,
    a head-on vessel abeam to port (no line-of-sight rule any more): the candidates to port of the
    onset course are removed only with the duty's onset course."""
    course = math.radians(-20.0)  # own ship is already 20 deg to port of north
    own = OwnShip(0.0, 0.0, course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    obs = (Obstacle("h", 0.2, -1.8, -0.2, 0.0, 0.5),)  # abeam to port, heading south
    e = Encounter("h", Situation.HEAD_ON, Role.GIVE_WAY, "Rule 14", Side.PORT, 1.8, math.radians(-84.0), 0.0,
                  math.pi, 1.8, -0.5, True)  # fmt: skip
    onsets = () if onset is None else (onset,)
    inp = PlannerInput(WS, own, START, (8.0, -6.0), obs, (e,), 0.0, 5.0, (0,), onsets)
    if method == "nf":
        return nf.step(inp, nf.NavigationFunctionParams(), Variant.COLREGS)
    return sf.step(inp, sf.StreamFunctionParams(), Variant.COLREGS)


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_head_on_no_port_of_the_onset_course_until_past_and_clear(method):
    # the target lies to port (north-west): without the duty the planner heads for it
    free = _head_on_after_the_turn(method, None)
    d = np.subtract(free.next_waypoint, START)
    assert math.atan2(d[1], d[0]) < math.radians(-5.0)
    assert not any("onset course" in n for n in free.notes)
    held = _head_on_after_the_turn(method, 0.0)
    d = np.subtract(held.next_waypoint, START)
    assert math.atan2(d[1], d[0]) >= -1e-9  # not to port of north
    assert any("Rule 8(d) no port of the onset course" in n for n in held.notes)


def _stand_on_heading(drift_deg: float, onsets: tuple[float, ...]) -> list[float]:
    course = math.radians(drift_deg)
    own = OwnShip(0.0, 0.0, course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    obs = (Obstacle("c", 4.0, -6.0, 0.0, 0.2, 0.5),)  # on the port bow, crossing to the east
    e = Encounter("c", Situation.CROSSING, Role.STAND_ON, "Rule 17", Side.PORT, 7.2, math.radians(-36.0), 0.0,
                  math.pi / 2, 3.0, 25.0, True)  # fmt: skip
    inp = PlannerInput(WS, own, START, TARGET, obs, (e,), 0.0, 5.0, (0,), onsets)
    out = []
    for step in (
        nf.step(inp, nf.NavigationFunctionParams(), Variant.COLREGS),
        sf.step(inp, sf.StreamFunctionParams(), Variant.COLREGS),
    ):
        assert any("Rule 17(a) keep course" in n for n in step.notes), step.notes
        d = np.subtract(step.next_waypoint, START)
        out.append(math.degrees(math.atan2(d[1], d[0])))
    return out


def test_stand_on_keeps_the_onset_course_within_the_band():
    """Rule 17(a) with a duty: own ship drifted 8 deg to port of its onset course (north) steers
    back onto it; without the duty it keeps the drifted course; 20 deg off (beyond the 10 deg band:
    an action taken) the cone stays about its present course."""
    assert all(h < -3.0 for h in _stand_on_heading(-8.0, ()))
    assert all(abs(h) <= 3.0 for h in _stand_on_heading(-8.0, (0.0,)))
    assert all(h < -10.0 for h in _stand_on_heading(-20.0, (0.0,)))


def test_original_variants_ignore_the_duties():
    assert _original(None) == _original(0.0)


def _original(onset: float | None):
    course = math.radians(-20.0)
    own = OwnShip(0.0, 0.0, course, 0.2 * math.cos(course), 0.2 * math.sin(course))
    obs = (Obstacle("h", 0.2, -1.8, -0.2, 0.0, 0.5),)
    e = Encounter("h", Situation.HEAD_ON, Role.GIVE_WAY, "Rule 14", Side.PORT, 1.8, math.radians(-84.0), 0.0,
                  math.pi, 1.8, -0.5, True)  # fmt: skip
    inp = PlannerInput(
        WS, own, START, (8.0, -6.0), obs, (e,), 0.0, 5.0, (0,), () if onset is None else (onset,)
    )
    return (
        nf.step(inp, nf.NavigationFunctionParams(), Variant.ORIGINAL),
        sf.step(inp, sf.StreamFunctionParams(), Variant.ORIGINAL),
    )


def _head_on_ahead(method: str, alterations: tuple[float, ...]):
    own = OwnShip(0.0, 0.0, 0.0, 0.2, 0.0)
    obs = (Obstacle("h", 7.0, 0.3, -0.2, 0.0, 0.5),)  # dead ahead, reciprocal course
    e = Encounter("h", Situation.HEAD_ON, Role.GIVE_WAY, "Rule 14", Side.AHEAD, 7.0, 0.04, 0.0, math.pi,
                  0.3, 17.5, True)  # fmt: skip
    inp = PlannerInput(WS, own, START, TARGET, obs, (e,), 0.0, 5.0, (0,), (0.0,), alterations)
    if method == "nf":
        return nf.step(inp, nf.NavigationFunctionParams(), Variant.COLREGS)
    return sf.step(inp, sf.StreamFunctionParams(), Variant.COLREGS)


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_give_way_alters_substantially_when_required(method):
    need = math.radians(Q.substantial_deg)
    small = _head_on_ahead(method, (0.0,))
    d = np.subtract(small.next_waypoint, START)
    assert math.degrees(math.atan2(d[1], d[0])) < Q.substantial_deg - 1.0  # a small alteration
    big = _head_on_ahead(method, (need,))
    d = np.subtract(big.next_waypoint, START)
    assert Q.substantial_deg - 1e-6 <= math.degrees(math.atan2(d[1], d[0])) <= 180.0 - Q.substantial_deg
    assert any("Rule 8(b) substantial alteration" in n for n in big.notes)
