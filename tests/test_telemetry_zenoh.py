"""Telemetry builders (pure), the telemetry publisher and status queryable, the track subscriber
feeding the track table, on real loopback Zenoh sessions; and a router restart (hub process)."""

from __future__ import annotations

import contextlib
import json
import math
import re
import selectors
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator

import pytest

from guidance_service.bus import keys
from guidance_service.bus.publishers import TelemetryPublisher, session_bus_up
from guidance_service.bus.session import ZenohOpenError, open_session
from guidance_service.bus.subscribers import TrackSubscriber
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path
from guidance_service.sim.scenario import ObstacleSpec
from guidance_service.tracks import TrackTable, TrackTableParams
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import decode_message
from guidance_service.wire.telemetry import (
    LinkStatus,
    SetpointValues,
    duration_stats,
    encounters_message,
    health_message,
    own_track_message,
    plan_message,
    segment_progress,
    state_message,
    status_message,
)
from guidance_service.wire.track_pb2 import TimeBase
from sil_vessel.traffic import TrafficModel, TrafficPublisher

zenoh = pytest.importorskip("zenoh")

ORIGIN = GeodeticOrigin(63.44, 10.40, 0.0)
WAIT_S = 10.0
SPECS = (
    ObstacleSpec("ts1", (-2.0, 0.3), (0.1, 0.0), 1.5),
    ObstacleSpec("ts2", (3.0, -4.0), (0.0, 0.05), 2.0),
    ObstacleSpec("buoy", (0.0, 5.0), (0.0, 0.0), 0.5),
)
STATE = VesselState(1.0, 2.0, math.pi / 2, 1.0, 0.5, 0.1)


def _encounter(oid: str, risk: bool = True) -> Encounter:
    return Encounter(
        obstacle_id=oid,
        situation=Situation.CROSSING,
        role=Role.GIVE_WAY,
        rule="Rule 15",
        side=Side.STARBOARD,
        distance_m=12.0,
        relative_bearing_rad=math.radians(45.0),
        aspect_rad=math.radians(-170.0),
        course_difference_rad=math.radians(90.0),
        cpa_m=1.5,
        tcpa_s=20.0,
        risk=risk,
    )


def _guidance() -> GuidanceState:
    wps = ((0.0, 0.0), (4.0, 0.0), (8.0, 3.0))
    path, _ = Path.from_waypoints(wps, PathParams(method="pragmatic"))
    return GuidanceState(target=(12.0, 3.0), waypoints=wps, path=path)


# ------------------------------------------------------------------ pure builders


def test_state_message_converts_pose_velocity_and_modes():
    sp = SetpointValues(
        north_m=3.0, east_m=4.0, heading_rad=-math.pi / 2, yaw_rate_rps=0.2, surge_force_n=1.5
    )
    msg = state_message(
        "cse1",
        12.5,
        STATE,
        origin=ORIGIN,
        path_parameter=0.25,
        path_parameter_rate_per_s=0.05,
        segment_index=2,
        guidance_mode="following",
        autopilot_custom_mode=15,
        armed=True,
        setpoint_mode="position",
        setpoint=sp,
    )
    assert msg.vessel_id == "cse1" and msg.timestamp_s == 12.5
    assert msg.time_base == TimeBase.TIME_BASE_SIMULATION
    assert msg.heading_deg == pytest.approx(90.0) and msg.yaw_rate_dps == pytest.approx(math.degrees(0.1))
    # R(psi) nu with psi = 90 deg: north = -v, east = u (eq. (4.5))
    assert msg.speed_over_ground_mps == pytest.approx(math.hypot(1.0, 0.5))
    assert msg.course_over_ground_deg == pytest.approx(math.degrees(math.atan2(1.0, -0.5)))
    assert geodetic_to_ned(ORIGIN, msg.latitude_deg, msg.longitude_deg) == pytest.approx((1.0, 2.0), abs=1e-6)
    assert msg.guidance_mode == pb.GUIDANCE_MODE_FOLLOWING and msg.autopilot_mode == pb.AUTOPILOT_MODE_GUIDED
    assert msg.autopilot_custom_mode == 15 and msg.armed and msg.setpoint_mode == pb.SETPOINT_MODE_POSITION
    assert msg.setpoint.heading_deg == pytest.approx(270.0) and msg.setpoint.surge_force_n == 1.5
    assert msg.setpoint.yaw_rate_dps == pytest.approx(math.degrees(0.2))
    bare = state_message("cse1", 0.0, VesselState(0, 0, 0, 0, 0, 0), autopilot_custom_mode=7)
    assert bare.autopilot_mode == pb.AUTOPILOT_MODE_OTHER and not bare.HasField("latitude_deg")
    assert bare.course_over_ground_deg == 0.0 and not bare.HasField("setpoint")


