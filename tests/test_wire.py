"""Wire schemas (proto/seaguide/v1): generated code freshness, round trips, codec validation."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.bus import keys
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from guidance_service.tracks.report import TrackReport, UnreadableReport
from guidance_service.wire import codec, generate, telemetry_pb2, track_pb2
from guidance_service.wire.codec import (
    WireDecodeError,
    decode_message,
    decode_track,
    encode_message,
    encode_message_json,
    encode_track,
    encode_track_json,
    obstacle_from_track,
    track_from_obstacle,
    track_identity,
)
from guidance_service.wire.reports import read_report, read_track, report_from_track
from guidance_service.wire.telemetry_pb2 import (
    Encounter,
    Encounters,
    Health,
    LinkHealth,
    NedPoint,
    Plan,
    Role,
    Setpoint,
    SetpointMode,
    Situation,
    Status,
    VesselState,
)
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track
from guidance_service.world import Obstacle

PROTOBUF = "application/protobuf"
JSON = "application/json"


def full_track() -> Track:
    t = Track(
        id="ts1",
        mmsi=257123456,
        source="sil",
        timestamp_s=12.5,
        time_base=TimeBase.TIME_BASE_SIMULATION,
        north_m=-2.0,
        east_m=0.3,
        latitude_deg=63.44,
        longitude_deg=10.4,
        course_over_ground_deg=270.0,
        speed_over_ground_mps=0.1,
        heading_deg=271.5,
        rate_of_turn_dps=-0.5,
        length_m=1.255,
        beam_m=0.29,
        radius_m=1.5,
        navigational_status=NavigationalStatus.NAVIGATIONAL_STATUS_RESTRICTED_MANOEUVRABILITY,
        report_interval_s=1.0,
    )
    return t


def telemetry_messages() -> list:
    state = VesselState(
        vessel_id="cse1",
        timestamp_s=3.0,
        time_base=TimeBase.TIME_BASE_SIMULATION,
        north_m=1.0,
        east_m=-2.0,
        heading_deg=45.0,
        latitude_deg=63.44,
        longitude_deg=10.4,
        surge_mps=0.2,
        sway_mps=-0.01,
        yaw_rate_dps=1.5,
        course_over_ground_deg=42.0,
        speed_over_ground_mps=0.2,
        path_parameter=0.25,
        path_parameter_rate_per_s=0.04,
        segment_index=2,
        guidance_mode=telemetry_pb2.GuidanceMode.GUIDANCE_MODE_FOLLOWING,
        autopilot_mode=telemetry_pb2.AutopilotMode.AUTOPILOT_MODE_GUIDED,
        autopilot_custom_mode=15,
        armed=True,
        setpoint_mode=SetpointMode.SETPOINT_MODE_POSITION_VELOCITY,
        setpoint=Setpoint(north_m=1.1, east_m=-1.9, heading_deg=46.0, velocity_north_mps=0.14),
    )
    plan = Plan(
        vessel_id="cse1",
        planner="sf",
        waypoints=[NedPoint(north_m=8.0, east_m=0.0), NedPoint(north_m=6.0, east_m=0.5)],
        next_waypoint=NedPoint(north_m=4.0, east_m=1.0),
        target=NedPoint(north_m=-8.0, east_m=0.0),
        segment_index=1,
        control_points=[NedPoint(north_m=8.0 - 0.25 * i, east_m=0.05 * i) for i in range(8)],
    )
    encounters = Encounters(
        vessel_id="cse1",
        encounters=[
            Encounter(
                obstacle_id="ts1",
                situation=Situation.SITUATION_HEAD_ON,
                role=Role.ROLE_GIVE_WAY,
                rule="Rule 14",
                side=telemetry_pb2.Side.SIDE_AHEAD,
                distance_m=10.0,
                relative_bearing_deg=-2.0,
                aspect_deg=1.0,
                course_difference_deg=179.0,
                cpa_m=0.3,
                tcpa_s=33.0,
                risk=True,
            )
        ],
    )
    health = Health(
        vessel_id="cse1",
        links={
            "mavlink": LinkHealth(up=True, last_message_age_s=0.05, messages_received=1000),
            "tracks": LinkHealth(up=False, messages_rejected=3),
        },
        rejected_tracks_by_reason={"non_finite": 2, "json": 1},
        rejected_mavlink_frames=7,
        rejected_mavlink_frames_by_reason={"unsigned": 7},
        planner_step_time=telemetry_pb2.DurationStats(
            count=10, last_ms=1.0, mean_ms=1.2, p95_ms=2.0, max_ms=3.5
        ),
        qp_fallbacks=1,
        bus_up=True,
        stuck_fallbacks=2,
        planner_steps=40,
    )
    status = Status(vessel_id="cse1", software_version="0.1.0", config_json='{"a": 1}')
    status.health.CopyFrom(health)
    return [state, plan, encounters, health, status]


# ------------------------------------------------------------------ generated code


def test_generated_code_is_not_stale():
    if importlib.util.find_spec("grpc_tools") is None:
        pytest.skip("grpcio-tools (dev extra) is not installed: cannot regenerate to compare")
    fresh = generate.render()
    stale = []
    for name, text in fresh.items():
        path = generate.OUT_DIR / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            stale.append(name)
    assert set(fresh) == set(generate.generated_names())
    assert not stale, f"{generate.STALE_MESSAGE} (differs: {', '.join(stale)})"


def test_generated_modules_live_in_the_wire_package_and_keep_proto_names():
    assert track_pb2.DESCRIPTOR.name == "seaguide/v1/track.proto"
    assert telemetry_pb2.DESCRIPTOR.name == "seaguide/v1/telemetry.proto"
    assert Track.DESCRIPTOR.full_name == "seaguide.v1.Track"
    assert type(Track()).__module__ == "guidance_service.wire.track_pb2"
    text = (generate.OUT_DIR / "telemetry_pb2.py").read_text(encoding="utf-8")
    assert "from seaguide" not in text
    assert "from guidance_service.wire import track_pb2" in text


def test_every_enum_starts_with_unspecified_zero():
    for module in (track_pb2, telemetry_pb2):
        for enum in module.DESCRIPTOR.enum_types_by_name.values():
            zero = enum.values_by_number[0].name
            assert zero.endswith("_UNSPECIFIED"), f"{enum.name}: value 0 is {zero}"


def test_situation_and_role_enums_mirror_the_encounter_types():
    from guidance_service.encounters.types import Role as PyRole
    from guidance_service.encounters.types import Side as PySide
    from guidance_service.encounters.types import Situation as PySituation

    for py_enum, pb_enum, prefix in (
        (PySituation, Situation, "SITUATION_"),
        (PyRole, Role, "ROLE_"),
        (PySide, telemetry_pb2.Side, "SIDE_"),
    ):
        names = {n.removeprefix(prefix) for n in pb_enum.keys()} - {"UNSPECIFIED"}  # noqa: SIM118
        assert names == {m.name for m in py_enum}


def test_every_numeric_field_name_carries_a_unit():
    units = ("_m", "_deg", "_s", "_mps", "_dps", "_n", "_nm", "_ms", "_per_s")
    unitless = {"path_parameter", "segment_index", "mmsi", "autopilot_custom_mode", "qp_fallbacks"}
    unitless |= {"stuck_fallbacks", "planner_steps"}
    counters = ("rejected_", "messages_", "count", "bus_publish_failures")
    numeric = {1, 2, 3, 4, 5, 6, 7, 13, 15, 16, 17, 18}  # FieldDescriptor numeric TYPE_* codes
    for module in (track_pb2, telemetry_pb2):
        for msg in module.DESCRIPTOR.message_types_by_name.values():
            for f in msg.fields:
                if f.type not in numeric or f.name in unitless or f.name.startswith(counters):
                    continue
                assert f.name.endswith(units), f"{msg.name}.{f.name} has no unit suffix"


# ------------------------------------------------------------------ round trips


def test_track_round_trips_through_protobuf_binary():
    t = full_track()
    back = decode_track(encode_track(t), PROTOBUF)
    assert back == t
    assert back.HasField("mmsi") and back.HasField("heading_deg")


def test_track_round_trips_through_the_json_mapping():
    t = full_track()
    payload = encode_track_json(t)
    data = json.loads(payload)
    assert data["north_m"] == -2.0 and data["navigational_status"].startswith("NAVIGATIONAL_STATUS_")
    assert decode_track(payload, JSON) == t
    assert decode_track(payload, "text/json") == t


def test_absent_latitude_is_distinguished_from_zero_in_both_encodings():
    absent = Track(id="a", north_m=1.0)
    zero = Track(id="a", north_m=1.0, latitude_deg=0.0, longitude_deg=0.0)
    for enc, fn in ((PROTOBUF, encode_track), (JSON, encode_track_json)):
        assert not decode_track(fn(absent), enc).HasField("latitude_deg")
        back = decode_track(fn(zero), enc)
        assert back.HasField("latitude_deg") and back.latitude_deg == 0.0


@pytest.mark.parametrize("index", range(5))
def test_telemetry_messages_round_trip_binary_and_json(index):
    msg = telemetry_messages()[index]
    cls = type(msg)
    assert decode_message(cls, encode_message(msg), PROTOBUF) == msg
    assert decode_message(cls, encode_message_json(msg), JSON) == msg


def test_health_encoding_is_deterministic_despite_maps():
    a = telemetry_messages()[3]
    b = Health()
    b.CopyFrom(a)
    b.rejected_tracks_by_reason.clear()
    b.rejected_tracks_by_reason["json"] = 1
    b.rejected_tracks_by_reason["non_finite"] = 2
    assert encode_message(a) == encode_message(b)


def test_health_stuck_fallbacks_and_planner_steps_have_presence_in_both_encodings():
    full = telemetry_messages()[3]
    zero = Health(vessel_id="cse1", stuck_fallbacks=0, planner_steps=0)
    old = Health(vessel_id="cse1", qp_fallbacks=1)  # a publisher from before fields 12 and 13
    for enc, fn in ((PROTOBUF, encode_message), (JSON, encode_message_json)):
        back = decode_message(Health, fn(full), enc)
        assert (back.stuck_fallbacks, back.planner_steps) == (2, 40)
        back_zero = decode_message(Health, fn(zero), enc)
        assert back_zero.HasField("stuck_fallbacks") and back_zero.HasField("planner_steps")
        back_old = decode_message(Health, fn(old), enc)
        assert not back_old.HasField("stuck_fallbacks") and not back_old.HasField("planner_steps")
    assert Health.DESCRIPTOR.fields_by_name["stuck_fallbacks"].number == 12
    assert Health.DESCRIPTOR.fields_by_name["planner_steps"].number == 13


def test_plan_carries_eight_control_points():
    plan = decode_message(Plan, encode_message(telemetry_messages()[1]))
    assert len(plan.control_points) == 8 and plan.HasField("next_waypoint")


def test_json_from_a_shell_accepts_camel_case_and_enum_names():
    payload = (
        b'{"id": "kayak", "source": "ais", "northM": 3, "eastM": -4, "courseOverGroundDeg": 90,'
        b' "speedOverGroundMps": 0.5, "navigationalStatus": "NAVIGATIONAL_STATUS_AT_ANCHOR"}'
    )
    t = decode_track(payload, "text/json")
    assert (t.id, t.north_m, t.east_m) == ("kayak", 3.0, -4.0)
    assert t.navigational_status == NavigationalStatus.NAVIGATIONAL_STATUS_AT_ANCHOR


def test_zenoh_encoding_objects_and_schema_suffixes_are_understood():
    import zenoh

    t = full_track()
    assert decode_track(encode_track(t), zenoh.Encoding.APPLICATION_PROTOBUF) == t
    assert decode_track(encode_track(t), zenoh.Encoding.ZENOH_BYTES) == t
    assert decode_track(encode_track(t), "application/protobuf;seaguide.v1.Track") == t
    assert decode_track(encode_track_json(t), zenoh.Encoding.APPLICATION_JSON.with_schema("x")) == t
    assert decode_track(encode_track(t), None) == t  # no encoding: protobuf


# ------------------------------------------------------------------ NaN and validation


@pytest.mark.parametrize(
    "field", ["north_m", "speed_over_ground_mps", "timestamp_s", "latitude_deg", "heading_deg"]
)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_encoding_a_non_finite_track_field_raises_value_error_naming_it(field, value):
    t = full_track()
    setattr(t, field, value)
    with pytest.raises(ValueError, match=field):
        encode_track(t)
    with pytest.raises(ValueError, match=field):
        encode_track_json(t)


@pytest.mark.parametrize("literal", ['"NaN"', '"Infinity"', '"-Infinity"'])
def test_json_nan_and_infinity_are_rejected_as_non_finite(literal):
    payload = f'{{"id": "x", "east_m": {literal}}}'.encode()
    with pytest.raises(WireDecodeError) as err:
        decode_track(payload, JSON)
    assert err.value.reason == "non_finite" and "east_m" in str(err.value)


@pytest.mark.parametrize("field", ["north_m", "east_m", "speed_over_ground_mps", "radius_m", "time_base"])
def test_json_booleans_are_not_numbers(field):
    with pytest.raises(WireDecodeError) as err:
        decode_track(f'{{"id": "x", "{field}": true}}'.encode(), JSON)
    assert err.value.reason == "json" and field in str(err.value)
    assert decode_track(f'{{"id": "x", "{field}": 1}}'.encode(), JSON).id == "x"


def test_bare_nan_literal_is_not_json():
    with pytest.raises(WireDecodeError) as err:
        decode_track(b'{"id": "x", "east_m": NaN}', JSON)
    assert err.value.reason == "json"


def test_binary_nan_is_rejected_on_decode():
    raw = Track(id="x", north_m=math.nan).SerializeToString()  # bypasses the encoder's check
    with pytest.raises(WireDecodeError) as err:
        decode_track(raw, PROTOBUF)
    assert err.value.reason == "non_finite"


def test_nested_non_finite_telemetry_is_rejected_both_ways():
    health = telemetry_messages()[3]
    health.links["mavlink"].last_message_age_s = math.inf
    with pytest.raises(ValueError, match=r"links\['mavlink'\]\.last_message_age_s"):
        encode_message(health)
    with pytest.raises(WireDecodeError) as err:
        decode_message(Health, health.SerializeToString())
    assert err.value.reason == "non_finite"
    plan = telemetry_messages()[1]
    plan.control_points[3].east_m = math.nan
    with pytest.raises(ValueError, match=r"control_points\[3\]\.east_m"):
        encode_message_json(plan)


@pytest.mark.parametrize(
    ("payload", "encoding", "reason"),
    [
        (b"\xff\xff\xff", PROTOBUF, "protobuf"),
        (b"{not json", JSON, "json"),
        (b'{"id": "x", "colour": "red"}', JSON, "json"),
        (b'{"id": "x", "mmsi": -1}', JSON, "json"),
        (b'{"id": "x", "north_m": "far"}', JSON, "json"),
        (b"\xc3\x28", JSON, "json"),
        (b"{}", "text/plain", "encoding"),
        (b"{}", "application/yaml", "encoding"),
        (b"x" * (codec.MAX_PAYLOAD_BYTES + 1), PROTOBUF, "too_large"),
        (b"", PROTOBUF, "missing_id"),
        (b'{"source": "sil"}', JSON, "missing_id"),
        (b'{"id": "a/b"}', JSON, "bad_id"),
        (b'{"id": "a*"}', JSON, "bad_id"),
        (b'{"id": "ok", "source": "s p"}', JSON, "bad_id"),
        (b'{"id": "x", "latitude_deg": 91, "longitude_deg": 0}', JSON, "out_of_range"),
        (b'{"id": "x", "latitude_deg": 10}', JSON, "out_of_range"),
        (b'{"id": "x", "course_over_ground_deg": 360}', JSON, "out_of_range"),
        (b'{"id": "x", "speed_over_ground_mps": -0.1}', JSON, "out_of_range"),
        (b'{"id": "x", "radius_m": -1}', JSON, "out_of_range"),
        (b'{"id": "x", "timestamp_s": -5}', JSON, "out_of_range"),
        (b'{"mmsi": 1000000000}', JSON, "out_of_range"),
    ],
)
def test_undecodable_payloads_raise_wire_decode_error_with_reason(payload, encoding, reason):
    with pytest.raises(WireDecodeError) as err:
        decode_track(payload, encoding)
    assert err.value.reason == reason


@pytest.mark.parametrize("payload", [None, 42, 3.5, object(), ["x"]])
def test_non_bytes_payloads_raise_wire_decode_error(payload):
    with pytest.raises(WireDecodeError) as err:
        decode_track(payload, PROTOBUF)
    assert err.value.reason == "payload"


def test_wire_decode_error_is_a_value_error_with_reason_and_detail():
    err = WireDecodeError("json", "bad")
    assert isinstance(err, ValueError) and err.reason == "json" and str(err) == "json: bad"


@settings(max_examples=300, deadline=None)
@given(
    payload=st.binary(max_size=200),
    encoding=st.sampled_from([PROTOBUF, JSON, "zenoh/bytes", "text/json", "", "text/plain"]),
)
def test_decode_track_raises_only_wire_decode_error_on_arbitrary_bytes(payload, encoding):
    try:
        t = decode_track(payload, encoding)
    except WireDecodeError:
        return
    assert t.id or t.HasField("mmsi")
    assert math.isfinite(t.north_m) and math.isfinite(t.east_m)


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=120))
def test_decode_track_raises_only_wire_decode_error_on_arbitrary_json_text(text):
    with contextlib.suppress(WireDecodeError):
        decode_track(text.encode("utf-8", "surrogatepass"), JSON)


def test_unknown_enum_numbers_decode_as_unspecified():
    raw = Track(id="x", navigational_status=99, time_base=7).SerializeToString()  # type: ignore[arg-type]
    t = decode_track(raw, PROTOBUF)
    assert t.navigational_status == NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED
    assert t.time_base == TimeBase.TIME_BASE_UNSPECIFIED


def test_mmsi_alone_identifies_a_track():
    t = decode_track(Track(mmsi=2570001).SerializeToString(), PROTOBUF)
    assert track_identity(t) == "002570001"
    assert obstacle_from_track(t).id == "002570001"


def test_ais_navigational_status_codes_map_to_value_plus_one():
    for code in range(15):
        value = codec.navigational_status_from_ais(code)
        assert value == code + 1 and codec.navigational_status_to_ais(value) == code
    assert codec.navigational_status_from_ais(15) == NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED
    assert codec.navigational_status_to_ais(0) == 15
    assert NavigationalStatus.Name(codec.navigational_status_from_ais(8)).endswith("UNDER_WAY_SAILING")
    with pytest.raises(ValueError):
        codec.navigational_status_from_ais(16)


# ------------------------------------------------------------------ world model conversions


@pytest.mark.parametrize(
    ("velocity", "cog_deg", "sog_mps"),
    [((0.1, 0.0), 0.0, 0.1), ((0.0, 0.2), 90.0, 0.2), ((-0.3, 0.0), 180.0, 0.3), ((0.0, -0.2), 270.0, 0.2)],
)
def test_track_from_obstacle_reports_course_and_speed_over_ground(velocity, cog_deg, sog_mps):
    t = track_from_obstacle(Obstacle("ts1", 1.0, 2.0, *velocity, radius_m=2.0), timestamp_s=4.0)
    assert t.course_over_ground_deg == pytest.approx(cog_deg, abs=1e-12)
    assert t.speed_over_ground_mps == pytest.approx(sog_mps, abs=1e-15)
    assert (t.id, t.source, t.north_m, t.east_m, t.radius_m) == ("ts1", "sil", 1.0, 2.0, 2.0)
    assert not t.HasField("latitude_deg") and not t.HasField("heading_deg")


@settings(max_examples=200, deadline=None)
@given(
    n=st.floats(-1e4, 1e4),
    e=st.floats(-1e4, 1e4),
    vn=st.floats(-20, 20),
    ve=st.floats(-20, 20),
    r=st.floats(0, 100),
)
def test_obstacle_survives_track_encoding(n, e, vn, ve, r):
    ob = Obstacle("o", n, e, vn, ve, r)
    t = decode_track(encode_track(track_from_obstacle(ob, timestamp_s=1.0)), PROTOBUF)
    back = obstacle_from_track(t, default_radius_m=r)
    assert back.north_m == n and back.east_m == e and back.radius_m == r
    assert back.velocity_north_mps == pytest.approx(vn, abs=1e-12)
    assert back.velocity_east_mps == pytest.approx(ve, abs=1e-12)


def test_zero_radius_track_gets_the_receiver_default():
    t = Track(id="x", radius_m=0.0)
    assert obstacle_from_track(t, default_radius_m=2.5).radius_m == 2.5


def test_geodetic_origin_maps_to_itself_and_a_kilometre_north_is_about_0_009_degrees():
    o = GeodeticOrigin(63.44, 10.40, 0.0)
    assert ned_to_geodetic(o, 0.0, 0.0) == pytest.approx((63.44, 10.40), abs=1e-12)
    lat, lon = ned_to_geodetic(o, 1000.0, 0.0)
    # meridional radius of curvature at 63.44 deg ~ 6.3788e6 m (WGS-84): 1 km ~ 0.008983 deg
    assert lat - 63.44 == pytest.approx(math.degrees(1000.0 / 6.3788e6), rel=2e-3)
    assert lon == pytest.approx(10.40, abs=1e-9)
    n, e = geodetic_to_ned(o, *ned_to_geodetic(o, 20.0, -15.0))
    assert (n, e) == pytest.approx((20.0, -15.0), abs=1e-6)


def test_track_with_origin_carries_lat_lon_and_geodetic_wins_on_the_way_back():
    o = GeodeticOrigin(63.44, 10.40, 0.0)
    t = track_from_obstacle(Obstacle("ts1", 5.0, -3.0), timestamp_s=0.0, origin=o)
    assert t.HasField("latitude_deg") and t.HasField("longitude_deg")
    other = GeodeticOrigin(63.44, 10.40 + math.degrees(10.0 / (6.39e6 * math.cos(math.radians(63.44)))), 0.0)
    ob = obstacle_from_track(t, origin=other)  # a receiver whose origin is ~10 m further east
    assert ob.north_m == pytest.approx(5.0, abs=0.01)
    assert ob.east_m == pytest.approx(-13.0, abs=0.05)
    assert obstacle_from_track(t).position == (5.0, -3.0)  # no origin: the NED fields


def test_geodetic_origin_rejects_bad_values():
    with pytest.raises(ValueError):
        GeodeticOrigin(91.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin(0.0, math.nan)


# ------------------------------------------------------------------ keys


def test_track_and_vessel_keys_follow_the_layout():
    assert keys.track_key("sil", "ts1") == "seaguide/tracks/sil/ts1"
    assert keys.track_key("ais", "257123456", prefix="lab/tracks") == "lab/tracks/ais/257123456"
    assert keys.parse_track_key("seaguide/tracks/sil/ts1") == ("sil", "ts1")
    assert keys.tracks_selector() == "seaguide/tracks/*/*"
    assert keys.vessel_key("cse1", "state") == "seaguide/vessels/cse1/state"
    assert [keys.vessel_key("v", t).rsplit("/", 1)[1] for t in keys.TELEMETRY_TOPICS] == [
        "state",
        "plan",
        "encounters",
        "health",
        "status",
    ]
    assert set(keys.TELEMETRY_MESSAGES.values()) <= set(telemetry_pb2.DESCRIPTOR.message_types_by_name)


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "$x", "a?b", "a#", "@admin", "a b", "tab\t", "x" * 129])
def test_bad_key_chunks_are_rejected(bad):
    with pytest.raises(ValueError):
        keys.track_key("sil", bad)


@pytest.mark.parametrize("bad", ["", "/seaguide", "seaguide/", "a//b", "a/*/b"])
def test_bad_key_prefixes_are_rejected(bad):
    with pytest.raises(ValueError):
        keys.track_key("sil", "ts1", prefix=bad)
    with pytest.raises(ValueError):
        keys.parse_track_key("seaguide/tracks/sil/ts1/extra")


# --------------------------------------------------------------------------- Track -> TrackReport


def test_a_track_becomes_a_report_with_every_field_in_its_units():
    r = report_from_track(full_track())
    assert (r.id, r.source, r.mmsi, r.identity) == ("ts1", "sil", 257123456, "ts1")
    assert (r.timestamp_s, r.time_base, r.north_m, r.east_m) == (12.5, "simulation", -2.0, 0.3)
    assert (r.latitude_deg, r.longitude_deg, r.heading_deg, r.rate_of_turn_dps) == (63.44, 10.4, 271.5, -0.5)
    assert (r.course_over_ground_deg, r.speed_over_ground_mps) == (270.0, 0.1)
    assert (r.length_m, r.beam_m, r.radius_m, r.report_interval_s) == (1.255, 0.29, 1.5, 1.0)
    assert r.navigational_status == 3  # AIS code of RESTRICTED_MANOEUVRABILITY (value 4)
    bare = report_from_track(Track(mmsi=1234, time_base=TimeBase.TIME_BASE_UNIX_UTC))
    assert bare.identity == "000001234" and bare.time_base == "unix_utc" and bare.navigational_status == 15
    assert bare.latitude_deg is bare.heading_deg is bare.rate_of_turn_dps is None


def test_the_report_reader_checks_the_format_and_leaves_ranges_to_the_table():
    sentinel = full_track()
    sentinel.heading_deg, sentinel.latitude_deg, sentinel.length_m = 511.0, 91.0, 5000.0
    r = report_from_track(sentinel)  # out of range, but well formed: the table judges it
    assert (r.heading_deg, r.latitude_deg, r.length_m) == (511.0, 91.0, 5000.0)
    half = full_track()
    half.ClearField("longitude_deg")
    nan = full_track()
    nan.rate_of_turn_dps = math.nan
    ten_digits = full_track()
    ten_digits.mmsi = 1_000_000_000
    cases = [
        (Track(source="sil"), "missing_id"),
        (Track(id="a/b"), "bad_id"),
        (Track(id="a", source="@x"), "bad_id"),
        (half, "out_of_range"),
        (nan, "non_finite"),
        (ten_digits, "out_of_range"),
    ]
    for track, reason in cases:
        with pytest.raises(WireDecodeError) as info:
            report_from_track(track)
        assert info.value.reason == reason
        assert read_track(track) == UnreadableReport(reason, info.value.detail)
    assert read_track("not a track").reason == "payload"  # type: ignore[arg-type]


def test_read_report_decodes_payloads_and_never_raises():
    assert read_report(encode_track(full_track()), PROTOBUF) == report_from_track(full_track())
    assert read_report(encode_track_json(full_track()), JSON) == report_from_track(full_track())
    assert read_report(b"\xff\xfe", PROTOBUF).reason == "protobuf"
    assert read_report(b"{", JSON).reason == "json"
    assert read_report(b"", "text/plain").reason == "encoding"
    assert read_report(123, PROTOBUF).reason == "payload"
    unknown = Track(id="x", navigational_status=99, time_base=7).SerializeToString()  # type: ignore[arg-type]
    r = read_report(unknown, PROTOBUF)
    assert isinstance(r, TrackReport) and r.navigational_status == 15 and r.time_base == "unspecified"
