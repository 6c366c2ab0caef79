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
        ({"own": {"initial_speed_mps": -0.1}}, r"own\.initial_speed_mps"),
        ({"own": {"initial_speed_mps": 6.0}}, r"own\.initial_speed_mps"),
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


def test_own_ship_starts_at_rest_unless_an_initial_speed_is_given():
    """``[own] initial_speed_mps``: 0 by default (the thesis' basin runs start at rest); the DNV
    encounter set starts own ship under way at its service speed, on its heading, and the run's
    first sample has that surge speed (no start ramp braking it)."""
    from guidance_service.sim.scenario_run import run_scenario

    base = {"duration_s": 1.0, "own": {"start_m": [-4.0, 0.0], "heading_deg": 0.0, "target_m": [8.0, 0.0]}}
    rest = scenario_from_mapping(base)
    assert rest.own.initial_speed_mps == 0.0
    moving = scenario_from_mapping({**base, "own": {**base["own"], "initial_speed_mps": 0.2}})
    for sc, u0 in ((rest, 0.0), (moving, 0.2)):
        recs = run_scenario(sc, "nf").records
        assert recs[0].state.surge_mps == u0
        assert (recs[-1].state.surge_mps > 0.15) is (u0 > 0.0)  # under way after 1 s only when started so
    for f in sorted(glob.glob("scenarios/standard/*.toml")):
        own = load_scenario(f).own
        assert own.initial_speed_mps == own.speed_mps == 0.25, f