def test_builders_reject_nan_and_unknown_enum_names():
    with pytest.raises(ValueError, match="path_parameter"):
        state_message("cse1", 0.0, STATE, path_parameter=math.nan)
    with pytest.raises(ValueError, match="guidance mode"):
        state_message("cse1", 0.0, STATE, guidance_mode="sailing")
    with pytest.raises(ValueError, match="time base"):
        health_message("cse1", 0.0, time_base="gps")
    with pytest.raises(ValueError, match="JSON"):
        status_message("cse1", 0.0, config={"x": math.inf}, guidance_mode="idle")


def test_plan_message_has_the_waypoints_and_the_current_segment_control_points():
    g = _guidance()
    assert segment_progress(g.path, 1.25) == (1, 0.25)
    msg = plan_message("cse1", 3.0, g, planner="sf", sigma=1.25)
    assert [(p.north_m, p.east_m) for p in msg.waypoints] == list(g.waypoints)
    assert msg.segment_index == 1 and len(msg.control_points) == 8
    assert [(p.north_m, p.east_m) for p in msg.control_points] == list(g.path.segments[1].points)
    assert (msg.next_waypoint.north_m, msg.next_waypoint.east_m) == (8.0, 3.0)
    assert (msg.target.north_m, msg.target.east_m) == (12.0, 3.0) and msg.planner == "sf"
    first = plan_message("cse1", 3.0, g, planner="sf", sigma=0.5)
    assert (first.next_waypoint.north_m, first.next_waypoint.east_m) == (4.0, 0.0)
    done = plan_message("cse1", 3.0, g, planner="sf", sigma=2.0, target_reached=True)
    assert done.target_reached and not done.HasField("next_waypoint")
    empty = plan_message("cse1", 0.0, GuidanceState(target=(1.0, 1.0), waypoints=((0.0, 0.0),)), planner="nf")
    assert not empty.control_points and (empty.next_waypoint.north_m, empty.next_waypoint.east_m) == (
        0.0,
        0.0,
    )


def test_encounters_message_maps_the_assessment_per_obstacle_in_degrees():
    msg = encounters_message("cse1", 1.0, {"b": _encounter("b"), "a": _encounter("a", risk=False)})
    assert [e.obstacle_id for e in msg.encounters] == ["a", "b"]
    e = msg.encounters[1]
    assert e.situation == pb.SITUATION_CROSSING and e.role == pb.ROLE_GIVE_WAY and e.side == pb.SIDE_STARBOARD
    assert e.rule == "Rule 15" and e.risk and not msg.encounters[0].risk
    assert e.relative_bearing_deg == pytest.approx(45.0) and e.aspect_deg == pytest.approx(-170.0)
    assert e.course_difference_deg == pytest.approx(90.0) and (e.cpa_m, e.tcpa_s) == (1.5, 20.0)


