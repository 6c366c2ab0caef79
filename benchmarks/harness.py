"""Timing harness shared by the benchmark modules."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Case:
    """One timed callable.

    ``number`` calls per batch, ``repeat`` batches; the figure is the median per-call time.
    ``target_us`` is the issue's target (<=), shown beside the figure. ``baseline`` names
    another case in the same module: the table then shows ``baseline / this`` as a ratio.
    ``unit_scale`` divides the per-call time (e.g. a call that runs 1000 steps reports per step).
    ``insitu`` gives the in-situ figure of the same call (us) and a note (``benchmarks.insitu``:
    the calls of a recorded closed-loop run replayed with the work between them); the target is
    then checked on it, and both figures are the thread's CPU time (preemption on a shared machine
    left out), not wall time.
    """

    name: str
    func: Callable[[], object]
    number: int = 1000
    repeat: int = 15
    target_us: float | None = None
    baseline: str | None = None
    min_ratio: float | None = None
    unit_scale: float = 1.0
    note: str = ""
    insitu: Callable[[], tuple[float, str]] | None = None
    timed: bool = True  # False: ``func`` is not timed (a figure measured elsewhere, ``insitu`` only)


@dataclass(frozen=True)
class Result:
    case: Case
    median_us: float
    p90_us: float
    insitu_us: float | None = None
    insitu_note: str = ""


def run_case(case: Case) -> Result:
    if not case.timed:
        assert case.insitu is not None
        value, note = case.insitu()
        return Result(case, float("nan"), float("nan"), value, note)
    case.func()  # warm-up
    # with an in-situ column both are the thread's CPU time (benchmarks.insitu), else wall time
    clock = time.thread_time if case.insitu is not None else time.perf_counter
    per_call = []
    for _ in range(case.repeat):
        t0 = clock()
        for _ in range(case.number):
            case.func()
        per_call.append((clock() - t0) / case.number / case.unit_scale * 1e6)
    per_call.sort()
    insitu_us, note = case.insitu() if case.insitu is not None else (None, "")
    p90 = per_call[int(0.9 * (len(per_call) - 1))]
    return Result(case, statistics.median(per_call), p90, insitu_us, note)
