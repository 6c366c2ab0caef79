import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.paths.bezier import BezierCurve, bernstein, power_basis_matrix

coord = st.floats(-10, 10, allow_nan=False)
points8 = st.lists(st.tuples(coord, coord), min_size=8, max_size=8)
s_values = st.floats(0.0, 1.0)


def bernstein_eval(pts, s):
    n = len(pts) - 1
    return (
        sum(bernstein(n, i, s) * p[0] for i, p in enumerate(pts)),
        sum(bernstein(n, i, s) * p[1] for i, p in enumerate(pts)),
    )


@given(points8, s_values)
def test_power_basis_equals_bernstein_form_eq_5_28(pts, s):
    x, y = BezierCurve(pts).position(s)
    xr, yr = bernstein_eval(pts, s)
    assert x == pytest.approx(xr, abs=1e-9) and y == pytest.approx(yr, abs=1e-9)


@given(points8, s_values, st.integers(1, 3))
def test_derivatives_match_derivative_control_points_eq_5_32(pts, s, k):
    c = BezierCurve(pts)
    x, y = c.derivative(s, k)
    xr, yr = bernstein_eval(c.derivative_points(k), s)
    assert x == pytest.approx(xr, abs=1e-7) and y == pytest.approx(yr, abs=1e-7)


def test_power_basis_coefficients_eq_5_30():
    m = power_basis_matrix(3)
    assert m == [[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]


def test_end_points_are_first_and_last_control_points():
    c = BezierCurve([(0, 0), (1, 2), (3, 3), (4, 0)])
    assert c.position(0.0) == pytest.approx((0, 0)) and c.position(1.0) == pytest.approx((4, 0))


@settings(max_examples=50)
@given(points8, st.floats(0.05, 0.95))
def test_heading_derivatives_match_finite_differences_eq_6_3_6_4(pts, s):
    c = BezierCurve(pts)
    d1 = c.derivative(s, 1)
    if math.hypot(*d1) < 0.5:
        return
    h = 1e-5
    a, b, m = c.sample(s - h), c.sample(s + h), c.sample(s)
    dpsi = math.remainder(b.heading_rad - a.heading_rad, 2 * math.pi) / (2 * h)
    assert m.d1[2] == pytest.approx(dpsi, rel=1e-4, abs=1e-4)
    assert m.d2[2] == pytest.approx((b.d1[2] - a.d1[2]) / (2 * h), rel=1e-3, abs=1e-3)


def test_straight_line_length_and_heading():
    c = BezierCurve([(i * 1.0, i * 1.0) for i in range(8)])
    assert c.length() == pytest.approx(7 * math.sqrt(2), rel=1e-9)
    smp = c.sample(0.3)
    assert smp.heading_rad == pytest.approx(math.pi / 4) and smp.d1[2] == pytest.approx(0.0)


def test_non_finite_control_points_are_rejected():
    with pytest.raises(ValueError, match="finite"):
        BezierCurve([(0, 0), (float("nan"), 1)])


def _bits(v):
    if isinstance(v, float):
        return v.hex()
    return tuple(_bits(x) for x in v)


coord_z = st.floats(-1e6, 1e6) | st.sampled_from([0.0, -0.0, 1e-300, 1.0])


@settings(max_examples=300)
@given(st.lists(st.tuples(coord_z, coord_z), min_size=8, max_size=8))
def test_degree_7_sums_written_out_equal_the_general_rows(pts):
    from guidance_service.paths.bezier import _power_basis_rows, _sum_chain, curve7_from_floats

    c = BezierCurve(pts)
    for axis, got in ((0, c._dcx), (1, c._dcy)):
        ref = _sum_chain(_power_basis_rows(7), [float(p[axis]) for p in pts])
        assert _bits(got) == _bits(ref)
    assert c._cx is c._dcx[0] and c._cy is c._dcy[0]
    fast = curve7_from_floats(tuple((float(a), float(b)) for a, b in pts))
    assert fast == c
    assert _bits((fast._dcx, fast._dcy)) == _bits((c._dcx, c._dcy))


def test_curve7_from_floats_rejects_non_finite_points():
    from guidance_service.paths.bezier import curve7_from_floats

    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="finite"):
            curve7_from_floats(((0.0, 0.0),) * 7 + ((bad, 1.0),))
    # finite points whose coefficient sums overflow are still accepted, as by the constructor
    big = tuple((1e308 * (-1) ** i, 1e308) for i in range(8))
    assert curve7_from_floats(big).points == BezierCurve(big).points


@settings(max_examples=300)
@given(
    st.lists(st.floats(-1e3, 1e3) | st.sampled_from([0.0, -0.0, math.inf, math.nan]), min_size=1, max_size=9),
    st.floats(-2.0, 2.0) | st.sampled_from([0.0, -0.0, 1.0, math.inf]),
)
def test_written_out_horner_equals_the_loop(coefs, s):
    from guidance_service.paths.bezier import horner

    acc = 0.0
    for a in reversed(coefs):
        acc = acc * s + a
    got = horner(tuple(coefs), s)
    assert got.hex() == acc.hex() or (math.isnan(got) and math.isnan(acc))
