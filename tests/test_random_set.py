"""The seeded random set: reproducible, every target of its type by the entry criteria, solvable."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.params import ParamError
from guidance_service.sim.campaign import random_set as rs
from guidance_service.sim.campaign.standard_set import TYPE_ABBREV

ABBREV_TYPE = {v: k for k, v in TYPE_ABBREV.items()}


def _wrap(a):
    return (a + 180.0) % 360.0 - 180.0


def oracle(own_pos, own_course_deg, u_o, ts_pos, ts_vel):
    """Entry criteria of the evaluation spec (Woerner / NTNU values), written out independently;
    beta = 0 exactly (dead ahead, not head-on) is crossing give-way, as the evaluator chose."""
    dn, de = ts_pos[0] - own_pos[0], ts_pos[1] - own_pos[1]
    bearing = math.degrees(math.atan2(de, dn))
    beta = _wrap(bearing - own_course_deg)  # of the TS from the OS, + starboard
    alpha = _wrap(bearing + 180.0 - math.degrees(math.atan2(ts_vel[1], ts_vel[0])))  # of the OS from the TS
    u_t = math.hypot(*ts_vel)
    if abs(beta) < 13.0 and abs(alpha) < 13.0:
        return "head-on"
    if 112.5 <= alpha % 360.0 <= 247.5 and abs(beta) < 45.0 and u_o > u_t:
        return "overtaking-give-way"
    if 112.5 <= beta % 360.0 <= 247.5 and abs(alpha) < 45.0 and u_t > u_o:
        return "overtaking-stand-on"
    if 0.0 <= beta <= 112.5:
        return "crossing-give-way"
    if -112.5 <= beta < 0.0:
        return "crossing-stand-on"
    return "none"


def test_same_seed_and_count_give_the_same_set():
    a = rs.random_set(7, 12)
    assert a == rs.random_set(7, 12)
    assert a[:5] == rs.random_set(7, 5)  # drawn in sequence: a prefix is the smaller set
    assert a != rs.random_set(8, 12)
    assert len({s.name for s in a}) == 12


def test_strata_cover_every_type_and_target_count():
    sc = rs.random_set(3, 20)
    firsts = {s.obstacles[0].id.split("-", 1)[1] for s in sc}
    assert firsts == set(TYPE_ABBREV.values())
    assert sorted({len(s.obstacles) for s in sc}) == [1, 2, 3, 4]


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1))
def test_every_target_is_its_type_outside_the_keep_out_radii_and_off_the_goal(seed):
    for sc in rs.random_set(seed, 10):
        own = sc.own
        assert 0.2 <= own.speed_mps <= 0.3
        assert 1 <= len(sc.obstacles) <= 4
        t_arr = math.dist(own.start_m, own.target_m) / own.speed_mps
        for o in sc.obstacles:
            kind = ABBREV_TYPE[o.id.split("-", 1)[1]]
            assert oracle(own.start_m, own.heading_deg, own.speed_mps, o.position_m, o.velocity_mps) == kind
            assert sc.workspace.contains(*o.position_m)
            assert math.dist(o.position_m, own.start_m) > o.radius_m
            assert math.dist(o.position_m, own.target_m) > o.radius_m
            ts = np.linspace(t_arr, t_arr + rs.ARRIVAL_WINDOW_S, 201)
            gap = np.hypot(
                o.position_m[0] + o.velocity_mps[0] * ts - own.target_m[0],
                o.position_m[1] + o.velocity_mps[1] * ts - own.target_m[1],
            )
            assert gap.min() > o.radius_m
            # CPA of the nominal straight runs within the meeting disc (trafficgen's future-position draw)
            rn = o.position_m[0] - own.start_m[0]
            re = o.position_m[1] - own.start_m[1]
            vn = o.velocity_mps[0] - own.speed_mps * math.cos(math.radians(own.heading_deg))
            ve = o.velocity_mps[1] - own.speed_mps * math.sin(math.radians(own.heading_deg))
            tcpa = -(rn * vn + re * ve) / (vn * vn + ve * ve)
            assert tcpa > 0.0  # closing
            # at the drawn TCPA T in TCPA_S the range is the drawn meeting distance d <= MAX_MEETING_M
            tt = np.linspace(*rs.TCPA_S, 2001)
            assert np.hypot(rn + vn * tt, re + ve * tt).min() <= rs.MAX_MEETING_M + 0.01


@pytest.mark.parametrize(
    ("beta", "alpha", "u_t", "kind"),
    [
        (12.9, -12.9, 0.2, "head-on"),
        (13.1, 0.0, 0.2, "crossing-give-way"),
        (-13.1, 0.0, 0.2, "crossing-stand-on"),
        (0.0, 112.6, 0.1, "overtaking-give-way"),
        (0.0, 112.4, 0.1, "crossing-give-way"),  # dead ahead, not head-on: given way to
        (44.9, 180.0, 0.1, "overtaking-give-way"),
        (45.1, 180.0, 0.1, "crossing-give-way"),
        (0.0, 180.0, 0.3, "crossing-give-way"),  # dead ahead, same course, faster
        (180.0, 0.0, 0.3, "overtaking-stand-on"),
        (180.0, 0.0, 0.1, "none"),  # dead astern, slower: no encounter
        (112.4, 44.0, 0.3, "crossing-give-way"),
        (112.6, 44.0, 0.3, "overtaking-stand-on"),
        (112.6, 44.0, 0.2, "none"),  # abaft, not faster: no encounter
        (-112.5, 40.0, 0.1, "crossing-stand-on"),
    ],
)
def test_entry_situation_on_both_sides_of_each_threshold(beta, alpha, u_t, kind):
    # own ship at the origin, course 000, 0.2 m/s; the target at bearing beta, range 5 m
    b = math.radians(beta)
    pn, pe = 5.0 * math.cos(b), 5.0 * math.sin(b)
    # alpha = bearing of own ship from the target (beta + 180) minus the target's course
    chi_t = math.radians(beta + 180.0 - alpha)
    assert rs.entry_situation(0.0, 0.0, 0.0, 0.2, pn, pe, chi_t, u_t) == kind


@pytest.mark.parametrize(("seed", "count"), [(-1, 5), (0, 0), (0, 100_001), (1.5, 3), (0, True)])
def test_bad_seed_or_count_is_a_param_error(seed, count):
    with pytest.raises(ParamError):
        rs.random_set(seed, count)
