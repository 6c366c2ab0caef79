"""Course over ground, bearings and CPA: reference values from the equations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.evaluation.geometry import cpa, motion, relative_bearing, trailing_mean, wrap


@given(st.floats(-100.0, 100.0))
def test_wrap_is_in_range_and_congruent(a):
    w = float(wrap(a))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_trailing_mean_matches_a_direct_loop():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.1, 1.0, 60))
    v = rng.normal(size=60)
    (got,) = trailing_mean(t, 3.0, v)
    want = [v[(t >= t[k] - 3.0 - 1e-9) & (t <= t[k])].mean() for k in range(60)]
    np.testing.assert_allclose(got, want)


def test_course_is_the_mean_velocity_direction_so_a_weave_about_a_course_is_not_a_turn():
    t = np.arange(0.0, 100.0, 0.5)
    weave = np.radians(20.0) * np.sign(np.sin(2.0 * np.pi * t / 10.0))  # +-20 deg legs of 5 s
    vn, ve = 0.2 * np.cos(weave), 0.2 * np.sin(weave)
    m = motion(t, vn, ve, weave, 10.0, 0.8)
    assert np.max(np.abs(np.degrees(m.course_rad[40:]))) < 5.0  # half the stand-on 10 deg band
    m0 = motion(t, vn, ve, weave, 0.0, 0.8)  # no window: the weave shows
    assert np.max(np.abs(np.degrees(m0.course_rad[40:]))) == pytest.approx(20.0)


def test_before_it_is_under_way_own_course_is_its_heading():
    t = np.arange(0.0, 30.0, 1.0)
    u = np.minimum(t / 10.0, 1.0) * 0.2
    heading = np.full_like(t, math.radians(90.0))
    vn = u * np.cos(math.radians(30.0))  # drifting at 30 deg while accelerating
    ve = u * np.sin(math.radians(30.0))
    m = motion(t, vn, ve, heading, 0.0, 0.8)
    assert m.k_underway == 8  # u = 0.16 = 0.8 * 0.2 at t = 8 s
    np.testing.assert_allclose(np.degrees(m.course_rad[:8]), 90.0)
    np.testing.assert_allclose(np.degrees(m.course_rad[8:]), 30.0)
    np.testing.assert_allclose(np.hypot(m.velocity_north_mps[:8], m.velocity_east_mps[:8]), 0.2)
    np.testing.assert_allclose(m.speed_mps[:8], 0.2)


def test_relative_bearing_is_clockwise_from_the_course():
    z = np.zeros(1)
    assert np.degrees(relative_bearing(z, z, z + 1.0, z + 1.0, z))[0] == pytest.approx(45.0)
    assert np.degrees(relative_bearing(z, z, z + 1.0, z - 1.0, z))[0] == pytest.approx(-45.0)
    assert np.degrees(relative_bearing(z, z, z, z + 1.0, z + math.pi))[0] == pytest.approx(-90.0)


def test_cpa_reference_values():
    # target 10 m north, closing at 1 m/s with 3 m lateral offset: CPA 3 m at t = 10 s
    d, tc = cpa(np.array([10.0]), np.array([3.0]), np.array([-1.0]), np.array([0.0]))
    assert d[0] == pytest.approx(3.0) and tc[0] == pytest.approx(10.0)
    d, tc = cpa(np.array([3.0]), np.array([4.0]), np.array([0.0]), np.array([0.0]))  # no relative motion
    assert d[0] == pytest.approx(5.0) and tc[0] == 0.0
    d, tc = cpa(np.array([10.0]), np.array([0.0]), np.array([1.0]), np.array([0.0]))  # opening
    assert tc[0] == pytest.approx(-10.0) and d[0] == pytest.approx(0.0)
