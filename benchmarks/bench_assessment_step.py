"""The encounter-assessment and obstacle-prediction stages of one planning step, alone.

The same inputs as the ``breakdown`` cases of :mod:`benchmarks.bench_planning` (which this
reuses), only those two stages: ``ObstacleArrays.predicted_from`` on a tuple of ``Obstacle`` and
``assess_indexed`` on the predicted columns, with 50 and 1,000 obstacles. Budgets (alone):
prediction <= 6 us / 80 us, assessment <= 30 us / 100 us.
"""

from __future__ import annotations

import dataclasses

from benchmarks.bench_planning import _breakdown
from benchmarks.harness import Case

_TARGETS_US = {
    ("obstacle prediction", 50): 6.0,
    ("obstacle prediction", 1000): 80.0,
    ("assessment", 50): 30.0,
    ("assessment", 1000): 100.0,
}


def cases() -> list[Case]:
    out: list[Case] = []
    for method in ("nf", "sf"):
        for n in (50, 1000):
            for case in _breakdown(method, n):
                stage = case.name.split(": ", 1)[1]
                target = _TARGETS_US.get((stage, n))
                if target is not None:
                    out.append(dataclasses.replace(case, target_us=target))
    return out
