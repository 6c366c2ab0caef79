"""The daemon's pure planning/control loop, driven by fake vessels (no sockets, no clocks)."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st_

from guidance_service.allocation.qp import QpAllocator
from guidance_service.control.params import ControllerParams
from guidance_service.daemon import loop as dl
from guidance_service.daemon import phases
from guidance_service.daemon.mission_store import (
    Progress,
    load_progress,
    resume_index,
    save_progress,
    targets_signature,
)
from guidance_service.frames import ned_to_body
from guidance_service.geodesy import GeodeticOrigin, ned_to_geodetic
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.mavlink.clock import VesselClock
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.mission import MissionDownload, item_point, targets_from_items
from guidance_service.mavlink.pose import PoseTracker
from guidance_service.models.cse1 import CSE1_MODEL, VesselState
from guidance_service.models.integrators import rk4_step
from guidance_service.world import Obstacle

DT = 0.05  # 20 Hz


class Ticks:
    """A deterministic timer: each call advances 1 ms."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> float:
        self.n += 1
        return self.n * 1e-3


@dataclass
class FakeVessel:
    """An autopilot that applies commands at once: GUIDED follows the setpoint with a first-order
    lag (time constant 0.1 s) plus its velocity; MANUAL drives the CSE1 plant with the
    normalised forces; HOLD and disarmed stop (position kept)."""

    state: VesselState
    mode: int = dl.MODE_HOLD
    armed: bool = False
    failsafe: bool = False
    epoch: int = 1
    link_up: bool = True
    maxima: tuple[float, float, float] = (2.06, 4.4915974, 1.740494)
    commands: list = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.commands = []
        self.alloc = QpAllocator()
        self.last_sp: dl.PositionSetpoint | None = None
        self.last_th: dl.ThrustSetpoint | None = None

    def status(self, t: float) -> dl.VesselStatus:
        return dl.VesselStatus(self.link_up, self.mode, self.armed, self.failsafe, self.epoch, t)

    def apply(self, out: dl.StepOutput, t: float) -> None:
        if out.mode is not None:
            self.commands.append((t, "mode", out.mode))
            self.mode = out.mode
            self.failsafe = False
        if out.arm is not None:
            self.commands.append((t, "arm", out.arm))
            self.armed = out.arm
        if out.setpoint is not None:
            self.last_sp = out.setpoint
        if out.thrust is not None:
            self.last_th = out.thrust

    def advance(self, dt: float) -> None:
        s = self.state
        if not self.armed or self.mode == dl.MODE_HOLD:
            self.state = VesselState(s.north_m, s.east_m, s.heading_rad, 0.0, 0.0, 0.0)
            return
        if self.mode == dl.MODE_GUIDED and self.last_sp is not None:
            sp = self.last_sp
            a = 1.0 - math.exp(-dt / 0.1)
            n = s.north_m + a * (sp.north_m - s.north_m) + sp.velocity_north_mps * dt
            e = s.east_m + a * (sp.east_m - s.east_m) + sp.velocity_east_mps * dt
            u, v = ned_to_body(sp.velocity_north_mps, sp.velocity_east_mps, sp.heading_rad)
            self.state = VesselState(n, e, sp.heading_rad, u, v, sp.yaw_rate_rps)
        elif self.mode == dl.MODE_MANUAL and self.last_th is not None:
            th = self.last_th
            tau = tuple(x / 1000.0 * m for x, m in zip((th.x, th.y, th.r), self.maxima, strict=True))
            achieved = self.alloc.allocate(tau).tau_achieved  # type: ignore[arg-type]
            for _ in range(5):
                self.state = rk4_step(CSE1_MODEL, self.state, achieved, dt / 5)


def params(mode: str = "position", method: str = "sf", speed: float = 0.2, **kw) -> dl.LoopParams:
    g = replace(GuidanceParams(), method=method, speed_mps=speed)
    return dl.LoopParams(
        guidance=g, controller=replace(ControllerParams(), speed_mps=speed), setpoint_mode=mode, **kw
    )


def mission(*points: tuple[float, float], start: int = 0) -> dl.MissionPlan:
    return dl.MissionPlan(tuple(dl.Target(i + 1, n, e) for i, (n, e) in enumerate(points)), start)


def run(
    p: dl.LoopParams,
    vessel: FakeVessel,
    plan: dl.MissionPlan,
    obstacles=lambda t: (),
    t_end: float = 200.0,
    hook=None,
    st: dl.LoopState | None = None,
    t0: float = 0.0,
):
    """Step the loop at 20 Hz until ARRIVED (or ``t_end``); returns (state, outputs, trace)."""
    timer = Ticks()
    if st is None:
        st, _ = dl.set_mission(dl.initial_state(), plan, t0)
    outs: list[tuple[float, dl.StepOutput]] = []
    trace: list[tuple[float, VesselState]] = []
    t = t0
    while t < t_end:
        pose = dl.Pose(t, vessel.state)
        if hook is not None:
            pose = hook(t, vessel, pose)
        st, out = dl.step(st, p, t, pose, vessel.status(t), obstacles, timer)
        outs.append((t, out))
        vessel.apply(out, t)
        trace.append((t, vessel.state))
        if st.phase is dl.Phase.ARRIVED:
            break
        vessel.advance(DT)
        t = round(t + DT, 9)
    return st, outs, trace


def events(outs, name: str):
    return [(t, e) for t, o in outs for e in o.events if e.name == name]


# ------------------------------------------------------------------ following and arrival


def test_position_mode_engages_follows_and_arrives_without_obstacles():
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((-8.0, 0.0)))
    assert st.phase is dl.Phase.ARRIVED and st.complete
    assert math.dist((v.state.north_m, v.state.east_m), (-8.0, 0.0)) <= 0.25
    assert v.commands[:2] == [(0.0, "mode", dl.MODE_GUIDED), (0.0, "arm", True)]
    assert v.commands[-1][1:] == ("mode", dl.MODE_HOLD)  # arrival commands HOLD
    reached = [s for _, o in outs for s in o.reached]
    assert reached == [1]
    assert events(outs, "engaged") and events(outs, "arrived")
    # setpoints at every step while following, carrying the path speed as feed-forward
    sps = [o.setpoint for _, o in outs if o.setpoint is not None]
    speeds = [math.hypot(s.velocity_north_mps, s.velocity_east_mps) for s in sps]
    assert max(speeds) == pytest.approx(0.2, rel=0.1)


