import glob

import pytest

from guidance_service.params import ParamError
from guidance_service.sim.scenario import load_scenario, scenario_from_mapping

THESIS = sorted(glob.glob("scenarios/thesis/*.toml"))


def test_eight_thesis_scenarios_with_table_7_4_obstacle_counts():
    counts = [len(load_scenario(f).obstacles) for f in THESIS]
    assert counts == [1, 1, 1, 3, 3, 3, 5, 5]


@pytest.mark.parametrize(
    "f", sorted(f for f in glob.glob("scenarios/*/*.toml") if not f.startswith("scenarios/fleet/"))
)  # the fleet scenarios ([[vessels]]) load through sil_vessel.harness.fleet: tests/test_fleet.py
def test_every_shipped_scenario_loads(f):
    s = load_scenario(f)
    assert s.workspace.contains(*s.own.start_m) and s.duration_s > 0


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"nmae": "x"}, "nmae"),
        ({"own": {"speed": 1.0}}, r"own\.speed"),
        ({"own": {"speed_mps": -1.0}}, r"own\.speed_mps"),
        ({"obstacles": [{"id": "a", "radius_m": "big"}]}, r"obstacles\[0\]\.radius_m"),
        ({"obstacles": [{"id": "a"}, {"id": "a"}]}, "duplicate"),
        ({"own": {"start_m": [50.0, 0.0]}}, r"own\.start_m"),
        ({"duration_s": 0}, "duration_s"),
        ({"planner": {"xx": {}}}, r"planner\.xx"),
    ],
)
def test_bad_scenarios_are_rejected_naming_the_key(data, key):
    with pytest.raises(ParamError, match=key):
        scenario_from_mapping(data)


def test_obstacles_move_at_constant_velocity():
    s = scenario_from_mapping({"obstacles": [{"id": "a", "position_m": [1, 2], "velocity_mps": [0.1, -0.2]}]})
    (o,) = s.obstacles_at(10.0)
    assert (o.north_m, o.east_m) == pytest.approx((2.0, 0.0))
