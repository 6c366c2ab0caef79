"""Run every ``benchmarks/bench_*.py`` (or those whose name contains FILTER) and print medians.

Two columns: ``hot`` (the call repeated back to back) and, for the planning and control cases,
``in situ`` (the same kind of call replayed inside a recorded closed-loop run, ``benchmarks.insitu``);
a target is checked on the in-situ figure when there is one.

After each module has built its cases the objects alive so far are moved to the garbage
collector's permanent generation (``gc.freeze()``), as ``guidance-service`` does after start-up:
otherwise every full collection rescans the ~100,000 objects of numpy, scipy, numba and zenoh and
adds its pause to whichever call it lands in (up to +90 % on the 50-obstacle planning step).
"""

from __future__ import annotations

import gc
import importlib
import pkgutil
import sys
from pathlib import Path

from benchmarks.harness import Result, run_case


def _fmt_us(v: float) -> str:
    return f"{v:,.1f} us" if v < 10_000 else f"{v / 1000:,.2f} ms"


def main(argv: list[str]) -> int:
    flt = argv[0] if argv else ""
    here = Path(__file__).parent
    mods = sorted(m.name for m in pkgutil.iter_modules([str(here)]) if m.name.startswith("bench_"))
    rows: list[tuple[str, str, str, str, str, str, str]] = []
    failed = 0
    for name in mods:
        if flt and flt not in name:
            continue
        mod = importlib.import_module(f"benchmarks.{name}")
        results: dict[str, Result] = {}
        cases = mod.cases()
        gc.collect()
        gc.freeze()  # as the daemon after start-up (module docstring)
        for case in cases:
            res = run_case(case)
            results[case.name] = res
            target = f"<= {_fmt_us(case.target_us)}" if case.target_us is not None else ""
            ok = ""
            headline = res.insitu_us if res.insitu_us is not None else res.median_us
            if case.target_us is not None:
                ok = "ok" if headline <= case.target_us else "MISS"
            ratio = ""
            if case.baseline and case.baseline in results:
                r = results[case.baseline].median_us / res.median_us
                ratio = f"{r:,.1f}x vs {case.baseline}"
                if case.min_ratio is not None:
                    ratio += f" (>= {case.min_ratio:g}x)"
                    if r < case.min_ratio:
                        ok = "MISS"
                    elif not ok:
                        ok = "ok"
            failed += ok == "MISS"
            insitu = _fmt_us(res.insitu_us) if res.insitu_us is not None else ""
            label = f"{name[6:]}: {case.name}"
            hot = _fmt_us(res.median_us) if case.timed else ""
            rows.append((label, hot, insitu, target, ratio, ok, res.insitu_note))
            print(f"  {label:<58} {rows[-1][1]:>12} {insitu:>12}", file=sys.stderr, flush=True)
    w = max((len(r[0]) for r in rows), default=10)
    print(f"\n{'benchmark':<{w}}  {'hot':>12}  {'in situ':>12}  {'target':<14}  {'ratio':<30}  status  note")
    print("-" * (w + 100))
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:>12}  {r[2]:>12}  {r[3]:<14}  {r[4]:<30}  {r[5]:<6}  {r[6]}")
    print(f"\n{len(rows)} benchmarks, {failed} missed their target")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
