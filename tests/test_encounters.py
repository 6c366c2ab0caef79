"""Encounter assessment: CPA/TCPA, reference situations, invariances, swap symmetry, hysteresis."""

from __future__ import annotations

import dataclasses
import math
import pickle

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from guidance_service.encounters import (
    Encounter,
    EncounterParams,
    Role,
    Side,
    Situation,
    assess,
    assess_one,
    cpa_tcpa,
)
from guidance_service.encounters.assessment import _EncounterBlank
from guidance_service.encounters.cpa import REL_SPEED_EPS
from guidance_service.frames import angle_diff, rad
from guidance_service.params.schema import ParamError, from_mapping
from guidance_service.world import Obstacle, OwnShip

P = EncounterParams()
HEAD_ON = rad(P.head_on_sector_deg)
STERN = rad(P.overtaking_sector_deg)
RECIP = rad(P.reciprocal_tolerance_deg)
MARGIN = rad(P.hysteresis_deg)


def own_ship(n: float, e: float, heading_deg: float, speed: float, sway: float = 0.0) -> OwnShip:
    psi = rad(heading_deg)
    return OwnShip(
        n, e, psi, speed * math.cos(psi) - sway * math.sin(psi), speed * math.sin(psi) + sway * math.cos(psi)
    )


def vessel(oid: str, n: float, e: float, course_deg: float, speed: float, radius: float = 1.5) -> Obstacle:
    c = rad(course_deg)
    return Obstacle(oid, n, e, speed * math.cos(c), speed * math.sin(c), radius)


def labels(enc: Encounter) -> tuple[Situation, Role, str, Side, bool]:
    return enc.situation, enc.role, enc.rule, enc.side, enc.risk


# ---------------------------------------------------------------------------------------- CPA


def test_cpa_of_reciprocal_offset_courses_is_the_lateral_offset():
    cpa, tcpa = cpa_tcpa((0.0, 0.0), (0.2, 0.0), (9.0, 0.3), (-0.1, 0.0))
    assert cpa == pytest.approx(0.3)
    assert tcpa == pytest.approx(30.0)


def test_cpa_with_equal_velocities_is_current_distance_at_tcpa_zero():
    cpa, tcpa = cpa_tcpa((1.0, 1.0), (0.1, 0.2), (4.0, 5.0), (0.1, 0.2))
    assert (cpa, tcpa) == (5.0, 0.0)


def test_cpa_after_closest_approach_is_current_distance_with_negative_tcpa():
    cpa, tcpa = cpa_tcpa((0.0, 0.0), (0.2, 0.0), (-3.0, 4.0), (0.0, 0.0))
    assert cpa == pytest.approx(5.0)
    assert tcpa == pytest.approx(-15.0)


def test_cpa_rejects_non_finite_input():
    with pytest.raises(ValueError, match="non-finite"):
        cpa_tcpa((0.0, math.nan), (0.0, 0.0), (1.0, 1.0), (0.0, 0.0))


finite = st.floats(-20.0, 20.0, allow_nan=False)
speed = st.floats(-0.5, 0.5, allow_nan=False)


@given(finite, finite, speed, speed, finite, finite, speed, speed)
def test_cpa_matches_brute_force_time_sampling(a, b, c, d, e, f, g, h):
    cpa, tcpa = cpa_tcpa((a, b), (c, d), (e, f), (g, h))
    vx, vy = g - c, h - d
    t_end = max(tcpa, 0.0) + 50.0
    n = 4000
    dt = t_end / n
    dists = [math.hypot(e - a + vx * k * dt, f - b + vy * k * dt) for k in range(n + 1)]
    # below REL_SPEED_EPS the vessels count as not moving apart: the distance may drift by |v| t
    drift = math.hypot(vx, vy) * t_end if vx * vx + vy * vy < REL_SPEED_EPS else 0.0
    # the analytic value is the minimum over t >= 0 ...
    assert min(dists) >= cpa - 1e-9 - drift
    # ... and the sampled minimum is within one sampling step of it
    assert min(dists) <= cpa + math.hypot(vx, vy) * dt + 1e-9
    if tcpa > 0.0:
        assert math.hypot(e - a + vx * tcpa, f - b + vy * tcpa) == pytest.approx(cpa, abs=1e-9)
    else:
        assert cpa == pytest.approx(math.hypot(e - a, f - b))


