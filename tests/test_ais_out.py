"""AIS_VESSEL (301) out of the daemon: the pure message builder against hand-computed values, the
nearest-first rate limiter, dead reckoning, and the forwarder over a real track table."""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.geodesy import GeodeticOrigin, ned_to_geodetic
from guidance_service.mavlink.ais_out import (
    EARTH_RADIUS_M,
    FLAG_HIGH_VELOCITY,
    FLAG_LARGE_BOW,
    FLAG_LARGE_PORT,
    FLAG_LARGE_STARBOARD,
    FLAG_LARGE_STERN,
    FLAG_TURN_RATE_SIGN_ONLY,
    FLAG_VALID_COG,
    FLAG_VALID_DIMENSIONS,
    FLAG_VALID_TURN_RATE,
    FLAG_VALID_VELOCITY,
    AisForwarder,
    AisOutParams,
    AisRateLimiter,
    Target,
    ais_vessel_fields,
    predict_geodetic,
    synthetic_mmsi,
)
from guidance_service.tracks.report import TrackReport
from guidance_service.tracks.table import TrackTable

os.environ.setdefault("MAVLINK20", "1")
from guidance_service.mavlink.dialect import mavlink

ORIGIN = GeodeticOrigin(63.44, 10.40, 0.0)


def target(**kw) -> Target:
    base = {"key": "ais/257000001", "mmsi": 257000001, "north_m": 100.0, "east_m": -50.0, "course_deg": 45.0,
            "speed_mps": 5.0, "heading_deg": None, "rate_of_turn_dps": None, "navigational_status": 0,
            "length_m": 0.0, "beam_m": 0.0, "report_t_s": 10.0}  # fmt: skip
    return Target(**(base | kw))


def test_fields_are_in_mavlink_units_with_the_valid_flags():
    f = ais_vessel_fields(target(heading_deg=90.5, rate_of_turn_dps=1.5), ORIGIN, 13.7, 257000001)
    lat, lon = ned_to_geodetic(ORIGIN, 100.0, -50.0)
    assert (f["lat"], f["lon"]) == (round(lat * 1e7), round(lon * 1e7))
    assert (f["COG"], f["velocity"], f["heading"], f["turn_rate"]) == (4500, 500, 9050, 15)
    assert f["flags"] == FLAG_VALID_VELOCITY | FLAG_VALID_COG | FLAG_VALID_TURN_RATE
    assert f["tslc"] == 3 and f["MMSI"] == 257000001 and f["navigational_status"] == 0
    msg = mavlink.MAVLink_ais_vessel_message(**f)
    mav = mavlink.MAVLink(None, 1, 191)
    back = mav.decode(bytearray(msg.pack(mav)))
    assert back.get_type() == "AIS_VESSEL" and back.heading == 9050 and back.flags == f["flags"]


def test_unknown_values_are_flagged_invalid_not_sent_as_numbers():
    f = ais_vessel_fields(target(speed_mps=0.0), ORIGIN, 10.0, 1)
    assert f["heading"] == 36000 and f["turn_rate"] == 0
    assert f["flags"] == FLAG_VALID_VELOCITY  # no COG at rest, no turn rate, no dimensions
    assert (f["dimension_bow"], f["dimension_port"]) == (0, 0)


def test_large_and_fast_values_are_clamped_with_their_flags():
    f = ais_vessel_fields(
        target(speed_mps=60.0, rate_of_turn_dps=-20.0, length_m=1100.0, beam_m=140.0), ORIGIN, 0.0, 1
    )
    assert f["velocity"] == round(52.5765 * 100) and f["flags"] & FLAG_HIGH_VELOCITY
    assert f["turn_rate"] == -127 and f["flags"] & FLAG_TURN_RATE_SIGN_ONLY
    assert (f["dimension_bow"], f["dimension_stern"], f["dimension_port"], f["dimension_starboard"]) == (
        511, 511, 63, 63,
    )  # fmt: skip
    large = FLAG_LARGE_BOW | FLAG_LARGE_STERN | FLAG_LARGE_PORT | FLAG_LARGE_STARBOARD
    assert f["flags"] & large == large and f["flags"] & FLAG_VALID_DIMENSIONS
    f = ais_vessel_fields(target(length_m=41.0, beam_m=10.0), ORIGIN, 0.0, 1)
    assert (f["dimension_bow"], f["dimension_stern"], f["dimension_port"], f["dimension_starboard"]) == (
        20, 20, 5, 5,
    ) and not f["flags"] & large  # fmt: skip
    assert ais_vessel_fields(target(), ORIGIN, 1e9, 1)["tslc"] == 65535


def test_dead_reckoning_moves_the_position_by_v_dt_over_r():
    lat, lon = predict_geodetic(60.0, 10.0, 10.0, 0.0, 100.0)
    assert lat - 60.0 == pytest.approx(math.degrees(1000.0 / EARTH_RADIUS_M)) and lon == 10.0
    lat, lon = predict_geodetic(60.0, 10.0, 0.0, 10.0, 100.0)
    assert lon - 10.0 == pytest.approx(2.0 * math.degrees(1000.0 / EARTH_RADIUS_M), rel=1e-9)  # cos 60 = 1/2
    assert predict_geodetic(0.0, 179.9999, 0.0, 100.0, 10.0)[1] < -179.0  # wraps