def test_health_message_carries_links_rejections_and_step_statistics():
    steps = [1.0, 2.0, 3.0, 10.0] + [1.0] * 16
    msg = health_message(
        "cse1",
        5.0,
        links={"mavlink": LinkStatus(True, 0.1, 100, 2), "tracks": LinkStatus(False)},
        rejected_tracks_by_reason={"protobuf": 3, "jump": 1},
        rejected_mavlink_frames_by_reason={"bad_signature": 4},
        planner_step_ms=steps,
        planner_step_count=1234,
        qp_fallbacks=2,
        bus_up=True,
        bus_publish_failures=7,
    )
    assert msg.links["mavlink"].last_message_age_s == pytest.approx(0.1)
    assert msg.links["mavlink"].messages_rejected == 2
    assert not msg.links["tracks"].HasField("last_message_age_s")
    assert dict(msg.rejected_tracks_by_reason) == {"protobuf": 3, "jump": 1}
    assert msg.rejected_mavlink_frames == 4 and msg.qp_fallbacks == 2 and msg.bus_up
    st = msg.planner_step_time
    assert st.count == 1234 and st.last_ms == 1.0 and st.max_ms == 10.0
    assert st.mean_ms == pytest.approx(sum(steps) / 20) and st.p95_ms == 3.0  # 19th of 20 sorted
    assert duration_stats([]).count == 0


def test_health_message_round_trips_stuck_fallbacks_and_planner_steps():
    from guidance_service.wire.codec import encode_message, encode_message_json

    msg = health_message("cse1", 5.0, qp_fallbacks=1, stuck_fallbacks=3, planner_steps=40)
    for payload, encoding in (
        (encode_message(msg), "application/protobuf"),
        (encode_message_json(msg), "application/json"),
    ):
        back = decode_message(pb.Health, payload, encoding)
        assert back == msg
        assert (back.stuck_fallbacks, back.planner_steps, back.qp_fallbacks) == (3, 40, 1)
        assert back.HasField("stuck_fallbacks") and back.HasField("planner_steps")
    zero = health_message("cse1", 5.0, stuck_fallbacks=0, planner_steps=0)
    assert zero.HasField("stuck_fallbacks") and zero.stuck_fallbacks == 0  # zero is reported, not absent
    unknown = health_message("cse1", 5.0)
    assert not unknown.HasField("stuck_fallbacks") and not unknown.HasField("planner_steps")


@pytest.mark.parametrize("bad", [-1, 1.5, True, math.nan])
def test_health_message_rejects_a_count_that_is_not_a_non_negative_integer(bad):
    with pytest.raises(ValueError, match="stuck_fallbacks"):
        health_message("cse1", 5.0, stuck_fallbacks=bad)
    with pytest.raises(ValueError, match="planner_steps"):
        health_message("cse1", 5.0, planner_steps=bad)


def test_status_message_has_the_configuration_as_a_json_object_and_the_health():
    health = health_message("cse1", 1.0, bus_up=True)
    msg = status_message(
        "cse1",
        1.0,
        config={"vessel_id": "cse1", "zenoh": {"listen": ("tcp/127.0.0.1:7447",)}},
        guidance_mode="hold",
        health=health,
        software_version="0.1.0",
    )
    assert json.loads(msg.config_json) == {"vessel_id": "cse1", "zenoh": {"listen": ["tcp/127.0.0.1:7447"]}}
    assert (
        msg.guidance_mode == pb.GUIDANCE_MODE_HOLD and msg.health.bus_up and msg.software_version == "0.1.0"
    )
    with pytest.raises(ValueError, match="object"):
        status_message("cse1", 1.0, config="[1, 2]", guidance_mode="idle")


def test_own_track_message_reports_the_vessel_as_a_track():
    track = own_track_message("cse1", 4.0, STATE, origin=ORIGIN, radius_m=1.0, report_interval_s=0.5)
    assert track.id == "cse1" and track.source == "seaguide" and track.radius_m == 1.0
    assert track.heading_deg == pytest.approx(90.0) and track.rate_of_turn_dps == pytest.approx(
        math.degrees(0.1)
    )
    assert track.speed_over_ground_mps == pytest.approx(math.hypot(1.0, 0.5))
    assert track.HasField("latitude_deg") and track.report_interval_s == 0.5