# ------------------------------------------------------------------------------ reference cases


def test_classic_head_on_is_give_way_rule_14():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 8.0, 0.2, 180, 0.1))
    assert labels(enc) == (Situation.HEAD_ON, Role.GIVE_WAY, "Rule 14", Side.AHEAD, True)
    assert enc.cpa_m == pytest.approx(0.2)
    assert enc.tcpa_s == pytest.approx(8.0 / 0.3)
    assert abs(angle_diff(enc.course_difference_rad, math.pi)) < 1e-12


def test_thesis_head_on_scenario_is_head_on():
    # scenario loader example: own from (8, 0) heading south, obstacle at (-2, 0.3) moving north
    enc = assess_one(OwnShip(8.0, 0.0, math.pi, -0.2, 0.0), Obstacle("ts1", -2.0, 0.3, 0.1, 0.0))
    assert (enc.situation, enc.role, enc.risk) == (Situation.HEAD_ON, Role.GIVE_WAY, True)


def test_crossing_from_starboard_is_give_way_rule_15():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 5.0, 5.0, 270, 0.2))
    assert labels(enc) == (Situation.CROSSING, Role.GIVE_WAY, "Rule 15", Side.STARBOARD, True)
    assert enc.relative_bearing_rad == pytest.approx(math.pi / 4)
    assert enc.aspect_rad == pytest.approx(-math.pi / 4)
    assert enc.cpa_m == pytest.approx(0.0, abs=1e-9)
    assert enc.tcpa_s == pytest.approx(25.0)


def test_crossing_from_port_is_stand_on_rule_17():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 5.0, -5.0, 90, 0.2))
    assert labels(enc) == (Situation.CROSSING, Role.STAND_ON, "Rule 17", Side.PORT, True)


def test_overtaking_from_astern_of_the_other_is_give_way_rule_13():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 4.0, 0.3, 0, 0.05))
    assert labels(enc) == (Situation.OVERTAKING, Role.GIVE_WAY, "Rule 13", Side.AHEAD, True)


def test_being_overtaken_is_stand_on():
    enc = assess_one(own_ship(0, 0, 0, 0.05), vessel("a", -4.0, 0.3, 0, 0.2))
    assert labels(enc) == (Situation.OVERTAKEN, Role.STAND_ON, "Rule 17", Side.ASTERN, True)


def test_stationary_obstacle_has_no_situation_but_reports_risk():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("rock", 5.0, 0.0, 0, 0.0))
    assert (enc.situation, enc.role, enc.rule) == (Situation.NONE, Role.NONE, "")
    assert enc.risk
    assert enc.cpa_m == pytest.approx(0.0)


def test_diverging_vessel_has_no_risk_and_no_situation():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 5.0, 5.0, 45, 0.2))
    assert enc.tcpa_s < 0.0
    assert (enc.situation, enc.role, enc.risk) == (Situation.NONE, Role.NONE, False)
    assert enc.cpa_m == pytest.approx(enc.distance_m)


def test_closing_vessel_without_risk_is_labelled_without_role():
    enc = assess_one(own_ship(0, 0, 0, 0.2), vessel("a", 5.0, 8.0, 270, 0.1))
    assert enc.cpa_m > P.safety_distance_m
    assert (enc.situation, enc.role, enc.rule, enc.risk) == (Situation.CROSSING, Role.NONE, "", False)


def test_obstacle_radius_larger_than_safety_distance_sets_the_risk_threshold():
    own = own_ship(0, 0, 0, 0.2)
    small = assess_one(own, vessel("a", 8.0, 4.0, 180, 0.1, radius=1.5))
    big = assess_one(own, vessel("a", 8.0, 4.0, 180, 0.1, radius=5.0))
    assert not small.risk
    assert big.risk


