"""Simulated traffic (sil_vessel.traffic) and the Zenoh links: the schedule, determinism, and real
loopback sessions carrying tracks from a TrafficPublisher to a subscriber."""

from __future__ import annotations

import json
import math
import socket
import statistics
import time
from collections.abc import Callable, Iterator

import pytest

from guidance_service.bus import keys
from guidance_service.bus.session import (
    ZenohOpenError,
    ZenohParams,
    open_session,
    parse_endpoint,
    zenoh_config,
)
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.params.schema import ParamError, from_mapping
from guidance_service.sim.scenario import ObstacleSpec, Scenario, scenario_from_mapping
from guidance_service.wire.codec import WireDecodeError, decode_track, obstacle_from_track
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track
from guidance_service.world import OwnShip
from sil_vessel.traffic import TrafficModel, TrafficParams, TrafficPublisher

zenoh = pytest.importorskip("zenoh")

SPECS = (
    ObstacleSpec("ts1", (-2.0, 0.3), (0.1, 0.0), 1.5),
    ObstacleSpec("ts2", (3.0, -4.0), (0.0, 0.05), 2.0),
    ObstacleSpec("buoy", (0.0, 5.0), (0.0, 0.0), 0.5),
)
ORIGIN = GeodeticOrigin(63.44, 10.40, 0.0)
WAIT_S = 5.0


def scenario() -> Scenario:
    return scenario_from_mapping(
        {
            "name": "three",
            "obstacles": [
                {"id": s.id, "position_m": list(s.position_m), "velocity_mps": list(s.velocity_mps)}
                | {"radius_m": s.radius_m}
                for s in SPECS
            ],
        }
    )


# ------------------------------------------------------------------ the pure model


def test_reports_follow_the_staggered_schedule():
    model = TrafficModel(SPECS, report_interval_s=1.5)
    phases = (0.0, 0.5, 1.0)
    assert model.phases_s == pytest.approx(phases)
    seen: dict[str, list[float]] = {s.id: [] for s in SPECS}
    t = 0.0
    while t <= 4.6:
        for tr in model.due(t):
            seen[tr.id].append(tr.timestamp_s)
        t = round(t + 0.05, 10)
    for spec, phase in zip(SPECS, phases, strict=True):
        expected = [phase + k * 1.5 for k in range(4) if phase + k * 1.5 <= 4.6]
        assert seen[spec.id] == pytest.approx(expected)


def test_unstaggered_reports_all_fall_at_multiples_of_the_interval():
    model = TrafficModel(SPECS, report_interval_s=2.0, stagger=False)
    assert [t.id for t in model.due(0.0)] == ["ts1", "ts2", "buoy"]
    assert model.due(1.99) == []
    assert {t.timestamp_s for t in model.due(2.0)} == {2.0}


def test_noise_free_reports_are_the_constant_velocity_obstacles_at_report_time():
    sc = scenario()
    model = TrafficModel.from_scenario(sc, TrafficParams(report_interval_s=1.0))
    for t in (0.0, 0.7, 3.2, 10.0):
        for track in model.due(t, ORIGIN):
            truth = next(o for o in sc.obstacles_at(track.timestamp_s) if o.id == track.id)
            assert (track.north_m, track.east_m) == pytest.approx(truth.position, abs=1e-12)
            assert track.speed_over_ground_mps == pytest.approx(truth.speed_mps, abs=1e-15)
            assert track.radius_m == truth.radius_m
            assert track.source == "sil" and track.time_base == TimeBase.TIME_BASE_SIMULATION
            assert track.report_interval_s == 1.0 and track.HasField("latitude_deg")
            back = obstacle_from_track(track, origin=ORIGIN)
            assert back.position == pytest.approx(truth.position, abs=1e-6)


def test_moving_tracks_are_under_way_with_heading_and_fixed_ones_unspecified():
    tracks = {t.id: t for t in TrafficModel(SPECS, stagger=False).due(0.0)}
    assert tracks["ts1"].navigational_status == NavigationalStatus.NAVIGATIONAL_STATUS_UNDER_WAY_USING_ENGINE
    assert tracks["ts1"].heading_deg == pytest.approx(0.0) and tracks["ts2"].heading_deg == pytest.approx(
        90.0
    )
    assert tracks["buoy"].navigational_status == NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED
    assert not tracks["buoy"].HasField("heading_deg")