def test_thrust_mode_runs_the_backstepping_controller_on_the_live_state_and_arrives():
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, trace = run(params("thrust"), v, mission((-8.0, 0.0)))
    assert st.phase is dl.Phase.ARRIVED
    assert v.commands[0] == (0.0, "mode", dl.MODE_MANUAL)
    ths = [o.thrust for _, o in outs if o.thrust is not None]
    assert ths and all(-1000 <= x <= 1000 for th in ths for x in (th.x, th.y, th.r))
    assert any(th.x > 0 for th in ths)  # surges forward
    # it stays near the straight path (tracking error of the controller)
    assert max(abs(s.east_m) for _, s in trace) < 0.3


def test_thrust_values_are_the_force_normalised_by_the_maxima_and_clipped():
    th = dl._thrust((1.03, -9.0, 0.0), (2.06, 4.5, 1.74))
    assert (th.x, th.y, th.r) == (500, -1000, 0)
    assert th.saturated and th.tau == (1.03, -9.0, 0.0)


def test_head_on_obstacle_is_avoided_with_replans_and_no_collision():
    ob = Obstacle("ts1", -2.0, 0.3, 0.1, 0.0, 1.5)
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    obstacles = lambda t: (ob.predicted(t),)  # noqa: E731
    st, outs, trace = run(params("position"), v, mission((-8.0, 0.0)), obstacles)
    assert st.phase is dl.Phase.ARRIVED
    clear = min(math.hypot(s.north_m - o.north_m, s.east_m - o.east_m) - o.radius_m
                for t, s in trace for o in obstacles(t))  # fmt: skip
    assert clear > 0.0
    plans = events(outs, "plan")
    assert len(plans) >= 10
    assert all(e.get("obstacles") == 1 for _, e in plans)


def test_several_targets_make_one_continuous_path_reported_in_order():
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((2.0, 0.0), (2.0, 6.0), (-6.0, 6.0)), t_end=400)
    assert st.phase is dl.Phase.ARRIVED
    assert [s for _, o in outs for s in o.reached] == [1, 2, 3]
    assert [o.progress_index for _, o in outs if o.progress_index is not None] == [1, 2, 3]
    assert st.tracking.guidance is not None and st.tracking.guidance.path is not None
    wps = st.tracking.guidance.waypoints
    for target in ((2.0, 0.0), (2.0, 6.0), (-6.0, 6.0)):
        assert min(math.dist(w, target) for w in wps) < 1e-9  # the path passes every target
    # intermediate targets are passed without stopping: one HOLD only, at the end
    assert [c for c in v.commands if c[1:] == ("mode", dl.MODE_HOLD)] == [v.commands[-1]]


def test_resume_starts_at_the_stored_index_and_a_complete_mission_commands_nothing():
    v = FakeVessel(VesselState(2.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((2.0, 0.0), (-6.0, 0.0), start=1))
    assert st.phase is dl.Phase.ARRIVED
    assert [s for _, o in outs for s in o.reached] == [2]
    v2 = FakeVessel(VesselState(2.0, 0.0, math.pi, 0.0, 0.0, 0.0), mode=dl.MODE_GUIDED, armed=True)
    st2, outs2, _ = run(params("position"), v2, mission((2.0, 0.0), start=1), t_end=5.0)
    assert st2.phase is dl.Phase.ARRIVED and v2.commands == []
    assert all(o.setpoint is None and o.thrust is None for _, o in outs2)


# ------------------------------------------------------------------ staleness, overrides, reconnects


def test_stale_telemetry_holds_reports_and_resumes_when_fresh():
    frozen: dict[str, dl.Pose] = {}

    def stale_between_20_and_25(t, vessel, pose):
        if 20.0 <= t < 25.0:
            return frozen.setdefault("p", pose)  # the last pose before the gap, growing old
        return pose

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((-8.0, 0.0)), hook=stale_between_20_and_25)
    assert st.phase is dl.Phase.ARRIVED
    stale = events(outs, "telemetry_stale")
    assert len(stale) == 1 and 21.0 < stale[0][0] <= 21.1  # older than 1 s
    assert events(outs, "telemetry_fresh")[0][0] == 25.0
    in_gap = [o for t, o in outs if stale[0][0] <= t < 25.0]
    assert all(o.setpoint is None for o in in_gap)
    assert in_gap[0].mode == dl.MODE_HOLD
    assert len(events(outs, "engaged")) == 2  # re-engaged after the gap


def test_operator_mode_change_is_respected_until_the_mode_comes_back():
    def operator(t, vessel, pose):
        if t == 30.0:
            vessel.mode = dl.MODE_MANUAL  # an operator takes over (position mode runs in GUIDED)
        if t == 40.0:
            vessel.mode = dl.MODE_GUIDED  # and hands back
        return pose

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((-8.0, 0.0)), hook=operator)
    assert st.phase is dl.Phase.ARRIVED and st.stats.overrides == 1
    assert events(outs, "operator_override")[0][0] == 30.0
    assert events(outs, "override_end")[0][0] == 40.0
    assert all(o.setpoint is None and o.mode is None for t, o in outs if 30.0 <= t < 40.0)


def test_vessel_failsafe_hold_is_re_engaged():
    def failsafe(t, vessel, pose):
        if t == 30.0:
            vessel.mode, vessel.failsafe = dl.MODE_HOLD, True
        return pose

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((-8.0, 0.0)), hook=failsafe)
    assert st.phase is dl.Phase.ARRIVED and st.stats.overrides == 0
    assert events(outs, "vessel_failsafe")[0][0] == 30.0
    assert (30.0, "mode", dl.MODE_GUIDED) in v.commands


