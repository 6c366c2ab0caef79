"""Evaluator thresholds: validation naming the key, the scale factors and their derivation."""

from __future__ import annotations

import math

import pytest

from guidance_service.evaluation import FULL_SCALE, EvaluationParams, basin_scale
from guidance_service.evaluation.params import KN_MPS, NM_M
from guidance_service.params.schema import ParamError, from_mapping


def test_basin_scale_maps_the_6_nm_ring_onto_9_m_and_12_kn_onto_own_speed():
    k_l, k_t = basin_scale(9.0, 0.2)
    assert k_l == pytest.approx(9.0 / (6.0 * 1852.0))
    assert k_l == pytest.approx(8.1e-4, rel=1e-3)
    # k_T = k_L / k_V, k_V = 0.2 / (12 kn)
    assert k_t == pytest.approx(k_l / (0.2 / (12.0 * 1852.0 / 3600.0)))
    assert k_t == pytest.approx(1.0 / 40.0, rel=1e-3)
    assert basin_scale(9.0, 0.3)[1] == pytest.approx(1.0 / 60.0, rel=1e-3)  # the spec's example


def test_default_params_are_the_basin_scale_and_thresholds_scale_with_k_l_and_k_t():
    p = EvaluationParams()
    assert (p.length_scale, p.time_scale) == pytest.approx(basin_scale())
    assert p.dist(p.safe_passing_m) == pytest.approx(1000.0 * p.length_scale)
    assert p.time(p.collision_horizon_s) == pytest.approx(300.0 / 40.0, rel=1e-3)
    assert p.speed(12.0 * KN_MPS) == pytest.approx(0.2, rel=1e-9)
    assert p.dist(p.risk_range_m) == pytest.approx(18.0)  # two vessels across the 9 m ring
    assert FULL_SCALE.dist(1000.0) == 1000.0 and FULL_SCALE.time(420.0) == 420.0
    s = FULL_SCALE.scaled(0.5, 0.25)
    assert (s.length_scale, s.time_scale, s.safe_passing_m) == (0.5, 0.25, 1000.0)


def test_a_distance_threshold_never_goes_below_the_keep_out_radius():
    p = EvaluationParams()
    assert p.safe_distance_m(p.safe_passing_m, 1.5) == 1.5  # 0.81 m scaled < hull overlap
    assert p.safe_distance_m(p.safe_passing_m, 0.1) == pytest.approx(p.dist(1000.0))


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("length_scale", 0.0),
        ("time_scale", -1.0),
        ("head_on_deg", 0.0),
        ("overtaking_abaft_deg", 80.0),
        ("safe_passing_m", math.nan),
        ("substantial_speed_fraction", 1.5),
        ("course_window_s", -1.0),
        ("give_way_contact_deg", (10.0, -10.0)),
        ("near_miss_m", 5000.0),
    ],
)
def test_bad_values_raise_param_error_naming_the_key(key, value):
    with pytest.raises(ParamError) as exc:
        EvaluationParams(**{key: value})
    assert str(exc.value).startswith(key)


def test_from_mapping_names_the_full_key():
    with pytest.raises(ParamError, match=r"^evaluation\.head_on_deg"):
        from_mapping(EvaluationParams, {"head_on_deg": 200.0}, "evaluation")
    p = from_mapping(EvaluationParams, {"head_on_deg": 5.0, "give_way_contact_deg": [-20.0, 160.0]})
    assert p.head_on_deg == 5.0 and p.give_way_contact_deg == (-20.0, 160.0)


def test_basin_scale_rejects_non_positive_inputs():
    with pytest.raises(ParamError, match="own_speed_mps"):
        basin_scale(9.0, 0.0)
    assert NM_M == 1852.0
