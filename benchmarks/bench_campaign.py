"""Campaign throughput: the in-process scenario run's real-time factor and the standard campaign.

Targets (issue): every in-process run (planner -> Bézier QP -> controller -> allocator -> plant,
100 Hz control) >= 200x real time, i.e. <= 5,000 us of wall time per simulated second (the
``per sim s`` cases below, one per scenario and method); the 110-run standard campaign
(``guidance-sim campaign standard --method nf,sf --workers 2``) in <= 3 min wall on 2 cores.

``python -m benchmarks.bench_campaign`` prints the median real-time factor over the thesis
scenarios (nf and sf); ``--campaign`` also times the standard campaign with 2 workers (a
subprocess, with plots) and prints where the time of one run goes (cProfile, top entries).
"""

from __future__ import annotations

import cProfile
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.harness import Case

ROOT = Path(__file__).resolve().parents[1]
CASES = (
    "scenarios/thesis/02_head_on.toml",
    "scenarios/thesis/07_complex.toml",
    "scenarios/standard/36_crgw_crgw_crgw.toml",
)
TARGET_US_PER_SIM_S = 1e6 / 200.0


def _load(path: str):
    from guidance_service.sim.scenario import load_scenario

    return load_scenario(ROOT / path)


def cases() -> list[Case]:
    from guidance_service import planners
    from guidance_service.sim.scenario_run import run_scenario

    planners.warm_up()
    out = []
    for path in CASES:
        sc = _load(path)
        for method in ("nf", "sf"):
            sim_s = run_scenario(sc, method).time_s  # the run is deterministic: same length every call

            def func(sc=sc, method=method):
                return run_scenario(sc, method)

            out.append(
                Case(
                    f"run {sc.name} {method} per sim s",
                    func,
                    number=1,
                    repeat=1,
                    target_us=TARGET_US_PER_SIM_S,
                    unit_scale=sim_s,
                    note=f"{sim_s:.1f} s simulated",
                )
            )
    return out


def median_real_time_factor(paths: list[Path]) -> tuple[float, list[tuple[str, str, float]]]:
    from guidance_service import planners
    from guidance_service.sim.scenario import load_scenario
    from guidance_service.sim.scenario_run import run_scenario

    planners.warm_up()
    rows = []
    for p in paths:
        sc = load_scenario(p)
        for m in ("nf", "sf"):
            t0 = time.perf_counter()
            run = run_scenario(sc, m)
            rows.append((sc.name, m, run.time_s / (time.perf_counter() - t0)))
    return statistics.median(r[2] for r in rows), rows


def profile_one(path: str = CASES[0], method: str = "nf", top: int = 15) -> None:
    from guidance_service.sim.scenario_run import run_scenario

    sc = _load(path)
    pr = cProfile.Profile()
    pr.enable()
    run_scenario(sc, method)
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(top)


def time_standard_campaign(workers: int = 2) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "guidance_service.cli.sim",
                "campaign",
                "standard",
                "--method",
                "nf,sf",
                "--workers",
                str(workers),
                "--out",
                tmp,
                "--quiet",
            ],
            check=True,
            cwd=ROOT,
        )
        return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    med, rows = median_real_time_factor(sorted((ROOT / "scenarios/thesis").glob("*.toml")))
    for name, m, rtf in rows:
        print(f"  {name:<20} {m:<3} {rtf:7.1f}x real time")
    print(f"median real-time factor {med:.1f}x (target >= 200x)")
    if "--campaign" in argv:
        profile_one()
        wall = time_standard_campaign()
        print(f"standard campaign (110 runs, 2 workers, plots): {wall:.1f} s wall (target <= 180 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
