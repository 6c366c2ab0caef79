"""Open water: geodetic scenario keys, the small-craft evaluation profile, a multi-km mission run in
process on the following workspace, and the open-water scenario files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.daemon.config import config_from_mapping
from guidance_service.evaluation.params import (
    EvaluationParams,
    basin_scale,
    profile_params,
    small_craft_params,
)
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.params.schema import ParamError
from guidance_service.sim.scenario import load_scenario, local_to_geodetic, scenario_from_mapping
from guidance_service.sim.scenario_run import evaluation_params_for, guidance_params_for, run_scenario
from tests.evaluation_scenes import check, one, own, target

OPEN_WATER = Path(__file__).resolve().parents[1] / "guidance_service" / "scenarios" / "open_water"
ORIGIN = {"latitude_deg": 63.44, "longitude_deg": 10.40}


def _geo(start, tgt, obstacle) -> dict:
    return {
        "origin": dict(ORIGIN),
        "workspace": {"mode": "follow"},
        "own": {"start_deg": list(start), "target_deg": list(tgt), "speed_mps": 1.0},
        "obstacles": [
            {"id": "a", "position_deg": list(obstacle), "velocity_mps": [0.0, -5.0], "radius_m": 50.0}
        ],
    }


offset = st.floats(-0.05, 0.05, allow_nan=False)


@given(st.tuples(offset, offset), st.tuples(offset, offset), st.tuples(offset, offset))
def test_geodetic_keys_round_trip(start, tgt, obs):
    lat0, lon0 = ORIGIN["latitude_deg"], ORIGIN["longitude_deg"]
    pts = [(lat0 + a, lon0 + b) for a, b in (start, tgt, obs)]
    sc = scenario_from_mapping(_geo(*pts))
    origin = GeodeticOrigin(lat0, lon0)
    back = [
        local_to_geodetic(origin, p) for p in (sc.own.start_m, sc.own.target_m, sc.obstacles[0].position_m)
    ]
    for (lat, lon), (blat, blon) in zip(pts, back, strict=True):
        # within 1 cm: the tangent plane drops the height (down = 0), a few mm at 5 km
        assert abs(lat - blat) * 111_000.0 < 0.01
        assert abs(lon - blon) * 111_000.0 * math.cos(math.radians(lat)) < 0.01


def test_geodetic_keys_are_metres_through_the_origin():
    sc = scenario_from_mapping(_geo((63.44, 10.40), (63.4579422, 10.40), (63.448934, 10.5030203)))
    assert sc.own.start_m == pytest.approx((0.0, 0.0), abs=1e-6)
    assert sc.own.target_m == pytest.approx((2000.0, 0.0), abs=0.01)  # 2 km north
    assert sc.obstacles[0].position_m == pytest.approx((1000.0, 5140.0), abs=0.01)
    assert sc.origin == GeodeticOrigin(63.44, 10.40)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda d: d.pop("origin"), r"own.start_deg: latitude/longitude need an \[origin\]"),
        (lambda d: d["own"].update(start_m=[0.0, 0.0]), "own.start_deg: give either"),
        (lambda d: d["own"].update(target_deg=[95.0, 10.0]), "own.target_deg: latitude 95.0 out of range"),
        (
            lambda d: d["obstacles"][0].update(position_deg=[63.4]),
            r"obstacles\[0\].position_deg: expected \[",
        ),
        (lambda d: d["origin"].update(latitude_deg=91.0), "origin.latitude_deg"),
        (lambda d: d.update(evaluation={"profile": "yacht"}), "evaluation.profile"),
        (lambda d: d.update(guidance={"speed_mps": 2.0}), "guidance.speed_mps: not settable here"),
        (lambda d: d.update(guidance={"encounter": {"assessment_range_m": -1.0}}), "guidance.encounter"),
        (lambda d: d["workspace"].update(follow={"cell_m": 1e-4}), "workspace.follow: .*at most 100000"),
    ],
)
def test_bad_open_water_keys_name_the_key(change, key):
    data = _geo((63.44, 10.40), (63.4579422, 10.40), (63.448934, 10.5030203))
    change(data)
    with pytest.raises(ParamError, match=key):
        scenario_from_mapping(data)


def test_fixed_workspace_still_rejects_a_far_target():
    data = _geo((63.44, 10.40), (63.4579422, 10.40), (63.448934, 10.5030203))
    data["workspace"] = {}
    with pytest.raises(ParamError, match=r"own\.target_m: .* lies outside the workspace"):
        scenario_from_mapping(data)


def test_daemon_config_takes_far_waypoints_with_a_following_workspace():
    far = {"mission": {"waypoints_m": [[2000.0, 50.0], [4000.0, 0.0]]}}
    with pytest.raises(ParamError, match="outside the workspace"):
        config_from_mapping(far)
    cfg = config_from_mapping({**far, "workspace": {"mode": "follow"}})
    assert cfg.workspace.follows


# --------------------------------------------------------------------------- evaluation profile


def test_profiles():
    assert profile_params("basin", 0.2) == EvaluationParams().scaled(*basin_scale(own_speed_mps=0.2))
    sc = small_craft_params()
    assert (sc.length_scale, sc.time_scale) == (1.0, 1.0)
    assert (sc.safe_passing_m, sc.near_miss_m, sc.collision_m) == (100.0, 50.0, 30.0)
    assert profile_params("ship", 1.0).safe_passing_m == 1000.0
    with pytest.raises(ParamError, match=r"evaluation\.profile"):
        profile_params("dinghy", 1.0)


@pytest.mark.parametrize(("abeam_m", "passes"), [(99.0, False), (101.0, True)])
def test_small_craft_safe_passing_on_both_sides(abeam_m, passes):
    """Own ship north at 1.5 m/s, a ship southbound at 5 m/s abeam_m to starboard (radius 0): C1
    judges the minimum distance against 100 m at scale 1."""
    o = own((0.0, 0.0), [(0.0, 0.0, 1.5)], 1200.0)
    tg = target("ship", (4000.0, abeam_m), [(0.0, 180.0, 5.0)], 1200.0)
    c1 = check(one(o, tg, small_craft_params()), "C1")
    assert c1.threshold == 100.0
    assert c1.value == pytest.approx(abeam_m, abs=0.1)  # 1 s samples
    assert c1.passed is passes


def test_scenario_profile_selects_the_evaluation():
    sc = load_scenario(OPEN_WATER / "01_crossing.toml")
    assert sc.evaluation.profile == "small_craft"
    assert evaluation_params_for(sc) == small_craft_params()
    thesis = load_scenario("bundled:thesis/02_head_on.toml")
    assert evaluation_params_for(thesis) == profile_params("basin", thesis.own.speed_mps)


# --------------------------------------------------------------------------- scenarios and a run


def test_open_water_scenarios_load_with_km_geodetic_missions():
    files = sorted(OPEN_WATER.glob("*.toml"))
    assert len(files) >= 3
    for f in files:
        sc = load_scenario(f)
        assert sc.workspace.follows and sc.origin is not None
        assert math.dist(sc.own.start_m, sc.own.target_m) >= 2000.0 - 0.01
        for o in sc.obstacles:
            speed_kn = math.hypot(*o.velocity_mps) * 3600.0 / 1852.0
            assert 5.0 <= speed_kn <= 15.0 and 25.0 <= o.radius_m <= 100.0  # 50-200 m ships
        g = guidance_params_for(sc, "nf")
        assert g.encounter.assessment_range_m == 3000.0 and g.nf.clearance_m == 80.0


def test_a_two_km_mission_in_process():
    """The open-water head-on with the navigation function, on the following workspace: reached,
    no collision, compliant with the small-craft thresholds; bounded by the scenario's duration."""
    sc = load_scenario(OPEN_WATER / "02_head_on.toml")
    run = run_scenario(sc, "nf")
    assert run.reached and not run.collision
    assert run.time_s < sc.duration_s
    assert run.travelled_m >= 2000.0
    assert run.evaluation.compliant, [c for t in run.evaluation.targets for c in t.checks if not c.passed]
    assert run.min_clearance_m >= 100.0 - 75.0  # the ship's centre at least 100 m away (radius 75)


def test_daemon_loop_sails_a_mission_beyond_any_fixed_grid_on_a_following_workspace():
    """The daemon's loop, position mode, two targets 150 m apart (far outside the 20 m basin grid)
    at 1 m/s: with ``mode = "follow"`` it plans every leg, passes both targets and arrives."""
    from guidance_service.daemon import loop as dl
    from guidance_service.models.cse1 import VesselState
    from guidance_service.world import Workspace
    from tests.test_daemon_loop import FakeVessel, mission, params, run

    v = FakeVessel(VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    p = params("position", speed=1.0, workspace=Workspace(mode="follow"))
    st, outs, _ = run(p, v, mission((150.0, 0.0), (150.0, 150.0)), t_end=800.0)
    assert st.phase is dl.Phase.ARRIVED
    assert [s for _, o in outs for s in o.reached] == [1, 2]
    assert math.dist((v.state.north_m, v.state.east_m), (150.0, 150.0)) <= p.arrival_radius_m
    wps = st.tracking.guidance.waypoints
    assert len(wps) > 50  # n_r cells of 1 m a leg, not one leg per target
