"""The README's main command (``sil-demo``, sil_vessel.harness.demo): the dashboard URL first, the dashboard
wired to both processes and stopped at the end, and the exit status from the run's outcome."""

from __future__ import annotations

import urllib.request
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from guidance_service.sim import report
from sil_vessel.harness import demo, procs
from sil_vessel.harness import run as sil_run


class FakeDashboard:
    url = "http://127.0.0.1:8123/"
    zenoh_endpoint = "tcp/127.0.0.1:7999"

    def __init__(self) -> None:
        self.stopped = 0

    def stop(self) -> int:
        self.stopped += 1
        return 0


def _result(reached: bool = True, collision: bool = False, compliant: bool = True) -> Any:
    evaluation = SimpleNamespace(compliant=compliant, targets=())
    run = SimpleNamespace(reached=reached, collision=collision, evaluation=evaluation)
    ok = reached and not collision and compliant
    return SimpleNamespace(run=run, ok=ok, error="", wall_s=1.0)


@pytest.fixture
def fakes(monkeypatch, tmp_path):
    calls: dict[str, Any] = {"dashboards": []}

    def start_dashboard(log_path: Path, http_port: int | None = None) -> FakeDashboard:
        calls["dashboard_args"] = (log_path, http_port)
        d = FakeDashboard()
        calls["dashboards"].append(d)
        return d

    def run_sil_scenario(*args: Any, **kwargs: Any) -> Any:
        calls["run_kwargs"] = kwargs
        return calls.get("result", _result())

    monkeypatch.setattr(procs, "start_dashboard", start_dashboard)
    monkeypatch.setattr(sil_run, "run_sil_scenario", run_sil_scenario)
    monkeypatch.setattr(report, "write_reports", lambda out, runs, plots: [out / "report.md"])
    monkeypatch.setattr(report, "markdown_report", lambda rows: "| table |")
    monkeypatch.setattr(report, "run_summary", lambda run: {})
    calls["out"] = ["--out", str(tmp_path / "demo")]
    return calls


def test_the_dashboard_url_is_printed_before_the_run_and_the_dashboard_is_stopped(fakes, capsys):
    assert demo.main(fakes["out"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == f"watch live: {FakeDashboard.url}"
    (d,) = fakes["dashboards"]
    assert d.stopped == 1
    kw = fakes["run_kwargs"]
    assert kw["daemon_overrides"] == {"zenoh.connect": [FakeDashboard.zenoh_endpoint]}
    assert list(kw["sil_extra_args"]) == ["--zenoh-connect", FakeDashboard.zenoh_endpoint]
    assert kw["speedup"] == demo.DEFAULT_SPEEDUP


def test_no_dashboard_skips_it(fakes, capsys):
    assert demo.main([*fakes["out"], "--no-dashboard"]) == 0
    assert fakes["dashboards"] == []
    assert "watch live" not in capsys.readouterr().out
    assert "daemon_overrides" not in fakes["run_kwargs"]


def test_record_mcap_asks_the_daemon_for_a_recording_beside_the_dashboard_endpoint(fakes, tmp_path):
    path = tmp_path / "run.mcap"
    assert demo.main([*fakes["out"], "--record-mcap", str(path)]) == 0
    assert fakes["run_kwargs"]["daemon_overrides"] == {
        "zenoh.connect": [FakeDashboard.zenoh_endpoint],
        "logging.mcap_file": str(path.resolve()),
    }
    assert demo.main([*fakes["out"], "--no-dashboard", "--record-mcap", str(path)]) == 0
    assert fakes["run_kwargs"]["daemon_overrides"] == {"logging.mcap_file": str(path.resolve())}


@pytest.mark.parametrize("outcome", [dict(reached=False), dict(collision=True)], ids=str)
def test_exit_status_is_1_unless_reached_without_collision(fakes, outcome):
    fakes["result"] = _result(**outcome)
    assert demo.main(fakes["out"]) == 1
    assert fakes["dashboards"][0].stopped == 1


def test_a_non_compliant_verdict_is_reported_and_exits_1_only_when_compliance_is_required(fakes, capsys):
    fakes["result"] = _result(compliant=False)
    assert demo.main(fakes["out"]) == 0
    assert "OK, but not COLREGs compliant" in capsys.readouterr().out
    assert demo.main([*fakes["out"], "--require-compliant"]) == 1
    assert "FAILED" in capsys.readouterr().out
    assert all(d.stopped == 1 for d in fakes["dashboards"])


def test_a_failed_run_exits_1_and_still_stops_the_dashboard(fakes):
    fakes["result"] = SimpleNamespace(run=None, ok=False, error="boom", wall_s=1.0)
    assert demo.main(fakes["out"]) == 1
    assert fakes["dashboards"][0].stopped == 1


def test_an_interrupted_run_exits_130_and_still_stops_the_dashboard(fakes, monkeypatch):
    def explode(*args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(sil_run, "run_sil_scenario", explode)
    assert demo.main(fakes["out"]) == 130
    assert fakes["dashboards"][0].stopped == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["--speedup", "0"],
        ["--speedup", "1000"],
        ["--dashboard-port", "70000"],
        ["--scenario", "nope.toml"],
        ["--scenario", "bundled:thesis/nope.toml"],
    ],
)
def test_bad_arguments_exit_2_without_starting_anything(fakes, argv, capsys):
    assert demo.main([*fakes["out"], *argv]) == 2
    assert fakes["dashboards"] == [] and "run_kwargs" not in fakes
    assert capsys.readouterr().err.count("\n") == 1


def test_start_dashboard_serves_the_page_on_loopback_and_stops(tmp_path):
    d = procs.start_dashboard(tmp_path / "dashboard.log", http_port=0)
    try:
        assert d.url.startswith("http://127.0.0.1:") and d.zenoh_endpoint.startswith("tcp/127.0.0.1:")
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # loopback, never a proxy
        with opener.open(d.url, timeout=5) as r:
            assert r.status == 200 and b"seaguide" in r.read()
    finally:
        status = d.stop()
    assert status == 0


@pytest.mark.sil
def test_the_demo_run_reaches_the_dashboard_with_state_and_traffic(tmp_path, monkeypatch, capsys):
    import json
    import time

    real_run = sil_run.run_sil_scenario
    seen: dict[str, Any] = {}

    def run_and_look(*args: Any, **kwargs: Any) -> Any:
        def during(ctx: dict[str, Any]) -> None:  # poll the page's view while the vessel runs
            url = capsys.readouterr().out.split("watch live: ", 1)[1].split()[0]
            opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
            t_end = time.monotonic() + 15.0
            while time.monotonic() < t_end and not seen.get("ok"):
                with opener.open(url + "view.json", timeout=5) as r:
                    view = json.loads(r.read())
                seen["vessels"] = [v.get("id") for v in view["vessels"]]
                seen["tracks"] = sorted(t.get("id") for t in view["tracks"])
                seen["ok"] = seen["vessels"] == ["cse1"] and "ts1" in seen["tracks"]
                time.sleep(0.2)

        seen["res"] = res = real_run(*args, during=during, **kwargs)
        return res

    monkeypatch.setattr(sil_run, "run_sil_scenario", run_and_look)
    status = demo.main(["--speedup", "20", "--dashboard-port", "0", "--out", str(tmp_path / "demo")])
    assert seen.get("ok"), seen
    run = seen["res"].run
    assert run is not None and run.reached and not run.collision, seen["res"].error
    # exit 0: reached without collision (the COLREGs verdict is reported, not an exit condition
    # without --require-compliant; the default 02_head_on/sf is a known C4a failure,
    # tests/evaluation_known.py)
    assert status == 0
