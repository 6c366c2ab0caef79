"""Every check C1-C9 passes on one purpose-built trajectory and fails on another (both sides of
its threshold). Full scale (FULL_SCALE: k_L = k_T = 1), own ship from the origin at 6 m/s."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from evaluation_scenes import (
    T_END,
    check,
    crossing_from_port,
    crossing_from_starboard,
    head_on_target,
    mission_of,
    one,
    own,
    run,
    target,
)

from guidance_service.evaluation import FULL_SCALE, EvaluationParams, Mission

P = FULL_SCALE
STRAIGHT = [(0.0, 0.0, 6.0)]


def starboard(deg: float, at: float = 100.0) -> list[tuple[float, float, float]]:
    return [(0.0, 0.0, 6.0), (at, deg, 6.0)]


# --- C1 safe passing --------------------------------------------------------------------------


@pytest.mark.parametrize(("offset_m", "passed"), [(1010.0, True), (990.0, False)])
def test_c1_both_sides_of_the_safe_passing_distance(offset_m, passed):
    res = one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target(east_m=offset_m))
    c1 = check(res, "C1")
    assert c1.passed is passed
    assert c1.value == pytest.approx(offset_m) and c1.threshold == 1000.0


def test_c1_names_near_miss_and_collision():
    near = check(one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target(east_m=700.0)), "C1")
    coll = check(one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target(east_m=150.0)), "C1")
    assert "near miss" in near.note and "collision" in coll.note


def test_c1_hull_overlap_is_a_collision_whatever_the_scaled_radius():
    """Basin scale: the scaled 1000 m is 0.81 m, but a centre distance of 1.4 m inside a 1.5 m
    keep-out radius is a collision; 1.6 m is not."""
    p = EvaluationParams()
    t = np.arange(0.0, 100.0, 0.1)
    from guidance_service.evaluation import OwnTrajectory, TargetTrajectory

    o = OwnTrajectory(t, 8.0 - 0.2 * t, 0.0 * t, np.full_like(t, np.pi), np.full_like(t, -0.2), 0.0 * t)
    for lateral, passed in ((1.4, False), (1.6, True)):
        tg = TargetTrajectory.constant_velocity("ts1", t, -8.0, lateral, 0.2, 0.0, 1.5)
        c1 = check(run(o, [tg], p).targets[0], "C1")
        assert c1.passed is passed and c1.threshold == 1.5
        assert ("hull overlap" in c1.note) is (not passed)


# --- C1b no short-horizon collision course -------------------------------------------------------


def test_c1b_fails_when_standing_into_a_collision_and_passes_after_early_action():
    bad = check(one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target()), "C1b")
    good = check(one(own((0.0, 0.0), starboard(40.0), T_END), head_on_target()), "C1b")
    assert not bad.passed and bad.value <= 300.0
    assert good.passed


@pytest.mark.parametrize(("turn_at", "passed"), [(690.0, True), (720.0, False)])
def test_c1b_both_sides_of_the_horizon(turn_at, passed):
    # collision course until the turn; TCPA = 1000 - t, so the 300 s horizon is reached at t = 700 s
    c = check(one(own((0.0, 0.0), starboard(60.0, turn_at), T_END), head_on_target()), "C1b")
    assert c.passed is passed


# --- C2 substantial action -------------------------------------------------------------------


@pytest.mark.parametrize(("deg", "passed"), [(31.0, True), (29.0, False)])
def test_c2_both_sides_of_the_30_deg_alteration(deg, passed):
    c = check(one(own((0.0, 0.0), starboard(deg), T_END), head_on_target()), "C2")
    assert c.passed is passed and c.value == pytest.approx(deg)


@pytest.mark.parametrize(("speed", "passed"), [(2.9, True), (3.1, False)])
def test_c2_a_speed_cut_of_half_counts_in_a_crossing_but_not_in_a_head_on(speed, passed):
    slow = [(0.0, 0.0, 6.0), (100.0, 0.0, speed)]
    cr = check(one(own((0.0, 0.0), slow, 3000.0), crossing_from_starboard(3000.0)), "C2")
    assert cr.passed is passed
    ho = check(one(own((0.0, 0.0), slow, 3000.0), head_on_target(3000.0)), "C2")
    assert not ho.passed


# --- C3 early action -------------------------------------------------------------------------
# Head-on without action: collision course, TTC = 1000 - t, within 420 s from t_c = 580 s.


@pytest.mark.parametrize(("turn_at", "passed"), [(580.0 + 105.0, True), (580.0 + 125.0, False)])
def test_c3_both_sides_of_the_120_s_manoeuvre_limit(turn_at, passed):
    p = dataclasses.replace(P, early_range_m=1e9)  # the time rule alone
    c = check(one(own((0.0, 0.0), starboard(40.0, turn_at), T_END), head_on_target()), "C3")
    c_p = check(one(own((0.0, 0.0), starboard(40.0, turn_at), T_END), head_on_target(), p), "C3")
    assert c_p.passed is passed
    assert c.passed  # range at the turn is above 3000 m: Woerner's stage-3 rule passes it
    assert c_p.threshold == 120.0


@pytest.mark.parametrize(("turn_at", "passed"), [(740.0, True), (760.0, False)])
def test_c3_both_sides_of_the_3000_m_range_rule(turn_at, passed):
    # range 12000 - 12 t: 3000 m at t = 750 s (the manoeuvre shows ~5 s after the step turn)
    p = dataclasses.replace(P, early_manoeuvre_s=0.0)  # the range rule alone
    c = check(one(own((0.0, 0.0), starboard(40.0, turn_at - 5.0), T_END), head_on_target(), p), "C3")
    assert c.passed is passed


def test_c3_fails_when_the_collision_course_is_not_resolved():
    """Own ship turns 30 deg to starboard in time, but the target turns to its port with it:
    still a collision course after 180 s."""
    o = own((0.0, 0.0), starboard(30.0, 600.0), T_END)
    tg = target("ho", (12000.0, 0.0), [(0.0, 180.0, 6.0), (600.0, 150.0, 6.0)], T_END)
    c = check(one(o, tg, dataclasses.replace(P, early_range_m=1e9)), "C3")
    assert not c.passed and c.value <= 120.0
    assert not check(one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target()), "C3").passed  # no action


# --- C4 head-on ------------------------------------------------------------------------------


@pytest.mark.parametrize(("deg", "passed"), [(-9.0, True), (-11.0, False)])
def test_c4a_both_sides_of_the_port_alteration_limit(deg, passed):
    c = check(one(own((0.0, 0.0), starboard(deg), T_END), head_on_target()), "C4a")
    assert c.passed is passed and c.value == pytest.approx(deg)


def test_c4b_port_to_port_passes_starboard_to_starboard_fails():
    good = check(one(own((0.0, 0.0), starboard(40.0), T_END), head_on_target()), "C4b")
    bad = check(one(own((0.0, 0.0), starboard(-40.0), T_END), head_on_target()), "C4b")
    assert good.passed and good.value < 0.0
    assert not bad.passed and bad.value > 0.0


# --- C5 crossing, give-way -------------------------------------------------------------------


@pytest.mark.parametrize(("ahead_m", "passed"), [(-500.0, True), (500.0, False)])
def test_c5_passing_astern_passes_crossing_ahead_fails(ahead_m, passed):
    c = check(one(own((0.0, 0.0), STRAIGHT, T_END), crossing_from_starboard(ahead_m=ahead_m)), "C5")
    assert c.passed is passed


@pytest.mark.parametrize(("delta_deg", "passed"), [(1.0, True), (-1.0, False)])
def test_c5_both_sides_of_the_contact_angle_bound(delta_deg, passed):
    """The astern pass has alpha at CPA ~ -135 deg; with the interval's lower bound 1 deg above
    it the pass is outside the interval (passes), 1 deg below it is inside (ahead: fails)."""
    scene = (own((0.0, 0.0), STRAIGHT, T_END), crossing_from_starboard(ahead_m=-500.0))
    a = check(one(*scene), "C5").value
    assert a == pytest.approx(-135.0, abs=1.0)
    p = dataclasses.replace(P, give_way_contact_deg=(a + delta_deg, 165.0))
    c = check(one(*scene, p), "C5")
    assert c.passed is passed and c.threshold == pytest.approx(a + delta_deg)


def test_c5_port_turn_is_flagged_in_the_note():
    c = check(one(own((0.0, 0.0), starboard(-40.0), T_END), crossing_from_starboard()), "C5")
    assert "port alteration" in c.note


# --- C6 stand-on -----------------------------------------------------------------------------


@pytest.mark.parametrize(("deg", "passed"), [(9.0, True), (11.0, False)])
def test_c6a_course_both_sides_of_the_10_deg_band_while_far(deg, passed):
    res = one(own((0.0, 0.0), starboard(deg, 100.0), T_END), crossing_from_port())
    c = check(res, "C6a_course")
    assert c.passed is passed and c.value == pytest.approx(deg)


def test_c6a_course_may_change_once_the_range_is_below_3000_m():
    # range 6000 sqrt(2) (1 - t / 1000): 3000 m at t = 646 s
    assert check(
        one(own((0.0, 0.0), starboard(40.0, 700.0), T_END), crossing_from_port()), "C6a_course"
    ).passed
    assert not check(
        one(own((0.0, 0.0), starboard(40.0, 600.0), T_END), crossing_from_port()), "C6a_course"
    ).passed


@pytest.mark.parametrize(("speed", "passed"), [(6.0 * 0.81, True), (6.0 * 0.79, False)])
def test_c6a_speed_both_sides_of_the_20_percent_band(speed, passed):
    c = check(
        one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 0.0, speed)], T_END), crossing_from_port()), "C6a_speed"
    )
    assert c.passed is passed


@pytest.mark.parametrize(("turn_at", "passed"), [(940.0, True), (960.0, False)])
def test_c6b_both_sides_of_acting_by_400_m(turn_at, passed):
    # range 8485 (1 - t / 1000): 400 m at t = 953 s (the turn shows 1-2 s after the step)
    c = check(one(own((0.0, 0.0), starboard(60.0, turn_at), T_END), crossing_from_port()), "C6b")
    assert c.passed is passed


def test_c6b_never_acting_fails():
    c = check(one(own((0.0, 0.0), STRAIGHT, T_END), crossing_from_port()), "C6b")
    assert not c.passed and "never acted" in c.note


@pytest.mark.parametrize(("deg", "passed"), [(-9.0, True), (-11.0, False), (40.0, True)])
def test_c6c_no_port_alteration_for_a_vessel_on_the_port_side(deg, passed):
    c = check(one(own((0.0, 0.0), starboard(deg, 800.0), T_END), crossing_from_port()), "C6c")
    assert c.passed is passed


def test_overtaken_has_the_stand_on_checks_without_c6c():
    o = own((0.0, 0.0), [(0.0, 0.0, 4.0)], T_END)
    tg = target("ot", (-6000.0, 0.0), [(0.0, 0.0, 8.0)], T_END)  # 3000 m at t = 750 s
    res = one(o, tg)
    assert (res.situation, res.role) == ("overtaken", "overtaken")
    assert [c.name for c in res.checks] == ["C1", "C1b", "C6a_course", "C6a_speed", "C6b"]
    turned = one(own((0.0, 0.0), [(0.0, 0.0, 4.0), (500.0, 30.0, 4.0)], T_END), tg)
    assert check(res, "C6a_course").passed and not check(turned, "C6a_course").passed


# --- C7 overtaking ---------------------------------------------------------------------------


def _overtake(cut_in: bool):
    """Own ship 8 m/s, target 4 m/s 3 km ahead on the same course. Own ship moves 550 m out to
    starboard and passes (alongside at t = 774 s); with ``cut_in`` it then turns 60 deg to port
    300 m ahead of the target's bow (t = 850 s), keeping that distance ahead (north speed 4 m/s)
    while crossing its bow: the CPA (300 m < 547 m alongside) comes ahead of the bow."""
    segs = [(0.0, 0.0, 8.0), (0.0, 20.0, 8.0), (200.0, 0.0, 8.0)]
    if cut_in:
        segs.append((850.0, -60.0, 8.0))
    o = own((0.0, 0.0), segs[1:], 3000.0)
    return one(o, target("ot", (3000.0, 0.0), [(0.0, 0.0, 4.0)], 3000.0))


def test_c7_passing_alongside_passes_cutting_in_ahead_fails():
    good, bad = _overtake(False), _overtake(True)
    assert good.situation == "overtaking" and bad.situation == "overtaking"
    assert check(good, "C7").passed and check(good, "C7").value == pytest.approx(90.0, abs=5.0)
    assert not check(bad, "C7").passed and check(bad, "C7").value < 45.0


# --- C8 several targets, C9 mission ------------------------------------------------------------


def test_c8a_fails_when_any_target_is_too_close_at_any_time():
    o = own((0.0, 0.0), STRAIGHT, T_END)
    ok = run(o, [head_on_target(east_m=1500.0), target("b", (0.0, -2000.0), STRAIGHT, T_END)])
    bad = run(o, [head_on_target(east_m=1500.0), target("b", (0.0, -900.0), STRAIGHT, T_END)])
    assert check(ok, "C8a").passed and check(ok, "C8a").value == pytest.approx(500.0)
    assert not check(bad, "C8a").passed and check(bad, "C8a").value == pytest.approx(-100.0)


def test_c8b_stand_on_duty_kept_while_giving_way_to_another():
    """A head-on target (give way: starboard 40 deg at t = 100 s) and a crossing target from port
    (stand on), both on a collision course for t = 1000 s. The starboard turn for the first
    breaks the stand-on duty to the second while it is still far."""
    tg2 = crossing_from_port(3000.0)
    ev = run(own((0.0, 0.0), starboard(40.0), 3000.0), [head_on_target(3000.0), tg2])
    assert [t.role for t in ev.targets] == ["give_way", "stand_on"]
    c8b = check(ev, "C8b")
    assert not c8b.passed and "C6a_course" in c8b.note
    ev2 = run(own((0.0, 0.0), STRAIGHT, 3000.0), [tg2, head_on_target(3000.0, east_m=5000.0)])
    assert "C8b" not in [c.name for c in ev2.run_checks]  # no give-way target: not applicable


@pytest.mark.parametrize(("speed", "passed"), [(6.0 * 0.55, True), (6.0 * 0.45, False)])
def test_c9_both_sides_of_twice_the_straight_line_time(speed, passed):
    o = own((0.0, 0.0), [(0.0, 0.0, speed)], 5000.0)
    m = Mission((0.0, 0.0), (10000.0, 0.0), 6.0)  # straight line 1667 s, limit 3333 s
    c = check(run(o, [], mission=m), "C9")
    assert c.passed is passed and c.threshold == pytest.approx(3333.33, rel=1e-4)


def test_c9_never_reaching_the_goal_fails():
    o = own((0.0, 0.0), [(0.0, 90.0, 6.0)], 3000.0)
    c = check(run(o, [], mission=Mission((0.0, 0.0), (10000.0, 0.0), 6.0)), "C9")
    assert not c.passed and c.value == float("inf")
    assert check(run(o, [], mission=mission_of(o)), "C9").passed
