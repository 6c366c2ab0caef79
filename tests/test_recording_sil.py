"""A short SIL run (sil-vessel + guidance-service, DNV head-on situation 01) recorded to MCAP: the
``mcap`` reader lists its schemas and message counts, and ``guidance-sim replay`` reproduces every
planner decision from it (and does not when the recorded tracks are left out)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from guidance_service.cli import sim
from guidance_service.recording.replay import read_recording, replay_messages
from guidance_service.wire.track_pb2 import Track
from sil_vessel.harness.run import run_sil_scenario

mcap_reader = pytest.importorskip("mcap.reader")
ROOT = Path(__file__).resolve().parents[1]


def test_a_sil_run_records_an_mcap_that_replays_to_the_same_decisions(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    # in lockstep, so the run (and whether a planner call adds no waypoint, which leaves no Plan
    # message but updates the planners' memory: docs/recording.md) does not depend on host load
    res = run_sil_scenario(
        ROOT / "scenarios" / "standard" / "01_ho.toml", "sf", "position", speedup=math.inf, out_dir=tmp_path,
        daemon_overrides={"logging.mcap_file": str(path), "mission.settle_s": 0.3},
        sil_config="[traffic]\nstagger = false\n", lockstep=True,
    )  # fmt: skip
    # arrival is not the point: the recording is, and every decision in it
    assert res.daemon_status == 0 and len(res.summary["waypoints"]) > 4, res.summary
    with open(path, "rb") as f:
        s = mcap_reader.make_reader(f).get_summary()
    schemas = {x.name for x in s.schemas.values()}
    counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    assert schemas == {f"seaguide.v1.{m}" for m in ("Track", "VesselState", "Plan", "Encounters", "Health")}
    assert counts["seaguide/tracks/sil/ts1-HO"] > 10 and counts["seaguide/vessels/cse1/plan"] > 5
    assert {"seaguide/vessels/cse1/state", "seaguide/vessels/cse1/encounters"} <= set(counts)
    # the decisions: as many as the daemon's waypoints after the start, all reproduced
    assert sim.main(["replay", str(path), "--json", str(tmp_path / "replay.json")]) == 0
    out = json.loads((tmp_path / "replay.json").read_text())
    assert out["decisions"] == len(res.summary["waypoints"]) - 1 == out["reproduced"] > 3
    assert "reproduced" in capsys.readouterr().out
    # the comparison can fail: without the tracks the head-on avoidance is not reproduced
    config, messages = read_recording(str(path))
    blind = replay_messages(config, [(k, m) for k, m in messages if not isinstance(m, Track)])
    assert blind.reproduced < len(blind.decisions)