def test_bearing_sectors_use_heading_not_course():
    # own ship crabs: heading north, moving north-east; the other is dead ahead of the bow
    own = own_ship(0, 0, 0, 0.15, sway=0.15)
    enc = assess_one(own, vessel("a", 6.0, 0.0, 180, 0.1))
    assert enc.relative_bearing_rad == pytest.approx(0.0)
    assert enc.side is Side.AHEAD
    assert enc.course_difference_rad == pytest.approx(math.pi * 3 / 4)  # vs the 45 deg course


def test_assess_prunes_by_range_and_keeps_input_order():
    own = own_ship(0, 0, 0, 0.2)
    obs = [
        vessel("far", 30.0, 0.0, 180, 0.1),
        vessel("b", 5.0, -5.0, 90, 0.2),
        vessel("a", 8.0, 0.2, 180, 0.1),
        vessel("edge", 0.0, P.assessment_range_m + 0.01, 0, 0.1),
    ]
    out = assess(own, obs)
    assert [e.obstacle_id for e in out] == ["b", "a"]
    far = assess_one(own, obs[0])
    assert far.situation is Situation.NONE
    assert far.distance_m == pytest.approx(30.0)


def test_assess_rejects_duplicate_ids_and_non_finite_own_state():
    own = own_ship(0, 0, 0, 0.2)
    with pytest.raises(ValueError, match="duplicate"):
        assess(own, [vessel("a", 5, 0, 0, 0.1), vessel("a", 6, 0, 0, 0.1)])
    with pytest.raises(ValueError, match="non-finite"):
        assess(OwnShip(0.0, math.inf, 0.0), [vessel("a", 5, 0, 0, 0.1)])
    with pytest.raises(ValueError, match="previous encounter"):
        assess_one(own, vessel("a", 5, 0, 0, 0.1), previous=assess_one(own, vessel("b", 5, 0, 0, 0.1)))


def test_retyped_blank_encounter_equals_the_dataclass_constructor():
    args = ("a", Situation.CROSSING, Role.GIVE_WAY, "Rule 15", Side.PORT, 1.0, 0.1, 0.2, 0.3, 0.4, 5.0, True)
    assert _EncounterBlank is not None  # the fast path is in use
    made = object.__new__(_EncounterBlank)
    for f, value in zip(dataclasses.fields(Encounter), args, strict=True):
        setattr(made, f.name, value)
    made.__class__ = Encounter
    assert made == Encounter(*args) and hash(made) == hash(Encounter(*args))
    assert type(made) is Encounter
    assert pickle.loads(pickle.dumps(made)) == Encounter(*args)
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.risk = False  # type: ignore[misc]
    own = own_ship(0, 0, 0, 0.2)
    encounters = assess(own, [vessel("a", 5, 0, 180, 0.1), vessel("b", 3, 4, 270, 0.1)])
    assert all(type(e) is Encounter for e in encounters)


def test_params_validate_from_mapping():
    p = from_mapping(EncounterParams, {"head_on_sector_deg": 6.0, "hysteresis_deg": 2.0}, "encounters")
    assert p.head_on_sector_deg == 6.0
    with pytest.raises(ParamError, match=r"encounters\.hysteresis_deg"):
        from_mapping(EncounterParams, {"head_on_sector_deg": 6.0, "hysteresis_deg": 7.0}, "encounters")
    with pytest.raises(ParamError, match=r"encounters\.overtaking_sector_deg"):
        from_mapping(EncounterParams, {"overtaking_sector_deg": 80.0}, "encounters")


# ---------------------------------------------------------------------------- property tests

DEG = math.pi / 180.0


def _near(x: float, marks: tuple[float, ...], tol: float) -> bool:
    return any(abs(x - m) < tol for m in marks)