# ------------------------------------------------------------------ sessions


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _sessions(n_clients: int = 1) -> Iterator[tuple[object, list[object]]]:
    """A listening peer (the hub) and ``n_clients`` client sessions connected to it."""
    opened: list[object] = []
    try:
        for _attempt in range(5):  # a parallel test may take the free port in between
            endpoint = f"tcp/127.0.0.1:{_free_port()}"
            try:
                hub = open_session("peer", [endpoint], [])
            except ZenohOpenError:
                continue
            opened.append(hub)
            break
        else:
            pytest.fail("could not open a listening zenoh peer on a free loopback port")
        clients = [open_session("client", [], [endpoint]) for _ in range(n_clients)]
        opened.extend(clients)
        yield hub, clients
    finally:
        for s in reversed(opened):
            s.close()


def _wait_for(
    cond: Callable[[], bool], pump: Callable[[], None] = lambda: None, timeout_s: float = WAIT_S
) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pump()
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def _collect(session: object, selector: str) -> tuple[object, dict[str, list[object]]]:
    got: dict[str, list[object]] = {}

    def on_sample(sample: object) -> None:
        got.setdefault(str(sample.key_expr), []).append((sample.payload.to_bytes(), str(sample.encoding)))

    return session.declare_subscriber(selector, on_sample), got


def _status(config: dict, health: pb.Health) -> Callable[[], pb.Status]:
    return lambda: status_message("cse1", 2.0, config=config, guidance_mode="following", health=health)


def _publish_all(pub: TelemetryPublisher, t: float = 1.0) -> None:
    pub.publish_state(state_message("cse1", t, STATE, guidance_mode="following"))
    pub.publish_plan(plan_message("cse1", t, _guidance(), planner="nf", sigma=0.5))
    pub.publish_encounters(encounters_message("cse1", t, [_encounter("sil/ts1")]))
    pub.publish_health(health_message("cse1", t, bus_up=pub.bus_up, rejected_tracks_by_reason={"json": 1}))


def test_a_dashboard_receives_state_plan_encounters_and_health_that_decode():
    with _sessions(1) as (dashboard, (daemon,)):
        pub = TelemetryPublisher(daemon, "cse1")
        _sub, got = _collect(dashboard, keys.vessel_selector("cse1"))
        wanted = {keys.vessel_key("cse1", t) for t in ("state", "plan", "encounters", "health")}
        assert _wait_for(lambda: wanted <= set(got), lambda: _publish_all(pub))
        decoded = {}
        for topic, cls in (
            ("state", pb.VesselState),
            ("plan", pb.Plan),
            ("encounters", pb.Encounters),
            ("health", pb.Health),
        ):
            payload, encoding = got[keys.vessel_key("cse1", topic)][0]
            assert encoding == f"application/protobuf;seaguide.v1.{cls.DESCRIPTOR.name}"
            decoded[topic] = decode_message(cls, payload, encoding)
        assert decoded["state"].vessel_id == "cse1" and decoded["state"].heading_deg == pytest.approx(90.0)
        assert len(decoded["plan"].control_points) == 8
        assert decoded["encounters"].encounters[0].obstacle_id == "sil/ts1"
        assert decoded["health"].bus_up and decoded["health"].rejected_tracks_by_reason["json"] == 1
        assert pub.publish_failures == 0 and pub.bus_up
        pub.close()


def test_the_status_queryable_answers_with_configuration_and_health():
    with _sessions(1) as (dashboard, (daemon,)):
        health = health_message("cse1", 2.0, bus_up=True, qp_fallbacks=3, stuck_fallbacks=2, planner_steps=9)
        pub = TelemetryPublisher(daemon, "cse1", status_provider=_status({"planner": "nf"}, health))
        status_key = keys.vessel_key("cse1", "status")
        replies: list[pb.Status] = []

        def ask() -> None:
            for reply in dashboard.get(status_key, timeout=1.0):
                if reply.ok is not None:
                    replies.append(decode_message(pb.Status, reply.ok.payload, reply.ok.encoding))

        assert _wait_for(lambda: bool(replies), ask)
        status = replies[0]
        assert status.vessel_id == "cse1" and json.loads(status.config_json) == {"planner": "nf"}
        assert status.health.qp_fallbacks == 3 and status.guidance_mode == pb.GUIDANCE_MODE_FOLLOWING
        assert (status.health.stuck_fallbacks, status.health.planner_steps) == (2, 9)
        assert pub.status_queries >= 1 and pub.status_failures == 0
        pub.close()


