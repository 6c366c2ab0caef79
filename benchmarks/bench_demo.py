"""The daemon's own figures in the SIL demo: ``sil-vessel`` + ``guidance-service`` as processes.

One headless run of the demo's scenario (``sil_vessel.harness.demo.DEFAULT_SCENARIO``, the stream
function, position mode, the demo's speedup) through :func:`sil_vessel.harness.run.run_sil_scenario`,
with a Zenoh client subscribed to the daemon's ``health`` topic. Reported:

* from the last ``Health`` message: the planner step time (``planner_step_time``: mean, p95,
  max over the steps the daemon made) and the number of planner steps;
* from the daemon's run summary (written at exit): the loop step p50 / p99 (wall clock of one
  pose-driven step) and the missed control cycles.

The figures go to the in-situ column (a process on a loaded machine, so compare runs); there is
no hot figure. ``python -m benchmarks.bench_demo`` prints the same as JSON.
"""

from __future__ import annotations

import json
import sys
import tempfile
import threading
from functools import cache
from typing import Any

from benchmarks.harness import Case


@cache
def demo_figures() -> dict[str, Any]:
    """Run the demo scenario headless once and collect the daemon's figures (module docstring)."""
    from guidance_service.bus.keys import vessel_key
    from guidance_service.bus.session import open_session
    from guidance_service.sim.bundled import bundled_path
    from guidance_service.wire.telemetry_pb2 import Health
    from sil_vessel.harness.demo import DEFAULT_SCENARIO, DEFAULT_SPEEDUP
    from sil_vessel.harness.run import run_sil_scenario

    health: list[Any] = []
    lock = threading.Lock()
    sessions: list[Any] = []

    def on_health(sample: Any) -> None:
        msg = Health()
        msg.ParseFromString(sample.payload.to_bytes())
        with lock:
            health.append(msg)

    def during(ctx: dict[str, Any]) -> None:
        port = ctx["ports"]["zenoh"]
        session = open_session("client", connect=[f"tcp/127.0.0.1:{port}"])
        session.declare_subscriber(vessel_key("cse1", "health"), on_health)
        sessions.append(session)

    scenario = bundled_path(DEFAULT_SCENARIO.removeprefix("bundled:"))
    with tempfile.TemporaryDirectory(prefix="bench_demo_") as out:
        try:
            res = run_sil_scenario(
                scenario, "sf", "position", speedup=DEFAULT_SPEEDUP, out_dir=out, during=during
            )
        finally:
            for s in sessions:
                s.close()
    if res.error or not health:
        raise RuntimeError(f"the demo run failed: {res.error or 'no health message received'}")
    last = health[-1]
    pst = last.planner_step_time
    loop = res.summary.get("loop", {})
    return {
        "health_messages": len(health),
        "planner_steps": pst.count,
        "planner_step_mean_us": pst.mean_ms * 1000.0,
        "planner_step_p95_us": pst.p95_ms * 1000.0,
        "planner_step_max_us": pst.max_ms * 1000.0,
        "loop_steps": loop.get("steps", 0),
        "loop_step_p50_us": loop.get("step_p50_us", float("nan")),
        "loop_step_p99_us": loop.get("step_p99_us", float("nan")),
        "missed_cycles": loop.get("missed_cycles", -1),
        "reached": bool(res.run is not None and res.run.reached),
        "wall_s": res.wall_s,
    }


def _figure(key: str, note: str) -> tuple[float, str]:
    f = demo_figures()
    return float(f[key]), note.format(**f)


def cases() -> list[Case]:
    def case(name: str, key: str, note: str) -> Case:
        return Case(name, demo_figures, timed=False, insitu=lambda: _figure(key, note))

    return [
        case(
            "daemon planner step mean (health)",
            "planner_step_mean_us",
            "p95 {planner_step_p95_us:,.0f} us, max {planner_step_max_us:,.0f} us, {planner_steps} steps",
        ),
        case(
            "daemon loop step p50 (summary)",
            "loop_step_p50_us",
            "p99 {loop_step_p99_us:,.0f} us over {loop_steps} steps, {missed_cycles} missed cycles",
        ),
        case("daemon loop step p99 (summary)", "loop_step_p99_us", "missed cycles {missed_cycles}"),
    ]


if __name__ == "__main__":
    print(json.dumps(demo_figures(), indent=2))
    sys.exit(0)
