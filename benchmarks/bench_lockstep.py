"""Lockstep pair throughput: one ``sil-vessel --lockstep --speedup max`` + one ``guidance-service``.

Target (issue): a lockstep pair runs a thesis scenario at >= 50x real time, i.e. <= 20,000 us of
wall time per simulated second. ``python -m benchmarks.bench_lockstep [SCENARIO...]`` runs each
scenario (default: 02_head_on, 03_crossing, 07_complex; planner sf, position setpoints) through
:func:`sil_vessel.harness.run.run_sil_scenario` and prints the vessel's own figure (simulated
time over the wall time of its loop, from the first step to the stop: process start-up and
planner compilation excluded), the CPU time each process used per simulated second from the
vessel's start on (``/proc``: what the two loops cost; the pair alternates, so on an idle
machine the wall time per simulated second is about their sum plus the hand-overs), the CPU
time both processes used over the whole run and the machine's load average (on a loaded
machine each hand-over waits for a time slice, and the factor falls with the load). The
``cases()`` figure (the
``python -m benchmarks`` table) is the whole run including start-up, per simulated second.
"""

from __future__ import annotations

import math
import os
import re
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

from benchmarks.harness import Case

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("02_head_on", "03_crossing", "07_complex")
TARGET_FACTOR = 50.0
TARGET_US_PER_SIM_S = 1e6 / TARGET_FACTOR
_STOPPED = re.compile(r"stopped at t = ([0-9.]+) s sim after ([0-9.]+) s wall")


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _proc_cpu_s(pid: int) -> float | None:
    """User + system CPU of process ``pid`` so far (Linux ``/proc``; None when gone)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _LoopCpu:
    """CPU of each process of the pair from the vessel's start (``during``) to its exit, sampled
    every 20 ms from ``/proc`` (what the loops cost, start-up excluded)."""

    def __init__(self) -> None:
        self.cpu_s: dict[str, float] = {}

    def __call__(self, ctx: dict) -> None:
        pids = {"vessel": ctx["sil"].pid, "daemon": ctx["daemon"].pid}
        first = {k: _proc_cpu_s(p) for k, p in pids.items()}

        def watch() -> None:
            while True:
                now = {k: _proc_cpu_s(p) for k, p in pids.items()}
                if all(v is None for v in now.values()):
                    return
                for k, v in now.items():
                    f = first[k]
                    if v is not None and f is not None:
                        self.cpu_s[k] = v - f
                time.sleep(0.02)

        threading.Thread(target=watch, daemon=True).start()


def run_pair(name: str, out_dir: Path) -> tuple[float, float, dict, float, dict[str, float]]:
    """One lockstep run of thesis scenario ``name``: (simulated s, loop wall s, lockstep counters,
    CPU s of both processes over the whole run, start-up included, and CPU s of each process
    from the vessel's start on)."""
    from sil_vessel.harness.run import run_sil_scenario

    cpu0 = _children_cpu_s()
    loop_cpu = _LoopCpu()
    res = run_sil_scenario(
        ROOT / "scenarios" / "thesis" / f"{name}.toml",
        "sf",
        "position",
        speedup=math.inf,
        out_dir=out_dir,
        lockstep=True,
        during=loop_cpu,
    )
    if res.run is None:
        raise RuntimeError(f"{name}: {res.error}")
    log = (out_dir / f"{name}__sf__position.sil.log").read_text(encoding="utf-8")
    m = _STOPPED.search(log)
    if m is None:
        raise RuntimeError(f"{name}: no stop line in the vessel's log")
    time.sleep(0.05)  # the watcher's last sample
    cpu = dict(loop_cpu.cpu_s)
    lock = res.summary.get("lockstep", {})
    return float(m.group(1)), float(m.group(2)), lock, _children_cpu_s() - cpu0, cpu


def cases() -> list[Case]:
    tmp = Path(tempfile.mkdtemp(prefix="bench-lockstep-"))
    sim_s = run_pair("02_head_on", tmp / "probe")[0]  # deterministic: the same length every run

    def func() -> object:
        return run_pair("02_head_on", tmp / "run")

    return [
        Case(
            "lockstep pair 02_head_on sf per sim s (with start-up)",
            func,
            number=1,
            repeat=1,
            target_us=TARGET_US_PER_SIM_S,
            unit_scale=sim_s,
            note=f"{sim_s:.1f} s simulated",
        )
    ]


def main(argv: list[str]) -> int:
    names = argv or list(DEFAULT)
    tmp = Path(tempfile.mkdtemp(prefix="bench-lockstep-"))
    worst = math.inf
    for name in names:
        load0 = os.getloadavg()[0]
        sim_s, wall_s, lock, cpu_s, loop = run_pair(name, tmp / name)
        factor = sim_s / wall_s
        worst = min(worst, factor)
        load = (load0 + os.getloadavg()[0]) / 2
        per = ", ".join(f"{k} {1e3 * v / sim_s:.1f}" for k, v in sorted(loop.items()))
        print(
            f"{name}: {sim_s:.1f} s simulated in {wall_s:.2f} s wall = {factor:.1f}x real time "
            f"(target >= {TARGET_FACTOR:g}x); answers {lock.get('answers')}; CPU per simulated s "
            f"(ms, the loops): {per}; CPU of both processes {cpu_s:.1f} s for the whole run "
            f"(start-up included); load average {load:.1f} on {os.cpu_count()} CPUs"
        )
    return 0 if worst >= TARGET_FACTOR else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
