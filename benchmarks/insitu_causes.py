"""What makes a planning step slower in situ: the same recorded call after different work.

``python -m benchmarks.insitu_causes N METHOD`` records the ``bench_planning`` scene's run
(:func:`benchmarks.insitu.record`) and, for up to 60 legs x 2 passes, times each recorded
``plan_next`` call (thread CPU time) and counts its minor page faults after: the leg's control
steps (in situ), the same call (hot, twice), a 16 MB array sweep (data caches and the L2/L3
copies of code evicted), a 20 ms sleep (other processes on the core), and 20,000 small tuples
allocated and freed. Prints the medians (docs/performance.md).
"""

from __future__ import annotations

import gc
import resource
import statistics
import sys
import time

import numpy as np

from benchmarks import insitu
from guidance_service.guidance import stepwise
from guidance_service.sim import scenario_run


def main(argv: list[str]) -> int:
    n, method = int(argv[0]), argv[1]
    rec = insitu.record(n, method)
    gc.collect()
    gc.freeze()
    plan, step = stepwise.plan_next, scenario_run.closed_loop_step
    big = np.ones(16 * 2**20 // 8)
    clock = time.thread_time
    keys = ("in situ", "hot", "16 MB sweep", "20 ms sleep", "tuple churn")
    times: dict[str, list[float]] = {k: [] for k in keys}
    faults: dict[str, list[int]] = {k: [] for k in keys}

    def timed(key: str, args: tuple) -> None:
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        t0 = clock()
        plan(*args)
        times[key].append((clock() - t0) * 1e6)
        faults[key].append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)

    for _ in range(2):
        for args, ctrl in zip(rec.plans[:60], rec.controls[:60], strict=True):
            for a in ctrl:
                step(*a)
            timed("in situ", args)
            timed("hot", args)
            timed("hot", args)
            big += 1.0
            timed("16 MB sweep", args)
            time.sleep(0.02)
            timed("20 ms sleep", args)
            junk = [tuple(range(8)) for _ in range(20000)]
            del junk
            timed("tuple churn", args)
    for k in keys:
        med, flt = statistics.median(times[k]), statistics.mean(faults[k])
        print(f"{k:12s} median {med:9.1f} us   minor faults/call {flt:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
