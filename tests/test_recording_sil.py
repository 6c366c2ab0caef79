"""A SIL run in lockstep (sil-vessel + guidance-service, challenge crowded_crossing: plans and
replans) recorded to MCAP: the ``mcap`` reader lists its schemas and message counts, and
``guidance-sim replay`` reproduces every planner call from it (and does not without the recorded
obstacles, or with another planner)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from guidance_service.cli import sim
from guidance_service.guidance.calls import PlannerCall
from guidance_service.recording.replay import read_recording, replay_messages
from sil_vessel.harness.run import run_sil_scenario

mcap_reader = pytest.importorskip("mcap.reader")
ROOT = Path(__file__).resolve().parents[1]


def test_a_sil_run_records_an_mcap_that_replays_every_planner_call(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    # challenge crowded_crossing: replans (the encounter picture changes) besides the regular plans,
    # and the duties memory carried between calls; in lockstep, so the run does not depend on load
    res = run_sil_scenario(
        ROOT / "scenarios" / "challenge" / "crowded_crossing.toml", "sf", "position", speedup=math.inf,
        out_dir=tmp_path, daemon_overrides={"logging.mcap_file": str(path), "mission.settle_s": 0.3},
        sil_config="[traffic]\nstagger = false\n", lockstep=True,
    )  # fmt: skip
    # arrival is not the point: the recording is, and every decision in it
    assert res.daemon_status == 0 and res.summary["replans"] > 3, res.summary
    with open(path, "rb") as f:
        s = mcap_reader.make_reader(f).get_summary()
    schemas = {x.name for x in s.schemas.values()}
    counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    protobuf = {f"seaguide.v1.{m}" for m in ("Track", "VesselState", "Plan", "Encounters", "Health")}
    assert schemas == protobuf | {"seaguide.PlannerCall"}
    assert counts["seaguide/tracks/sil/w1"] > 10 and counts["seaguide/vessels/cse1/plan"] > 5
    assert {"seaguide/vessels/cse1/state", "seaguide/vessels/cse1/encounters"} <= set(counts)
    # every planner call is recorded, and replayed to the same outcome
    assert counts["seaguide/vessels/cse1/planner_calls"] == res.summary["planner_calls"]
    assert sim.main(["replay", str(path), "--json", str(tmp_path / "replay.json")]) == 0
    out = json.loads((tmp_path / "replay.json").read_text())
    assert out["decisions"] == res.summary["planner_calls"] == out["reproduced"] > 20
    assert out["replans"] == res.summary["replans"] and out["max_deviation_m"] == 0.0
    assert out["fresh_starts"] == 1  # the first call only: the memory carried through the run
    assert "reproduced" in capsys.readouterr().out
    # the comparison can fail: with the obstacles left out of the calls, or another planner
    config, messages = read_recording(str(path))
    messages = list(messages)
    blind = replay_messages(
        config, [(k, replace(m, obstacles=()) if isinstance(m, PlannerCall) else m) for k, m in messages]
    )
    assert blind.reproduced < len(blind.decisions)
    cfg = json.loads(config)
    cfg["guidance"]["method"] = "nf"
    other = replay_messages(json.dumps(cfg), messages)
    assert other.reproduced < len(other.decisions)
