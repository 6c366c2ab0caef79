import csv
import itertools
import json
import subprocess
import sys

import pytest

SCENARIO = "scenarios/thesis/02_head_on.toml"


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "guidance_service.cli.sim", "run", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def test_run_writes_report_json_markdown_csv_and_plot(tmp_path):
    out = tmp_path / "out"
    r = _run(SCENARIO, "--method", "nf", "--out", str(out))
    assert r.returncode in (0, 1), r.stderr
    report = json.loads((out / "report.json").read_text())
    assert len(report) == 1
    row = report[0]
    for key in (
        "scenario",
        "method",
        "reached",
        "collision",
        "path_length_m",
        "time_s",
        "min_clearance_m",
        "colregs_compliant",
        "encounters",
        "planner_steps",
        "planner_step_median_us",
    ):
        assert key in row
    assert row["scenario"] == "02_head_on" and row["method"] == "nf"
    assert row["encounters"][0]["obstacle"] == "ts1" and "reason" in row["encounters"][0]
    # the evaluator's per-target checks and the scale they were judged at
    (tgt,) = row["targets"]
    assert (tgt["id"], tgt["situation"], tgt["role"]) == ("ts1", "head_on", "give_way")
    assert {"C1", "C1b", "C2", "C3", "C4a", "C4b"} == set(tgt["checks"])
    assert all(set(c) == {"pass", "value", "threshold"} for c in tgt["checks"].values())
    assert set(row["run_checks"]) >= {"C8a", "C9"}
    every = [c["pass"] for c in tgt["checks"].values()] + [c["pass"] for c in row["run_checks"].values()]
    assert row["colregs_compliant"] is all(every)
    assert row["evaluation_scale"]["k_L"] == pytest.approx(9.0 / (6 * 1852.0))
    assert row["evaluation_scale"]["k_T"] == pytest.approx(0.025, rel=1e-3)
    md = (out / "report.md").read_text()
    assert "| 02_head_on | nf |" in md
    with open(out / "runs" / "02_head_on__nf.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for col in (
        "t_s",
        "north_m",
        "east_m",
        "heading_deg",
        "north_d_m",
        "s",
        "X_N",
        "ts1_north_m",
        "ts1_east_m",
    ):
        assert col in header
    t = [float(x[0]) for x in rows[1:]]
    assert max(b - a for a, b in itertools.pairwise(t)) <= 0.1 + 1e-9  # >= 10 Hz
    png = (out / "runs" / "02_head_on__nf.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert r.returncode == (0 if row["reached"] and not row["collision"] and row["colregs_compliant"] else 1)


@pytest.mark.parametrize(
    ("content", "key"),
    [
        ("name = 'x'\n[own]\nspeed_mps = 'fast'\n", "own.speed_mps"),
        ("name = 'x'\nbogus = 1\n", "bogus"),
        ("name = 'x'\n[planner.nf]\nkappa = -1.0\n", "planner.nf.kappa"),
    ],
)
def test_bad_scenario_file_exits_2_with_one_line_naming_the_key(tmp_path, content, key):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    r = _run(str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    last = r.stderr.strip().splitlines()[-1]
    assert key in last


def test_unknown_method_is_a_usage_error(tmp_path):
    r = _run(SCENARIO, "--method", "astar", "--out", str(tmp_path))
    assert r.returncode == 2 and "--method" in r.stderr