def _clear_of_boundaries(own: OwnShip, obs: Obstacle) -> bool:
    """True when no label of the scene is within ~1 deg (or a small margin) of a decision boundary."""
    enc = assess_one(own, obs)
    d_safe = max(P.safety_distance_m, obs.radius_m)
    vx = obs.velocity_north_mps - own.velocity_north_mps
    vy = obs.velocity_east_mps - own.velocity_east_mps
    return not (
        _near(abs(enc.relative_bearing_rad), (0.0, HEAD_ON, STERN, math.pi), DEG)
        or _near(abs(enc.aspect_rad), (HEAD_ON, STERN), DEG)
        or _near(abs(angle_diff(enc.course_difference_rad, math.pi)), (RECIP,), DEG)
        or abs(enc.tcpa_s) < 0.05
        or _near(enc.tcpa_s, (P.tcpa_horizon_s,), 0.05)
        or _near(enc.cpa_m, (d_safe,), 1e-3)
        or _near(enc.distance_m, (d_safe, P.assessment_range_m), 1e-3)
        or _near(obs.speed_mps, (P.min_speed_mps,), 1e-3)
        or _near(own.speed_mps, (P.min_speed_mps,), 1e-3)
        or vx * vx + vy * vy < 1e-8
    )


@st.composite
def scenes(draw: st.DrawFn) -> tuple[OwnShip, Obstacle]:
    n, e = draw(finite), draw(finite)
    heading = draw(st.floats(0.0, 360.0))
    u = draw(st.floats(0.0, 0.3))
    sway = draw(st.sampled_from([0.0, 0.0, 0.03]))
    own = own_ship(n, e, heading, u, sway)
    rng = draw(st.floats(0.5, 11.5))
    brg = draw(st.floats(0.0, 360.0))
    course = draw(st.floats(0.0, 360.0))
    uo = draw(st.sampled_from([0.0, draw(st.floats(0.0, 0.3))]))
    obs = vessel("x", n + rng * math.cos(rad(brg)), e + rng * math.sin(rad(brg)), course, uo)
    return own, obs


@st.composite
def collision_courses(draw: st.DrawFn) -> tuple[OwnShip, Obstacle, OwnShip, Obstacle]:
    """Both vessels reach point P at time t_c (CPA = 0); returns the scene and its swap."""
    pn, pe = draw(finite), draw(finite)
    t_c = draw(st.floats(5.0, 40.0))
    c1 = draw(st.floats(0.0, 360.0))
    # half of the cases nearly reciprocal: head-on and fine crossings
    reciprocal = draw(st.booleans())
    c2 = c1 + 180.0 + draw(st.floats(-20.0, 20.0)) if reciprocal else draw(st.floats(0.0, 360.0))
    u1, u2 = draw(st.floats(0.03, 0.3)), draw(st.floats(0.03, 0.3))
    v1 = (u1 * math.cos(rad(c1)), u1 * math.sin(rad(c1)))
    v2 = (u2 * math.cos(rad(c2)), u2 * math.sin(rad(c2)))
    p1 = (pn - v1[0] * t_c, pe - v1[1] * t_c)
    p2 = (pn - v2[0] * t_c, pe - v2[1] * t_c)
    own = OwnShip(p1[0], p1[1], rad(c1), *v1)
    other = Obstacle("x", p2[0], p2[1], *v2)
    own_sw = OwnShip(p2[0], p2[1], rad(c2), *v2)
    other_sw = Obstacle("x", p1[0], p1[1], *v1)
    return own, other, own_sw, other_sw


def _transform(own: OwnShip, obs: Obstacle, phi: float, tn: float, te: float) -> tuple[OwnShip, Obstacle]:
    c, s = math.cos(phi), math.sin(phi)

    def rot(x: float, y: float) -> tuple[float, float]:
        return c * x - s * y, s * x + c * y  # rotation by phi clockwise from north (NED)

    on, oe = rot(own.north_m, own.east_m)
    ovn, ove = rot(own.velocity_north_mps, own.velocity_east_mps)
    bn, be = rot(obs.north_m, obs.east_m)
    bvn, bve = rot(obs.velocity_north_mps, obs.velocity_east_mps)
    return (
        OwnShip(on + tn, oe + te, own.heading_rad + phi, ovn, ove),
        Obstacle(obs.id, bn + tn, be + te, bvn, bve, obs.radius_m),
    )


@settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow]
)
@given(
    st.one_of(scenes(), collision_courses().map(lambda s: (s[0], s[1]))),
    st.floats(-2 * math.pi, 2 * math.pi),
    finite,
    finite,
)
def test_labels_are_invariant_under_rotation_and_translation(scene, phi, tn, te):
    own, obs = scene
    own2, obs2 = _transform(own, obs, phi, tn, te)
    assume(_clear_of_boundaries(own, obs) and _clear_of_boundaries(own2, obs2))
    a, b = assess_one(own, obs), assess_one(own2, obs2)
    assert labels(a) == labels(b)
    assert b.distance_m == pytest.approx(a.distance_m, abs=1e-9)
    assert b.cpa_m == pytest.approx(a.cpa_m, abs=1e-6)
    assert b.tcpa_s == pytest.approx(a.tcpa_s, rel=1e-6, abs=1e-6)
    assert abs(angle_diff(b.relative_bearing_rad, a.relative_bearing_rad)) < 1e-9
    if obs.speed_mps > 1e-6:
        assert abs(angle_diff(b.aspect_rad, a.aspect_rad)) < 1e-6
        assert abs(angle_diff(b.course_difference_rad, a.course_difference_rad)) < 1e-6


SWAPPED_ROLE = {Role.GIVE_WAY: Role.STAND_ON, Role.STAND_ON: Role.GIVE_WAY}
SWAPPED_SITUATION = {
    Situation.HEAD_ON: Situation.HEAD_ON,
    Situation.CROSSING: Situation.CROSSING,
    Situation.OVERTAKING: Situation.OVERTAKEN,
    Situation.OVERTAKEN: Situation.OVERTAKING,
}


@settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow]
)
@given(collision_courses())
def test_swapping_the_vessels_swaps_the_roles(scene):
    own, other, own_sw, other_sw = scene
    assume(_clear_of_boundaries(own, other) and _clear_of_boundaries(own_sw, other_sw))
    a, b = assess_one(own, other), assess_one(own_sw, other_sw)
    assume(a.distance_m <= P.assessment_range_m)
    assert a.risk and b.risk
    assert b.situation is SWAPPED_SITUATION[a.situation]
    if a.situation is Situation.HEAD_ON:
        assert a.role is b.role is Role.GIVE_WAY
    else:
        assert b.role is SWAPPED_ROLE[a.role]
    # each vessel's bearing of the other is the other's aspect of it
    assert abs(angle_diff(a.relative_bearing_rad, b.aspect_rad)) < 1e-9
    assert abs(angle_diff(a.aspect_rad, b.relative_bearing_rad)) < 1e-9


# --------------------------------------------------------------------------- memory: hysteresis


def _reciprocal_at(bearing_deg: float) -> tuple[OwnShip, Obstacle]:
    """Own heading north at 0.05 m/s, the other 10 m away at ``bearing_deg`` heading south at
    0.05 m/s: aspect = bearing, reciprocal courses, TCPA ~ 100 s > horizon, so no risk."""
    b = rad(bearing_deg)
    return own_ship(0, 0, 0, 0.05), vessel("a", 10.0 * math.cos(b), 10.0 * math.sin(b), 180, 0.05)


def test_head_on_label_holds_while_bearing_oscillates_within_the_margin():
    own, obs = _reciprocal_at(P.head_on_sector_deg - 2.0)
    enc = assess_one(own, obs)
    assert (enc.situation, enc.risk) == (Situation.HEAD_ON, False)
    outside = P.head_on_sector_deg + P.hysteresis_deg - 1.0
    assert assess_one(*_reciprocal_at(outside)).situation is Situation.CROSSING  # fresh label
    for brg in [outside, P.head_on_sector_deg - 2.0, outside, -outside, outside] * 3:
        enc = assess_one(*_reciprocal_at(brg), previous=enc)
        assert enc.situation is Situation.HEAD_ON
    enc = assess_one(*_reciprocal_at(P.head_on_sector_deg + P.hysteresis_deg + 1.0), previous=enc)
    assert enc.situation is Situation.CROSSING


