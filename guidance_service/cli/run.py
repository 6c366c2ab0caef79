"""``guidance-sim run [SCENARIO.toml...] [--set NAME]... --method METHOD|all [--out DIR]``.

A scenario is a file path or a bundled name ``bundled:SET/NAME.toml``; ``--set thesis`` adds every
bundled scenario of a set (:mod:`guidance_service.sim.bundled`).

Runs each scenario in process with each method (a registered planner method, ``all``: every
one of :func:`~guidance_service.planners.registry.methods`) (planner -> Bézier QP -> controller ->
allocator -> plant, obstacles moving) and writes ``report.json``, ``report.md`` and
``runs/<scenario>__<method>.{csv,png}`` (see :mod:`guidance_service.sim.report`).

Conditions (each overrides the scenario's keys): ``--current N E`` (m/s, the ``[environment]``
current), ``--wind SPEED FROM_DEG``, ``--plant-mismatch F`` (``[plant] mismatch``) and ``--seed S``
(the mismatch's and the environment's seed); ``--disturbance-estimate auto|on|off`` (auto: on
when the run has current, wind or a mismatch). Every run's summary line and ``report.json`` give
the path-following error and the conditions.

Exit codes: 0 every run reached its target with no collision and a compliant verdict, 1
otherwise (the reports are still written), 2 bad arguments or a bad scenario file (one line
naming the key).
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from typing import Any

from guidance_service.guidance.stepwise import METHODS

ALL = "all"


def add_run(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO.toml", help="scenario files or bundled:SET/NAME.toml names"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME",
        dest="sets",
        help="add every bundled scenario of the set NAME (thesis, challenge, ...); repeatable",
    )
    p.add_argument(
        "--method",
        default=ALL,
        type=_methods,
        metavar="METHOD[,METHOD...]|all",
        help=f"waypoint planners, comma-separated ({', '.join(METHODS)}); 'all' runs every one (default all)",
    )
    p.add_argument("--out", default="out/run", metavar="DIR", help="output directory (default out/run)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (faster)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--current", nargs=2, type=float, metavar=("NORTH", "EAST"), help="current over ground, m/s"
    )
    p.add_argument(
        "--wind", nargs=2, type=float, metavar=("SPEED", "FROM_DEG"), help="mean wind, m/s, coming from (deg)"
    )
    p.add_argument(
        "--plant-mismatch",
        type=float,
        metavar="F",
        help="perturb the plant's mass, added mass, damping by U[1-F, 1+F]",
    )
    p.add_argument("--seed", type=int, metavar="S", help="seed of the plant mismatch and the environment")
    p.add_argument(
        "--disturbance-estimate",
        choices=("auto", "on", "off"),
        default="auto",
        help="controller's disturbance estimate (auto: on with current, wind or mismatch)",
    )


def conditions(args: argparse.Namespace, scenario: Any) -> tuple[Any, Any]:
    """``(environment, plant)`` of a scenario with the command line's overrides applied.

    Raises :class:`~guidance_service.params.ParamError` naming the key for bad values."""
    from guidance_service.models.environment import EnvironmentParams
    from guidance_service.params.schema import from_mapping, to_mapping
    from guidance_service.sim.scenario import PlantSpec

    env = to_mapping(scenario.environment) if scenario.environment is not None else {}
    if args.current is not None:
        env["current_mps"] = list(args.current)
    if args.wind is not None:
        env["wind_speed_mps"], env["wind_from_deg"] = args.wind
    if args.seed is not None:
        env["seed"] = args.seed
    plant = to_mapping(scenario.plant)
    if args.plant_mismatch is not None:
        plant["mismatch"] = args.plant_mismatch
    if args.seed is not None:
        plant["seed"] = args.seed
    return from_mapping(EnvironmentParams, env, "environment"), from_mapping(PlantSpec, plant, "plant")


def _methods(text: str) -> tuple[str, ...]:
    """``--method``: ``all`` or a comma-separated list of registered methods."""
    if text == ALL:
        return tuple(METHODS)
    names = tuple(m.strip() for m in text.split(","))
    bad = [m for m in names if m not in METHODS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown method {', '.join(bad) or text!r} (choose from {', '.join(METHODS)}, all)"
        )
    return tuple(dict.fromkeys(names))


def cmd_run(args: argparse.Namespace) -> int:
    from guidance_service.params import ParamError
    from guidance_service.sim import bundled
    from guidance_service.sim.report import run_summary, write_reports
    from guidance_service.sim.scenario import load_scenario
    from guidance_service.sim.scenario_run import run_scenario

    parser: argparse.ArgumentParser = args._parser
    files = list(args.scenarios)
    for name in args.sets:
        try:
            files += bundled.set_members(name)
        except ValueError as exc:
            parser.error(f"argument --set: {exc}")
    if not files:
        parser.error("give scenario files or --set NAME")
    try:
        scenarios = [load_scenario(f) for f in files]
    except ParamError as exc:
        parser.error(f"scenario: {exc}")
    methods = args.method
    from guidance_service import planners

    planners.warm_up()  # compile the kernels now, not inside the first timed planner step
    gc.collect()
    gc.freeze()  # as the daemon: full collections need not rescan the libraries' objects
    runs = []
    ok = True
    estimate = {"auto": None, "on": True, "off": False}[args.disturbance_estimate]
    for sc in scenarios:
        try:
            env, plant = conditions(args, sc)
        except ParamError as exc:
            parser.error(f"{sc.source or sc.name}: {exc}")
        for m in methods:
            t0 = time.perf_counter()
            try:
                run = run_scenario(sc, m, environment=env, plant=plant, disturbance_estimate=estimate)
            except ParamError as exc:
                parser.error(f"{sc.source or sc.name}: {exc}")
            wall = time.perf_counter() - t0
            runs.append(run)
            s = run_summary(run)
            good = s["reached"] and not s["collision"] and s["colregs_compliant"]
            ok &= good
            if not args.quiet:
                clear = "-" if s["min_clearance_m"] is None else f"{s['min_clearance_m']:5.2f}"
                rms = s["tracking"]["rms_position_error_m"]
                track = "-" if rms is None else f"{rms:.3f}"
                print(
                    f"{sc.name:<26} {m:<12} {'reached' if s['reached'] else 'NOT REACHED':<11} "
                    f"{'COLLISION' if s['collision'] else 'no collision':<12} "
                    f"path {s['path_length_m']:6.2f} m  clearance {clear} m  "
                    f"COLREGs {'yes' if s['colregs_compliant'] else 'NO '}  tracking rms {track} m  "
                    f"({wall:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    try:
        files = write_reports(args.out, runs, plots=not args.no_plots)
    except OSError as exc:
        print(f"guidance-sim run: error: cannot write output to {args.out!r}: {exc}", file=sys.stderr)
        return 1
    print((files[1]).read_text(encoding="utf-8"))
    print(f"wrote {files[0].parent}/report.json, report.md and {len(runs)} runs under runs/")
    return 0 if ok else 1
