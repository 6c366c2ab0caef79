"""``guidance-sim campaign SET_OR_FILES... --method nf,sf --out DIR [--workers N] [--seed S --count N]
[--dask-scheduler ADDR]``.

Runs every (scenario, method) pair in parallel, on a local process pool (``--workers``, default
all cores) or on an existing Dask cluster (``--dask-scheduler tcp://HOST:8786``, needs the
``campaign`` extra); both are :class:`concurrent.futures.Executor` s and take the same code path
(:func:`guidance_service.sim.campaign.runner.run_campaign`). SET is ``standard``, ``random``
(``--seed``, ``--count``), ``thesis``, ``challenge``, or scenario files.

Writes ``campaign.json``, ``campaign.csv``, ``campaign.md``, three summary plots and
``runs/<scenario>__<method>.csv|png`` into ``--out``. A progress bar on a terminal, one line a run
otherwise.

Exit codes: 0 the campaign ran (failing runs are data), 1 the output could not be written, 2 bad
input (one line naming the argument).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from guidance_service.guidance.stepwise import METHODS


def _int_in(name: str, lo: int, hi: int) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in [{lo}, {hi}], got {text!r}")
        return v

    return conv


def _methods(text: str) -> tuple[str, ...]:
    ms = tuple(m.strip() for m in text.split(","))
    bad = [m for m in ms if m not in METHODS]
    if bad or not ms:
        raise argparse.ArgumentTypeError(
            f"unknown method(s) {', '.join(map(repr, bad))} (allowed: {', '.join(METHODS)})"
        )
    return tuple(dict.fromkeys(ms))


def add_campaign(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "sets",
        nargs="+",
        metavar="SET_OR_FILE",
        help="standard, random, thesis, challenge or scenario .toml files",
    )
    p.add_argument(
        "--method", type=_methods, default=("nf", "sf"), help="comma-separated methods (default nf,sf)"
    )
    p.add_argument(
        "--out", default="out/campaign", metavar="DIR", help="output directory (default out/campaign)"
    )
    p.add_argument(
        "--workers",
        type=_int_in("--workers", 1, 1024),
        default=None,
        metavar="N",
        help="local worker processes (default: all cores; ignored with --dask-scheduler)",
    )
    p.add_argument(
        "--seed",
        type=_int_in("--seed", 0, 2**63 - 1),
        default=0,
        metavar="S",
        help="random set seed (default 0)",
    )
    p.add_argument(
        "--count",
        type=_int_in("--count", 1, 100_000),
        default=50,
        metavar="N",
        help="random set size (default 50)",
    )
    p.add_argument(
        "--dask-scheduler",
        default=None,
        metavar="ADDR",
        help="run on this Dask scheduler (tcp://HOST:8786) instead of a local pool",
    )
    p.add_argument("--no-plots", action="store_true", help="skip every PNG (faster)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


class _Progress:
    """A bar on a terminal, one line a run otherwise (both on stderr)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, rec: dict[str, Any]) -> None:
        if self.quiet:
            return
        wall = time.perf_counter() - self.t0
        if self.tty:
            w = 30
            fill = round(w * done / total)
            print(
                f"\r[{'#' * fill}{'.' * (w - fill)}] {done}/{total} runs, {wall:.0f} s",
                end="",
                file=sys.stderr,
                flush=True,
            )
            if done == total:
                print(file=sys.stderr)
            return
        d = rec["min_distance_m"]
        state = rec.get("error") or (
            f"{'reached' if rec['reached'] else 'NOT REACHED'} "
            f"{'COLLISION' if rec['collision'] else 'no collision'} "
            f"min distance {'-' if d is None else f'{d:.2f}'} m"
        )
        print(
            f"[{done}/{total}] {rec['scenario']} {rec['method']}: {state} ({wall:.0f} s)",
            file=sys.stderr,
            flush=True,
        )


def cmd_campaign(args: argparse.Namespace) -> int:
    from concurrent.futures import Executor, ProcessPoolExecutor

    from guidance_service.params import ParamError
    from guidance_service.sim.campaign import report, runner, sets

    parser: argparse.ArgumentParser = args._parser
    try:
        scenarios = sets.resolve(args.sets, seed=args.seed, count=args.count)
    except ParamError as exc:
        parser.error(f"argument SET_OR_FILE: {exc}")
    tasks = runner.make_tasks(scenarios, args.method, args.out, plots=not args.no_plots)
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"guidance-sim campaign: error: cannot write output to {args.out!r}: {exc}", file=sys.stderr)
        return 1
    client = None
    executor: Executor
    if args.dask_scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            parser.error("argument --dask-scheduler: needs the 'campaign' extra (pip install distributed)")
        try:
            client = Client(args.dask_scheduler, timeout=10)
        except (OSError, ValueError, TimeoutError) as exc:
            parser.error(f"argument --dask-scheduler: cannot connect to {args.dask_scheduler!r}: {exc}")
        executor = client.get_executor()
        where = f"Dask scheduler {args.dask_scheduler}"
    else:
        workers = args.workers or os.cpu_count() or 1
        runner.warm_up()  # compile the planner kernels once; forked workers inherit them
        fork = "fork" in multiprocessing.get_all_start_methods()
        executor = ProcessPoolExecutor(
            max_workers=min(workers, max(1, len(tasks))),
            mp_context=multiprocessing.get_context("fork") if fork else None,
        )
        where = f"{workers} local workers"
    t0 = time.perf_counter()
    try:
        with executor:
            records = runner.run_campaign(tasks, executor, _Progress(args.quiet))
    finally:
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    meta = {"runs": len(records), "methods": ",".join(args.method), "sets": " ".join(args.sets), "on": where}
    if "random" in args.sets:
        meta["random"] = f"seed {args.seed}, count {args.count}"
    try:
        report.write_campaign(args.out, records, meta, plots=not args.no_plots)
    except OSError as exc:
        print(f"guidance-sim campaign: error: cannot write output to {args.out!r}: {exc}", file=sys.stderr)
        return 1
    errors = sum(bool(r.get("error")) for r in records)
    print(
        f"{len(records)} runs on {where} in {wall:.1f} s ({errors} with errors); "
        f"wrote {args.out}/campaign.json, campaign.csv, campaign.md and runs/"
    )
    return 0
