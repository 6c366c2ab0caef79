"""The fleet: scenario format, judging, the barrier between vessels, and ``sil-fleet`` end to end.

Units: the ``[[vessels]]`` format (errors name the key), the per-vessel scenario a
``sil-vessel`` reads, the judge on trajectories with known geometry. Integration: two
:class:`~sil_vessel.barrier.FleetBarrier` members on one loopback Zenoh session. SIL: the head-on
fleet scenario in lockstep at ``--speedup max``: both vessels reach without collision, each
daemon saw the other vessel as a track and the evaluator judged each against the other; run
again beside a CPU-burning process, the trajectory CSVs are byte-identical.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import pytest

from guidance_service.models.cse1 import VesselState
from guidance_service.params.schema import ParamError
from guidance_service.sim.scenario import scenario_from_mapping
from sil_vessel.harness.fleet import fleet_from_mapping, judge, load_fleet, vessel_scenario_toml
from sil_vessel.harness.recorder import Sample

REPO = Path(__file__).resolve().parents[1]
FLEET = sorted((REPO / "scenarios" / "fleet").glob("*.toml"))


def _fleet(**extra):
    data = {
        "name": "f",
        "duration_s": 100.0,
        "workspace": {"size_m": [20.0, 20.0], "cells": [100, 100]},
        "vessels": [
            {"id": "a", "start_m": [8.0, 0.0], "heading_deg": 180.0, "target_m": [-8.0, 0.0]},
            {"id": "b", "start_m": [-8.0, 0.0], "heading_deg": 0.0, "target_m": [8.0, 0.0]},
        ],
    }
    data.update(extra)
    return data


def test_the_bundled_fleet_scenarios_load_with_two_or_more_vessels():
    names = [p.stem for p in FLEET]
    assert names == ["01_head_on", "02_crossing", "03_junction", "04_among_traffic"]
    counts = [len(load_fleet(p).vessels) for p in FLEET]
    assert counts == [2, 2, 3, 2]
    assert [o.id for o in load_fleet(FLEET[3]).traffic.obstacles] == ["ts1", "ts2"]


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"vessels": []}, "vessels"),
        ({"own": {"start_m": [0.0, 0.0]}}, "own"),
        ({"vessels": [{"id": "a"}, {"id": "a"}]}, "vessels"),
        ({"vessels": [{"id": "a/b"}, {"id": "c"}]}, "vessels[0].id"),
        ({"vessels": [{"id": "a"}, {"id": "b", "start_m": [50.0, 0.0]}]}, "vessels[1].start_m"),
        ({"vessels": [{"id": "a"}, {"id": "b", "speed_mps": -1.0}]}, "vessels[1].speed_mps"),
        ({"obstacles": [{"id": "a"}]}, "vessels"),
    ],
)
def test_a_bad_fleet_scenario_is_an_error_naming_the_key(change, key):
    with pytest.raises(ParamError) as err:
        fleet_from_mapping(_fleet(**change))
    assert err.value.key == key, str(err.value)


def test_each_vessel_gets_its_own_pose_and_only_the_first_publishes_the_traffic():
    fleet = load_fleet(FLEET[3])
    import tomllib

    for i, v in enumerate(fleet.vessels):
        sc = scenario_from_mapping(tomllib.loads(vessel_scenario_toml(v.scenario, with_traffic=i == 0)))
        assert sc.own == v.scenario.own
        assert sc.obstacles == (v.scenario.obstacles if i == 0 else ())
        assert sc.workspace == v.scenario.workspace


def _line(t, n0, e0, vn, ve):
    return [Sample(x, VesselState(n0 + vn * x, e0 + ve * x, math.atan2(ve, vn), math.hypot(vn, ve), 0.0, 0.0))
            for x in t]  # fmt: skip


def test_the_judge_measures_the_distance_between_the_vessels_and_flags_an_overlap():
    t = [0.1 * k for k in range(801)]
    fleet = fleet_from_mapping(_fleet())
    # parallel reciprocal tracks 4 m apart: closest approach 4 m at t = 40 s, no collision
    trajs = {"a": _line(t, 8.0, 0.0, -0.2, 0.0), "b": _line(t, -8.0, 4.0, 0.2, 0.0)}
    res = judge(fleet, trajs, {"a": None, "b": None}, 0.5, 1.5)
    assert [r.vessel_id for r in res] == ["a", "b"]
    for r in res:
        assert r.min_distance_m == pytest.approx(4.0, abs=1e-9)
        assert not r.collision and not r.reached
        assert [x.id for x in r.evaluation.targets] == ["b" if r.vessel_id == "a" else "a"]
    # on the same line: they meet, a collision for both
    trajs = {"a": _line(t, 8.0, 0.0, -0.2, 0.0), "b": _line(t, -8.0, 0.0, 0.2, 0.0)}
    assert all(r.collision for r in judge(fleet, trajs, {"a": 10.0, "b": 10.0}, 0.5, 1.5))


def test_fleet_barrier_members_wait_for_each_other_and_time_out_alone():
    from guidance_service.bus.session import open_session
    from sil_vessel.barrier import MAX_CONSECUTIVE_TIMEOUTS, FleetBarrier

    session = open_session("peer", [], [])
    try:
        a = FleetBarrier(session, "a", 2, prefix="test/barrier", timeout_s=0.3, start_timeout_s=10.0)
        b = FleetBarrier(session, "b", 2, prefix="test/barrier", timeout_s=0.3, start_timeout_s=10.0)
        got = {}
        th = threading.Thread(target=lambda: got.setdefault("a", a.arrive(0)))
        th.start()
        assert b.arrive(0) is True
        th.join(10.0)
        assert got == {"a": True} and a.timeouts == b.timeouts == 0
        th = threading.Thread(target=lambda: got.setdefault("b", b.arrive(10, count=7)))
        th.start()
        assert a.arrive(10, count=3) is True
        th.join(10.0)
        assert got["b"] is True and a.others_count(10) == 7 and b.others_count(10) == 3
        assert a.others_count(0) == 0  # a put without a count counts nothing
        for k in range(MAX_CONSECUTIVE_TIMEOUTS):
            assert a.arrive(10 * (k + 2)) is False
        assert a.timeouts == MAX_CONSECUTIVE_TIMEOUTS and a.broken
        stop = threading.Event()
        stop.set()
        assert b.arrive(100, stop) is False and b.timeouts == 0  # stopping is no timeout
        a.close()
        b.close()
    finally:
        session.close()


@pytest.mark.sil
@pytest.mark.timeout(480)
def test_sil_fleet_head_on_both_reach_without_collision_each_seeing_the_other_the_same_under_load(tmp_path):
    import subprocess
    import sys

    from sil_vessel.harness.fleet import main

    status = main(["--scenario", str(FLEET[0]), "--out", str(tmp_path), "--lockstep"])
    report = json.loads((tmp_path / "report.json").read_text())
    by_id = {v["vessel_id"]: v for v in report["vessels"]}
    assert status == 0, (tmp_path / "report.md").read_text()
    assert set(by_id) == {"alpha", "bravo"}
    for vid, other in (("alpha", "bravo"), ("bravo", "alpha")):
        v = by_id[vid]
        assert v["reached"] and not v["collision"] and v["min_distance_m"] > 1.5
        assert [t["id"] for t in v["targets"]] == [other]
        assert v["targets"][0]["situation"] == "head_on"
        summary = json.loads((tmp_path / f"{vid}.summary.json").read_text())
        assert summary["tracks"]["accepted"] > 10  # the other vessel's own Track, over the router
        assert summary["lockstep"]["answers"] > 500
        assert (tmp_path / f"{vid}.png").stat().st_size > 0
        assert (tmp_path / f"{vid}.csv").read_text().startswith("t_s,north_m")
    assert "| alpha |" in (tmp_path / "report.md").read_text()
    # the same run again beside a CPU-burning process: the same trajectories, bit for bit
    burner = subprocess.Popen(
        [sys.executable, "-c", "import time\nt = time.monotonic() + 240\nwhile time.monotonic() < t: pass"]
    )
    try:
        again = tmp_path / "again"
        assert main(["--scenario", str(FLEET[0]), "--out", str(again), "--lockstep"]) == 0
    finally:
        burner.kill()
        burner.wait(timeout=10)
    for vid in ("alpha", "bravo"):
        first, second = ((d / f"{vid}.csv").read_bytes() for d in (tmp_path, again))
        assert first.count(b"\n") > 900 and second == first  # ends at the last arrival: > 90 s each
        lock = json.loads((again / f"{vid}.summary.json").read_text())["lockstep"]
        assert lock["tracks_timeouts"] == 0 and lock["tracks_waits"] > 0  # the fleet's reports counted
