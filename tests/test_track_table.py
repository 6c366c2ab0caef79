"""Track table (guidance_service.tracks): validation with counted reasons, AIS sentinels, jump
check, expiry, prediction, own-id filter, bounded memory; and the ingest queue (no Zenoh)."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.bus.subscribers import IngestQueue
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from guidance_service.params.schema import ParamError, from_mapping
from guidance_service.tracks import REASONS, RejectionCounts, TrackTable, TrackTableParams
from guidance_service.tracks.report import TrackReport, UnreadableReport
from guidance_service.tracks.table import AIS_SPEED_NOT_AVAILABLE_MPS
from guidance_service.wire.codec import (
    MAX_PAYLOAD_BYTES,
    encode_track,
    encode_track_json,
    track_from_obstacle,
)
from guidance_service.wire.reports import read_report, read_track
from guidance_service.wire.track_pb2 import TimeBase, Track
from guidance_service.world import Obstacle

PB = "application/protobuf;seaguide.v1.Track"
JS = "application/json"
ORIGIN = GeodeticOrigin(63.44, 10.40, 0.0)


def make_track(
    track_id: str = "ts1",
    t_s: float = 10.0,
    north_m: float = 0.0,
    east_m: float = 0.0,
    vn: float = 1.0,
    ve: float = 0.0,
    *,
    origin: GeodeticOrigin | None = None,
    interval_s: float = 1.0,
    radius_m: float = 2.0,
    source: str = "sil",
    **fields: object,
) -> Track:
    track = track_from_obstacle(
        Obstacle(track_id, north_m, east_m, vn, ve, radius_m),
        timestamp_s=t_s,
        source=source,
        origin=origin,
        report_interval_s=interval_s,
    )
    for name, value in fields.items():
        setattr(track, name, value)
    return track


def raw(track: Track) -> bytes:
    """Serialise without validation (to build payloads the codec must reject)."""
    return track.SerializeToString()


def key(track_id: str = "ts1", source: str = "sil") -> str:
    return f"seaguide/tracks/{source}/{track_id}"


def feed(table: TrackTable, payload: object, encoding: object, k: str | None, now_s: float) -> bool:
    """One Zenoh sample through the wire reader into the table (what the ingest queue does)."""
    return table.ingest(read_report(payload, encoding), now_s, k)


def ingest(table: TrackTable, track: Track, now_s: float = 10.0, *, k: str | None = "auto") -> bool:
    kk = key(track.id or f"{track.mmsi:09d}", track.source or "sil") if k == "auto" else k
    return feed(table, raw(track), PB, kk, now_s)


# ------------------------------------------------------------------ acceptance


def test_a_valid_protobuf_track_is_stored_with_its_fields():
    table = TrackTable()
    assert feed(table, encode_track(make_track(north_m=5.0, east_m=-3.0)), PB, key(), 10.5)
    assert len(table) == 1 and "sil/ts1" in table and table.counts.total == 0
    rec = table.get("sil/ts1")
    assert rec is not None
    assert (rec.north_m, rec.east_m, rec.timestamp_s) == (5.0, -3.0, 10.0)
    assert rec.source == "sil" and rec.identity == "ts1" and rec.radius_m == 2.0
    assert rec.speed_over_ground_mps == pytest.approx(1.0) and rec.course_over_ground_deg == 0.0
    assert rec.expires_at_s == pytest.approx(13.0) and rec.updates == 1 and rec.accepted_at_s == 10.5
    assert table.accepted == table.inserted == table.received == 1 and table.last_accepted_s == 10.5


def test_a_json_track_is_stored_like_the_protobuf_one():
    table = TrackTable()
    assert feed(table, encode_track_json(make_track()), JS, key(), 10.0)
    hand = json.dumps({"id": "kayak", "source": "shell", "timestampS": 9.5, "northM": 4.0, "eastM": -1.0})
    assert feed(table, hand.encode(), "text/json", key("kayak", "shell"), 10.0)
    assert [r.key for r in table.snapshot()] == ["shell/kayak", "sil/ts1"]


def test_a_track_without_source_takes_the_source_of_its_key():
    table = TrackTable()
    assert ingest(table, make_track(source=""), k=key("ts1", "radar"))
    assert table.get("radar/ts1") is not None


def test_an_mmsi_track_without_id_is_keyed_by_its_nine_digit_mmsi():
    table = TrackTable()
    track = make_track(source="ais")
    track.id = ""
    track.mmsi = 257123456
    assert feed(table, raw(track), PB, key("257123456", "ais"), 10.0)
    assert table.get("ais/257123456").mmsi == 257123456


def test_a_decoded_track_is_read_without_changing_it_and_checked_like_a_payload():
    table = TrackTable()
    track = make_track(heading_deg=511.0)
    assert table.ingest(read_track(track), 10.0)
    assert track.heading_deg == 511.0  # the caller's message is untouched
    assert table.get("sil/ts1").heading_deg is None
    assert not table.ingest(read_track(make_track(speed_over_ground_mps=AIS_SPEED_NOT_AVAILABLE_MPS)), 10.0)
    assert table.counts["not_available_speed"] == 1
    assert not table.ingest(read_track(make_track("x", course_over_ground_deg=-1.0)), 10.0)
    assert table.counts["out_of_range_course"] == 1


def _report(**fields: object) -> TrackReport:
    base: dict[str, object] = {
        "id": "ts1",
        "source": "sil",
        "timestamp_s": 10.0,
        "time_base": "simulation",
        "north_m": 3.0,
        "east_m": -4.0,
        "course_over_ground_deg": 90.0,
        "speed_over_ground_mps": 2.0,
    }
    return TrackReport(**{**base, **fields})  # type: ignore[arg-type]


def test_the_table_takes_a_domain_report_without_any_wire_message():
    table = TrackTable(TrackTableParams(time_base="simulation", default_radius_m=1.25))
    assert table.ingest(_report(heading_deg=511.0, rate_of_turn_dps=-128.0), 10.0, key())
    rec = table.get("sil/ts1")
    assert rec.heading_deg is None and rec.rate_of_turn_dps is None and rec.radius_m == 1.25
    assert rec.time_base == "simulation" and rec.navigational_status == 15
    assert table.notices.as_dict() == {"heading_not_available": 1, "rate_of_turn_not_available": 1}
    (ob,) = table.obstacles_at(12.0)  # 2 m/s east for 2 s, constant-velocity prediction (section 4.6)
    assert (ob.north_m, ob.east_m) == pytest.approx((3.0, 0.0)) and ob.radius_m == 1.25
    assert not table.ingest(_report(id="b", time_base="unix_utc"), 10.0)
    assert not table.ingest(_report(id="c", length_m=5000.0), 10.0)
    assert not table.ingest(_report(id="d", latitude_deg=91.0, longitude_deg=10.0), 10.0)
    assert table.counts.as_dict() == {"time_base_mismatch": 1, "out_of_range": 1, "not_available_position": 1}


@pytest.mark.parametrize("name", ["north_m", "speed_over_ground_mps", "course_over_ground_deg", "radius_m"])
def test_a_domain_report_with_a_nan_is_rejected_never_stored(name):
    table = TrackTable()
    assert not table.ingest(_report(**{name: math.nan}), 10.0)
    assert len(table) == 0 and table.rejected == 1


def test_an_unreadable_report_is_counted_under_its_reason_after_the_key_check():
    table = TrackTable()
    assert not table.ingest(UnreadableReport("protobuf", "bad bytes"), 10.0, key())
    assert not table.ingest(UnreadableReport("protobuf"), 10.0, "elsewhere/sil/ts1")
    assert not table.ingest("not a report", 10.0)  # type: ignore[arg-type]
    assert table.counts.as_dict() == {"protobuf": 1, "bad_key": 1, "payload": 1}
    assert table.recent_rejections[0].detail == "bad bytes" and table.received == 3


# ------------------------------------------------------------------ rejection reasons


def _bad_tracks() -> list[tuple[str, object, str]]:
    """(reason, payload, encoding) for every payload-level rejection, key = sil/ts1."""
    nan = make_track()
    nan.east_m = math.nan
    big_length = make_track(length_m=5000.0)
    no_id = make_track()
    no_id.id = ""
    return [
        ("payload", 12345, PB),
        ("encoding", raw(make_track()), "text/plain"),
        ("too_large", b"\x00" * (MAX_PAYLOAD_BYTES + 1), PB),
        ("protobuf", b"\xff\xfe\xfd", PB),
        ("json", b'{"id": "ts1", "bogus": 1}', JS),
        ("missing_id", raw(no_id), PB),
        ("non_finite", raw(nan), PB),
        ("non_finite", b'{"id": "ts1", "source": "sil", "northM": "Infinity"}', JS),
        ("out_of_range", raw(big_length), PB),
        ("not_available_position", raw(make_track(origin=ORIGIN, latitude_deg=91.0)), PB),
        ("not_available_position", raw(make_track(origin=ORIGIN, longitude_deg=181.0)), PB),
        ("out_of_range_latitude", raw(make_track(origin=ORIGIN, latitude_deg=-95.0)), PB),
        ("out_of_range_longitude", raw(make_track(origin=ORIGIN, longitude_deg=200.0)), PB),
        ("not_available_speed", raw(make_track(speed_over_ground_mps=AIS_SPEED_NOT_AVAILABLE_MPS)), PB),
        ("not_available_speed", raw(make_track(speed_over_ground_mps=52.6278)), PB),
        ("out_of_range_speed", raw(make_track(speed_over_ground_mps=150.0)), PB),
        ("out_of_range_speed", raw(make_track(speed_over_ground_mps=60.0)), PB),  # > speed_range_mps
        ("out_of_range_speed", raw(make_track(speed_over_ground_mps=-1.0)), PB),
        ("not_available_course", raw(make_track(course_over_ground_deg=360.0)), PB),
        ("out_of_range_course", raw(make_track(course_over_ground_deg=400.0)), PB),
        ("out_of_range_heading", raw(make_track(heading_deg=400.0)), PB),
        (
            "not_available_course",
            b'{"id": "ts1", "source": "sil", "courseOverGroundDeg": 360, "speedOverGroundMps": 2}',
            JS,
        ),
    ]


@pytest.mark.parametrize(("reason", "payload", "encoding"), _bad_tracks())
def test_each_bad_payload_is_rejected_and_counted_under_its_reason(reason, payload, encoding):
    table = TrackTable()
    assert feed(table, payload, encoding, key(), 10.0) is False
    assert table.counts.as_dict() == {reason: 1}
    assert len(table) == 0 and table.rejected == 1
    (rej,) = table.recent_rejections
    assert rej.reason == reason and rej.key == key() and rej.now_s == 10.0 and rej.seq == 1
    assert reason in REASONS


def test_a_bad_id_is_rejected():
    table = TrackTable()
    track = make_track()
    track.id = "a b"
    assert not feed(table, raw(track), PB, None, 10.0)
    assert table.counts.as_dict() == {"bad_id": 1}


@pytest.mark.parametrize(
    ("k", "reason"),
    [
        ("other/tracks/sil/ts1", "bad_key"),
        ("seaguide/tracks/sil", "bad_key"),
        ("seaguide/tracks/sil/ts1/extra", "bad_key"),
        ("seaguide/tracks/sil/ts2", "key_mismatch"),
        ("seaguide/tracks/ais/ts1", "key_mismatch"),
    ],
)
def test_the_key_must_be_prefix_source_id_and_match_the_payload(k, reason):
    table = TrackTable()
    assert not feed(table, raw(make_track()), PB, k, 10.0)
    assert table.counts.as_dict() == {reason: 1}


def test_a_key_source_that_is_not_a_chunk_is_a_bad_key_when_adopted():
    table = TrackTable()
    assert not feed(table, raw(make_track(source="")), PB, "seaguide/tracks/@x/ts1", 10.0)
    assert table.counts.as_dict() == {"bad_key": 1}


def test_timestamps_in_the_future_or_too_old_are_rejected():
    table = TrackTable(TrackTableParams(max_future_s=2.0, max_age_s=60.0))
    assert not ingest(table, make_track(t_s=12.5), now_s=10.0)
    assert ingest(table, make_track("near", t_s=12.0), now_s=10.0)  # exactly at the tolerance
    assert not ingest(table, make_track("old", t_s=0.0, interval_s=100.0), now_s=70.5)  # > max_age_s
    assert not ingest(table, make_track("late", t_s=10.0, interval_s=1.0), now_s=13.5)  # > its expiry (3 s)
    assert table.counts.as_dict() == {"future_timestamp": 1, "too_old": 2}


def test_a_track_on_another_clock_is_rejected_when_the_table_names_its_clock():
    sim_table = TrackTable(TrackTableParams(time_base="simulation"))
    utc = make_track(time_base=TimeBase.TIME_BASE_UNIX_UTC)
    unspecified = make_track("u", time_base=TimeBase.TIME_BASE_UNSPECIFIED)
    assert not ingest(sim_table, utc)
    assert ingest(sim_table, unspecified) and ingest(sim_table, make_track("s"))
    assert sim_table.counts.as_dict() == {"time_base_mismatch": 1}
    assert ingest(TrackTable(), utc)  # "any": not checked


def test_stale_and_duplicate_updates_are_rejected_and_keep_the_stored_report():
    table = TrackTable()
    assert ingest(table, make_track(t_s=10.0, north_m=0.0), now_s=10.0)
    assert not ingest(table, make_track(t_s=10.0, north_m=0.5), now_s=10.1)
    assert not ingest(table, make_track(t_s=9.0, north_m=-1.0), now_s=10.2)
    assert table.counts.as_dict() == {"duplicate": 1, "stale_update": 1}
    assert table.get("sil/ts1").north_m == 0.0
    assert ingest(table, make_track(t_s=11.0, north_m=1.0), now_s=11.0)
    assert table.get("sil/ts1").updates == 2


def test_own_vessel_ids_and_mmsi_are_filtered_out():
    table = TrackTable(TrackTableParams(own_ids=("cse1", "257000001")))
    assert not ingest(table, make_track("cse1"))
    by_mmsi = make_track("own-ais", source="ais")
    by_mmsi.mmsi = 257000001
    assert not ingest(table, by_mmsi)
    assert ingest(table, make_track("other"))
    assert table.counts.as_dict() == {"own_vessel": 2} and len(table) == 1


def test_configured_geographic_ranges_reject_tracks_outside_the_operating_area():
    params = TrackTableParams(latitude_range_deg=(63.0, 64.0), longitude_range_deg=(10.0, 11.0))
    table = TrackTable(params)
    assert ingest(table, make_track(origin=ORIGIN))
    far = make_track("far", origin=GeodeticOrigin(60.0, 5.0, 0.0))
    assert not ingest(table, far)
    east = make_track("east", origin=GeodeticOrigin(63.5, 12.0, 0.0))
    assert not ingest(table, east)
    assert table.counts.as_dict() == {"out_of_range_latitude": 1, "out_of_range_longitude": 1}


# ------------------------------------------------------------------ AIS sentinels


def test_ais_not_available_heading_and_rate_of_turn_are_dropped_and_the_track_kept():
    table = TrackTable()
    assert ingest(table, make_track(heading_deg=511.0, rate_of_turn_dps=-128.0))
    rec = table.get("sil/ts1")
    assert rec.heading_deg is None and rec.rate_of_turn_dps is None
    assert table.notices.as_dict() == {"heading_not_available": 1, "rate_of_turn_not_available": 1}
    assert table.counts.total == 0


def test_ais_heading_sentinel_in_json_is_dropped_too():
    table = TrackTable()
    text = json.dumps({"id": "ts1", "source": "sil", "timestamp_s": 10.0, "heading_deg": 511})
    assert feed(table, text, JS, key(), 10.0)
    assert table.get("sil/ts1").heading_deg is None


def test_ais_course_not_available_is_harmless_at_rest_and_rejected_when_moving():
    table = TrackTable()
    assert ingest(table, make_track("buoy", vn=0.0, course_over_ground_deg=360.0, speed_over_ground_mps=0.0))
    assert table.get("sil/buoy").course_over_ground_deg == 0.0
    assert not ingest(table, make_track("ship", course_over_ground_deg=360.0, speed_over_ground_mps=3.0))
    assert table.counts.as_dict() == {"not_available_course": 1}
    assert table.notices["course_not_available_at_rest"] == 1


def test_a_speed_just_below_the_ais_sentinel_is_out_of_the_default_range_not_a_sentinel():
    table = TrackTable(TrackTableParams(speed_range_mps=(0.0, 100.0)))
    assert ingest(table, make_track(speed_over_ground_mps=52.5762))  # 102.2 kn: a real (fast) speed
    assert not ingest(table, make_track("x", speed_over_ground_mps=52.6270))
    assert table.counts.as_dict() == {"not_available_speed": 1}


# ------------------------------------------------------------------ jump check


def test_a_displacement_faster_than_max_speed_is_a_jump_and_does_not_replace_the_track():
    table = TrackTable(TrackTableParams(max_speed_mps=30.0, jump_tolerance_m=10.0))
    assert ingest(table, make_track(t_s=10.0, north_m=0.0), now_s=10.0)
    assert ingest(table, make_track(t_s=11.0, north_m=39.9), now_s=11.0)  # 30 m/s * 1 s + 10 m
    assert not ingest(table, make_track(t_s=12.0, north_m=39.9 + 40.5), now_s=12.0)
    assert table.counts.as_dict() == {"jump": 1}
    assert table.get("sil/ts1").north_m == 39.9


def test_the_jump_check_uses_geodetic_distance_when_both_reports_have_latitude_longitude():
    table = TrackTable(TrackTableParams(max_speed_mps=5.0, jump_tolerance_m=0.0))
    first = make_track(t_s=10.0, origin=ORIGIN)
    # north_m/east_m say "no motion" but the geodetic position moved 20 m north in 1 s
    second = make_track(t_s=11.0, origin=ORIGIN)
    second.latitude_deg, second.longitude_deg = ned_to_geodetic(ORIGIN, 20.0, 0.0)
    assert ingest(table, first, now_s=10.0)
    assert not ingest(table, second, now_s=11.0)
    ok = make_track(t_s=11.0, origin=ORIGIN)
    ok.latitude_deg, ok.longitude_deg = ned_to_geodetic(ORIGIN, 4.9, 0.0)
    assert ingest(table, ok, now_s=11.0)
    assert table.counts.as_dict() == {"jump": 1}


def test_after_a_rejected_jump_the_track_restarts_once_the_old_report_expires():
    table = TrackTable(TrackTableParams(max_speed_mps=5.0, jump_tolerance_m=0.0))
    assert ingest(table, make_track(t_s=10.0), now_s=10.0)
    assert not ingest(table, make_track(t_s=11.0, north_m=500.0), now_s=11.0)
    assert table.expire(13.5) == ("sil/ts1",)
    assert ingest(table, make_track(t_s=13.5, north_m=500.0), now_s=13.5)


# ------------------------------------------------------------------ expiry


def test_a_track_expires_after_the_multiple_of_its_report_interval():
    table = TrackTable(TrackTableParams(expiry_multiple=3.0))
    ingest(table, make_track(t_s=10.0, interval_s=2.0), now_s=10.0)
    assert table.expire(16.0) == ()  # 3 x 2 s: still valid at exactly the limit
    assert table.expire(16.01) == ("sil/ts1",)
    assert len(table) == 0 and table.expired == 1


def test_expiry_uses_the_default_interval_and_the_floor_and_cap():
    params = TrackTableParams(
        expiry_multiple=3.0, default_report_interval_s=10.0, min_expiry_s=1.0, max_expiry_s=60.0
    )
    table = TrackTable(params)
    ingest(table, make_track("noint", interval_s=0.0))
    ingest(table, make_track("fast", interval_s=0.1))
    ingest(table, make_track("slow", interval_s=3600.0))
    expires = {r.identity: r.expires_at_s - r.timestamp_s for r in table.snapshot()}
    assert expires == pytest.approx({"noint": 30.0, "fast": 1.0, "slow": 60.0})
    assert table.expire(11.5) == ("sil/fast",)
    assert table.expire(40.5) == ("sil/noint",)
    assert table.expire(70.5) == ("sil/slow",)


def test_an_update_postpones_expiry():
    table = TrackTable()
    ingest(table, make_track(t_s=10.0), now_s=10.0)
    ingest(table, make_track(t_s=12.0, north_m=2.0), now_s=12.0)
    assert table.expire(14.0) == ()
    assert table.expire(15.5) == ("sil/ts1",)


# ------------------------------------------------------------------ prediction


@given(
    n=st.floats(-1e4, 1e4),
    e=st.floats(-1e4, 1e4),
    sog=st.floats(0.0, 30.0),
    cog=st.floats(0.0, 359.99),
    dt=st.floats(-5.0, 60.0),
)
def test_obstacles_are_predicted_under_constant_velocity_from_the_report_time(n, e, sog, cog, dt):
    table = TrackTable()
    track = make_track(north_m=n, east_m=e, course_over_ground_deg=cog, speed_over_ground_mps=sog)
    assert ingest(table, track, now_s=10.0)
    (ob,) = table.obstacles_at(10.0 + dt)
    vn, ve = sog * math.cos(math.radians(cog)), sog * math.sin(math.radians(cog))
    assert ob.id == "sil/ts1" and ob.radius_m == 2.0
    assert ob.velocity == pytest.approx((vn, ve), abs=1e-12)
    assert ob.position == pytest.approx((n + vn * dt, e + ve * dt), abs=1e-9)


def test_latitude_longitude_give_the_position_through_the_origin_when_one_is_given():
    table = TrackTable()
    track = make_track(north_m=100.0, east_m=50.0, vn=0.0, origin=ORIGIN)
    track.north_m, track.east_m = 7.0, 7.0  # a producer whose local frame differs
    assert ingest(table, track)
    (ob,) = table.obstacles_at(10.0, ORIGIN)
    assert ob.position == pytest.approx((100.0, 50.0), abs=1e-6)
    (ob_local,) = table.obstacles_at(10.0)
    assert ob_local.position == (7.0, 7.0)
    other = GeodeticOrigin(63.441, 10.401, 0.0)
    (ob_other,) = table.obstacles_at(10.0, other)
    expected = geodetic_to_ned(other, track.latitude_deg, track.longitude_deg)
    assert ob_other.position == pytest.approx(expected, abs=1e-9)


def test_the_default_radius_applies_when_a_track_gives_none_and_output_is_ordered_by_key():
    table = TrackTable(TrackTableParams(default_radius_m=3.0))
    for tid in ("b", "c", "a"):
        ingest(table, make_track(tid, radius_m=0.0))
    obs = table.obstacles_at(10.0)
    assert [o.id for o in obs] == ["sil/a", "sil/b", "sil/c"] and {o.radius_m for o in obs} == {3.0}


def test_obstacles_at_rejects_a_non_finite_time():
    with pytest.raises(ValueError, match="t_s"):
        TrackTable().obstacles_at(math.nan)
    with pytest.raises(ValueError, match="now_s"):
        feed(TrackTable(), b"", PB, None, math.inf)


# ------------------------------------------------------------------ bounded memory


def test_the_table_holds_at_most_max_tracks_and_evicts_only_expired_or_farther_ones():
    table = TrackTable(TrackTableParams(max_tracks=5))
    for i in range(5):  # interval 10 s: each expires 30 s after its report
        assert ingest(table, make_track(f"t{i}", t_s=10.0 + i, interval_s=10.0), now_s=10.0 + i)
    # a new track farther from own ship (at the origin) than every stored one is refused
    assert not ingest(table, make_track("t5", t_s=20.0, north_m=100.0), now_s=20.0)
    assert table.counts.as_dict() == {"too_many_tracks": 1} and len(table) == 5
    assert ingest(table, make_track("t4", t_s=20.1, north_m=0.1, interval_s=10.0), now_s=20.1)  # updates ok
    # t0 (reported at 10 s) has expired at 40.5 s and is the least recently updated: it makes room
    assert ingest(table, make_track("t6", t_s=40.5), now_s=40.5)
    assert len(table) == 5 and "sil/t0" not in table and table.evicted == 1
    assert not ingest(table, make_track("t7", t_s=40.6, north_m=100.0), now_s=40.6)  # t1 has not expired


def test_the_recent_rejections_are_bounded_and_can_be_read_once():
    table = TrackTable(TrackTableParams(recent_rejections=4))
    for i in range(10):
        feed(table, b"\xff", PB, key(f"j{i}"), 10.0)
    recent = table.recent_rejections
    assert len(recent) == 4 and [r.seq for r in recent] == [7, 8, 9, 10]
    assert [r.seq for r in table.rejections_after(8)] == [9, 10]


# ------------------------------------------------------------------ junk


PB_JUNK = st.binary(max_size=200)
ENCODINGS = st.sampled_from([PB, JS, "zenoh/bytes", "", "text/plain", "application/json;x"])


@given(payload=st.one_of(PB_JUNK, st.text(max_size=100), st.integers(), st.none()), encoding=ENCODINGS)
def test_junk_payloads_never_raise_and_are_always_counted(payload, encoding):
    table = TrackTable()
    stored = feed(table, payload, encoding, key(), 10.0)
    assert isinstance(stored, bool)
    assert table.received == 1 and table.accepted + table.rejected == 1
    assert set(table.counts) <= set(REASONS)


@given(
    mutation=st.dictionaries(
        st.sampled_from(
            [
                "north_m",
                "east_m",
                "course_over_ground_deg",
                "speed_over_ground_mps",
                "heading_deg",
                "timestamp_s",
                "radius_m",
                "report_interval_s",
                "rate_of_turn_dps",
                "length_m",
            ]
        ),
        st.floats(allow_nan=True, allow_infinity=True),
        max_size=4,
    )
)
def test_tracks_with_arbitrary_numbers_are_stored_or_counted_never_raise(mutation):
    table = TrackTable()
    track = make_track()
    for name, value in mutation.items():
        setattr(track, name, value)
    stored = feed(table, raw(track), PB, key(), 10.0)
    assert table.accepted + table.rejected == 1
    if stored:
        (ob,) = table.obstacles_at(11.0)
        assert all(math.isfinite(v) for v in (*ob.position, *ob.velocity, ob.radius_m))


def _junk_mix(n: int) -> list[tuple[object, str, str]]:
    kinds = [
        (b"\xff\xfe", PB),
        (b"{not json", JS),
        (raw(make_track(speed_over_ground_mps=math.nan)), PB),
        (raw(make_track(heading_deg=720.0)), PB),
        (raw(make_track(origin=ORIGIN, latitude_deg=91.0)), PB),
        (raw(make_track(t_s=1e6)), PB),
        (b"\x00" * 100, "text/html"),
    ]
    return [(kinds[i % len(kinds)][0], kinds[i % len(kinds)][1], key(f"j{i % 50}")) for i in range(n)]


def test_ten_thousand_malformed_payloads_are_counted_and_leave_the_table_correct():
    table = TrackTable()
    for i in range(100):
        assert ingest(table, make_track(f"v{i}", north_m=float(i)), now_s=10.0)
    before = table.obstacles_at(10.5)
    for payload, encoding, k in _junk_mix(10_000):
        assert feed(table, payload, encoding, k, 10.5) is False
    assert table.rejected == 10_000 and table.counts.total == 10_000
    assert len(table) == 100 and table.obstacles_at(10.5) == before
    assert len(table.recent_rejections) == table.params.recent_rejections
    assert ingest(table, make_track("v0", t_s=11.0, north_m=1.0), now_s=11.0)  # still ingesting


# ------------------------------------------------------------------ ingest queue (no zenoh)


def test_the_ingest_queue_drops_the_oldest_when_full_and_forwards_the_count():
    q = IngestQueue(maxlen=3)
    for i in range(5):
        q.push(raw(make_track(f"t{i}")), PB, key(f"t{i}"), float(i))
    assert len(q) == 3 and q.dropped_overflow == 2 and q.pushed == 5
    table = TrackTable()
    assert q.drain(table, 10.0, max_items=10) == 3
    assert sorted(r.identity for r in table.snapshot()) == ["t2", "t3", "t4"]
    assert table.counts.as_dict() == {"queue_overflow": 2}
    assert q.drain(table, 10.0) == 0 and table.counts["queue_overflow"] == 2  # forwarded once


def test_drain_processes_a_bounded_number_per_call():
    q = IngestQueue(maxlen=100)
    for i in range(25):
        q.push(raw(make_track(f"t{i}")), PB, key(f"t{i}"), 0.0)
    table = TrackTable()
    assert [q.drain(table, 10.0, max_items=10) for _ in range(4)] == [10, 10, 5, 0]
    assert len(table) == 25 and q.drained == 25


def test_drain_stops_at_its_time_budget():
    q = IngestQueue(maxlen=1000)
    for i in range(100):
        q.push(b"\xff", PB, key(f"t{i}"), 0.0)
    ticks = iter(range(10_000))
    n = q.drain(TrackTable(), 10.0, max_items=100, time_budget_s=2.5, clock=lambda: float(next(ticks)))
    assert n == 48  # the fake clock advances 1 s per check; a check every 16 items


def test_oversized_payloads_are_counted_and_not_queued():
    q = IngestQueue(maxlen=10)
    q.push(b"\x00" * (MAX_PAYLOAD_BYTES + 1), PB, key(), 0.0)
    assert len(q) == 0 and q.dropped_too_large == 1
    table = TrackTable()
    q.drain(table, 10.0)
    assert table.counts.as_dict() == {"too_large": 1}


# ------------------------------------------------------------------ params and counts


def test_track_table_params_validate_with_key_names():
    p = from_mapping(TrackTableParams, {"max_speed_mps": 15.0, "own_ids": ["cse1"]}, "tracks")
    assert p.max_speed_mps == 15.0 and p.own_ids == ("cse1",)
    with pytest.raises(ParamError, match=r"tracks\.max_speed_mps"):
        from_mapping(TrackTableParams, {"max_speed_mps": 0.0}, "tracks")
    with pytest.raises(ParamError, match=r"tracks\.own_ids\[0\]"):
        from_mapping(TrackTableParams, {"own_ids": ["a/b"]}, "tracks")
    with pytest.raises(ParamError, match=r"tracks\.latitude_range_deg"):
        from_mapping(TrackTableParams, {"latitude_range_deg": [10.0, 5.0]}, "tracks")
    with pytest.raises(ParamError, match=r"tracks\.time_base"):
        from_mapping(TrackTableParams, {"time_base": "gps"}, "tracks")
    with pytest.raises(ParamError, match=r"tracks\.key_prefix"):
        from_mapping(TrackTableParams, {"key_prefix": "a//b"}, "tracks")
    with pytest.raises(ParamError, match=r"tracks\.bogus"):
        from_mapping(TrackTableParams, {"bogus": 1}, "tracks")


def test_rejection_counts_read_zero_for_unseen_reasons_and_are_a_snapshot():
    table = TrackTable()
    feed(table, b"\xff", PB, key(), 10.0)
    counts = table.counts
    assert isinstance(counts, RejectionCounts)
    assert counts["protobuf"] == 1 and counts["jump"] == 0 and "jump" not in counts
    feed(table, b"\xff", PB, key(), 10.0)
    assert counts["protobuf"] == 1 and table.counts["protobuf"] == 2


def test_clear_forgets_tracks_but_keeps_counters():
    table = TrackTable()
    ingest(table, make_track())
    feed(table, b"\xff", PB, key(), 10.0)
    table.clear()
    assert len(table) == 0 and table.counts.total == 1 and table.accepted == 1
    assert ingest(table, make_track(t_s=0.5), now_s=1.0)  # a restarted clock is accepted again
