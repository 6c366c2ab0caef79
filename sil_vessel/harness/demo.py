"""The README's main command: a vessel avoids a ship under COLREGs, over real links, watched live.

::

    sil-demo [--scenario FILE|bundled:SET/NAME.toml] [--method nf|sf] [--mode position|thrust]
             [--speedup N] [--out DIR] [--no-dashboard] [--dashboard-port PORT] [--require-compliant]

(also ``python -m sil_vessel.harness.demo``). Starts ``guidance-dashboard`` on loopback (port
8080 when free, else a free one; it listens for Zenoh on the loopback port it reports) and
prints ``watch live: http://127.0.0.1:PORT/`` before the run; then ``guidance-service`` (a
Zenoh peer listening on loopback: no router, no multicast) and ``sil-vessel`` with the
scenario (default: thesis scenario 2, head-on) whose traffic it publishes on Zenoh, with
MAVLink 2 between them
(:func:`sil_vessel.harness.run.run_sil_scenario`). Both also connect to the dashboard, so its
page shows the daemon's state, plan and encounters and the traffic. ``--no-dashboard`` skips it.

Speed: ``--speedup`` defaults to 5x: the scenario's ~107 s of simulated time take ~22 s of wall
time (about 25 s in all with the start-up), enough to open the page and watch the head-on
encounter (closest approach about 12 s into the run) while it happens, and still well under a
minute; the page also draws the history from the start when it is opened late.

Progress is printed every 10 s of simulated time; at the end the KPI table (reached, collision,
minimum clearance, path length, COLREGs verdict from the recorded trajectory), ``report.md``/
``report.json``, the trajectory CSV and a trajectory plot are written to ``--out`` (default
``out/demo``), and the dashboard (only the process this command started) is stopped. Exit
status 0 when the vessel reached the target without collision (the COLREGs evaluation is
reported, with every failing check named; with ``--require-compliant`` a non-compliant verdict
exits 1 too), 1 when it did not reach, collided or the run failed, 2 for bad arguments, 130 when
interrupted (Ctrl-C or SIGTERM: the processes it started are stopped first).
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: the default scenario, shipped with the package (:mod:`guidance_service.sim.bundled`)
DEFAULT_SCENARIO = "bundled:thesis/02_head_on.toml"
#: default speedup: a watchable run (module docstring)
DEFAULT_SPEEDUP = 5.0
PROG = "sil-demo"


def build_parser() -> argparse.ArgumentParser:
    """The demo's argument parser (errors: one line, exit status 2)."""
    from guidance_service.cli.common import OneLineArgumentParser

    p = OneLineArgumentParser(prog="sil-demo", description=__doc__.split("\n")[0])
    p.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        help=f"scenario TOML or bundled:SET/NAME.toml (default {DEFAULT_SCENARIO}: thesis scenario 2)",
    )
    p.add_argument("--method", choices=("nf", "sf"), default="sf", help="waypoint planner (default sf)")
    p.add_argument("--mode", choices=("position", "thrust"), default="position", help="setpoint mode")
    p.add_argument(
        "--speedup",
        type=float,
        default=DEFAULT_SPEEDUP,
        help=f"simulation speedup in [0.1, 100] (default {DEFAULT_SPEEDUP:g}: about 25 s, watchable)",
    )
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--no-dashboard", action="store_true", help="do not start guidance-dashboard")
    p.add_argument(
        "--dashboard-port",
        type=int,
        default=None,
        metavar="PORT",
        help="the dashboard's HTTP port on 127.0.0.1 (default 8080 when free, else a free one; 0 = any)",
    )
    p.add_argument(
        "--record-mcap",
        metavar="PATH",
        default=None,
        help="the daemon records what it publishes and receives on Zenoh to this MCAP file "
        "(docs/recording.md; list it with python -m guidance_service.recording PATH)",
    )
    p.add_argument(
        "--require-compliant",
        action="store_true",
        help="exit 1 also when the COLREGs evaluation is not compliant (default: reported only)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo (module docstring); returns the exit status."""
    from guidance_service.cli.common import fail

    args = build_parser().parse_args(argv)
    if not 0.1 <= args.speedup <= 100.0:
        return fail(PROG, "--speedup must be in [0.1, 100]")
    if args.dashboard_port is not None and not 0 <= args.dashboard_port <= 65535:
        return fail(PROG, "--dashboard-port must be in [0, 65535]")
    from guidance_service.sim import bundled

    if bundled.is_bundled(args.scenario):
        try:
            scenario = bundled.bundled_path(args.scenario)
        except ValueError as exc:
            return fail(PROG, str(exc))
    else:
        scenario = Path(args.scenario)
    if not scenario.exists():
        return fail(PROG, f"scenario {scenario} not found")
    from sil_vessel.harness.procs import start_dashboard

    out = Path(args.out)
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    print(
        f"seaguide demo: {scenario.name}, planner {args.method}, {args.mode} setpoints, {args.speedup:g}x",
        flush=True,
    )
    # SIGTERM unwinds like Ctrl-C, so the processes this command started are stopped (by pid)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    dashboard = None
    try:
        if not args.no_dashboard:
            try:
                dashboard = start_dashboard(logs / "dashboard.log", args.dashboard_port)
            except RuntimeError as exc:
                print(f"  note: no dashboard ({exc}); the run goes on without it", flush=True)
        return _run(args, scenario, out, dashboard)
    except KeyboardInterrupt:
        print("demo: interrupted; the processes it started are stopped", file=sys.stderr)
        return 130
    finally:
        if dashboard is not None:
            dashboard.stop()
        signal.signal(signal.SIGTERM, previous)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _run(args: argparse.Namespace, scenario: Path, out: Path, dashboard: Any) -> int:
    from guidance_service.sim.report import markdown_report, run_summary, write_reports
    from guidance_service.sim.scenario import load_scenario
    from sil_vessel.harness.run import run_sil_scenario

    vessel = load_scenario(scenario).vessel_profile
    links = (
        "  guidance-service (Zenoh peer, loopback) <- MAVLink 2 -> "
        f"sil-vessel ({vessel} + traffic on Zenoh)"
    )
    extra: dict[str, Any] = {}
    overrides: dict[str, Any] = {}
    if dashboard is not None:
        print(f"watch live: {dashboard.url}", flush=True)
        links += "\n  both -> Zenoh -> guidance-dashboard (the live page)"
        ep = dashboard.zenoh_endpoint
        overrides["zenoh.connect"] = [ep]
        extra["sil_extra_args"] = ["--zenoh-connect", ep]
    if args.record_mcap:
        overrides["logging.mcap_file"] = str(Path(args.record_mcap).resolve())
        links += f"\n  guidance-service -> {args.record_mcap} (MCAP recording of the bus)"
    if overrides:
        extra["daemon_overrides"] = overrides
    print(links, flush=True)
    res = run_sil_scenario(
        scenario, args.method, args.mode, speedup=args.speedup, out_dir=out / "logs",
        progress=lambda line: print("  " + line, flush=True), **extra,
    )  # fmt: skip
    if res.run is None:
        print(f"demo: the run failed: {res.error}", file=sys.stderr)
        print(f"  logs in {out / 'logs'}", file=sys.stderr)
        return 1
    files = write_reports(out, [res.run], plots=True)
    print()
    print(markdown_report([run_summary(res.run)]))
    for e in res.run.evaluation.targets:
        failed = ", ".join(f"{c.name} ({c.note})" if c.note else c.name for c in e.checks if not c.passed)
        print(f"  {e.id}: {e.situation}, {e.role}: {'NOT compliant - ' + failed if failed else 'compliant'}")
    if res.error:
        print(f"  note: {res.error}")
    r = res.run
    safe = r.reached and not r.collision
    passed = safe and (r.evaluation.compliant or not args.require_compliant)
    outcome = "OK" if res.ok else ("OK, but not COLREGs compliant" if passed else "FAILED")
    print(
        f"\n  {outcome}: reached {'yes' if r.reached else 'no'}, collision {'yes' if r.collision else 'no'}, "
        f"COLREGs {'compliant' if r.evaluation.compliant else 'NOT compliant'}; wall time {res.wall_s:.1f} s"
    )
    print("  files: " + ", ".join(str(f) for f in files))
    if dashboard is not None:
        print(f"  dashboard stopped (it served {dashboard.url}; its log is {out / 'logs' / 'dashboard.log'})")
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
