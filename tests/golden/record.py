"""Record the golden planner-decision corpus: ``python -m tests.golden.record [--out DIR]``.

Runs every thesis and challenge scenario (``scenarios/thesis/*.toml``, ``scenarios/challenge/*.toml``)
with every method in process (:func:`guidance_service.sim.scenario_run.run_scenario`) and records
each planner call (its :class:`PlannerInput`, parameters and variant) and its :class:`PlannerStep`.
One ``<scenario>__<method>.json.gz`` per run under ``tests/data/golden/``; the replay test
(``tests/test_golden_planners.py``) replays every call through the production planners.

A run whose vessel stalls (a stuck planner asked again at every control step) makes thousands of
nearly equal calls; of a run with more than ``--max-calls`` calls the first half of that budget
and an evenly spaced selection of the rest are kept (``total_calls`` says how many there were),
which keeps the corpus under 1 MB.

The calls are caught at the module functions ``navigation_function.step`` and
``stream_function.step``, which every planner call of the guidance goes through.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

from tests.golden.codec import encode_call

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "golden"
METHODS = ("nf", "sf", "nf-original", "sf-original")


def scenario_files() -> list[Path]:
    return sorted((ROOT / "scenarios" / "thesis").glob("*.toml")) + sorted(
        (ROOT / "scenarios" / "challenge").glob("*.toml")
    )


def select(calls: list[dict], max_calls: int) -> list[dict]:
    """``calls`` if at most ``max_calls``, else the first ``max_calls // 2`` and an evenly spaced
    selection of the rest (the last call included)."""
    if len(calls) <= max_calls:
        return calls
    head = max_calls // 2
    rest = calls[head:]
    n = max_calls - head
    picked = sorted({round(i * (len(rest) - 1) / (n - 1)) for i in range(n)})
    return calls[:head] + [rest[i] for i in picked]


def record(out: Path, max_calls: int) -> int:
    from guidance_service import planners
    from guidance_service.planners import navigation_function as nf_mod
    from guidance_service.planners import stream_function as sf_mod
    from guidance_service.planners.base import Variant
    from guidance_service.sim.scenario import load_scenario
    from guidance_service.sim.scenario_run import run_scenario

    planners.warm_up()
    out.mkdir(parents=True, exist_ok=True)
    calls: list[dict] = []
    params_table: list[dict] = []
    params_index: dict[str, int] = {}

    def wrap(planner: str, fn):
        def recorded(inp, params, variant=Variant.COLREGS):
            result = fn(inp, params, variant)
            calls.append(encode_call(planner, inp, params, variant, result, params_table, params_index))
            return result

        return recorded

    nf_step, sf_step = nf_mod.step, sf_mod.step
    nf_mod.step = wrap("nf", nf_step)
    sf_mod.step = wrap("sf", sf_step)
    total = 0
    try:
        for f in scenario_files():
            sc = load_scenario(f)
            for m in METHODS:
                calls.clear()
                params_table.clear()
                params_index.clear()
                run_scenario(sc, m)
                doc = {"scenario": f.relative_to(ROOT).as_posix(), "method": m, "params": params_table,
                       "total_calls": len(calls), "calls": select(calls, max_calls)}  # fmt: skip
                path = out / f"{sc.name}__{m}.json.gz"
                with gzip.open(path, "wt", encoding="utf-8", compresslevel=9) as fh:
                    json.dump(doc, fh, separators=(",", ":"))
                kept = len(doc["calls"])
                total += kept
                print(f"{sc.name:<26} {m:<12} {len(calls):5d} calls, {kept} kept", file=sys.stderr)
    finally:
        nf_mod.step, sf_mod.step = nf_step, sf_step
    print(f"{total} calls kept under {out}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.golden.record", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=DATA, help=f"output directory (default {DATA})")
    p.add_argument("--max-calls", type=int, default=400, help="calls kept per run (default 400)")
    args = p.parse_args(argv)
    return record(args.out, args.max_calls)


if __name__ == "__main__":
    raise SystemExit(main())