def test_crossing_label_becomes_head_on_only_when_deep_inside_the_head_on_sector():
    own, obs = _reciprocal_at(P.head_on_sector_deg + 2.0)
    enc = assess_one(own, obs)
    assert enc.situation is Situation.CROSSING
    inside = P.head_on_sector_deg - P.hysteresis_deg + 1.0
    for brg in [inside, P.head_on_sector_deg + 2.0] * 3:
        enc = assess_one(*_reciprocal_at(brg), previous=enc)
        assert enc.situation is Situation.CROSSING
    enc = assess_one(*_reciprocal_at(P.head_on_sector_deg - P.hysteresis_deg - 1.0), previous=enc)
    assert enc.situation is Situation.HEAD_ON


def _from_abaft(aspect_deg: float) -> tuple[OwnShip, Obstacle]:
    """Own heading north at 0.1 m/s; the other 8 m dead ahead moving at 0.025 m/s on course
    180 - aspect, so own ship is at ``aspect_deg`` from its bow. TCPA > horizon: no risk."""
    return own_ship(0, 0, 0, 0.1), vessel("a", 8.0, 0.0, 180.0 - aspect_deg, 0.025)


def test_overtaking_label_holds_across_the_abaft_the_beam_boundary():
    enc = assess_one(*_from_abaft(P.overtaking_sector_deg + 2.0))
    assert (enc.situation, enc.risk) == (Situation.OVERTAKING, False)
    inside = P.overtaking_sector_deg - P.hysteresis_deg + 1.0
    assert assess_one(*_from_abaft(inside)).situation is Situation.CROSSING
    for asp in [inside, P.overtaking_sector_deg + 2.0] * 3:
        enc = assess_one(*_from_abaft(asp), previous=enc)
        assert enc.situation is Situation.OVERTAKING
    enc = assess_one(*_from_abaft(P.overtaking_sector_deg - P.hysteresis_deg - 1.0), previous=enc)
    assert enc.situation is Situation.CROSSING


def test_assess_uses_previous_encounters_by_obstacle_id():
    own, obs = _reciprocal_at(P.head_on_sector_deg - 2.0)
    first = {e.obstacle_id: e for e in assess(own, [obs])}
    own2, obs2 = _reciprocal_at(P.head_on_sector_deg + 1.0)
    assert assess(own2, [obs2])[0].situation is Situation.CROSSING
    assert assess(own2, [obs2], previous=first)[0].situation is Situation.HEAD_ON


# ------------------------------------------------------------------------ memory: sticky label


def test_established_encounter_is_sticky_until_past_and_clear():
    own = own_ship(0, 0, 0, 0.2)
    other = vessel("a", 5.0, 5.0, 270, 0.2)
    enc = assess_one(own, other)
    assert (enc.situation, enc.role) == (Situation.CROSSING, Role.GIVE_WAY)
    # own ship turns hard to starboard: the other is now on the port bow, the CPA opens up,
    # yet the vessels are still closing -> the established give-way crossing is kept
    turned = own_ship(1.0, 0.5, 80, 0.2)
    later = other.predicted(5.0)
    enc = assess_one(turned, later, previous=enc)
    assert enc.relative_bearing_rad < 0.0
    assert enc.tcpa_s > 0.0
    assert (enc.situation, enc.role, enc.rule) == (Situation.CROSSING, Role.GIVE_WAY, "Rule 15")
    fresh = assess_one(turned, later)
    assert fresh.role is not Role.GIVE_WAY
    # once opening and beyond the safety distance: released
    past = own_ship(1.0, 9.0, 80, 0.2)
    enc = assess_one(past, other.predicted(40.0), previous=enc)
    assert enc.tcpa_s < 0.0 and enc.distance_m > P.safety_distance_m
    assert (enc.situation, enc.role) == (Situation.NONE, Role.NONE)