def test_mode_commands_are_repeated_at_most_once_per_retry_interval():
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    deaf = replace(v)
    deaf.apply = lambda out, t: deaf.commands.append((t, "mode", out.mode)) if out.mode is not None else None
    st, _, _ = run(params("position", command_retry_s=1.0), deaf, mission((-8.0, 0.0)), t_end=5.0)
    assert st.phase is dl.Phase.ENGAGING
    times = [t for t, _, _ in deaf.commands]
    assert times == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_a_new_link_epoch_re_engages_and_restarts_the_leg_when_the_vessel_moved():
    def reboot(t, vessel, pose):
        if t == 30.0:  # the vessel rebooted elsewhere, disarmed in HOLD
            vessel.epoch += 1
            vessel.mode, vessel.armed = dl.MODE_HOLD, False
            vessel.state = VesselState(6.0, 3.0, math.pi, 0.0, 0.0, 0.0)
            return dl.Pose(t, vessel.state)
        return pose

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position"), v, mission((-8.0, 0.0)), hook=reboot)
    assert st.phase is dl.Phase.ARRIVED and st.stats.restarts == 1
    assert events(outs, "reconnected")[-1][0] == 30.0
    assert events(outs, "leg_restart")[0][1].get("distance_m") > 1.0
    assert (30.0, "arm", True) in v.commands


# ------------------------------------------------------------------ replanning


def test_a_new_risk_replans_only_the_future_leg_without_a_jump_of_the_reference():
    ghost = Obstacle("late", -3.0, 0.0, 0.1, 0.0, 1.5)  # appears at t = 20 s, head-on

    def obstacles(t):
        return (ghost.predicted(t - 20.0),) if t >= 20.0 else ()

    p = params("position")
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, _ = dl.set_mission(dl.initial_state(), mission((-8.0, 0.0)), 0.0)
    timer = Ticks()
    t = 0.0
    replanned = None
    while t < 60.0:
        before = st
        st, out = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), obstacles, timer)
        v.apply(out, t)
        if any(e.name == "replan" for e in out.events):
            replanned = (before, st, out)
            break
        v.advance(DT)
        t = round(t + DT, 9)
    assert replanned is not None, "no replan"
    before, after, out = replanned
    assert after.stats.replans == 1
    assert "risk late" in next(e for e in out.events if e.name == "replan").get("reason")
    pb, pa = before.path, after.path
    assert pb is not None and pa is not None
    k = int(after.tracking.sigma)
    # the segments up to the one being followed are unchanged; only the future leg differs
    assert pa.segments[: k + 1] == pb.segments[: k + 1]
    assert pa.segments[-1] != pb.segments[-1]
    assert pa.sample(after.tracking.sigma).north_m == pytest.approx(pb.sample(after.tracking.sigma).north_m)


def test_a_track_off_its_prediction_triggers_a_replan():
    turn_t = 15.0
    base = Obstacle("ts", 0.0, 8.0, 0.05, 0.0, 1.5)  # abeam to port of the track, never a risk

    def obstacles(t):
        if t < turn_t:
            return (base.predicted(t),)
        at = base.predicted(turn_t)  # then it turns away to the east
        return (replace(at, velocity_north_mps=0.0, velocity_east_mps=0.3).predicted(t - turn_t),)

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    _, outs, _ = run(params("position"), v, mission((-8.0, 0.0)), obstacles)
    reasons = [e.get("reason") for _, e in events(outs, "replan")]
    assert any("off its prediction" in r for r in reasons), reasons


def test_truncate_future_leg_needs_two_segments():
    g = dl.stepwise.start((0.0, 0.0), (5.0, 0.0))
    with pytest.raises(ValueError):
        dl.truncate_future_leg(g, (5.0, 0.0))


def test_at_most_one_planner_call_per_step():
    ob = Obstacle("ts1", -2.0, 0.3, 0.1, 0.0, 1.5)
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, _ = dl.set_mission(dl.initial_state(), mission((-8.0, 0.0)), 0.0)
    p = params("position")
    t = 0.0
    while st.phase is not dl.Phase.ARRIVED and t < 200.0:
        n = st.stats.planner.count
        st, out = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (ob.predicted(s),), Ticks())
        assert st.stats.planner.count - n <= 1
        v.apply(out, t)
        v.advance(DT)
        t = round(t + DT, 9)
    assert st.phase is dl.Phase.ARRIVED


def test_the_loop_is_deterministic():
    def once():
        ob = Obstacle("ts1", -2.0, 0.3, 0.1, 0.0, 1.5)
        v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
        _, outs, trace = run(
            params("thrust"), v, mission((-8.0, 0.0)), lambda t: (ob.predicted(t),), t_end=40
        )
        return [o.thrust for _, o in outs], trace

    assert once() == once()


