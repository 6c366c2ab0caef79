"""The DNV standard set: committed TOMLs, the mapping (5 numbers from the scaling equations), regeneration."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from guidance_service.sim.campaign import standard_set as ss
from guidance_service.sim.campaign.sets import scenario_files
from guidance_service.sim.scenario import load_scenario, scenario_from_mapping

ROOT = Path(__file__).resolve().parents[1]
INPUTS = sorted((ROOT / "scenarios/standard/source/baseline_situations_input").glob("*.json"))
GENERATED = sorted((ROOT / "tests/data/trafficgen_generated").glob("*.json"))
ABBREV_TYPE = {v: k for k, v in ss.TYPE_ABBREV.items()}


def _inputs():
    return [json.loads(f.read_text(encoding="utf-8")) for f in INPUTS]


def _check_scenario(sc, inp):
    ws = sc.workspace
    assert ws.size_m == (20.0, 20.0) and ws.cells == (100, 100) and ws.center_m == (0.0, 0.0)
    assert 0.2 <= sc.own.speed_mps <= 0.3
    assert 1 <= len(sc.obstacles) <= 3
    types = ss.situation_types(inp)
    assert len(sc.obstacles) == len(types)  # trafficgen found every encounter of this set
    for o in sc.obstacles:
        k, abbrev = o.id.split("-", 1)
        assert ABBREV_TYPE[abbrev] == types[int(k[2:]) - 1]
        assert ws.contains(*o.position_m), (sc.name, o.id, o.position_m)
        assert 0.3 < o.radius_m <= ss.RADIUS_M
        # no run starts in collision
        d0 = math.dist(o.position_m, sc.own.start_m)
        assert d0 > o.radius_m
        # speed ratio to own ship within trafficgen's ranges (0.25 .. 2, capped by sogMax 17 kn)
        assert 0.2 <= math.hypot(*o.velocity_mps) / sc.own.speed_mps <= 2.0
    assert ws.contains(*sc.own.start_m) and ws.contains(*sc.own.target_m)


def test_scales_from_their_definitions():
    assert pytest.approx(9.0 / (6 * 1852.0)) == ss.K_L
    assert pytest.approx(0.25 / (10 * 1852.0 / 3600.0)) == ss.K_V
    assert pytest.approx(1.0 / 60.0, rel=1e-3) == ss.K_T  # 30 min situation length -> 30 s
    assert pytest.approx(0.81, abs=1e-3) == ss.RADIUS_M  # 1000 m x k_L


def test_committed_files_load_and_match_their_input_situations():
    files = scenario_files("standard")
    assert len(files) == 55
    for i, (f, inp, src) in enumerate(zip(files, _inputs(), INPUTS, strict=True), start=1):
        sc = load_scenario(f)
        assert (
            f.stem == sc.name
            and sc.name.startswith(f"{i:02d}_")
            and src.name.startswith(f"baseline_situation_{i:02d}_")
        )
        assert "DNV Standard Ship Encounter Set" in sc.description and "k_L" in sc.description
        _check_scenario(sc, inp)


def test_mapping_of_trafficgens_own_output():
    """Without trafficgen: map the copy of trafficgen's generated files; same structure, scaled values."""
    inputs = _inputs()
    gens = [json.loads(f.read_text(encoding="utf-8")) for f in GENERATED]
    files = ss.map_all(inputs, gens)
    assert len(files) == 55
    for (_name, text), inp in zip(files.items(), inputs, strict=True):
        import tomllib

        _check_scenario(scenario_from_mapping(tomllib.loads(text)), inp)
    # situation 01 (head-on) by hand: flat-earth offset of the target's start from own start, x k_L
    g = gens[0]
    own0 = g["ownShip"]["waypoints"][0]["position"]
    ts = g["targetShips"][0]
    p = ts["waypoints"][0]["position"]
    r_earth = 6371008.8
    dn = math.radians(p["lat"] - own0["lat"]) * r_earth
    de = math.radians(p["lon"] - own0["lon"]) * r_earth * math.cos(math.radians(own0["lat"]))
    data = ss.map_situation(1, inputs[0], g)
    o = data["obstacles"][0]
    assert o["position_m"][0] == pytest.approx(-4.5 + dn * ss.K_L, abs=0.02)
    assert o["position_m"][1] == pytest.approx(de * ss.K_L, abs=0.02)
    v = ts["waypoints"][0]["leg"]["sog"] * 1852.0 / 3600.0 * ss.K_V
    chi = math.radians(ts["initial"]["heading"])
    assert o["velocity_mps"] == pytest.approx([v * math.cos(chi), v * math.sin(chi)], abs=1e-4)
    assert o["id"] == "ts1-HO" and o["radius_m"] == ss.RADIUS_M


def test_start_inside_the_keep_out_radius_cuts_the_radius():
    sc = load_scenario(ROOT / "scenarios/standard/17_crso_otgw.toml")
    o = next(o for o in sc.obstacles if o.id == "ts2-OT-GW")
    d0 = math.dist(o.position_m, sc.own.start_m)
    assert d0 < ss.RADIUS_M
    assert o.radius_m == pytest.approx(ss.START_CLEARANCE_FRACTION * d0, abs=2e-3)


def test_regeneration_reproduces_the_committed_files():
    files = ss.regenerate()
    assert sorted(files) == [f.name for f in scenario_files("standard")]
    for name, text in files.items():
        assert (ROOT / "scenarios/standard" / name).read_text(encoding="utf-8") == text, name
