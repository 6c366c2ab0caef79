"""In-situ figures: the planning and control calls of a real closed-loop run, replayed.

A scenario is run once through :func:`guidance_service.sim.scenario_run.run_scenario` (what
``guidance-sim run`` does) while the arguments of every ``stepwise.plan_next`` call and of every
control step (``closed_loop_step``) are recorded, together with the run's own planner step times
(``planner_step_us``, the figure ``report.json`` reports as ``planner_step_median_us``, here taken
with the thread's CPU time instead of ``time.perf_counter``: on a shared machine a wall-clock
figure of a millisecond call includes preemption, 13x the CPU time at 1,000 obstacles and a load
average of 15). Then:

* **hot**: each recorded call alone, repeated back to back (data and code stay in cache);
* **in situ**: the recording replayed in order, every control step between two planning steps
  run again, and each call timed where it happens (after ~1,000 control steps for a planning
  step, between its neighbours for a control step).

The replay makes the same calls on the same inputs as the run, so hot / in-situ is the cost of
running inside the loop (cold caches, the allocator's state) and nothing else. Times are the
thread's CPU time (``time.thread_time``), so that preemption on a shared machine is left out.
"""

from __future__ import annotations

import math
import random
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

from guidance_service.control.backstepping import assign_speed, control_law
from guidance_service.guidance import stepwise
from guidance_service.models.integrators import rk4_step
from guidance_service.sim import scenario_run
from guidance_service.sim.scenario import ObstacleSpec, OwnSpec, Scenario
from guidance_service.world import Workspace

_WS = Workspace()
_START = (8.0, 0.0)
_TARGET = (-8.0, 0.0)


def scene_obstacles(n: int, seed: int = 11) -> tuple[ObstacleSpec, ...]:
    """``bench_planning``'s scene: a head-on vessel and N - 1 others moving about the basin."""
    rng = random.Random(seed)
    side = max(21.0, 3.0 * math.sqrt(n))
    obs = [ObstacleSpec("head_on", (1.0, 0.1), (0.1, 0.0), 1.5)]
    while len(obs) < n:
        pn, pe = rng.uniform(-side / 2, side / 2), rng.uniform(-side / 2, side / 2)
        if math.dist((pn, pe), _START) < 4.0 or math.dist((pn, pe), _TARGET) < 2.0:
            continue
        a = rng.uniform(0.0, 2.0 * math.pi)
        obs.append(ObstacleSpec(f"o{len(obs)}", (pn, pe), (0.1 * math.cos(a), 0.1 * math.sin(a)), 0.5))
    return tuple(obs)


def scene_scenario(n: int, duration_s: float = 150.0) -> Scenario:
    own = OwnSpec(start_m=_START, heading_deg=180.0, target_m=_TARGET, speed_mps=0.2)
    return Scenario(f"bench_{n}", duration_s, _WS, own, scene_obstacles(n))


@dataclass(frozen=True)
class Recording:
    """The calls of one run: ``plans[i]`` are the arguments of the i-th ``plan_next`` call,
    ``controls[i]`` those of the control steps run after it (before the next planning step)."""

    plans: tuple[tuple, ...]
    controls: tuple[tuple[tuple, ...], ...]
    run_step_us: tuple[float, ...]
    scenario: Scenario


@cache
def record(n: int, method: str) -> Recording:
    """Run the scene of ``n`` obstacles with ``method`` and record its calls (module docstring)."""
    plans: list[tuple] = []
    controls: list[list[tuple]] = [[]]
    plan_next, closed_loop_step = stepwise.plan_next, scenario_run.closed_loop_step

    def plan_rec(*args):
        plans.append(args)
        controls.append([])
        return plan_next(*args)

    def step_rec(*args):
        controls[-1].append(args)
        return closed_loop_step(*args)

    scenario = scene_scenario(n)
    stepwise.plan_next, scenario_run.closed_loop_step = plan_rec, step_rec
    try:
        run = scenario_run.run_scenario(scenario, method, clock=time.thread_time)
    finally:
        stepwise.plan_next, scenario_run.closed_loop_step = plan_next, closed_loop_step
    # controls[0] is empty (the first plan comes before any control step)
    return Recording(tuple(plans), tuple(tuple(c) for c in controls[1:]), run.planner_step_us, scenario)


def _hot(f: Callable[[], object], number: int) -> float:
    """Mean CPU time (us) of ``f`` repeated ``number`` times back to back, after one warm-up call."""
    clock = time.thread_time
    f()
    t0 = clock()
    for _ in range(number):
        f()
    return (clock() - t0) / number * 1e6


STAGES = ("path sample", "speed + control law", "QP allocation", "RK4")


def _control_stages(args: tuple, out: dict[str, list[float]]) -> None:
    """One recorded control step as ``closed_loop_step`` makes it (one plant substep), each stage
    timed: the path sample, ``assign_speed`` + ``control_law``, the allocation, the RK4 step."""
    state, sigma, path, model, allocator, params, dt, t = args[:8]
    clock = time.thread_time
    t0 = clock()
    smp = path.sample(sigma)
    t1 = clock()
    ctl = control_law(model, state.eta, state.nu, smp, assign_speed(smp, path.end_sigma, t, params), params)
    t2 = clock()
    alloc = allocator.allocate(ctl.tau)
    t3 = clock()
    rk4_step(model, state, alloc.tau_achieved, dt)
    t4 = clock()
    for name, a, b in zip(STAGES, (t0, t1, t2, t3), (t1, t2, t3, t4), strict=True):
        out[name].append((b - a) * 1e6)