def test_idle_without_mission_and_a_mission_without_targets():
    st = dl.initial_state()
    v = FakeVessel(VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    st, out = dl.step(st, params(), 0.0, dl.Pose(0.0, v.state), v.status(0.0), lambda t: (), Ticks())
    assert st.phase is dl.Phase.IDLE and out == dl.StepOutput()
    st, evs = dl.set_mission(st, dl.MissionPlan(()), 0.0)
    assert st.phase is dl.Phase.IDLE and evs[0].name == "mission_none"


def test_loop_params_reject_bad_values():
    with pytest.raises(ValueError):
        dl.LoopParams(setpoint_mode="velocity")
    with pytest.raises(ValueError):
        dl.LoopParams(max_forces_n=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="every axis actuated"):  # 0: not actuated (the Otter's Y)
        dl.LoopParams(setpoint_mode="thrust", max_forces_n=(1.0, 0.0, 1.0))
    assert dl.LoopParams(max_forces_n=(1.0, 0.0, 1.0)).max_forces_n[1] == 0.0  # position mode: unused
    with pytest.raises(ValueError):
        dl.MissionPlan((dl.Target(1, 0.0, 0.0),), start_index=3)


# ------------------------------------------------------------------ clock, pose, mission protocol, store


def test_vessel_clock_extrapolates_at_the_observed_speedup_and_detects_a_reboot():
    c = VesselClock("vessel")
    for k in range(50):  # 20x: 1 s of vessel time per 50 ms of wall time
        c.observe(k * 1.0, 100.0 + k * 0.05)
    assert c.rate == pytest.approx(20.0)
    assert c.now(100.0 + 49 * 0.05 + 0.05) == pytest.approx(50.0)
    assert c.age(100.0, 100.05) == pytest.approx(1.0)  # 50 ms of wall = 1 s of vessel time
    assert c.observe(0.5, 103.0) is True  # time_boot_ms went back: reboot
    w = VesselClock("wall")
    assert w.now(12.5) == 12.5 and w.age(1.0, 3.0) == 2.0 and w.sample_time(99.0, 7.0) == 7.0


def test_pose_tracker_combines_local_position_with_attitude():
    pt = PoseTracker("auto")
    assert pt.on_local(1.0, 1.0, 2.0, 0.1, 0.0) is None  # no attitude yet
    pt.on_attitude(1.0, math.pi / 2, 0.1)
    pose = pt.on_local(1.1, 1.0, 2.0, 0.0, 0.2)
    assert pose is not None
    s = pose.state
    assert s.heading_rad == pytest.approx(math.pi / 2 + 0.01)
    assert (s.surge_mps, s.sway_mps, s.yaw_rate_rps) == pytest.approx(
        (0.2 * math.cos(0.01), -0.2 * math.sin(0.01), 0.1)
    )
    assert pt.on_local(1.2, math.nan, 0.0, 0.0, 0.0) is None and pt.rejected == 1


def test_pose_tracker_falls_back_to_the_global_position_without_a_local_frame():
    origin = GeodeticOrigin(63.44, 10.40, 0.0)
    lat, lon = ned_to_geodetic(origin, 3.0, -4.0)
    pt = PoseTracker("auto")
    pose = pt.on_global(5.0, lat, lon, 0.1, 0.0, 0.0, origin)
    assert pose is not None and pose.state.north_m == pytest.approx(3.0, abs=1e-6)
    assert pose.state.east_m == pytest.approx(-4.0, abs=1e-6)
    pt.on_attitude(6.0, 0.0, 0.0)
    pt.on_local(6.0, 0.0, 0.0, 0.0, 0.0)
    assert pt.on_global(6.5, lat, lon, 0.0, 0.0, 0.0, origin) is None  # local frame present again
    assert PoseTracker("local").on_global(1.0, lat, lon, 0.0, 0.0, 0.0, origin) is None


AUTOPILOT = mavlink.MAVLink(None, 1, 1)


def _wire(msg):
    out = mavlink.MAVLink(None, 1, 191).parse_buffer(msg.pack(AUTOPILOT))
    assert out is not None and len(out) == 1
    return out[0]


def test_mission_download_speaks_the_ground_station_side_of_the_protocol():
    d = MissionDownload(1, 1, item_timeout_s=1.0, max_retries=2)
    out = d.start(0.0)
    assert [m.get_type() for m in out] == ["MISSION_REQUEST_LIST"]
    assert d.tick(0.5) == [] and [m.get_type() for m in d.tick(1.0)] == ["MISSION_REQUEST_LIST"]
    out = d.on_message(_wire(mavlink.MAVLink_mission_count_message(1, 191, 2, 0)), 1.1)
    assert [(m.get_type(), m.seq) for m in out] == [("MISSION_REQUEST_INT", 0)]
    home = mavlink.MAVLink_mission_item_int_message(
        1, 191, 0, 0, 16, 0, 1, 0, 0, 0, 0, 634400000, 104000000, 0.0
    )
    wp = mavlink.MAVLink_mission_item_int_message(1, 191, 1, 1, 16, 0, 1, 0, 0, 0, 0, -80000, 20000, 0.0)
    assert d.on_message(_wire(wp), 1.2)[0].seq == 0  # wrong seq: asks again
    assert d.on_message(_wire(home), 1.3)[0].seq == 1
    out = d.on_message(_wire(wp), 1.4)
    assert [m.get_type() for m in out] == ["MISSION_ACK"] and d.state == "done"
    targets, notes, sig = targets_from_items(d.items, GeodeticOrigin(63.44, 10.40, 0.0), skip_home=True)
    assert targets == (dl.Target(1, -8.0, 2.0),) and notes == [] and len(sig) == 16


def test_mission_download_gives_up_after_its_retries():
    d = MissionDownload(1, 1, item_timeout_s=1.0, max_retries=2)
    d.start(0.0)
    d.tick(1.0)
    d.tick(2.0)
    assert d.tick(3.0) == [] and d.state == "failed" and "no answer" in d.error


def test_global_mission_items_map_through_the_origin():
    origin = GeodeticOrigin(63.44, 10.40, 0.0)
    lat, lon = ned_to_geodetic(origin, -5.0, 7.0)
    item = _wire(
        mavlink.MAVLink_mission_item_int_message(
            1, 191, 1, 6, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0
        )
    )
    n, e = item_point(item, origin)  # type: ignore[misc]
    assert (n, e) == pytest.approx((-5.0, 7.0), abs=0.02)
    other = _wire(mavlink.MAVLink_mission_item_int_message(1, 191, 2, 6, 21, 0, 1, 0, 0, 0, 0, 0, 0, 0.0))
    assert item_point(other, origin) is None  # not a NAV_WAYPOINT


def test_mission_store_round_trips_and_refuses_another_mission(tmp_path):
    path = tmp_path / "state.json"
    sig = targets_signature([(1.0, 2.0), (3.0, 4.0)])
    assert load_progress(path) == (None, "no state file")
    save_progress(path, Progress("cse1", "config", sig, 1, 2, 5.0))
    prog, why = load_progress(path)
    assert why == "" and prog == Progress("cse1", "config", sig, 1, 2, 5.0)
    assert resume_index(prog, "cse1", "config", sig, 2) == 1
    assert resume_index(prog, "cse1", "config", targets_signature([(1.0, 2.0)]), 2) is None
    assert resume_index(prog, "other", "config", sig, 2) is None
    path.write_text("{not json", encoding="utf-8")
    prog, why = load_progress(path)
    assert prog is None and why.startswith("unreadable")
    assert list(tmp_path.iterdir()) == [path]  # no temporary files left behind


def test_position_reference_waits_on_its_leash_for_a_vessel_that_cannot_follow():
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    stuck = replace(v)
    stuck.advance = lambda dt: None  # engaged, but never moves
    st, outs, _ = run(params("position", position_leash_m=1.0), stuck, mission((-8.0, 0.0)), t_end=60.0)
    assert st.phase is dl.Phase.FOLLOWING
    ref = st.path.position(st.tracking.sigma)  # type: ignore[union-attr]
    assert 1.0 <= math.dist(ref, (8.0, 0.0)) <= 2.0
    sp = [o.setpoint for _, o in outs if o.setpoint is not None][-1]
    assert math.hypot(sp.velocity_north_mps, sp.velocity_east_mps) < 0.2  # slowed by the leash


def test_thrust_mode_path_variable_follows_the_update_law():
    p = params("thrust")
    v = FakeVessel(VesselState(8.0, 0.5, math.pi, 0.0, 0.0, 0.0), mode=dl.MODE_MANUAL, armed=True)
    st, _ = dl.set_mission(dl.initial_state(), mission((-8.0, 0.0)), 0.0)
    t = 0.0
    for _ in range(40):
        st, _ = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (), Ticks())
        t = round(t + DT, 9)
    assert st.phase is dl.Phase.FOLLOWING and st.tracking.thrust is not None
    smp = st.path.sample(st.tracking.sigma)  # type: ignore[union-attr]
    spd = dl.assign_speed(smp, st.path.end_sigma, t - DT - st.tracking.ramp_t0, p.controller)  # type: ignore[union-attr]
    law = dl.control_law(p.model, v.state.eta, v.state.nu, smp, spd, p.controller)
    assert st.tracking.sigma_dot == pytest.approx(law.sigma_dot, rel=1e-9)


