"""The Otter sails: in-process scenario runs in position mode (the sim's Rover-style steering) and one
lockstep SIL run (``sil-vessel`` with the otter profile driven by ``guidance-service`` over MAVLink).

The scenarios (``scenarios/otter/``) are a 200 m straight leg and thesis scenario 3's crossing
scaled to the Otter (lengths x 12.5, speeds x 5), in a fixed 250 m workspace.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from guidance_service.control.steering import SteeringParams
from guidance_service.sim.scenario import load_scenario
from guidance_service.sim.scenario_run import run_scenario

OTTER_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "otter"
RUNS = [("01_straight", "sf"), ("02_crossing", "nf"), ("02_crossing", "sf")]


@pytest.mark.parametrize(("name", "method"), RUNS, ids=["-".join(r) for r in RUNS])
def test_otter_scenario_reaches_the_target_in_position_mode(name, method):
    scenario = load_scenario(OTTER_DIR / f"{name}.toml")
    assert scenario.vessel_profile == "otter" and scenario.own.speed_mps == 1.0  # the service speed
    run = run_scenario(scenario, method)
    assert run.reached and not run.collision, (run.time_s, run.min_clearance_m)
    tx, ty = scenario.own.target_m
    last = run.records[-1].state
    assert math.hypot(last.north_m - tx, last.east_m - ty) <= 0.5 + 0.05  # a quarter length (+ last step)
    # underactuated: never a sway force, the speed near the service speed on the way
    assert all(r.tau_commanded[1] == 0.0 and r.tau_achieved[1] == 0.0 for r in run.records)
    speeds = [math.hypot(r.state.surge_mps, r.state.sway_mps) for r in run.records]
    assert 0.9 <= max(speeds) <= 1.0 * 1.25
    # the crossing makes the guidance leave the straight line, and it keeps clear of the keep-out disc
    if scenario.obstacles:
        assert run.min_clearance_m > 0.0 and run.travelled_m > 201.0


def test_the_otter_in_a_cross_current_with_a_mismatched_plant_still_arrives():
    """Position mode in process with a 0.2 m/s current from the west (a fifth of the path speed) and
    a plant 20 % unlike the design model: the steering crabs into the current (heading = course -
    drift angle), the hull moves sideways over the ground relative to its heading (steady sway) and
    arrives; in still water it does not crab. Without the drift compensation it stalls."""
    from guidance_service.models.environment import EnvironmentParams
    from guidance_service.sim.scenario import PlantSpec

    scenario = load_scenario(OTTER_DIR / "01_straight.toml")
    still = run_scenario(scenario, "sf")
    run = run_scenario(
        scenario, "sf", environment=EnvironmentParams(current_mps=(0.0, 0.2)), plant=PlantSpec(0.2, 1)
    )
    assert run.reached and not run.collision
    assert run.mismatch is not None and run.environment is not None
    late = [r.state for r in run.records if r.t_s > 30.0]
    assert sum(abs(st.sway_mps) for st in late) / len(late) > 0.05  # relative to the water, not the ground
    assert max(abs(r.state.sway_mps) for r in still.records if r.t_s > 30.0) < 0.02
    assert max(abs(r.state.east_m - scenario.own.start_m[1]) for r in run.records) < 5.0
    from dataclasses import replace as _replace

    from guidance_service.sim.scenario_run import run_scenario as _run

    no_crab = _run(
        scenario, "sf", environment=EnvironmentParams(current_mps=(0.0, 0.2)), plant=PlantSpec(0.2, 1),
        steering=_replace(SteeringParams(), max_drift_deg=0.0),
    )  # fmt: skip
    assert not no_crab.reached


@pytest.mark.sil
@pytest.mark.timeout(180)
def test_sil_vessel_with_the_otter_profile_driven_by_guidance_service(tmp_path):
    """The profile comes from each program's own config (``sil-vessel --config`` with ``[vessel]``,
    the daemon's ``vessel.profile``), not from the scenario: the scenario is 01_straight without its
    ``[vessel]`` table (and with the Otter's speed written out)."""
    from sil_vessel.harness.run import run_sil_scenario

    text = (OTTER_DIR / "01_straight.toml").read_text(encoding="utf-8")
    text = text.replace('[vessel]\nprofile = "otter"\n', "").replace("[own]\n", "[own]\nspeed_mps = 1.0\n")
    scenario_file = tmp_path / "straight_no_vessel.toml"
    scenario_file.write_text(text, encoding="utf-8")
    assert load_scenario(scenario_file).vessel is None
    res = run_sil_scenario(
        scenario_file,
        "sf",
        "position",
        speedup=math.inf,
        out_dir=tmp_path,
        daemon_overrides={"mission.settle_s": 0.3, "vessel.profile": "otter"},
        sil_config='[vessel]\nprofile = "otter"\n[traffic]\nstagger = false\n',
        lockstep=True,
    )
    assert res.daemon_status == 0, res.error
    assert res.run is not None and res.run.reached and not res.run.collision, res.error
    assert res.summary.get("arrived") is True
    daemon_toml = next(tmp_path.glob("*.daemon.toml")).read_text(encoding="utf-8")
    assert '[vessel]\nprofile = "otter"' in daemon_toml and "\nspeed_mps = 1.0\n" in daemon_toml
    # the vessel sailed was the Otter, at its service speed
    sil_log = next(tmp_path.glob("*.sil.log")).read_text(encoding="utf-8")
    assert "vessel otter;" in sil_log, sil_log[-2000:]
    assert max(s.state.surge_mps for s in res.samples) == pytest.approx(1.0, abs=0.15)
