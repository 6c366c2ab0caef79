"""The daemon's loop step at 20 Hz in thrust mode with 100 live tracks (in-process, fake links).

Targets: step CPU time p99 <= 5 ms, under 0.1 % missed cycles over a 10-minute soak,
RSS <= 150 MB.

One *step* is what ``guidance-service`` does per pose sample: drain the track queue into the
track table (100 live tracks reporting once a second each, i.e. 5 protobuf payloads per step),
expire, one :func:`guidance_service.daemon.loop.step` (planning when due, the encounter check
every 0.5 s, the backstepping controller) with the tracks predicted to the step time, and the
MANUAL_CONTROL frame packed for the (fake) link. The vessel is the CSE1 plant integrated between
steps (not timed). One track comes head-on through the basin; 99 move about within 150 m. The
mission alternates between (8, 0) and (-8, 0), so the soak keeps planning.

``cases()`` gives medians for ``python -m benchmarks daemon`` (each call is a step *and* the
simulated world between steps: plant, QP allocation, encoding the 5 reports; the world costs
about as much as the step); ``python -m benchmarks.bench_daemon
[SECONDS]`` runs the soak (default 600 s of simulated time at 20 Hz) and prints p50/p99/max step
CPU time (``time.thread_time``), missed cycles (steps over the 50 ms period) and the peak RSS.
"""

from __future__ import annotations

import math
import random
import resource
import sys
import time
from dataclasses import replace

from benchmarks.harness import Case
from guidance_service.allocation.qp import QpAllocator
from guidance_service.bus.subscribers import IngestQueue
from guidance_service.control.params import ControllerParams
from guidance_service.daemon import loop as dl
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.mavlink.dialect import mavlink
from guidance_service.models.cse1 import CSE1_MODEL, VesselState
from guidance_service.models.integrators import rk4_step
from guidance_service.tracks import TrackTable, TrackTableParams
from guidance_service.wire.codec import encode_track, track_from_obstacle
from guidance_service.wire.track_pb2 import TimeBase
from guidance_service.world import Obstacle

RATE_HZ = 20.0
DT = 1.0 / RATE_HZ
N_TRACKS = 100
ORIGIN = GeodeticOrigin()
PB = "application/protobuf;seaguide.v1.Track"


def _tracks(seed: int = 7) -> list[Obstacle]:
    rng = random.Random(seed)
    out = [Obstacle("ts0", -2.0, 0.3, 0.1, 0.0, 1.5)]
    for i in range(1, N_TRACKS):
        c = rng.uniform(0.0, 2.0 * math.pi)
        u = rng.uniform(0.05, 0.5)
        r = rng.uniform(25.0, 150.0)
        b = rng.uniform(0.0, 2.0 * math.pi)
        out.append(
            Obstacle(f"ts{i}", r * math.cos(b), r * math.sin(b), u * math.cos(c), u * math.sin(c), 1.5)
        )
    return out