def test_settling_waits_for_the_track_picture_before_engaging_and_planning():
    late = Obstacle("late", 2.0, 0.0, 0.0, 0.0, 1.5)  # reports for the first time at t = 0.5 s

    def obstacles(t):
        return (late,) if t >= 0.5 else ()

    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    _, outs, _ = run(params("position", settle_s=1.0), v, mission((-8.0, 0.0)), obstacles, t_end=3.0)
    early = [o for t, o in outs if t < 1.0]
    assert all(o.mode is None and o.arm is None and o.setpoint is None for o in early)
    assert v.commands[0] == (1.0, "mode", dl.MODE_GUIDED)
    first_plan = events(outs, "plan")[0][1]
    assert first_plan.get("obstacles") == 1  # planned with the late track


# ------------------------------------------------------------------ health telemetry of the daemon


class _HealthLink:
    """What :meth:`Daemon._health` and :func:`run_summary` read of the vessel link."""

    link_up = True
    frames_in = 120
    frames_out = 80
    rejected_frames = 0
    epoch = 1
    clock = VesselClock()

    def last_message_age_s(self, wall: float) -> float:
        return 0.1

    def rejected_by_reason(self) -> dict[str, int]:
        return {}


def test_the_daemon_health_and_summary_count_stuck_planner_fallbacks(monkeypatch):
    import io

    from guidance_service.daemon.config import load_config, resolve
    from guidance_service.daemon.main import Daemon, EventLog, run_summary
    from guidance_service.planners import navigation_function as nf
    from guidance_service.planners.base import PlannerStep

    def stuck(inp, params, variant):  # NF at a local minimum every step: stepwise takes the SF step
        return PlannerStep(inp.current_waypoint, False, 1.0, 0, stuck=True)

    monkeypatch.setattr(nf, "step", stuck)
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(params("position", method="nf"), v, mission((-8.0, 0.0)))
    g = st.tracking.guidance
    assert st.phase is dl.Phase.ARRIVED and g is not None
    assert g.planner_steps >= 2 and g.stuck_fallbacks == g.planner_steps  # every step fell back
    assert all("took the sf step" in e.get("stuck_fallback") for _, e in events(outs, "plan"))

    cfg = resolve(load_config(None))
    daemon = Daemon(cfg, EventLog(cfg.vessel_id, stream=io.StringIO()))
    daemon.link = _HealthLink()
    health = daemon._health(st, 12.0, 100.0)
    assert health.HasField("stuck_fallbacks") and health.HasField("planner_steps")
    assert (health.stuck_fallbacks, health.planner_steps) == (g.stuck_fallbacks, g.planner_steps)
    assert health.qp_fallbacks == g.qp_fallbacks
    summary = run_summary(daemon, st)
    assert (summary["stuck_fallbacks"], summary["planner_steps"]) == (g.stuck_fallbacks, g.planner_steps)


def test_the_daemon_health_reports_zero_fallbacks_before_any_guidance():
    import io

    from guidance_service.daemon.config import load_config, resolve
    from guidance_service.daemon.main import Daemon, EventLog

    cfg = resolve(load_config(None))
    daemon = Daemon(cfg, EventLog(cfg.vessel_id, stream=io.StringIO()))
    daemon.link = _HealthLink()
    health = daemon._health(dl.initial_state(), 0.0, 0.0)
    assert health.HasField("stuck_fallbacks") and (health.stuck_fallbacks, health.planner_steps) == (0, 0)