def test_a_coarse_poll_returns_only_the_latest_report_per_track():
    model = TrafficModel(SPECS, report_interval_s=1.0)
    model.due(0.0)
    times = {t.id: t.timestamp_s for t in model.due(7.25)}
    assert times == pytest.approx({"ts1": 7.0, "ts2": 6 + 1 / 3, "buoy": 6 + 2 / 3})


def test_time_going_backwards_yields_nothing():
    model = TrafficModel(SPECS)
    model.due(5.0)
    assert model.due(4.0) == []


def _fine_reports(model: TrafficModel, until_s: float, step_s: float) -> dict[tuple[str, int], bytes]:
    out = {}
    n = int(until_s / step_s)
    for i in range(n + 1):
        for tr in model.due(i * step_s):
            out[(tr.id, round(tr.timestamp_s, 6))] = tr.SerializeToString(deterministic=True)
    return out


def test_noise_and_drops_depend_on_seed_and_time_not_on_the_polling_pattern():
    kw = {"report_interval_s": 1.0, "position_noise_m": 0.5, "drop_probability": 0.3, "seed": 42}
    a = _fine_reports(TrafficModel(SPECS, **kw), 30.0, 0.01)
    b = _fine_reports(TrafficModel(SPECS, **kw), 30.0, 1.0 / 7.0)
    assert a and a == b
    c = _fine_reports(TrafficModel(SPECS, **{**kw, "seed": 43}), 30.0, 0.01)
    assert c != a


def test_drop_probability_and_noise_have_the_configured_statistics():
    model = TrafficModel(
        SPECS[:1], report_interval_s=1.0, position_noise_m=0.2, drop_probability=0.25, seed=7
    )
    n_reports = 4000
    tracks = [t for k in range(n_reports) for t in model.due(float(k))]
    assert len(tracks) / n_reports == pytest.approx(0.75, abs=0.03)
    errors = [t.north_m - (-2.0 + 0.1 * t.timestamp_s) for t in tracks]
    assert statistics.fmean(errors) == pytest.approx(0.0, abs=0.02)
    assert statistics.pstdev(errors) == pytest.approx(0.2, rel=0.06)


def test_own_vessel_is_reported_on_its_own_schedule():
    model = TrafficModel(SPECS, report_interval_s=1.0, own_track_id="cse1", own_radius_m=1.0)
    own = OwnShip(8.0, 0.0, math.pi, -0.2, 0.0)
    first = model.own_track(0.0, own, yaw_rate_rps=0.01, origin=ORIGIN)
    assert first is not None and first.id == "cse1" and first.radius_m == 1.0
    assert first.heading_deg == pytest.approx(180.0) and first.course_over_ground_deg == pytest.approx(180.0)
    assert first.rate_of_turn_dps == pytest.approx(math.degrees(0.01))
    assert model.own_track(0.5, own) is None
    assert model.own_track(1.0, own) is not None


def test_model_rejects_bad_configuration():
    with pytest.raises(ValueError, match="report_interval_s"):
        TrafficModel(SPECS, report_interval_s=0.0)
    with pytest.raises(ValueError, match="drop_probability"):
        TrafficModel(SPECS, drop_probability=1.5)
    with pytest.raises(ValueError, match="duplicate"):
        TrafficModel([SPECS[0], SPECS[0]])
    with pytest.raises(ValueError, match="obstacle id"):
        TrafficModel([ObstacleSpec("a/b")])
    with pytest.raises(ValueError, match="finite"):
        TrafficModel(SPECS).due(math.nan)


def test_traffic_params_validate_with_key_names():
    assert from_mapping(TrafficParams, {"report_interval_s": 5.0}, "traffic").report_interval_s == 5.0
    with pytest.raises(ParamError, match=r"traffic\.drop_probability"):
        from_mapping(TrafficParams, {"drop_probability": 2.0}, "traffic")
    with pytest.raises(ParamError, match=r"traffic\.source"):
        from_mapping(TrafficParams, {"source": "a/b"}, "traffic")


