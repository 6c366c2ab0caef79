"""Closed loops in a current and wind and with a mismatched plant: the integral action, reports."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path as FsPath

import pytest

from guidance_service.allocation.qp import QpAllocator
from guidance_service.cli.sim import main
from guidance_service.control.params import ControllerParams
from guidance_service.models.cse1 import CSE1_MODEL, VesselState
from guidance_service.models.environment import EnvironmentParams, Flow, wind_velocity_ned
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path
from guidance_service.sim.closed_loop import closed_loop_step
from guidance_service.sim.report import run_summary
from guidance_service.sim.scenario import PlantSpec, load_scenario
from guidance_service.sim.scenario_run import run_scenario
from sil_vessel.autopilot import Mode
from sil_vessel.config import config_from_mapping
from sil_vessel.core import SilCore
from tests.test_sil_autopilot import arm, set_mode

ROOT = FsPath(__file__).resolve().parents[1]
HEAD_ON = ROOT / "scenarios" / "thesis" / "02_head_on.toml"

# a strong steady disturbance: 0.1 m/s current and a 4 m/s wind, both on the beam of a hull
# heading north (the wind alone is about 1.2 N of sway force)
WN, WE = wind_velocity_ned(4.0, math.radians(90.0))
DISTURBED = Flow(0.0, 0.1, WN, WE)


def _hold_error(estimate: bool) -> tuple[float, float]:
    """Follow a 3 m leg north, then hold its end for the rest of 150 s: (final error, max error)."""
    path, _ = Path.from_waypoints([(0.0, 0.0), (3.0, 0.0)], PathParams())
    params = ControllerParams(disturbance_estimate=estimate)
    alloc = QpAllocator()
    state = VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    sigma, bias, worst = 0.0, None, 0.0
    for k in range(15000):
        state, sigma, rec = closed_loop_step(
            state, sigma, path, CSE1_MODEL, alloc, params, 0.01, k * 0.01, flow=DISTURBED, bias=bias
        )
        bias = rec.next_bias
        worst = max(worst, rec.tracking_error_m)
    end = path.end_point
    return math.hypot(state.north_m - end[0], state.east_m - end[1]), worst


def test_disturbance_estimate_removes_the_steady_state_offset_of_the_backstepping_controller():
    off, worst_off = _hold_error(False)
    on, worst_on = _hold_error(True)
    assert off > 0.02  # the plain law (6.13) holds the pose off by a force / gain offset
    assert on < 0.01 * off  # the estimate removes it (measured: 0.043 m -> 5e-8 m)
    assert worst_on < 0.3 and worst_off < 0.3  # bounded throughout


def _sil_hold(integral: str, current=(0.0, 0.1)) -> SilCore:
    cfg = config_from_mapping(
        {"environment": {"current_mps": list(current)}, "station_keeping": {"integral": integral}}
    )
    c = SilCore(cfg)
    c.handle(0, arm())
    c.handle(0, set_mode(Mode.HOLD))
    c.run_until(200.0)
    return c


def test_station_keeping_integral_action_removes_the_offset_in_a_current():
    off = _sil_hold("off")
    on = _sil_hold("on")
    auto = _sil_hold("auto", current=(0.0, 0.0))
    assert not off.integral and on.integral and not auto.integral
    err_off = math.hypot(off.state.north_m, off.state.east_m)
    err_on = math.hypot(on.state.north_m, on.state.east_m)
    # P loop: v_d = F / (m22 k_vel + d22) with F = d22 * 0.1 m/s, e = v_d / k_pos = 0.032 m
    assert err_off == pytest.approx(1.33 * 0.1 / (24.11 * 0.8 + 1.33) / 0.2, rel=0.1)
    assert err_on < 0.05 * err_off
    assert auto.state.north_m == 0.0 and auto.state.east_m == 0.0  # still water: nothing moves


def test_sil_plant_mismatch_and_environment_from_the_config():
    cfg = config_from_mapping(
        {"sim": {"plant_mismatch": 0.2, "seed": 5}, "environment": {"wind_speed_mps": 3.0}}
    )
    c = SilCore(cfg)
    assert c.mismatch is not None and c.mismatch.seed == 5 and c.plant.params != c.model.params
    assert c.environment is not None and c.integral
    c.run_until(5.0)  # disarmed: the wind from the north pushes the hull south
    assert c.state.north_m < 0.0


def test_scenario_run_with_a_mismatched_plant_is_seeded_and_reported():
    sc = load_scenario(HEAD_ON)
    env = EnvironmentParams(current_mps=(0.0, 0.05))
    a = run_scenario(sc, "nf", environment=env, plant=PlantSpec(0.2, 3))
    b = run_scenario(sc, "nf", environment=env, plant=PlantSpec(0.2, 3))
    c = run_scenario(sc, "nf", environment=env, plant=PlantSpec(0.2, 4))
    assert a.records == b.records and a.records != c.records
    s = run_summary(a)
    assert s["reached"] and not s["collision"]
    assert s["plant_mismatch"]["seed"] == 3 and s["plant_mismatch"]["fraction"] == 0.2
    assert s["environment"]["current_mps"] == [0.0, 0.05]
    assert s["disturbance_estimate"] is True
    t = s["tracking"]
    assert 0.0 < t["rms_position_error_m"] <= t["max_position_error_m"] < 0.5
    assert 0.0 < t["rms_cross_track_m"] <= t["max_cross_track_m"]
    assert t["path_deviation"]["samples"] > 100 and t["path_deviation"]["rms_m"] <= t["rms_position_error_m"]


def _brute_deviation(run, settle_time_s: float = 10.0, step_m: float = 0.02) -> tuple[float, float]:
    """Oracle of ``path_deviation``: every position against every segment of the same polyline."""
    import numpy as np

    path = run.guidance.path
    pts = np.array([(r.state.north_m, r.state.east_m) for r in run.records if r.t_s >= settle_time_s])
    per = max(8, math.ceil(path.length() / max(path.n_segments, 1) / step_m))
    sig = np.linspace(0.0, path.end_sigma, path.n_segments * per + 1)
    poly = np.array([(s.north_m, s.east_m) for s in (path.sample(float(x)) for x in sig)])
    a, ab = poly[:-1], poly[1:] - poly[:-1]
    q = pts[:, None, :]
    t = np.clip(((q - a) * ab).sum(axis=2) / np.maximum((ab * ab).sum(axis=1), 1e-18), 0.0, 1.0)
    d = q - (a + t[..., None] * ab)
    best = np.sqrt((d * d).sum(axis=2).min(axis=1))
    return float(np.sqrt(np.mean(best * best))), float(best.max())


def test_path_deviation_equals_the_all_segments_oracle():
    from guidance_service.sim.report import path_deviation

    sc = load_scenario("bundled:thesis/03_crossing.toml")
    run = run_scenario(sc, "sf", environment=EnvironmentParams(current_mps=(0.05, 0.0)))
    dev = path_deviation(run)
    rms, mx = _brute_deviation(run)
    assert dev["samples"] > 100
    # the report rounds to 0.1 mm
    assert dev["rms_m"] == pytest.approx(rms, abs=6e-5) and dev["max_m"] == pytest.approx(mx, abs=6e-5)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "guidance_service.cli.sim", "run", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_cli_run_with_current_and_mismatch_writes_tracking_and_conditions(tmp_path):
    proc = _cli(
        str(HEAD_ON), "--method", "sf", "--out", str(tmp_path), "--no-plots",
        "--current", "0.05", "0.0", "--plant-mismatch", "0.2", "--seed", "2",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    (s,) = json.loads((tmp_path / "report.json").read_text())
    assert s["plant_mismatch"]["seed"] == 2 and s["environment"]["current_mps"] == [0.05, 0.0]
    assert s["tracking"]["rms_position_error_m"] is not None
    assert "tracking rms" in proc.stderr
    assert "Path following" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (("--plant-mismatch", "0.9"), "plant.mismatch"),
        (("--current", "7", "0"), "environment.current_mps[0]"),
    ],
)
def test_cli_run_rejects_bad_conditions_naming_the_key(tmp_path, capsys, args, key):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(HEAD_ON), "--method", "nf", "--out", str(tmp_path), *args])
    assert exc.value.code == 2
    assert key in capsys.readouterr().err