def test_a_failing_status_provider_answers_an_error_and_is_counted():
    with _sessions(1) as (dashboard, (daemon,)):

        def broken() -> pb.Status:
            raise RuntimeError("not ready")

        pub = TelemetryPublisher(daemon, "cse1", status_provider=broken)
        errors: list[bytes] = []

        def ask() -> None:
            for reply in dashboard.get(keys.vessel_key("cse1", "status"), timeout=1.0):
                if reply.err is not None:
                    errors.append(reply.err.payload.to_bytes())

        assert _wait_for(lambda: bool(errors), ask)
        assert b"not ready" in errors[0] and pub.status_failures >= 1
        pub.close()


def test_the_own_track_reaches_other_vessels_but_not_the_own_subscriber():
    with _sessions(2) as (_hub, (daemon, other)):
        pub = TelemetryPublisher(daemon, "cse1")
        own_sub = TrackSubscriber(daemon)
        other_sub = TrackSubscriber(other)
        table = TrackTable()

        def pump() -> None:
            pub.publish_own_track(own_track_message("cse1", 1.0, STATE, radius_m=1.0))
            other_sub.drain(table, 1.0)

        assert _wait_for(lambda: "seaguide/cse1" in table, pump)
        assert table.get("seaguide/cse1").radius_m == 1.0
        assert own_sub.queue.pushed == 0
        for s in (own_sub, other_sub):
            s.close()
        pub.close()


def test_tracks_from_the_traffic_publisher_reach_the_table_through_the_subscriber():
    with _sessions(2) as (_hub, (daemon, sil)):
        sub = TrackSubscriber(daemon, clock=time.monotonic)
        table = TrackTable(TrackTableParams(time_base="simulation"))
        traffic = TrafficPublisher(sil, TrafficModel(SPECS, report_interval_s=1.0), source="sil")
        clock = {"t": 0.0}

        def pump() -> None:
            traffic.publish_due(clock["t"], ORIGIN)
            sub.drain(table, clock["t"])
            clock["t"] += 0.25

        assert _wait_for(lambda: len(table) == 3 and min(r.updates for r in table.snapshot()) >= 2, pump)
        t = clock["t"]
        for ob in table.obstacles_at(t, ORIGIN):
            spec = next(s for s in SPECS if f"sil/{s.id}" == ob.id)
            truth = spec.to_obstacle().predicted(t)
            assert ob.position == pytest.approx(truth.position, abs=1e-6)
            assert ob.velocity == pytest.approx(truth.velocity, abs=1e-9) and ob.radius_m == spec.radius_m
        assert table.counts.total == 0 and sub.callback_errors == 0
        assert sub.last_sample_age_s() is not None
        sub.close()
        traffic.close()