def replay(rec: Recording, passes: int = 2, number: int = 20) -> dict[str, list[float]]:
    """Samples (us): the recording replayed ``passes`` times, hot and in situ interleaved.

    Per leg (a planning step and the control steps after it): the planning step timed in situ
    (after the previous leg's control steps and, as in the run, the obstacles at that time taken
    from the scenario), then hot (``number`` repetitions); the leg's
    control steps timed in situ; then a few of them hot. With many short legs only every k-th
    leg gets hot repetitions, so that most in-situ calls follow real work, not a hot loop.
    """
    plan_next, step = stepwise.plan_next, scenario_run.closed_loop_step
    clock = time.thread_time
    out: dict[str, list[float]] = {"plan_insitu": [], "plan_hot": [], "ctrl_insitu": [], "ctrl_hot": []}
    for name in STAGES:
        out[name] = []
        out[name + " hot"] = []
    hot_stages: dict[str, list[float]] = {name: [] for name in STAGES}
    every_leg = max(1, len(rec.plans) // 40)
    for _ in range(passes):
        for i, (args, ctrl) in enumerate(zip(rec.plans, rec.controls, strict=True)):
            rec.scenario.obstacles_at(args[3])  # run_scenario's work just before plan_next
            t0 = clock()
            plan_next(*args)
            out["plan_insitu"].append((clock() - t0) * 1e6)
            hot_leg = i % every_leg == 0
            if hot_leg:
                out["plan_hot"].append(_hot(lambda a=args: plan_next(*a), number))
            for a in ctrl:
                t0 = clock()
                step(*a)
                out["ctrl_insitu"].append((clock() - t0) * 1e6)
            if hot_leg:
                for a in ctrl[:: max(1, len(ctrl) // 8)]:
                    out["ctrl_hot"].append(_hot(lambda a=a: step(*a), number))
                    for _ in range(number):
                        _control_stages(a, hot_stages)
                    for name in STAGES:
                        out[name + " hot"].append(statistics.median(hot_stages[name][1:]))
                        hot_stages[name].clear()
        # the stages in situ: a second run of the legs' control steps, each step split in stages
        for ctrl in rec.controls:
            for a in ctrl:
                _control_stages(a, out)
    return out


@dataclass(frozen=True)
class Figures:
    """Medians (us) of one recorded run: hot, in situ (replay) and the run's own figure."""

    plan_hot_us: float
    plan_insitu_us: float
    plan_run_us: float
    control_hot_us: float
    control_insitu_us: float
    stages_hot_us: dict[str, float]
    stages_insitu_us: dict[str, float]
    n_plans: int
    n_controls: int


@cache
def figures(n: int, method: str, passes: int = 2) -> Figures:
    """:class:`Figures` of the scene with ``n`` obstacles run with ``method`` (recorded once)."""
    rec = record(n, method)
    r = replay(rec, passes)
    med = statistics.median
    return Figures(
        med(r["plan_hot"]),
        med(r["plan_insitu"]),
        med(rec.run_step_us),
        med(r["ctrl_hot"]),
        med(r["ctrl_insitu"]),
        {name: med(r[name + " hot"]) for name in STAGES},
        {name: med(r[name]) for name in STAGES},
        len(rec.plans),
        sum(len(c) for c in rec.controls),
    )


def scene_toml(n: int, duration_s: float = 150.0) -> str:
    """The scene of :func:`scene_scenario` as a scenario file for ``guidance-sim run``."""
    lines = [
        f'name = "bench_{n}"',
        f"duration_s = {duration_s!r}",
        "[own]",
        f"start_m = [{_START[0]!r}, {_START[1]!r}]",
        "heading_deg = 180.0",
        f"target_m = [{_TARGET[0]!r}, {_TARGET[1]!r}]",
        "speed_mps = 0.2",
    ]
    for o in scene_obstacles(n):
        lines += [
            "[[obstacles]]",
            f'id = "{o.id}"',
            f"position_m = [{o.position_m[0]!r}, {o.position_m[1]!r}]",
            f"velocity_mps = [{o.velocity_mps[0]!r}, {o.velocity_mps[1]!r}]",
            f"radius_m = {o.radius_m!r}",
        ]
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    """``python -m benchmarks.insitu N METHOD``: ``guidance-sim run`` of the scene (a child process,
    the real command) next to the replay's in-situ figure of the same scene."""
    import json
    import shutil
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    n, method = int(argv[0]), argv[1]
    with tempfile.TemporaryDirectory(prefix="insitu_") as tmp:
        scen = Path(tmp) / f"bench_{n}.toml"
        scen.write_text(scene_toml(n), encoding="utf-8")
        exe = shutil.which("guidance-sim") or str(Path(sys.executable).with_name("guidance-sim"))
        cmd = [exe, "run", str(scen), "--method", method, "--no-plots", "--quiet", "--out", tmp]
        # exit status 1 only says a run collided or did not arrive: the report is written anyway
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, check=False)
        report = Path(tmp) / "report.json"
        if not report.exists():
            raise SystemExit(f"guidance-sim run exited {done.returncode} without a report.json")
        runs = json.loads(report.read_text(encoding="utf-8"))
    runs = runs if isinstance(runs, list) else runs.get("runs", [runs])
    report_us = float(runs[0]["planner_step_median_us"])
    f = figures(n, method)
    print(
        f"{method} {n} obstacles: report.json planner_step_median_us {report_us:,.1f} us (wall); "
        f"replay in situ {f.plan_insitu_us:,.1f} us, hot {f.plan_hot_us:,.1f} us (CPU); "
        f"ratio {report_us / f.plan_insitu_us:.2f}"
    )
    return 0


if __name__ == "__main__":
    import sys

    raise SystemExit(main(sys.argv[1:]))
