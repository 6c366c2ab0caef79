"""``guidance-sim``: in-process simulations of the guidance stack.

Subcommands are registered in :data:`SUBCOMMANDS` as ``(name, add_arguments, handler)``:

* ``follow``: follow a Bézier path through waypoints with the backstepping controller and the
  QP thrust allocator (sections 6.1, 6.2) and write ``trajectory.csv``, ``summary.json`` and
  ``trajectory.png``.
* ``run``: run scenario files with the stepwise COLREGs planners and write reports
  (:mod:`guidance_service.cli.run`).
* ``campaign``: run scenario sets with several methods in parallel on a local process pool or a
  Dask cluster and write campaign tables (:mod:`guidance_service.cli.campaign`).
* ``replay``: feed a ``guidance-service --record-mcap`` recording back into the planners and
  compare the decisions (:mod:`guidance_service.cli.replay`).

Exit codes: 0 success (for ``follow``: the vessel reached the end of the path), 1 the run
completed without reaching the goal or could not write its output, 2 bad arguments (one line
on stderr after the usage).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from guidance_service.cli.campaign import add_campaign, cmd_campaign
from guidance_service.cli.replay import add_replay, cmd_replay
from guidance_service.cli.run import add_run, cmd_run
from guidance_service.frames import deg

if TYPE_CHECKING:
    from guidance_service.sim.closed_loop import StepRecord

Handler = Callable[[argparse.Namespace], int]
AddArguments = Callable[[argparse.ArgumentParser], None]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose error message is guaranteed to be one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        super().error(" ".join(str(message).split()))


def _positive_float(name: str, hi: float) -> Callable[[str], float]:
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (0.0 < v <= hi):
            raise argparse.ArgumentTypeError(f"{name} must be in (0, {hi:g}], got {text!r}")
        return v

    return conv


# ---- follow -----------------------------------------------------------------------------------
def _add_follow(p: argparse.ArgumentParser) -> None:
    from guidance_service.sim.follow import DEFAULT_WAYPOINTS

    default_wps = ";".join(f"{n:g},{e:g}" for n, e in DEFAULT_WAYPOINTS)
    p.add_argument(
        "--waypoints",
        default=default_wps,
        metavar='"N,E;N,E;..."',
        help=f"waypoints in metres, north,east pairs separated by ';' (default: {default_wps})",
    )
    p.add_argument(
        "--speed",
        type=_positive_float("--speed", 5.0),
        default=None,
        metavar="MPS",
        help="desired path speed in m/s (default 0.2)",
    )
    p.add_argument("--out", default="out/follow", metavar="DIR", help="output directory (default out/follow)")
    p.add_argument(
        "--dt",
        type=_positive_float("--dt", 0.5),
        default=None,
        metavar="S",
        help="control step in s (default 0.01, i.e. 100 Hz)",
    )
    p.add_argument(
        "--max-time",
        type=_positive_float("--max-time", 1e6),
        default=None,
        metavar="S",
        help="simulated time limit in s (default 600)",
    )
    p.add_argument(
        "--start",
        default=None,
        metavar='"N,E,HEADING_DEG"',
        help="start pose (default: at rest on the first waypoint, heading along the path)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _cmd_follow(args: argparse.Namespace) -> int:
    from guidance_service.sim import follow as fl
    from guidance_service.sim.closed_loop import FollowParams

    parser: argparse.ArgumentParser = args._parser
    try:
        waypoints = fl.parse_waypoints(args.waypoints)
    except ValueError as exc:
        parser.error(f"argument --waypoints: {exc}")
    start = None
    if args.start is not None:
        try:
            start = fl.parse_start(args.start)
        except ValueError as exc:
            parser.error(f"argument --start: {exc}")
    if args.dt is not None and args.dt < 1e-4:
        parser.error(f"argument --dt: must be >= 0.0001, got {args.dt:g}")
    params = fl.with_overrides(FollowParams(), speed_mps=args.speed, dt_s=args.dt, max_time_s=args.max_time)

    def progress(rec: StepRecord) -> None:
        s = rec.state
        print(
            f"t={rec.t_s:7.1f} s  s={rec.sigma:6.3f}  N={s.north_m:7.2f} E={s.east_m:7.2f} "
            f"psi={deg(s.heading_rad):7.1f} deg  err={rec.tracking_error_m:.3f} m",
            file=sys.stderr,
            flush=True,
        )

    t0 = time.perf_counter()
    try:
        run = fl.simulate_follow(
            waypoints, params=params, start=start, progress=None if args.quiet else progress
        )
    except ValueError as exc:  # e.g. a path the generator cannot build through these waypoints
        parser.error(f"argument --waypoints: {exc}")
    wall = time.perf_counter() - t0
    r = run.result
    summary = fl.summary_of(
        run,
        wall_time_s=round(wall, 4),
        real_time_factor=round(r.time_s / wall, 1) if wall > 0 else None,
    )
    try:
        files = fl.write_follow_outputs(args.out, run, summary)
    except OSError as exc:
        print(f"guidance-sim follow: error: cannot write output to {args.out!r}: {exc}", file=sys.stderr)
        return 1
    rms = summary["rms_tracking_error_m"]
    mx = summary["max_tracking_error_m"]
    print(
        f"{'reached' if r.reached else 'NOT reached'} in {r.time_s:.2f} s "
        f"(path {summary['path_length_m']:.2f} m, {r.n_steps} steps, "
        f"{summary['real_time_factor']}x real time); "
        f"tracking error after {params.settle_time_s:g} s: rms {rms if rms is None else f'{rms:.4f}'} m, "
        f"max {mx if mx is None else f'{mx:.4f}'} m; saturated {100 * r.saturated_fraction:.1f}% of steps, "
        f"qp fallbacks {r.n_fallbacks}"
    )
    print("wrote " + ", ".join(str(f) for f in files))
    return 0 if r.reached else 1


SUBCOMMANDS: list[tuple[str, str, AddArguments, Handler]] = [
    (
        "follow",
        "follow a Bézier path through waypoints (backstepping + QP allocation)",
        _add_follow,
        _cmd_follow,
    ),
    ("run", "run scenario files with the COLREGs planners and write reports", add_run, cmd_run),
    (
        "campaign",
        "run scenario sets (standard, random, thesis, challenge, files) with several methods in parallel",
        add_campaign,
        cmd_campaign,
    ),
    ("replay", "feed a guidance-service MCAP recording back into the planners", add_replay, cmd_replay),
]


def build_parser() -> argparse.ArgumentParser:
    """The ``guidance-sim`` parser with one sub-parser per entry of :data:`SUBCOMMANDS`."""
    parser = _Parser(
        prog="guidance-sim", description="In-process simulations of the seaguide guidance stack."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, help_text, add_arguments, handler in SUBCOMMANDS:
        sp = sub.add_parser(name, help=help_text, description=help_text)
        add_arguments(sp)
        sp.set_defaults(_handler=handler, _parser=sp)
    return parser


_VALUE_OPTIONS = ("--waypoints", "--start")
_NEGATIVE = re.compile(r"^-\.?\d")


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--waypoints -8,0;...`` -> ``--waypoints=-8,0;...`` (argparse would take ``-8,0`` for an option)."""
    out: list[str] = []
    it = iter(argv)
    for a in it:
        if a in _VALUE_OPTIONS:
            nxt = next(it, None)
            if nxt is not None and _NEGATIVE.match(nxt):
                out.append(f"{a}={nxt}")
                continue
            out.append(a)
            if nxt is not None:
                out.append(nxt)
            continue
        out.append(a)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``guidance-sim`` console script."""
    args = build_parser().parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    return int(args._handler(args))


if __name__ == "__main__":
    raise SystemExit(main())
