"""The whole evaluation: which checks apply, the verdict, invariance of the scene, bad input.
Also the scenarios of the former post-run verdict, re-expressed at full scale."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.evaluation import (
    FULL_SCALE,
    Evaluation,
    Mission,
    OwnTrajectory,
    TargetTrajectory,
)
from tests.evaluation_scenes import (
    T_END,
    TargetResult,
    check,
    crossing_from_port,
    crossing_from_starboard,
    head_on_target,
    legs,
    one,
    own,
    run,
    target,
)

STRAIGHT = [(0.0, 0.0, 6.0)]


def test_checks_that_apply_per_situation():
    names = lambda r: [c.name for c in r.checks]  # noqa: E731
    ho = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 40.0, 6.0)], T_END), head_on_target())
    cr = one(own((0.0, 0.0), STRAIGHT, T_END), crossing_from_starboard(ahead_m=-500.0))
    so = one(own((0.0, 0.0), STRAIGHT, T_END), crossing_from_port())
    assert names(ho) == ["C1", "C1b", "C2", "C3", "C4a", "C4b"]
    assert names(cr) == ["C1", "C1b", "C2", "C3", "C5"]
    assert names(so) == ["C1", "C1b", "C6a_course", "C6a_speed", "C6b", "C6c"]


def test_a_good_head_on_is_compliant_and_any_failing_check_makes_the_run_non_compliant():
    o = own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 40.0, 6.0)], T_END)
    good = run(o, [head_on_target()])
    assert good.compliant and good.targets[0].passed and not good.targets[0].failures
    m_far = Mission((0.0, 0.0), (-50000.0, 0.0), 6.0)  # never reached: only C9 fails
    bad = run(o, [head_on_target()], mission=m_far)
    assert bad.targets[0].passed and not bad.compliant
    assert [c.name for c in bad.run_checks if not c.passed] == ["C9"]


def test_evaluation_reports_the_scale_it_judged_at():
    ev = run(own((0.0, 0.0), STRAIGHT, 100.0), [], FULL_SCALE.scaled(1e-3, 0.02))
    assert isinstance(ev, Evaluation) and (ev.length_scale, ev.time_scale) == (1e-3, 0.02)


def test_duplicate_target_ids_are_rejected():
    o = own((0.0, 0.0), STRAIGHT, 100.0)
    tg = target("x", (5000.0, 0.0), STRAIGHT, 100.0)
    with pytest.raises(ValueError, match="unique"):
        run(o, [tg, tg])


def test_targets_sampled_at_other_times_are_interpolated():
    o = own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 40.0, 6.0)], T_END)
    coarse = head_on_target(dt=10.0)
    a, b = one(o, head_on_target()), one(o, coarse)
    assert [(c.name, c.passed) for c in a.checks] == [(c.name, c.passed) for c in b.checks]
    assert a.min_distance_m == pytest.approx(b.min_distance_m, rel=1e-6)


def _transform(o: OwnTrajectory, tgs, theta: float, dn: float, de: float, k_l: float = 1.0, k_t: float = 1.0):
    c, s = math.cos(theta), math.sin(theta)

    def rot(n, e):
        return c * n - s * e, s * n + c * e

    def pos(n, e):
        rn, re = rot(n, e)
        return k_l * rn + dn, k_l * re + de

    k_v = k_l / k_t
    on, oe = pos(o.north_m, o.east_m)
    ovn, ove = rot(o.velocity_north_mps, o.velocity_east_mps)
    o2 = OwnTrajectory(k_t * o.t_s, on, oe, o.heading_rad + theta, k_v * ovn, k_v * ove)
    out = []
    for tg in tgs:
        tn, te = pos(tg.north_m, tg.east_m)
        vn, ve = rot(tg.velocity_north_mps, tg.velocity_east_mps)
        out.append(TargetTrajectory(tg.id, k_t * tg.t_s, tn, te, k_v * vn, k_v * ve, k_l * tg.radius_m))
    return o2, out


def _scene(turn_deg: float, turn_at: float):
    """Three targets, nudged off exact sample coincidences (a threshold met exactly at a sample
    would flip with the rounding of the rotation)."""
    o = own((0.0, 0.0), [(0.0, 0.0, 6.0), (turn_at, turn_deg, 6.0)], T_END)
    return o, [
        target("ho", (12003.0, 7.0), [(0.0, 180.0, 6.0)], T_END),
        target("cp", (6004.0, -6003.0), [(0.0, 90.0, 6.0)], T_END),
        target("ot", (-6000.0, 300.0), [(0.0, 0.0, 9.0)], T_END),
    ]


def _summary(ev: Evaluation):
    return [(t.id, t.situation, t.role, [(c.name, c.passed) for c in t.checks]) for t in ev.targets] + [
        [(c.name, c.passed) for c in ev.run_checks]
    ]


@settings(max_examples=25, deadline=None)
@given(
    turn_deg=st.sampled_from([-40.0, -20.0, 15.0, 35.0, 60.0]),
    turn_at=st.sampled_from([100.0, 500.0, 800.0]),
    theta=st.floats(-math.pi, math.pi),
    dn=st.floats(-1e5, 1e5),
    de=st.floats(-1e5, 1e5),
)
def test_the_evaluation_is_invariant_under_rotation_and_translation_of_the_scene(
    turn_deg, turn_at, theta, dn, de
):
    o, tgs = _scene(turn_deg, turn_at)
    m = Mission((0.0, 0.0), (float(o.north_m[-1]), float(o.east_m[-1])), 6.0)
    ref = run(o, tgs, mission=m)
    o2, tgs2 = _transform(o, tgs, theta, dn, de)
    g = (float(o2.north_m[-1]), float(o2.east_m[-1]))
    moved = run(o2, tgs2, mission=Mission((float(o2.north_m[0]), float(o2.east_m[0])), g, 6.0))
    assert _summary(moved) == _summary(ref)
    for a, b in zip(ref.targets, moved.targets, strict=True):
        assert b.min_distance_m == pytest.approx(a.min_distance_m, rel=1e-6, abs=1e-6)
        for ca, cb in zip(a.checks, b.checks, strict=True):
            if math.isfinite(ca.value):
                assert cb.value == pytest.approx(ca.value, rel=1e-5, abs=1e-4), ca.name


@settings(max_examples=10, deadline=None)
@given(turn_deg=st.sampled_from([-20.0, 35.0]), turn_at=st.sampled_from([100.0, 800.0]))
def test_a_scene_scaled_by_k_l_and_k_t_judged_at_that_scale_gives_the_same_verdicts(turn_deg, turn_at):
    k_l, k_t = 8.1e-4, 0.025
    o, tgs = _scene(turn_deg, turn_at)
    ref = run(o, tgs, mission=Mission((0.0, 0.0), (float(o.north_m[-1]), float(o.east_m[-1])), 6.0))
    o2, tgs2 = _transform(o, tgs, 0.0, 0.0, 0.0, k_l, k_t)
    p = dataclasses.replace(FULL_SCALE.scaled(k_l, k_t), course_window_s=FULL_SCALE.course_window_s * k_t)
    m2 = Mission((0.0, 0.0), (float(o2.north_m[-1]), float(o2.east_m[-1])), 6.0 * k_l / k_t)
    assert _summary(run(o2, tgs2, p, m2)) == _summary(ref)


# --- the former verdict's scenarios, as evaluator verdicts ------------------------------------


def test_head_on_port_turn_is_non_compliant_c4():
    res = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, -40.0, 6.0)], T_END), head_on_target())
    assert {c.name for c in res.failures} >= {"C4a", "C4b"}


def test_head_on_without_alteration_that_misses_is_still_non_compliant_c2():
    res = one(own((0.0, 0.0), STRAIGHT, T_END), head_on_target(east_m=-600.0))
    assert res.situation == "head_on" and not check(res, "C2").passed


def test_crossing_give_way_slowing_to_pass_astern_is_compliant():
    o = own((0.0, 0.0), [(0.0, 0.0, 6.0), (100.0, 0.0, 2.5)], 4000.0)
    res = one(o, crossing_from_starboard(4000.0))
    assert res.passed, res.failures


def test_stand_on_turning_to_port_for_the_give_way_vessel_on_its_port_side_fails_c6c():
    res = one(own((0.0, 0.0), [(0.0, 0.0, 6.0), (800.0, -60.0, 6.0)], T_END), crossing_from_port())
    assert [c.name for c in res.failures if c.name.startswith("C6")] == ["C6c"]


def test_stand_on_zig_zag_about_its_course_keeps_course():
    """A basin-style weave (+-15 deg legs of 5 s) about the course is not an alteration: the
    windowed course over ground stays within the C6a band."""
    t = legs((0.0, 0.0), STRAIGHT, T_END)[0]
    weave = np.radians(15.0) * np.sign(np.sin(2.0 * np.pi * (t + 0.5) / 10.0))
    vn, ve = 6.0 * np.cos(weave), 6.0 * np.sin(weave)
    n = np.concatenate(([0.0], np.cumsum(vn[:-1])))
    e = np.concatenate(([0.0], np.cumsum(ve[:-1])))
    res = one(OwnTrajectory(t, n, e, weave, vn, ve), crossing_from_port())
    assert check(res, "C6a_course").passed and check(res, "C6a_course").value < 10.0


def test_an_own_ship_that_never_moves_is_judged_without_nan():
    t = np.arange(0.0, 200.0, 1.0)
    z = np.zeros_like(t)
    o = OwnTrajectory(t, z, z, z, z, z)
    ev = run(o, [head_on_target(200.0)], mission=Mission((0.0, 0.0), (1000.0, 0.0), 6.0))
    values = [c.value for tr in ev.targets for c in tr.checks] + [c.value for c in ev.run_checks]
    assert not any(math.isnan(v) for v in values)
    assert not ev.compliant and not check(ev, "C9").passed


def test_a_target_recorded_over_a_shorter_span_is_a_clear_error():
    o = own((0.0, 0.0), STRAIGHT, 100.0)
    short = target("x", (5000.0, 0.0), STRAIGHT, 50.0)
    with pytest.raises(ValueError, match="'x': recorded over"):
        run(o, [short])


# --- the CPA of the pass when own ship starts from rest ------------------------------------------


def _from_rest_behind_slower(turn_deg: float | None) -> TargetResult:
    """Own ship at rest for 60 s, then north at 6 m/s (a turn of ``turn_deg`` at t = 100 s), 500 m
    behind a target running north at 3 m/s: a collision course at t = 0 (own ship judged at its
    median speed), the range opens to 680 m while own ship gets under way, and a 40 deg turn passes
    wider than 500 m, so the closest approach of the whole run is at t = 0."""
    segs = [(0.0, 0.0, 0.0), (60.0, 0.0, 6.0)]
    if turn_deg is not None:
        segs.append((100.0, turn_deg, 6.0))
    o = own((0.0, 0.0), segs, 1500.0)
    return one(o, target("slow", (500.0, 0.0), [(0.0, 0.0, 3.0)], 1500.0))


def test_from_rest_the_cpa_is_that_of_the_pass_and_a_substantial_turn_passes_c2():
    res = _from_rest_behind_slower(40.0)
    assert res.situation == "overtaking" and res.onset_t_s == 0.0
    assert res.min_distance_m == pytest.approx(500.0)  # at t = 0, not the CPA of the encounter
    assert res.cpa_t_s > 60.0
    c2 = check(res, "C2")
    assert c2.passed and c2.value == pytest.approx(40.0)


def test_from_rest_without_a_turn_c2_still_fails():
    res = _from_rest_behind_slower(None)
    assert res.situation == "overtaking" and res.cpa_t_s > 60.0
    c2 = check(res, "C2")
    assert not c2.passed and c2.value == pytest.approx(0.0)


def test_under_way_from_the_start_the_cpa_is_the_minimum_from_the_onset():
    """Own ship under way at t = 0 (no getting under way): the CPA is the run's closest approach
    after the onset, as before."""
    o = own((0.0, 0.0), STRAIGHT, 1500.0)
    res = one(o, target("slow", (500.0, 300.0), [(0.0, 0.0, 3.0)], 1500.0))
    assert res.situation == "overtaking" and res.onset_t_s == 0.0
    assert res.cpa_t_s == pytest.approx(500.0 / 3.0, abs=1.0)
    assert res.min_distance_m == pytest.approx(300.0, abs=0.1)