def test_established_encounter_stays_while_inside_the_safety_distance_even_if_opening():
    own = own_ship(0, 0, 0, 0.2)
    enc = assess_one(own, vessel("a", 8.0, 0.2, 180, 0.1))
    assert enc.role is Role.GIVE_WAY
    alongside = assess_one(own_ship(4.0, -0.5, 10, 0.2), vessel("a", 3.5, 1.0, 180, 0.1), previous=enc)
    assert alongside.tcpa_s < 0.0 and alongside.distance_m < P.safety_distance_m
    assert (alongside.situation, alongside.role) == (Situation.HEAD_ON, Role.GIVE_WAY)


def test_sticky_label_ends_when_the_obstacle_stops():
    own = own_ship(0, 0, 0, 0.2)
    enc = assess_one(own, vessel("a", 8.0, 0.2, 180, 0.1))
    stopped = assess_one(own, vessel("a", 7.0, 0.2, 180, 0.0), previous=enc)
    assert (stopped.situation, stopped.role) == (Situation.NONE, Role.NONE)


def test_overtaking_stays_overtaking_until_own_ship_is_past_and_clear_ahead_rule_13d():
    # own ship (0.2 m/s, north) comes up from dead astern of a 0.06 m/s vessel: overtaking
    enc = assess_one(own_ship(0.0, 0.0, 0, 0.2), vessel("a", 4.0, 0.0, 0, 0.06))
    assert (enc.situation, enc.role, enc.rule) == (Situation.OVERTAKING, Role.GIVE_WAY, "Rule 13")
    # a wide pass: abeam at 6 m, the range opening, own ship turning back towards the other's
    # track - a fresh assessment calls it a crossing, Rule 13(d) keeps it an overtaking
    other = vessel("a", 10.0, 0.0, 0, 0.06)
    abeam = own_ship(10.2, -6.0, 45, 0.2)
    fresh = assess_one(abeam, other)
    assert fresh.situation is Situation.CROSSING
    kept = assess_one(abeam, other, previous=enc)
    assert kept.distance_m > P.overtaking_clear_m  # opening and far: the old rule released it here
    assert (kept.situation, kept.role, kept.rule) == (Situation.OVERTAKING, Role.GIVE_WAY, "Rule 13")
    # own ship ahead along the other's course, but by less than overtaking_clear_m: still kept
    ahead = own_ship(14.0, -3.0, 0, 0.2)
    kept = assess_one(ahead, other, previous=kept)
    assert kept.tcpa_s < 0.0 and kept.distance_m > P.safety_distance_m
    assert kept.situation is Situation.OVERTAKING
    # finally past and clear: overtaking_clear_m ahead along its course and opening
    clear = own_ship(16.0, -3.0, 0, 0.2)
    done = assess_one(clear, other, previous=kept)
    assert done.tcpa_s < 0.0
    assert (done.situation, done.role) == (Situation.NONE, Role.NONE)


def test_overtaken_stays_overtaken_until_the_other_is_past_and_clear_ahead():
    enc = assess_one(own_ship(4.0, 0.0, 0, 0.06), vessel("a", 0.0, 0.0, 0, 0.2))
    assert (enc.situation, enc.role) == (Situation.OVERTAKEN, Role.STAND_ON)
    abeam = assess_one(own_ship(10.0, 0.0, 0, 0.06), vessel("a", 10.2, -6.0, 45, 0.2), previous=enc)
    assert abeam.situation is Situation.OVERTAKEN
    done = assess_one(own_ship(10.0, 0.0, 0, 0.06), vessel("a", 16.0, -3.0, 0, 0.2), previous=abeam)
    assert (done.situation, done.role) == (Situation.NONE, Role.NONE)