class Bench:
    """The loop with its track table, a CSE1 vessel and a fake MAVLink link."""

    def __init__(self, n_tracks: int = N_TRACKS, mode: str = "thrust") -> None:
        g = replace(GuidanceParams(), method="sf", speed_mps=0.2)
        self.p = dl.LoopParams(
            guidance=g, controller=replace(ControllerParams(), speed_mps=0.2), setpoint_mode=mode
        )
        self.obstacles = _tracks()[:n_tracks]
        self.table = TrackTable(TrackTableParams(time_base="simulation", default_report_interval_s=1.0))
        self.queue = IngestQueue()
        self.mav = mavlink.MAVLink(None, 1, 191)
        self.alloc = QpAllocator()
        self.state = VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0)
        self.st, _ = dl.set_mission(dl.initial_state(), dl.MissionPlan((dl.Target(1, -8.0, 0.0),)), 0.0)
        self.t = 0.0
        self.k = 0
        self.leg = 0
        self.tau = (0.0, 0.0, 0.0)
        self.timer = time.perf_counter
        for _ in range(int(RATE_HZ)):  # one full round of reports before the first step
            self._report()
            self.k += 1
        self.k = 0
        self.queue.drain(self.table, 0.0, 10_000)

    def _report(self) -> None:
        """This step's share of the reports: every track once a second."""
        per = max(1, round(len(self.obstacles) / RATE_HZ))
        start = (self.k * per) % max(1, len(self.obstacles))
        for o in self.obstacles[start : start + per]:
            at = o.predicted(self.t)
            tr = track_from_obstacle(
                at, timestamp_s=self.t, source="sil", time_base=TimeBase.TIME_BASE_SIMULATION,
                origin=ORIGIN, heading_rad=at.course_rad, report_interval_s=1.0,
            )  # fmt: skip
            self.queue.push(encode_track(tr), PB, f"seaguide/tracks/sil/{o.id}", self.t)

    def step(self) -> None:
        """One timed daemon step (module docstring)."""
        t = self.t
        self.queue.drain(self.table, t, 1000, time_budget_s=0.002)
        self.table.expire(t)
        vs = dl.VesselStatus(True, dl.MODE_MANUAL, True, False, 1, t)
        self.st, out = dl.step(
            self.st,
            self.p,
            t,
            dl.Pose(t, self.state),
            vs,
            lambda s: self.table.obstacles_at(s, ORIGIN),
            self.timer,
        )
        th = out.thrust
        if th is not None:
            mavlink.MAVLink_manual_control_message(1, th.x, th.y, 32767, th.r, 0).pack(self.mav)
            self.tau = tuple(
                x / 1000.0 * m for x, m in zip((th.x, th.y, th.r), self.p.max_forces_n, strict=True)
            )
        sp = out.setpoint
        if sp is not None:
            mavlink.MAVLink_set_position_target_local_ned_message(
                int(t * 1000), 1, 1, 1, 484, sp.north_m, sp.east_m, 0.0, sp.velocity_north_mps,
                sp.velocity_east_mps, 0.0, 0.0, 0.0, 0.0, sp.heading_rad, sp.yaw_rate_rps,
            ).pack(self.mav)  # fmt: skip

    def advance(self) -> None:
        """The world between steps (not timed): plant, reports, a new leg after arrival."""
        if self.p.setpoint_mode == "thrust":
            achieved = self.alloc.allocate(self.tau).tau_achieved  # type: ignore[arg-type]
            for _ in range(2):
                self.state = rk4_step(CSE1_MODEL, self.state, achieved, DT / 2)
        elif self.st.tracking.setpoint is not None:
            sp = self.st.tracking.setpoint
            self.state = VesselState(sp.north_m, sp.east_m, sp.heading_rad, 0.2, 0.0, sp.yaw_rate_rps)
        self.t = round(self.t + DT, 9)
        self.k += 1
        self._report()
        if self.st.phase is dl.Phase.ARRIVED:
            self.leg += 1
            n = 8.0 if self.leg % 2 else -8.0
            self.st, _ = dl.set_mission(self.st, dl.MissionPlan((dl.Target(self.leg + 1, n, 0.0),)), self.t)

    def step_and_advance(self) -> None:
        self.step()
        self.advance()


def soak(sim_seconds: float = 600.0, n_tracks: int = N_TRACKS) -> dict[str, float]:
    """Run the loop for ``sim_seconds`` of simulated time; statistics of the timed steps."""
    b = Bench(n_tracks)
    cpu: list[float] = []
    wall: list[float] = []
    n = round(sim_seconds * RATE_HZ)
    clock = time.thread_time
    perf = time.perf_counter
    for _ in range(n):
        c0, w0 = clock(), perf()
        b.step()
        cpu.append((clock() - c0) * 1e6)
        wall.append((perf() - w0) * 1e6)
        b.advance()
    cpu.sort()
    wall.sort()

    def q(xs: list[float], f: float) -> float:
        return xs[min(len(xs) - 1, max(0, math.ceil(f * len(xs)) - 1))]

    return {
        "steps": n,
        "legs": b.leg,
        "planner_calls": b.st.stats.planner.count,
        "tracks": len(b.table),
        "cpu_p50_us": q(cpu, 0.5),
        "cpu_p99_us": q(cpu, 0.99),
        "cpu_max_us": cpu[-1],
        "wall_p99_us": q(wall, 0.99),
        "missed_cycles": sum(1 for w in wall if w > DT * 1e6),
        "missed_fraction": sum(1 for w in wall if w > DT * 1e6) / n,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def cases() -> list[Case]:
    full = Bench(N_TRACKS)
    bare = Bench(0)
    pos = Bench(N_TRACKS, "position")
    return [
        Case("loop step + simulated world, thrust, no tracks", bare.step_and_advance, number=200, repeat=10),
        Case(
            "loop step + simulated world, thrust, 100 tracks",
            full.step_and_advance,
            number=200,
            repeat=10,
            target_us=5000.0,
            note="median; the soak (python -m benchmarks.bench_daemon) gives the p99",
        ),
        Case(
            "loop step + simulated world, position, 100 tracks", pos.step_and_advance, number=200, repeat=10
        ),
    ]


if __name__ == "__main__":
    secs = float(sys.argv[1]) if len(sys.argv) > 1 else 600.0
    t0 = time.perf_counter()
    res = soak(secs)
    for k, v in res.items():
        print(f"{k:>16}: {v:,.4g}" if isinstance(v, float) else f"{k:>16}: {v}")
    print(f"{'wall':>16}: {time.perf_counter() - t0:.1f} s")
