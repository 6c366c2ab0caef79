"""Evaluator inputs: validation, velocities over ground, interpolation of targets."""

from __future__ import annotations

import numpy as np
import pytest

from guidance_service.evaluation import Mission, OwnTrajectory, TargetTrajectory


def test_velocities_default_to_finite_differences_of_the_positions():
    t = np.linspace(0.0, 10.0, 11)
    o = OwnTrajectory(t, 2.0 * t, -1.0 * t, np.zeros_like(t))
    np.testing.assert_allclose(o.velocity_north_mps, 2.0)
    np.testing.assert_allclose(o.velocity_east_mps, -1.0)
    np.testing.assert_allclose(o.speed_mps, np.sqrt(5.0))
    assert len(o) == 11


def test_arrays_are_read_only_copies():
    t = np.linspace(0.0, 1.0, 3)
    n = np.zeros(3)
    o = OwnTrajectory(t, n, n, n)
    n[0] = 5.0
    assert o.north_m[0] == 0.0
    with pytest.raises(ValueError):
        o.north_m[0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_s": [0.0, 0.0, 1.0]}, "strictly increasing"),
        ({"t_s": [0.0]}, "at least 2"),
        ({"north_m": [0.0, 1.0]}, "north_m: 2 samples"),
        ({"east_m": [0.0, np.nan, 1.0]}, "NaN"),
        ({"heading_rad": [[0.0, 1.0, 2.0]]}, "1-D"),
        ({"velocity_north_mps": [1.0, 1.0, 1.0]}, "both"),
    ],
)
def test_bad_own_trajectory_is_a_clear_error(kwargs, match):
    base = {"t_s": [0.0, 1.0, 2.0], "north_m": [0.0, 1.0, 2.0], "east_m": [0.0] * 3, "heading_rad": [0.0] * 3}
    with pytest.raises(ValueError, match=match):
        OwnTrajectory(**{**base, **kwargs})


def test_bad_target_is_a_clear_error_naming_it():
    with pytest.raises(ValueError, match=r"'ts9'.*radius_m"):
        TargetTrajectory("ts9", [0.0, 1.0], [0.0, 0.0], [0.0, 0.0], radius_m=-1.0)
    with pytest.raises(ValueError, match="'ts9'"):
        TargetTrajectory("ts9", [0.0, 1.0], [0.0, np.inf], [0.0, 0.0])


def test_target_is_interpolated_onto_own_times_and_must_cover_them():
    tg = TargetTrajectory.constant_velocity("a", [0.0, 10.0], 5.0, 1.0, -1.0, 0.5, 2.0)
    n, e, vn, ve = tg.at(np.array([0.0, 2.5, 10.0]))
    np.testing.assert_allclose(n, [5.0, 2.5, -5.0])
    np.testing.assert_allclose(e, [1.0, 2.25, 6.0])
    np.testing.assert_allclose(vn, -1.0)
    np.testing.assert_allclose(ve, 0.5)
    with pytest.raises(ValueError, match="recorded over"):
        tg.at(np.array([0.0, 11.0]))


def test_mission_straight_line_time_and_validation():
    m = Mission((8.0, 0.0), (-8.0, 0.0), 0.2, 0.1)
    assert m.straight_length_m == pytest.approx(16.0)
    assert m.straight_time_s == pytest.approx(80.0)
    with pytest.raises(ValueError, match="speed_mps"):
        Mission((0.0, 0.0), (1.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="goal_m"):
        Mission((0.0, 0.0), (1.0, float("nan")), 1.0)