# ------------------------------------------------------------------ zenoh configuration


def test_zenoh_config_disables_multicast_and_gossip_and_uses_only_given_endpoints():
    cfg = zenoh_config("peer", ["tcp/127.0.0.1:0"], ["tcp/[::1]:7447"])
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/[::1]:7447"]
    assert json.loads(cfg.get_json("mode")) == "peer"
    client = zenoh_config("client", [], ["tcp/127.0.0.1:7447"])
    assert json.loads(client.get_json("listen/endpoints")) == []
    assert json.loads(client.get_json("scouting/multicast/enabled")) is False


@pytest.mark.parametrize(
    "endpoint",
    ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/192.168.1.10:7447", "udp/10.0.0.1:7447", "tcp/myhost:1"],
)
def test_non_loopback_listen_endpoints_need_explicit_permission(endpoint):
    with pytest.raises(ValueError, match="not loopback"):
        zenoh_config("peer", [endpoint], [])
    cfg = zenoh_config("peer", [endpoint], [], allow_non_loopback=True)
    assert json.loads(cfg.get_json("listen/endpoints")) == [endpoint]


@pytest.mark.parametrize(
    "endpoint",
    ["tcp/127.0.0.1:7447", "tcp/127.5.6.7:0", "tcp/[::1]:7447", "tcp/localhost:7447", "unixsock-stream/x"],
)
def test_loopback_endpoints_are_accepted(endpoint):
    assert parse_endpoint(endpoint).is_loopback
    zenoh_config("peer", [endpoint], [])


@pytest.mark.parametrize(
    ("mode", "listen", "connect"),
    [
        ("router", [], []),
        ("client", [], []),
        ("client", ["tcp/127.0.0.1:7447"], ["tcp/127.0.0.1:7447"]),
        ("peer", ["127.0.0.1:7447"], []),
        ("peer", ["tcp/127.0.0.1"], []),
        ("peer", ["tcp/127.0.0.1:99999"], []),
        ("peer", ["serial/ttyUSB0"], []),
        ("peer", [], ["tcp/127.0.0.1:0"]),
        ("peer", "tcp/127.0.0.1:7447", []),
    ],
)
def test_bad_zenoh_arguments_raise_value_error(mode, listen, connect):
    with pytest.raises(ValueError):
        zenoh_config(mode, listen, connect)


def test_zenoh_params_validate_with_key_names():
    with pytest.raises(ParamError, match=r"zenoh\.listen\[1\].*not loopback"):
        from_mapping(ZenohParams, {"listen": ["tcp/127.0.0.1:1", "tcp/0.0.0.0:1"]}, "zenoh")
    with pytest.raises(ParamError, match=r"zenoh\.connect"):
        from_mapping(ZenohParams, {"mode": "client"}, "zenoh")
    ok = from_mapping(ZenohParams, {"listen": ["tcp/0.0.0.0:1"], "allow_non_loopback": True}, "zenoh")
    assert ok.listen == ("tcp/0.0.0.0:1",)


def test_a_client_with_nobody_to_connect_to_fails_to_open():
    with pytest.raises(ZenohOpenError):
        open_session("client", [], [f"tcp/127.0.0.1:{_free_port()}"])


# ------------------------------------------------------------------ real sessions on loopback


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def session_pair(request) -> Iterator[tuple[object, object]]:
    """A listening peer and a session connected to it (``client`` or ``peer``), on a fresh port."""
    mode = getattr(request, "param", "client")
    opened = []
    try:
        for _attempt in range(5):  # the free port may be taken by a parallel test in between
            endpoint = f"tcp/127.0.0.1:{_free_port()}"
            try:
                listener = open_session("peer", [endpoint], [])
            except ZenohOpenError:
                continue
            opened.append(listener)
            break
        else:
            pytest.fail("could not open a listening zenoh peer on a free loopback port")
        connector = open_session(mode, [], [endpoint])
        opened.append(connector)
        yield listener, connector
    finally:
        for s in reversed(opened):
            s.close()