def test_an_internal_error_in_the_loop_commands_hold_before_the_daemon_exits(monkeypatch):
    import io
    import socket
    import threading

    from guidance_service.daemon import loop as daemon_loop
    from guidance_service.daemon.config import load_config, resolve
    from guidance_service.daemon.main import Daemon, EventLog

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = resolve(load_config(None, {"mavlink.url": f"udpin:127.0.0.1:{port}", "zenoh.listen": []}))
    assert not (cfg.zenoh.listen or cfg.zenoh.connect)  # no bus: the loop alone

    def broken_step(*args, **kwargs):
        raise RuntimeError("planner bug")

    calls = []
    real_shutdown = Daemon._shutdown

    def recording_shutdown(self, st, reason="signal"):
        calls.append(reason)
        return real_shutdown(self, st, reason=reason)

    monkeypatch.setattr(daemon_loop, "step", broken_step)
    monkeypatch.setattr(Daemon, "_shutdown", recording_shutdown)
    out = io.StringIO()
    with pytest.raises(RuntimeError, match="planner bug"):
        Daemon(cfg, EventLog(cfg.vessel_id, stream=out)).run(threading.Event())
    assert calls == ["error"]
    text = out.getvalue()
    assert "event=error" in text and "planner bug" in text
    assert "event=stop reason=error" in text


# ------------------------------------------------------------------ the state machine


def _following(p: dl.LoopParams, v: FakeVessel, plan: dl.MissionPlan) -> tuple[dl.LoopState, float]:
    """Drive the loop with a vessel that obeys until it is FOLLOWING; the state and the time."""
    st, _ = dl.set_mission(dl.initial_state(), plan, 0.0)
    t = 0.0
    while st.phase is not dl.Phase.FOLLOWING:
        assert t < 5.0, st.phase
        st, out = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (), Ticks())
        v.apply(out, t)
        v.advance(DT)
        t = round(t + DT, 9)
    return st, t


def _in_phase(phase: dl.Phase) -> tuple[dl.LoopState, FakeVessel, float, dl.LoopParams]:
    """A state in ``phase`` reached by stepping the loop (or adopting a mission), its vessel, the
    time of the next step and the parameters."""
    p = params("position")
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    plan = mission((-8.0, 0.0))
    if phase is dl.Phase.IDLE:
        return dl.initial_state(), v, 0.0, p
    if phase is dl.Phase.ARRIVED:
        st, _ = dl.set_mission(dl.initial_state(), mission((8.0, 0.0), start=1), 0.0)
        return st, v, 0.0, p
    if phase is dl.Phase.ENGAGING:
        st, _ = dl.set_mission(dl.initial_state(), plan, 0.0)
        st, _ = dl.step(st, p, 0.0, dl.Pose(0.0, v.state), v.status(0.0), lambda s: (), Ticks())
        return st, v, DT, p  # the vessel has not answered the commands yet
    st, t = _following(p, v, plan)
    if phase is dl.Phase.STALE:
        st, _ = dl.step(st, p, t + 1.5, dl.Pose(t, v.state), v.status(t + 1.5), lambda s: (), Ticks())
        return st, v, t + 1.6, p
    if phase is dl.Phase.OVERRIDDEN:
        v.mode = dl.MODE_MANUAL
        st, _ = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (), Ticks())
        return st, v, round(t + DT, 9), p
    return st, v, t, p


def _fire(src: dl.Phase, cause: dl.Cause) -> tuple[dl.LoopState, tuple[dl.Transition, ...], list[str]]:
    """Make ``cause`` happen in phase ``src``: the state after, the transitions and event names."""
    st, v, t, p = _in_phase(src)
    assert st.phase is src
    if cause in (dl.Cause.MISSION, dl.Cause.MISSION_NONE, dl.Cause.MISSION_COMPLETE):
        plan = {
            dl.Cause.MISSION: mission((-8.0, 0.0)),
            dl.Cause.MISSION_NONE: None,
            dl.Cause.MISSION_COMPLETE: mission((-8.0, 0.0), start=1),
        }[cause]
        after, evs = dl.set_mission(st, plan, t)
        return after, (dl.Transition(src, cause, after.phase),), [e.name for e in evs]
    pose = dl.Pose(t, v.state)
    if cause is dl.Cause.RECONNECTED:
        v.epoch += 1
        if src is dl.Phase.STALE:
            pose = dl.Pose(t - 1.6, v.state)
    elif cause is dl.Cause.TELEMETRY_STALE:
        pose = dl.Pose(t - 1.5, v.state)
    elif cause is dl.Cause.ENGAGED:
        v.mode, v.armed = dl.MODE_GUIDED, True  # the vessel answers the commands
        t = 0.3
        pose = dl.Pose(t, v.state)
    elif cause is dl.Cause.VESSEL_FAILSAFE:
        v.mode, v.failsafe = dl.MODE_HOLD, True
    elif cause is dl.Cause.REENGAGE:
        # the loop's own HOLD (sent when the pose went stale) shows up after it re-engaged
        st, _ = dl.step(st, p, t + 1.5, dl.Pose(t, v.state), v.status(t + 1.5), lambda s: (), Ticks())
        t += 1.8
        st, _ = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (), Ticks())
        assert st.phase is dl.Phase.FOLLOWING
        t = round(t + DT, 9)
        v.mode = dl.MODE_HOLD
        pose = dl.Pose(t, v.state)
    elif cause is dl.Cause.OPERATOR_OVERRIDE:
        v.mode = dl.MODE_MANUAL
    elif cause is dl.Cause.OVERRIDE_END:
        v.mode = dl.MODE_GUIDED
    elif cause is dl.Cause.ARRIVED:
        after, outs, _ = run(p, v, mission((-8.0, 0.0)), st=st, t0=t)
        trs = tuple(tr for _, o in outs for tr in o.transitions)
        return after, trs, [e.name for _, o in outs for e in o.events]
    after, out = dl.step(st, p, t, pose, v.status(t), lambda s: (), Ticks())
    return after, out.transitions, [e.name for e in out.events]


@pytest.mark.parametrize(("src", "cause"), sorted(dl.TRANSITIONS), ids=lambda x: str(x))
def test_every_transition_of_the_table_happens_with_its_event(src, cause):
    dst = dl.TRANSITIONS[(src, cause)]
    after, transitions, names = _fire(src, cause)
    assert dl.Transition(src, cause, dst) in transitions
    assert str(cause) in names  # the cause's event is emitted
    # a step may go on in the new phase (ENGAGING -> FOLLOWING when the vessel is engaged already)
    assert all(a.dst is b.src for a, b in itertools.pairwise(transitions))
    assert after.phase is transitions[-1].dst