def test_a_flood_of_malformed_payloads_is_counted_and_valid_tracks_still_arrive():
    n_junk = 10_000
    with _sessions(2) as (_hub, (daemon, sil)):
        sub = TrackSubscriber(daemon, maxlen=50_000)
        table = TrackTable()
        junk_pub = sil.declare_publisher(
            "seaguide/tracks/evil/x",
            encoding=zenoh.Encoding.APPLICATION_PROTOBUF,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        traffic = TrafficPublisher(sil, TrafficModel(SPECS, report_interval_s=1.0), source="sil")
        time.sleep(0.2)  # let the subscription reach the publisher's session
        for i in range(n_junk):  # valid reports interleaved with the junk, at 10.0, 10.1, ... 10.9 s
            junk_pub.put(b"\xff\xfe" + i.to_bytes(4, "little"))
            if i % 1000 == 0:
                traffic.publish_due(10.0 + i / 10_000)
        during_flood = traffic.published
        clock = {"t": 11.0}

        def pump() -> None:
            traffic.publish_due(clock["t"])
            sub.drain(table, clock["t"], max_items=2000)
            clock["t"] += 0.25

        # every payload is accounted for: stored, rejected as junk, or replaced on its key by a
        # newer one before it was read (the queue's latest-wins rule: junk, and the valid reports
        # of the flood that the first pump's reports replaced)
        def accounted() -> int:
            return table.accepted + table.counts.total

        assert _wait_for(lambda: accounted() >= n_junk + traffic.published and len(table) == 3, pump)
        assert set(table.counts.as_dict()) == {"protobuf", "superseded"}
        assert sub.queue.dropped_overflow == 0 and sub.callback_errors == 0
        assert {r.identity for r in table.snapshot()} == {s.id for s in SPECS}
        # stop publishing and let the last ones in flight arrive: all accounted for, and every valid
        # report stored but those replaced by a newer report of their own track
        assert _wait_for(
            lambda: accounted() == n_junk + traffic.published, lambda: sub.drain(table, clock["t"])
        )
        replaced = sub.queue.superseded_by_source
        assert table.accepted + replaced.get("sil", 0) == traffic.published and during_flood >= 3
        assert table.counts["protobuf"] + replaced.get("evil", 0) == n_junk
        junk_pub.undeclare()
        sub.close()
        traffic.close()


def test_a_publish_on_a_closed_session_is_counted_never_raised():
    with _sessions(1) as (_hub, (daemon,)):
        pub = TelemetryPublisher(daemon, "cse1")
        assert pub.bus_up
        assert pub.publish_state(state_message("cse1", 1.0, STATE))
        daemon.close()
        assert not pub.bus_up
        _publish_all(pub)
        assert pub.publish_own_track(own_track_message("cse1", 1.0, STATE)) is False
        assert pub.publish_failures == 5 and "closed" in pub.last_error.lower()
        pub.close()


def test_a_wrong_message_or_a_nan_is_a_counted_failure():
    with _sessions(1) as (_hub, (daemon,)):
        pub = TelemetryPublisher(daemon, "cse1")
        assert pub.publish_state(pb.Plan()) is False
        bad = state_message("cse1", 1.0, STATE)
        bad.north_m = math.nan
        assert pub.publish_state(bad) is False
        assert pub.publish_failures == 2 and pub.published["state"] == 0
        pub.close()


def test_a_lone_listening_peer_reports_the_bus_down():
    port = _free_port()
    lone = open_session("peer", [f"tcp/127.0.0.1:{port}"], [])
    try:
        assert not session_bus_up(lone)
    finally:
        lone.close()
    assert not session_bus_up(object())


# ------------------------------------------------------------------ router (hub process)


class Hub:
    """``python -m sil_vessel.harness.hub`` as a subprocess: the first start on port 0 (the hub
    reports the port it bound on its READY line), a restart on that same endpoint."""

    def __init__(self, endpoint: str, mode: str = "router") -> None:
        self.endpoint = endpoint
        self.mode = mode
        self.proc: subprocess.Popen[str] | None = None

    def start(self) -> None:
        for _attempt in range(20):  # the port may linger for a moment after a kill
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "sil_vessel.harness.hub",
                    "--listen",
                    self.endpoint,
                    "--mode",
                    self.mode,
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            bound = self._ready(proc)
            if bound:
                self.endpoint = bound
                self.proc = proc
                return
            proc.kill()
            proc.communicate(timeout=WAIT_S)
            time.sleep(0.1)
        pytest.fail(f"hub did not start on {self.endpoint}")

    @staticmethod
    def _ready(proc: subprocess.Popen[str]) -> str:
        """The endpoint on the hub's ``READY`` line ('' if it does not report one in time)."""
        assert proc.stdout is not None
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            if not sel.select(timeout=WAIT_S):
                return ""
        m = re.match(r"READY (tcp/127\.0\.0\.1:[1-9]\d*)", proc.stdout.readline())
        return m.group(1) if m else ""

    def stop(self, kill: bool = False) -> None:
        if self.proc is None:
            return
        if kill:
            self.proc.kill()
        else:
            self.proc.terminate()
        self.proc.communicate(timeout=WAIT_S)
        self.proc = None


@pytest.fixture
def hub() -> Iterator[Hub]:
    h = Hub("tcp/127.0.0.1:0")
    h.start()
    try:
        yield h
    finally:
        h.stop(kill=True)


def test_the_hub_exits_zero_on_sigterm(hub):
    assert hub.proc is not None
    proc = hub.proc
    hub.proc = None
    proc.terminate()
    proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 0


def test_after_a_router_restart_tracks_telemetry_and_status_resume(hub):
    endpoint = hub.endpoint
    daemon = open_session("client", [], [endpoint])
    sil = open_session("client", [], [endpoint])
    try:
        pub = TelemetryPublisher(
            daemon, "cse1", status_provider=_status({"k": 1}, health_message("cse1", 0.0))
        )
        sub = TrackSubscriber(daemon)
        table = TrackTable()
        traffic = TrafficPublisher(sil, TrafficModel(SPECS, report_interval_s=0.5), source="sil")
        _dash, got = _collect(sil, keys.vessel_selector("cse1"))
        clock = {"t": 0.0}
        state_key = keys.vessel_key("cse1", "state")

        def pump() -> None:
            traffic.publish_due(clock["t"])
            pub.publish_state(state_message("cse1", clock["t"], STATE))
            sub.drain(table, clock["t"])
            table.expire(clock["t"])
            clock["t"] += 0.25

        assert _wait_for(lambda: len(table) == 3 and state_key in got, pump)

        hub.stop(kill=True)  # the router goes away
        assert _wait_for(lambda: not pub.bus_up)
        failures = pub.publish_failures
        for _ in range(20):  # puts during the outage raise nothing and are lost
            pump()
        assert pub.publish_failures == failures and not pub.bus_up
        assert len(table) == 0  # the tracks expired meanwhile

        hub.start()  # and comes back on the same endpoint
        assert _wait_for(lambda: pub.bus_up and session_bus_up(sil))
        got.clear()
        assert _wait_for(lambda: len(table) == 3 and state_key in got, pump)
        replies: list[pb.Status] = []

        def ask() -> None:
            for reply in sil.get(keys.vessel_key("cse1", "status"), timeout=1.0):
                if reply.ok is not None:
                    replies.append(decode_message(pb.Status, reply.ok.payload, reply.ok.encoding))

        assert _wait_for(lambda: bool(replies), ask)
        assert json.loads(replies[0].config_json) == {"k": 1}
        sub.close()
        pub.close()
        traffic.close()
    finally:
        daemon.close()
        sil.close()


def test_two_peers_behind_a_router_receive_nothing_from_each_other_but_clients_do(hub):
    sessions = {
        name: open_session(mode, [], [hub.endpoint])
        for name, mode in (
            ("peer_a", "peer"),
            ("peer_b", "peer"),
            ("client_a", "client"),
            ("client_b", "client"),
        )
    }
    try:
        got: dict[str, int] = {"peer": 0, "client": 0}
        sessions["peer_b"].declare_subscriber("x/peer", lambda _s: got.__setitem__("peer", got["peer"] + 1))
        sessions["client_b"].declare_subscriber(
            "x/client", lambda _s: got.__setitem__("client", got["client"] + 1)
        )

        def pump() -> None:
            sessions["peer_a"].put("x/peer", b"1")
            sessions["client_a"].put("x/client", b"1")

        assert _wait_for(lambda: got["client"] >= 5, pump)
        assert got["peer"] == 0
    finally:
        for s in sessions.values():
            s.close()