def _collect_until(
    sub, done: Callable[[dict[str, Track]], bool], pump: Callable[[], None]
) -> dict[str, Track]:
    """Call ``pump`` and drain ``sub`` until ``done(received)`` or WAIT_S elapse (bounded wait)."""
    received: dict[str, Track] = {}
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        pump()
        while (sample := sub.try_recv()) is not None:
            track = decode_track(sample.payload, sample.encoding)
            assert keys.parse_track_key(str(sample.key_expr)) == (track.source, track.id)
            received[track.id] = track
        if done(received):
            break
        time.sleep(0.02)
    return received


@pytest.mark.parametrize("session_pair", ["client", "peer"], indirect=True)
def test_subscriber_receives_decodable_tracks_with_the_right_ids_and_positions(session_pair):
    listener, connector = session_pair
    sub = listener.declare_subscriber(keys.tracks_selector())
    model = TrafficModel(SPECS, report_interval_s=1.0)
    publisher = TrafficPublisher(connector, model, source="sil")
    clock = {"t": 0.0}

    def pump() -> None:  # advance simulated time; new reports fall due as it passes
        publisher.publish_due(clock["t"], ORIGIN)
        clock["t"] += 0.5

    received = _collect_until(sub, lambda r: set(r) == {s.id for s in SPECS}, pump)
    publisher.close()
    assert set(received) == {s.id for s in SPECS}
    assert publisher.put_failures == 0 and publisher.published >= 3
    for spec in SPECS:
        track = received[spec.id]
        truth = spec.to_obstacle().predicted(track.timestamp_s)
        assert (track.north_m, track.east_m) == pytest.approx(truth.position, abs=1e-12)
        assert track.source == "sil" and track.HasField("latitude_deg")


def test_json_payloads_with_json_encoding_decode(session_pair):
    listener, connector = session_pair
    sub = listener.declare_subscriber(keys.tracks_selector(source="shell"))
    hand_written = json.dumps(
        {"id": "kayak", "source": "shell", "north_m": 4.0, "east_m": -1.0, "course_over_ground_deg": 45.0}
    )
    publisher = TrafficPublisher(connector, TrafficModel(SPECS[:1]), source="shell", encoding="json")
    clock = {"t": 0.0}

    def pump() -> None:
        connector.put("seaguide/tracks/shell/kayak", hand_written, encoding=zenoh.Encoding.TEXT_JSON)
        publisher.publish_due(clock["t"])
        clock["t"] += 1.0

    received = _collect_until(sub, lambda r: {"kayak", "ts1"} <= set(r), pump)
    publisher.close()
    assert received["kayak"].north_m == 4.0 and received["kayak"].course_over_ground_deg == 45.0
    assert received["ts1"].source == "shell"


def test_garbage_on_the_track_keys_is_rejected_with_a_reason(session_pair):
    listener, connector = session_pair
    sub = listener.declare_subscriber(keys.tracks_selector())
    reasons: set[str] = set()
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and len(reasons) < 2:
        connector.put("seaguide/tracks/x/y", b"\xff\xfe", encoding=zenoh.Encoding.APPLICATION_PROTOBUF)
        connector.put("seaguide/tracks/x/z", b'{"id": "z", "north_m": "NaN"}', encoding="application/json")
        time.sleep(0.02)
        while (sample := sub.try_recv()) is not None:
            with pytest.raises(WireDecodeError) as err:
                decode_track(sample.payload, sample.encoding)
            reasons.add(err.value.reason)
    assert reasons == {"protobuf", "non_finite"}


def test_a_put_failure_is_counted_never_raised(session_pair):
    _listener, connector = session_pair
    publisher = TrafficPublisher(connector, TrafficModel(SPECS, stagger=False))
    assert publisher.publish_due(0.0) == 3
    connector.close()
    assert publisher.publish_due(1.0) == 0
    assert publisher.put_failures == 3 and publisher.last_error
    publisher.close()


def test_a_failing_session_object_is_counted_never_raised():
    class Broken:
        def declare_publisher(self, *_args, **_kwargs):
            raise RuntimeError("bus down")

    publisher = TrafficPublisher(Broken(), TrafficModel(SPECS, stagger=False))
    assert publisher.publish_due(0.0) == 0
    assert publisher.put_failures == 3 and "bus down" in publisher.last_error
