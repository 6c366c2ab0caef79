"""``guidance-sim replay FILE.mcap``: a daemon's recording fed back into the planners offline
(:mod:`guidance_service.recording.replay`).

Prints one line per decision (planner call) that differs and a summary line ``replay: N
decisions (W waypoints, K none), M reproduced (max deviation D m)``; ``--json PATH`` writes the
result as JSON. Exit status 0 when every decision is reproduced, 1 when one is not (or the
recording has none), 2 for a file that is not a ``guidance-service`` recording.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_replay(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", metavar="FILE.mcap", help="a guidance-service --record-mcap recording")
    p.add_argument(
        "--tolerance-m", type=float, default=1e-6, metavar="M", help="a decision is reproduced this close"
    )
    p.add_argument("--json", metavar="PATH", help="write the result as JSON")


def cmd_replay(args: argparse.Namespace) -> int:
    from guidance_service.recording.replay import read_recording, replay_messages

    try:
        config, messages = read_recording(args.recording)
        res = replay_messages(config, messages, tolerance_m=args.tolerance_m)
    except (OSError, ValueError) as exc:
        print(f"guidance-sim: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    for d in res.decisions:
        if d.deviation_m > res.tolerance_m:
            print(f"decision {d.index} at t={d.t_s:.3f}: recorded {d.recorded}, replayed {d.replayed}")
    added = sum(d.recorded is not None for d in res.decisions)
    print(
        f"replay: {len(res.decisions)} decisions ({added} waypoints, {len(res.decisions) - added} none), "
        f"{res.reproduced} reproduced (max deviation {res.max_deviation_m:.3g} m)"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(res.as_dict(), f, indent=1)
    return 0 if res.decisions and res.reproduced == len(res.decisions) else 1
