"""Run (scenario, method) pairs on any :class:`concurrent.futures.Executor`.

A local :class:`~concurrent.futures.ProcessPoolExecutor` or a Dask cluster's
``distributed.Client(addr).get_executor()`` take the same path: :func:`run_campaign` submits
:func:`run_task` once per :class:`Task`; each worker runs the scenario in process, writes
``runs/<scenario>__<method>.csv`` (and ``.png``) itself and returns a small JSON-ready
:func:`run_record` (no trajectories cross the process boundary).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from guidance_service.sim.scenario import Scenario


@dataclass(frozen=True, slots=True)
class Task:
    """One run: ``scenario`` with ``method``, files under ``out_dir/runs``."""

    scenario: Scenario
    method: str
    out_dir: str
    plots: bool = True

    @property
    def stem(self) -> str:
        return f"{self.scenario.name}__{self.method}"


def _r(x: float, digits: int = 4) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


def _checks(checks: Any) -> dict[str, dict[str, Any]]:
    return {
        ch.name: {"pass": bool(ch.passed), "value": _r(ch.value), "threshold": _r(ch.threshold)}
        for ch in checks
    }


def target_results(run: Any) -> list[dict[str, Any]]:
    """Per-target results of a run from its evaluation (:mod:`guidance_service.evaluation`):
    ``id``, ``situation``, ``role``, ``min_distance_m`` and ``checks`` as
    ``{name: {"pass", "value", "threshold"}}`` (non-finite numbers as ``None``)."""
    return [
        {
            "id": t.id,
            "situation": t.situation,
            "role": t.role,
            "min_distance_m": _r(t.min_distance_m),
            "checks": _checks(t.checks),
        }
        for t in run.evaluation.targets
    ]


def run_record(run: Any) -> dict[str, Any]:
    """The ``campaign.json`` object of one :class:`~guidance_service.sim.scenario_run.ScenarioRun`."""
    sc = run.scenario
    targets = target_results(run)
    dists = [t["min_distance_m"] for t in targets if t["min_distance_m"] is not None]
    straight = math.hypot(sc.own.target_m[0] - sc.own.start_m[0], sc.own.target_m[1] - sc.own.start_m[1])
    return {
        "scenario": sc.name,
        "method": run.method,
        "reached": bool(run.reached),
        "collision": bool(run.collision),
        "min_distance_m": min(dists) if dists else None,
        "path_length_m": _r(run.path_length_m),
        "travelled_m": _r(run.travelled_m),
        "straight_length_m": _r(straight),
        "time_s": _r(run.time_s, 2),
        "compliant": bool(run.evaluation.compliant),
        "checks": _checks(run.evaluation.run_checks),
        "targets": targets,
    }


_WARM = False


def warm_up() -> None:
    """Compile (or load) the planner kernels and freeze the GC once per process."""
    global _WARM
    if not _WARM:
        import gc

        from guidance_service import planners

        planners.warm_up()
        gc.collect()
        gc.freeze()
        _WARM = True


def run_task(task: Task) -> dict[str, Any]:
    """Worker entry point: run one task, write its run files, return its :func:`run_record`.

    A run that raises (e.g. the planner finds no first waypoint) is returned as a record with
    ``error`` set and ``reached`` false: a failing run is data.
    """
    from guidance_service.sim.report import plot_run, write_run_csv
    from guidance_service.sim.scenario_run import run_scenario

    warm_up()
    try:
        run = run_scenario(task.scenario, task.method)
    except (RuntimeError, ValueError, FloatingPointError) as exc:
        return {
            "scenario": task.scenario.name,
            "method": task.method,
            "reached": False,
            "collision": False,
            "min_distance_m": None,
            "path_length_m": None,
            "travelled_m": None,
            "straight_length_m": None,
            "time_s": None,
            "compliant": False,
            "checks": {},
            "targets": [],
            "error": f"{type(exc).__name__}: {exc}",
        }
    runs = Path(task.out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    write_run_csv(runs / f"{task.stem}.csv", run)
    if task.plots:
        plot_run(runs / f"{task.stem}.png", run)
    return run_record(run)


def make_tasks(
    scenarios: Sequence[Scenario], methods: Sequence[str], out_dir: str | Path, plots: bool = True
) -> list[Task]:
    """Every (scenario, method) pair, scenario-major."""
    return [Task(sc, m, str(out_dir), plots) for sc in scenarios for m in methods]


def run_campaign(
    tasks: Sequence[Task],
    executor: Executor,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every task on ``executor``; records in task order. ``progress(done, total, record)``."""
    futures = {executor.submit(run_task, t): i for i, t in enumerate(tasks)}
    records: list[dict[str, Any] | None] = [None] * len(tasks)
    for done, fut in enumerate(as_completed(futures), start=1):
        rec = fut.result()
        records[futures[fut]] = rec
        if progress is not None:
            progress(done, len(tasks), rec)
    return [r for r in records if r is not None]
