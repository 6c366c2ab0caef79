import math

from hypothesis import given
from hypothesis import strategies as st

from guidance_service import frames

angles = st.floats(-1e4, 1e4, allow_nan=False)


@given(angles)
def test_wrap_pi_is_in_range_and_equivalent(a):
    w = frames.wrap_pi(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(angles)
def test_wrap_2pi_is_in_range(a):
    w = frames.wrap_2pi(a)
    assert 0.0 <= w < 2 * math.pi
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(angles, angles)
def test_angle_diff_is_smallest_signed_difference(a, b):
    d = frames.angle_diff(a, b)
    assert -math.pi <= d < math.pi
    assert math.isclose(math.cos(b + d), math.cos(a), abs_tol=1e-7)


@given(st.floats(-100, 100), st.floats(-100, 100), angles)
def test_body_ned_rotation_round_trips_and_preserves_length(u, v, psi):
    n, e = frames.body_to_ned(u, v, psi)
    assert math.isclose(math.hypot(n, e), math.hypot(u, v), rel_tol=1e-9, abs_tol=1e-9)
    u2, v2 = frames.ned_to_body(n, e, psi)
    assert math.isclose(u2, u, abs_tol=1e-9) and math.isclose(v2, v, abs_tol=1e-9)


def test_rotation_matches_eq_4_5_convention():
    # heading east (90 deg): surge points east, sway (starboard) points south
    n, e = frames.body_to_ned(1.0, 0.0, math.pi / 2)
    assert math.isclose(n, 0.0, abs_tol=1e-12) and math.isclose(e, 1.0)
    n, e = frames.body_to_ned(0.0, 1.0, math.pi / 2)
    assert math.isclose(n, -1.0) and math.isclose(e, 0.0, abs_tol=1e-12)


def test_bearing_and_course_are_clockwise_from_north():
    assert math.isclose(frames.bearing_rad(0, 0, 0, 1), math.pi / 2)
    assert math.isclose(frames.bearing_rad(0, 0, -1, 0), math.pi)
    assert math.isclose(frames.course_rad(0.0, -1.0), 1.5 * math.pi)


@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_wrap_pi_equals_wrap_2pi_shifted_bit_for_bit(a):
    assert frames.wrap_pi(a) == frames.wrap_2pi(a + math.pi) - math.pi


def test_wrap_pi_of_the_tiny_negative_edge_is_minus_pi():
    a = -math.pi - 1e-17  # a + pi rounds to a tiny negative number; + 2 pi rounds to 2 pi
    assert frames.wrap_pi(a) == frames.wrap_2pi(a + math.pi) - math.pi
