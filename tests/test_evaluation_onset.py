"""Entry criteria at their boundaries, the onset, the onset course as reference, past and clear."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from guidance_service.evaluation import FULL_SCALE
from guidance_service.evaluation.onset import classify
from tests.evaluation_scenes import T_END, check, crossing_from_port, head_on_target, one, own, target

P = FULL_SCALE
r = math.radians


@pytest.mark.parametrize(
    ("beta", "alpha", "u_os", "u_ts", "want"),
    [
        (12.9, -12.9, 6.0, 6.0, ("head_on", "give_way")),
        (-12.9, 12.9, 6.0, 6.0, ("head_on", "give_way")),
        (13.0, 0.0, 6.0, 6.0, ("crossing", "give_way")),  # |beta| < 13 is head-on, 13 is not
        (-13.0, 0.0, 6.0, 6.0, ("crossing", "stand_on")),
        (0.0, 13.0, 6.0, 6.0, ("crossing", "give_way")),  # dead ahead, not reciprocal
        # overtaking: own ship more than 22.5 deg abaft the target's beam (|alpha| >= 112.5)
        (10.0, 112.5, 6.0, 3.0, ("overtaking", "overtaking")),
        (10.0, -112.5, 6.0, 3.0, ("overtaking", "overtaking")),
        (10.0, 112.4, 6.0, 3.0, ("crossing", "give_way")),
        (44.9, 180.0, 6.0, 3.0, ("overtaking", "overtaking")),
        (45.0, 180.0, 6.0, 3.0, ("crossing", "give_way")),
        (10.0, 180.0, 3.0, 3.0, ("crossing", "give_way")),  # not faster: not overtaking
        # overtaken: the mirror image
        (-112.5, 10.0, 3.0, 6.0, ("overtaken", "overtaken")),
        (180.0, -44.9, 3.0, 6.0, ("overtaken", "overtaken")),
        (-112.4, 10.0, 3.0, 6.0, ("crossing", "stand_on")),
        # crossing sectors end at 112.5 deg
        (112.5, 90.0, 6.0, 6.0, ("crossing", "give_way")),
        (112.6, 90.0, 6.0, 6.0, ("none", "none")),
        (-112.5, -90.0, 6.0, 6.0, ("crossing", "stand_on")),
        (-112.6, -90.0, 6.0, 6.0, ("none", "none")),
    ],
)
def test_entry_criteria_at_their_boundaries(beta, alpha, u_os, u_ts, want):
    assert classify(r(beta), r(alpha), u_os, u_ts, P) == want


def test_head_on_sector_is_a_parameter():
    wide = dataclasses.replace(P, head_on_deg=22.5)  # SB-MPC's value
    assert classify(r(20.0), r(-20.0), 6.0, 6.0, P) == ("crossing", "give_way")
    assert classify(r(20.0), r(-20.0), 6.0, 6.0, wide) == ("head_on", "give_way")


def test_onset_is_the_first_risk_of_collision_and_its_course_is_the_reference():
    """Own ship steers 45 deg for 100 s, then north into a head-on whose risk appears later
    (the target enters the 13 km range at t = 265 s). It never alters after the onset: C2 must
    fail with ~0 deg although it is 45 deg off its initial course."""
    p = dataclasses.replace(P, risk_range_m=13000.0)
    o = own((0.0, 0.0), [(0.0, 45.0, 6.0), (100.0, 0.0, 6.0)], 2500.0)
    e0 = 600.0 * math.sin(math.radians(45.0))
    tg = target("ho", (16000.0, e0), [(0.0, 180.0, 6.0)], 2500.0)
    res = one(o, tg, p)
    assert res.situation == "head_on"
    assert res.onset_t_s == pytest.approx(265.0)
    c2 = check(res, "C2")
    assert not c2.passed and c2.value == pytest.approx(0.0, abs=1e-6)
    # ... and an alteration made after the onset counts from the onset course
    o2 = own((0.0, 0.0), [(0.0, 45.0, 6.0), (100.0, 0.0, 6.0), (400.0, 35.0, 6.0)], 2500.0)
    c2b = check(one(o2, tg, p), "C2")
    assert c2b.passed and c2b.value == pytest.approx(35.0)


def test_no_risk_no_encounter():
    far = head_on_target(east_m=1500.0)  # passes 1.5 km off: CPA above risk_cpa_m
    res = one(own((0.0, 0.0), [(0.0, 0.0, 6.0)], T_END), far)
    assert (res.situation, res.role, res.onset_t_s) == ("none", "none", None)
    assert [c.name for c in res.checks] == ["C1"] and res.passed


def test_a_stationary_target_is_an_obstacle_not_an_encounter():
    parked = target("moored", (6000.0, 0.0), [(0.0, 0.0, 0.0)], T_END)
    res = one(own((0.0, 0.0), [(0.0, 0.0, 6.0)], T_END), parked)
    assert res.situation == "none" and not check(res, "C1").passed  # runs it down: C1 still judges


def test_situation_is_the_one_at_onset_even_when_the_geometry_changes_later():
    res = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (300.0, 60.0, 6.0)], T_END), crossing_from_port())
    assert (res.situation, res.role, res.onset_t_s) == ("crossing", "stand_on", 0.0)


def test_past_and_clear_ends_the_head_on_duty_a_return_to_port_after_it_is_compliant():
    """Starboard 40 deg at t = 100 s; back to port of the original course (-30 deg) either well
    after the target is past and clear (CPA 1000 s, past and clear 1015 s) or before the CPA
    (which then comes later and closer): C4a fails only for the latter."""
    tg = head_on_target()
    after = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 40.0, 6.0), (1300.0, -30.0, 6.0)], T_END), tg)
    before = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 40.0, 6.0), (950.0, -30.0, 6.0)], T_END), tg)
    note = check(after, "C4a").note
    t_pc = float(note.split("past and clear at t = ")[1].split(" s")[0])
    assert after.cpa_t_s == 1000.0 and 1000.0 < t_pc < 1300.0
    assert check(after, "C4a").passed
    assert not check(before, "C4a").passed and check(before, "C4a").value == pytest.approx(-30.0)


def test_past_and_clear_needs_an_opening_range_and_the_target_abaft_the_beam():
    from guidance_service.evaluation.onset import Relative, past_and_clear_index

    d = np.array([5.0, 4.0, 3.0, 3.5, 4.0, 5.0])
    beta = np.radians([0.0, 20.0, 90.0, 100.0, 113.0, 150.0])
    z = np.zeros(6)
    rel = Relative(d, beta, z, z, z, z, z)
    assert past_and_clear_index(rel, 2, P) == 4
    assert past_and_clear_index(rel._replace(distance_m=np.array([5.0, 4, 3, 2.5, 2.0, 1.9])), 2, P) == 5


def test_an_encounter_from_t0_is_judged_against_the_initial_heading_of_a_vessel_getting_under_way():
    """Basin scale: own ship starts from rest heading south and turns 40 deg to starboard while
    still accelerating (before it is under way). The reference is its initial heading, so the
    turn counts for C2 (a reference taken once under way would see no alteration)."""
    from guidance_service.evaluation import EvaluationParams

    segs = [(0.0, 180.0, 0.02), (2.0, 180.0, 0.06), (4.0, 220.0, 0.1), (6.0, 220.0, 0.15), (8.0, 220.0, 0.2)]
    o = own((8.0, 0.0), segs, 90.0, dt=0.1)
    tg = target("ts1", (-8.0, 0.0), [(0.0, 0.0, 0.2)], 90.0, radius_m=1.5, dt=0.1)
    res = one(o, tg, EvaluationParams())
    assert (res.situation, res.onset_t_s) == ("head_on", 0.0)
    c2 = check(res, "C2")
    assert c2.passed and c2.value == pytest.approx(40.0, abs=0.5)


def test_an_encounter_from_t0_is_judged_against_the_initial_course_of_a_vessel_under_way_at_t0():
    """Basin scale: own ship is under way at 0.2 m/s heading south from t = 0 (the DNV encounter
    set's start) and turns 40 deg to starboard at t = 2 s, before a full 10 s course window. The
    reference is its course at t = 0, so the turn counts for C2; one taken at the first full window
    (t = 10 s, after the turn) would see almost none. Holding course instead fails C2 with ~0 deg."""
    from guidance_service.evaluation import EvaluationParams

    tg = target("ts1", (-8.0, 0.0), [(0.0, 0.0, 0.2)], 90.0, radius_m=1.5, dt=0.1)
    p = EvaluationParams()
    turned = one(own((8.0, 0.0), [(0.0, 180.0, 0.2), (2.0, 220.0, 0.2)], 90.0, dt=0.1), tg, p)
    assert (turned.situation, turned.onset_t_s) == ("head_on", 0.0)
    c2 = check(turned, "C2")
    assert c2.passed and c2.value == pytest.approx(40.0, abs=0.5)
    held = one(own((8.0, 0.0), [(0.0, 180.0, 0.2)], 90.0, dt=0.1), tg, p)
    assert not check(held, "C2").passed and check(held, "C2").value == pytest.approx(0.0, abs=0.5)