def test_every_phase_has_a_handler_is_reachable_and_can_be_left():
    assert set(dl.HANDLERS) == set(dl.Phase)
    assert phases.reachable(dl.Phase.IDLE) == set(dl.Phase)
    for ph in dl.Phase:
        assert {dst for (src, _), dst in dl.TRANSITIONS.items() if src is ph and dst is not ph}, ph
    assert {c for _, c in dl.TRANSITIONS} == set(dl.Cause) == set(phases.CAUSES)


def test_a_pair_outside_the_table_is_refused():
    with pytest.raises(KeyError):
        phases.transition(dl.Phase.IDLE, dl.Cause.ENGAGED)


def test_docs_render_the_transition_table():
    text = (Path(__file__).resolve().parents[1] / "docs" / "daemon.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- transitions:begin -->\n(.*?)\n<!-- transitions:end -->", text, re.S)
    assert m, "docs/daemon.md has no transitions markers"
    assert m.group(1).strip() == phases.markdown_table().strip(), (
        "docs/daemon.md transition table is stale: paste `python -m guidance_service.daemon.phases`"
    )


def test_a_fresh_pose_after_a_stale_gap_goes_on_to_following_in_the_same_step():
    st, v, t, p = _in_phase(dl.Phase.STALE)
    t += 0.2  # the heartbeat comes CONFIRM_DELAY_S after the loop's HOLD: the vessel is in GUIDED
    st, out = dl.step(st, p, t, dl.Pose(t, v.state), v.status(t), lambda s: (), Ticks())
    assert [(tr.src, tr.dst) for tr in out.transitions] == [
        (dl.Phase.STALE, dl.Phase.ENGAGING),
        (dl.Phase.ENGAGING, dl.Phase.FOLLOWING),
    ]
    assert st.phase is dl.Phase.FOLLOWING and out.setpoint is not None


# ---- random input sequences


_MODES = st_.sampled_from([None, dl.MODE_HOLD, dl.MODE_GUIDED, dl.MODE_MANUAL])
_STEP = st_.fixed_dictionaries(
    {
        "dt": st_.sampled_from([0.05, 0.3, 0.3, 0.3, 0.5, 1.2]),
        "pose": st_.sampled_from(["fresh"] * 6 + ["none", "stale"]),
        "link_up": st_.sampled_from([True] * 7 + [False]),
        "vessel": st_.sampled_from(["obey"] * 8 + ["deaf", "operator", "operator", "failsafe", "failsafe"]),
        "mode": _MODES,
        "armed": st_.booleans(),
        "epoch": st_.sampled_from([0] * 9 + [1]),
        "heartbeat": st_.sampled_from(["now"] * 5 + ["old"]),
        "mission": st_.sampled_from(["keep"] * 20 + ["one", "near", "two", "clear", "complete"]),
        "jump": st_.none() | st_.none() | st_.tuples(st_.floats(-9.0, 9.0), st_.floats(-9.0, 9.0)),
    }
)
_CALM = st_.fixed_dictionaries(
    {
        "dt": st_.sampled_from([0.3, 0.5]),
        "pose": st_.just("fresh"),
        "link_up": st_.just(True),
        "vessel": st_.just("obey"),
        "mode": st_.none(),
        "armed": st_.just(True),
        "epoch": st_.just(0),
        "heartbeat": st_.just("now"),
        "mission": st_.just("keep"),
        "jump": st_.none(),
    }
)
#: a condition held for a number of steps (the mission, epoch and jump act on the first only)
_SEGMENTS = st_.lists(st_.tuples(_STEP | _CALM, st_.integers(1, 12)), min_size=2, max_size=8)
_PLANS = {
    "one": mission((-8.0, 0.0)),
    "near": mission((7.6, 0.0)),
    "two": mission((7.6, 0.0), (7.6, 0.5)),
    "clear": None,
    "complete": mission((-8.0, 0.0), start=1),
}


def _state_view(st) -> dict:
    """The reference's LoopState fields from either implementation."""
    if isinstance(st, dl.LoopState):
        pr, tk, en, rp, sa = st.progress, st.tracking, st.engagement, st.replanning, st.stats
        return {
            "phase": str(st.phase), "mission": pr.mission, "index": pr.index, "aim_index": pr.aim_index,
            "passes": pr.passes, "progress_t": pr.progress_t, "arrived_t": pr.arrived_t,
            "guidance": tk.guidance, "sigma": tk.sigma, "sigma_dot": tk.sigma_dot,
            "last_pose_t": tk.last_pose_t, "ramp_t0": tk.ramp_t0, "setpoint": tk.setpoint,
            "thrust": tk.thrust, "epoch": en.epoch, "resume_check": en.resume_check,
            "settle_t0": en.settle_t0, "last_command_t": en.last_command_t,
            "command_sent_t": en.command_sent_t, "hold_sent_t": en.hold_sent_t,
            "hold_requests": en.hold_requests, "engaged_t": en.engaged_t,
            "plan_retry_t": rp.plan_retry_t, "check_t": rp.check_t, "replan_t": rp.replan_t,
            "snapshot": rp.snapshot, "snapshot_t": rp.snapshot_t, "picture": rp.picture,
            "check_encounters": dict(rp.check_encounters), "encounters": rp.encounters,
            "stats": (sa.planner.count, sa.planner.recent_us), "replans": sa.replans,
            "stale_events": sa.stale_events, "overrides": sa.overrides, "restarts": sa.restarts,
        }  # fmt: skip
    view = {f: getattr(st, f) for f in st.__dataclass_fields__}
    view["phase"] = str(st.phase)
    view["check_encounters"] = dict(st.check_encounters)
    view["stats"] = (st.stats.count, st.stats.recent_us)
    return view


