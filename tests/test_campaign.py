"""``guidance-sim campaign``: a small campaign on the local pool and on a Dask LocalCluster, bad input."""

from __future__ import annotations

import csv
import json

import pytest

from guidance_service.cli.sim import main
from guidance_service.sim.campaign import report

SCENARIOS = ("scenarios/thesis/02_head_on.toml", "scenarios/standard/01_ho.toml")
RUN_KEYS = {
    "compliant",
    "checks",
    "scenario",
    "method",
    "reached",
    "collision",
    "min_distance_m",
    "path_length_m",
    "straight_length_m",
    "time_s",
    "targets",
}
TARGET_KEYS = {"id", "situation", "role", "min_distance_m", "checks"}


@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(["campaign", *SCENARIOS, "--method", "nf,sf", "--out", str(out), "--workers", "2"]) == 0
    return out


def test_local_pool_writes_every_file_with_the_schema(local_campaign):
    out = local_campaign
    runs = json.loads((out / "campaign.json").read_text())
    assert [(r["scenario"], r["method"]) for r in runs] == [
        ("02_head_on", "nf"),
        ("02_head_on", "sf"),
        ("01_ho", "nf"),
        ("01_ho", "sf"),
    ]
    for r in runs:
        assert set(r) >= RUN_KEYS and "error" not in r
        assert r["straight_length_m"] > 0 and r["path_length_m"] >= r["straight_length_m"] - 1e-6
        assert len(r["targets"]) == 1
        assert {"C8a", "C9"} <= set(r["checks"])
        for t in r["targets"]:
            assert set(t) >= TARGET_KEYS
            assert t["min_distance_m"] == pytest.approx(r["min_distance_m"])
            for chk in t["checks"].values():
                assert set(chk) == {"pass", "value", "threshold"} and isinstance(chk["pass"], bool)
        for ext in ("csv", "png"):
            assert (out / "runs" / f"{r['scenario']}__{r['method']}.{ext}").stat().st_size > 0
    with open(out / "campaign.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and set(report.CSV_COLUMNS) == set(rows[0])
    md = (out / "campaign.md").read_text()
    assert "## Pass rate per check" in md and "## Per situation type" in md and "## Per method" in md
    assert "(runs/02_head_on__nf.png)" in md
    for p in report.PLOTS:
        assert (out / p).read_bytes()[:4] == b"\x89PNG"


def test_dask_cluster_gives_the_same_results_as_the_local_pool(local_campaign, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
    ) as cluster:
        rc = main(
            [
                "campaign",
                *SCENARIOS,
                "--method",
                "nf,sf",
                "--out",
                str(tmp_path),
                "--no-plots",
                "--quiet",
                "--dask-scheduler",
                cluster.scheduler_address,
            ]
        )
    assert rc == 0
    assert json.loads((tmp_path / "campaign.json").read_text()) == json.loads(
        (local_campaign / "campaign.json").read_text()
    )
    assert (tmp_path / "runs" / "01_ho__sf.csv").read_text() == (
        local_campaign / "runs" / "01_ho__sf.csv"
    ).read_text()


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["nosuchset"], "SET_OR_FILE"),
        (["missing.toml"], "SET_OR_FILE"),
        (["random", "--count", "0"], "--count"),
        (["random", "--seed", "-1"], "--seed"),
        (["random", "--seed", "x"], "--seed"),
        (["thesis", "--method", "nf,xx"], "--method"),
        (["thesis", "--workers", "0"], "--workers"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_argument(argv, names, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["campaign", *argv, "--out", str(tmp_path)])
    assert exc.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert names in last and "error" in last


def test_bad_scenario_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[own]\nspeed_mps = -1.0\n')
    with pytest.raises(SystemExit) as exc:
        main(["campaign", str(bad), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "own.speed_mps" in capsys.readouterr().err


def test_pass_rates_and_worst_runs_by_hand():
    def t(id_, sit, ok):
        return {
            "id": id_,
            "situation": sit,
            "role": "give_way",
            "min_distance_m": 1.0,
            "checks": {"C1": {"pass": ok, "value": 1.0, "threshold": 0.81}},
        }

    recs = [
        {
            "scenario": "a",
            "method": "nf",
            "reached": True,
            "collision": False,
            "min_distance_m": 2.0,
            "targets": [t("ts1", "head_on", True), t("ts2", "crossing", False)],
        },
        {
            "scenario": "a",
            "method": "sf",
            "reached": True,
            "collision": True,
            "min_distance_m": 0.5,
            "targets": [t("ts1", "head_on", False), t("ts2", "crossing", False)],
        },
    ]
    recs[1]["checks"] = {"C9": {"pass": False, "value": 200.0, "threshold": 100.0}}
    assert report.pass_rates(recs, "check") == {"all": {"C1": (1, 4), "C9": (0, 1)}}
    assert report.pass_rates(recs, "situation") == {"crossing": {"C1": (0, 2)}, "head_on": {"C1": (1, 2)}}
    assert report.pass_rates(recs, "method") == {"nf": {"C1": (1, 2)}, "sf": {"C1": (0, 2), "C9": (0, 1)}}
    md = report.markdown_summary(recs)
    worst = [line for line in md.splitlines() if line.startswith("| a |")]
    assert worst[0].startswith("| a | sf |")  # the collision first
    assert "ts1: C1; ts2: C1; run: C9" in worst[0]
    assert "| 25 % (1/4) |" in md


def test_unreachable_dask_scheduler_exits_2(tmp_path, capsys):
    pytest.importorskip("distributed")
    with pytest.raises(SystemExit) as exc:
        main(["campaign", "thesis", "--out", str(tmp_path), "--dask-scheduler", "tcp://127.0.0.1:1"])
    assert exc.value.code == 2
    assert "--dask-scheduler" in capsys.readouterr().err.strip().splitlines()[-1]