def test_synthetic_mmsi_is_stable_and_in_the_9xx_range():
    a = synthetic_mmsi("sil/ts1")
    assert (
        a == synthetic_mmsi("sil/ts1") and 900_000_000 <= a <= 999_999_999 and a != synthetic_mmsi("sil/ts2")
    )


def test_the_limiter_sends_the_nearest_first_within_the_rate_and_the_period():
    p = AisOutParams(max_targets=3, period_s=2.0, max_rate_hz=2.0)
    lim = AisRateLimiter(p)
    ts = [target(key=k, north_m=d, east_m=0.0) for k, d in (("far", 900.0), ("near", 10.0), ("mid", 50.0),
                                                              ("farthest", 5000.0))]  # fmt: skip
    assert [t.key for t in lim.select(ts, (0.0, 0.0), 0.0)] == ["near", "mid"]  # 2 tokens
    assert [t.key for t in lim.select(ts, (0.0, 0.0), 0.5)] == ["far"]  # 1 token back; near/mid wait
    assert lim.select(ts, (0.0, 0.0), 1.0) == []  # one token, but every one of the 3 nearest was sent
    assert [t.key for t in lim.select(ts, (0.0, 0.0), 2.0)] == ["near", "mid"]  # "farthest" never
    # distances are from the own vessel
    assert [t.key for t in AisRateLimiter(p).select(ts, (5000.0, 0.0), 0.0)] == ["farthest", "far"]


@given(
    st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(0.0, 360.0, exclude_max=True),
    st.floats(0.0, 100.0),
    st.one_of(st.none(), st.floats(0.0, 359.99)), st.one_of(st.none(), st.floats(-720.0, 720.0)),
    st.floats(0.0, 1000.0), st.floats(0.0, 1000.0), st.integers(0, 15), st.floats(-1e5, 1e5),
)  # fmt: skip
def test_every_finite_target_makes_a_message_that_packs(n, e, cog, sog, hdg, rot, length, beam, status, age):
    f = ais_vessel_fields(
        target(north_m=n, east_m=e, course_deg=cog, speed_mps=sog, heading_deg=hdg, rate_of_turn_dps=rot,
               length_m=length, beam_m=beam, navigational_status=status, report_t_s=0.0),
        ORIGIN, age, 123456789,
    )  # fmt: skip
    mav = mavlink.MAVLink(None, 1, 191)
    back = mav.decode(bytearray(mavlink.MAVLink_ais_vessel_message(**f).pack(mav)))
    assert 0 <= back.COG < 36000 and 0 <= back.heading <= 36000 and -127 <= back.turn_rate <= 127


class FakeLink:
    def __init__(self) -> None:
        self.origin = ORIGIN
        self.pose = None
        self.sent: list = []

    def send(self, msg) -> None:
        self.sent.append(msg)


def test_the_forwarder_sends_the_tables_tracks_with_their_mmsi_or_a_synthetic_one():
    table = TrackTable()
    lat, lon = ned_to_geodetic(ORIGIN, 200.0, 0.0)
    table.ingest(
        TrackReport("", "ais", 100.0, "unix_utc", 0.0, 0.0, 90.0, 2.0, lat, lon, mmsi=257000009), 100.0
    )
    table.ingest(TrackReport("ts1", "sil", 100.0, "unix_utc", 30.0, 0.0, 0.0, 1.0), 100.0)
    link = FakeLink()
    fwd = AisForwarder(AisOutParams())
    assert fwd.tick(link, table, 102.0, 0.0) == 2 and fwd.errors == 0
    first, second = link.sent
    assert second.MMSI == 257000009 and synthetic_mmsi("sil/ts1") == first.MMSI  # nearest first
    p_lat, p_lon = predict_geodetic(lat, lon, 0.0, 2.0, 2.0)
    assert (second.lat, second.lon) == (round(p_lat * 1e7), round(p_lon * 1e7)) and second.tslc == 2
    assert fwd.tick(link, table, 102.5, 0.5) == 0  # the period has not passed
    only_ais = AisForwarder(AisOutParams(non_ais_tracks=False))
    link2 = FakeLink()
    assert only_ais.tick(link2, table, 102.0, 0.0) == 1 and link2.sent[0].MMSI == 257000009


def test_a_failing_link_is_counted_never_raised():
    class Broken(FakeLink):
        def send(self, msg) -> None:
            raise OSError("gone")

    table = TrackTable()
    table.ingest(TrackReport("ts1", "sil", 1.0, "unix_utc", 30.0, 0.0, 0.0, 1.0), 1.0)
    fwd = AisForwarder(AisOutParams())
    assert fwd.tick(Broken(), table, 1.0, 0.0) == 0 and fwd.errors == 1 and "gone" in fwd.last_error