def _output_view(out) -> tuple:
    events = tuple((e.name, e.fields) for e in out.events)
    return (out.setpoint, out.thrust, out.mode, out.arm, out.reached, out.progress_index, events)


@settings(max_examples=100)
@given(
    mode=st_.sampled_from(["position", "thrust"]),
    settle=st_.sampled_from([0.0, 0.5]),
    obstacle=st_.booleans(),
    first=st_.sampled_from(["one", "near", "two"]),
    segments=_SEGMENTS,
)
def test_random_inputs_never_raise_and_behave_as_the_reference_loop(mode, settle, obstacle, first, segments):
    """Pose present/absent/stale, link up/down, modes, arming, failsafe, epochs, missions set and
    cleared: no exception, a phase of the enum, finite commands, and the reference's outputs and
    state at every step."""
    from tests import loop_reference as ref

    p = params(mode, settle_s=settle, command_retry_s=0.5)
    ob = Obstacle("ts1", -2.0, 0.3, 0.1, 0.0, 1.5)
    obstacles = (lambda t: (ob.predicted(t),)) if obstacle else (lambda t: ())
    st, _ = dl.set_mission(dl.initial_state(), _PLANS[first], 0.0)
    st_ref, _ = ref.set_mission(ref.initial_state(), _PLANS[first], 0.0)
    timer, timer_ref = Ticks(), Ticks()
    state = VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0)
    t, epoch, last_pose = 0.0, 1, None
    custom_mode, armed, failsafe = dl.MODE_HOLD, False, False
    steps = [k if i == 0 else {**k, "mission": "keep", "epoch": 0, "jump": None}
             for k, n in segments for i in range(n)]  # fmt: skip
    for k in steps:
        if k["mission"] != "keep":
            st, evs = dl.set_mission(st, _PLANS[k["mission"]], t)
            st_ref, evs_ref = ref.set_mission(st_ref, _PLANS[k["mission"]], t)
            assert [(e.name, e.fields) for e in evs] == [(e.name, e.fields) for e in evs_ref]
        if k["jump"] is not None:
            state = VesselState(k["jump"][0], k["jump"][1], 0.5, 0.1, 0.0, 0.0)
        epoch += k["epoch"]
        if k["vessel"] == "operator":
            custom_mode, armed = k["mode"], k["armed"]
        elif k["vessel"] == "failsafe":
            custom_mode, failsafe = dl.MODE_HOLD, True
        if k["pose"] == "fresh" or (last_pose is None and k["pose"] == "stale"):
            last_pose = dl.Pose(t, state)
        pose = None if k["pose"] == "none" else last_pose
        hb = t if k["heartbeat"] == "now" else t - 2.0
        vessel = dl.VesselStatus(k["link_up"], custom_mode, armed, failsafe, epoch, hb)
        st, out = dl.step(st, p, t, pose, vessel, obstacles, timer)
        st_ref, out_ref = ref.step(st_ref, p, t, pose, vessel, obstacles, timer_ref)
        assert st.phase in set(dl.Phase)
        assert all(tr.dst is dl.TRANSITIONS[(tr.src, tr.cause)] for tr in out.transitions)
        for sp in (out.setpoint, st.tracking.setpoint):
            if sp is not None:
                assert all(math.isfinite(x) for x in (sp.north_m, sp.east_m, sp.velocity_north_mps,
                           sp.velocity_east_mps, sp.heading_rad, sp.yaw_rate_rps))  # fmt: skip
        for th in (out.thrust, st.tracking.thrust):
            if th is not None:
                assert all(-1000 <= x <= 1000 for x in (th.x, th.y, th.r))
                assert all(math.isfinite(x) for x in th.tau)
        assert _output_view(out) == _output_view(out_ref)
        assert _state_view(st) == _state_view(st_ref)
        if k["vessel"] != "deaf":  # the vessel applies what it was told
            if out.mode is not None:
                custom_mode, failsafe = out.mode, False
            armed = out.arm if out.arm is not None else armed
        if out.setpoint is not None and custom_mode == dl.MODE_GUIDED and armed:
            sp = out.setpoint
            state = VesselState(sp.north_m, sp.east_m, sp.heading_rad, 0.2, 0.0, sp.yaw_rate_rps)
        t = round(t + k["dt"], 9)


@dataclass
class PushedVessel(FakeVessel):
    """A FakeVessel whose MANUAL plant also feels a constant force towards the east, 1 N (NED)."""

    def advance(self, dt: float) -> None:
        if not (self.armed and self.mode == dl.MODE_MANUAL and self.last_th is not None):
            return super().advance(dt)
        th = self.last_th
        tau = tuple(x / 1000.0 * m for x, m in zip((th.x, th.y, th.r), self.maxima, strict=True))
        achieved = self.alloc.allocate(tau).tau_achieved  # type: ignore[arg-type]
        for _ in range(5):
            c, s = math.cos(self.state.heading_rad), math.sin(self.state.heading_rad)
            push = (s * 1.0, c * 1.0, 0.0)  # NED (0, 1.0) in BODY
            t_b = tuple(a + b for a, b in zip(achieved, push, strict=True))
            self.state = rk4_step(CSE1_MODEL, self.state, t_b, dt / 5)


def _pushed_offset(estimate: bool) -> float:
    v = PushedVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    p = params("thrust")
    p = replace(p, controller=replace(p.controller, disturbance_estimate=estimate))
    st, _, trace = run(p, v, mission((-8.0, 0.0)))
    assert st.phase is dl.Phase.ARRIVED
    late = [s.east_m for t, s in trace if t > 30.0]
    return sum(late) / len(late)


def test_thrust_mode_disturbance_estimate_removes_the_offset_of_a_steady_push():
    """The daemon carries the backstepping disturbance estimate between poses (thrust mode): a
    steady 1 N push towards the east leaves a 4 cm offset without it and almost none with it."""
    without, with_estimate = _pushed_offset(False), _pushed_offset(True)
    assert without > 0.02  # pushed off the path (east positive)
    assert abs(with_estimate) < 0.25 * without
