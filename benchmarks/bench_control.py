"""Backstepping controller (6.13), controller + QP allocation, closed-loop step and a whole follow run.

Targets: controller step <= 20 us; controller + QP allocation <= 60 us; ``guidance-sim follow``
on the default 6-waypoint path >= 150x real time at 100 Hz, i.e. <= 6,667 us of wall time per
simulated second (the ``follow run`` case reports us per simulated second).

In-situ column: the control steps of a ``guidance-sim run`` of ``bench_planning``'s 50-obstacle
scene (stream function), replayed with the planning steps between them (:mod:`benchmarks.insitu`);
the stages in situ are those of each recorded step timed one after the other, the note gives the
same stages repeated hot on the recorded inputs.
"""

from __future__ import annotations

import math
from dataclasses import replace

from benchmarks import insitu
from benchmarks.harness import Case
from guidance_service.allocation.qp import QpAllocator
from guidance_service.control.backstepping import assign_speed, control_law
from guidance_service.control.params import ControllerParams
from guidance_service.models.cse1 import CSE1_MODEL, VesselState
from guidance_service.models.environment import Flow, wind_velocity_ned
from guidance_service.sim.closed_loop import FollowParams, closed_loop_step, initial_state_on_path, run_follow
from guidance_service.sim.follow import DEFAULT_WAYPOINTS, build_path


def _stages(*names: str) -> tuple[float, str]:
    f = insitu.figures(50, "sf")
    total = sum(f.stages_insitu_us[n] for n in names)
    hot = sum(f.stages_hot_us[n] for n in names)
    return total, f"recorded steps hot {hot:,.1f} us"


def _loop() -> tuple[float, str]:
    f = insitu.figures(50, "sf")
    parts = ", ".join(f"{k} {v:,.1f}" for k, v in f.stages_insitu_us.items())
    return f.control_insitu_us, f"recorded steps hot {f.control_hot_us:,.1f} us; in situ: {parts} us"


def cases() -> list[Case]:
    path, _ = build_path(DEFAULT_WAYPOINTS)
    params = ControllerParams()
    alloc = QpAllocator()
    sigma = 0.37 * path.end_sigma
    smp = path.sample(sigma)
    # a typical state: near the path, moving along it
    state = VesselState(smp.north_m + 0.02, smp.east_m - 0.03, smp.heading_rad + 0.05, 0.19, 0.01, 0.02)
    end = path.end_sigma
    t = 20.0

    def controller_step() -> object:
        s = path.sample(sigma)
        return control_law(CSE1_MODEL, state.eta, state.nu, s, assign_speed(s, end, t, params), params)

    speed = assign_speed(smp, end, t, params)

    def control_law_only() -> object:
        return control_law(CSE1_MODEL, state.eta, state.nu, smp, speed, params)

    def controller_and_allocation() -> object:
        return alloc.allocate(controller_step().tau)  # type: ignore[attr-defined]

    def loop_step() -> object:
        return closed_loop_step(state, sigma, path, CSE1_MODEL, alloc, params, 0.01, t)

    wn, we = wind_velocity_ned(3.0, math.radians(60.0))
    flow = Flow(0.05, -0.02, wn, we)
    estimate = replace(params, disturbance_estimate=True)
    bias = (0.01, -0.02, 0.0)

    def loop_step_env() -> object:
        return closed_loop_step(
            state, sigma, path, CSE1_MODEL, alloc, estimate, 0.01, t, flow=flow, bias=bias
        )

    follow_params = FollowParams()
    start = initial_state_on_path(path)
    probe = run_follow(path, start, allocator=alloc, params=follow_params)
    sim_s = probe.time_s

    def follow_run() -> object:
        return run_follow(path, start, allocator=alloc, params=follow_params)

    assert math.isfinite(sim_s) and sim_s > 0.0
    return [
        Case(
            "control law (6.13) only",
            control_law_only,
            number=20000,
            repeat=15,
            insitu=lambda: _stages("speed + control law"),
        ),
        Case(
            "controller step: path sample + v_s + law",
            controller_step,
            number=20000,
            repeat=15,
            target_us=20.0,
            insitu=lambda: _stages("path sample", "speed + control law"),
        ),
        Case(
            "controller + QP allocation",
            controller_and_allocation,
            number=5000,
            repeat=15,
            target_us=60.0,
            insitu=lambda: _stages("path sample", "speed + control law", "QP allocation"),
        ),
        Case("closed-loop step (ctrl + QP + RK4)", loop_step, number=5000, repeat=15, insitu=_loop),
        Case(
            "closed-loop step, current + wind + estimate",
            loop_step_env,
            number=5000,
            repeat=15,
            baseline="closed-loop step (ctrl + QP + RK4)",
        ),
        Case(
            "follow run, default path (per sim second)",
            follow_run,
            number=1,
            repeat=5,
            target_us=1e6 / 150.0,
            unit_scale=sim_s,
            note=f"{sim_s:.1f} s simulated; real-time factor = 1e6 / figure",
        ),
    ]
