"""The track table cannot be starved: bounded expiry, per-source quotas, the contacts that matter
kept when full, and one position representation for the jump check (simulated time)."""

from __future__ import annotations

import math
import random

from guidance_service.encounters import Situation, assess
from guidance_service.geodesy import GeodeticOrigin, ned_to_geodetic
from guidance_service.tracks import TrackTable, TrackTableParams
from guidance_service.tracks.report import TrackReport
from guidance_service.world import OwnShip

ORIGIN = GeodeticOrigin(63.43, 10.39, 0.0)


def report(ident: str, t_s: float, north_m: float, east_m: float, cog_deg: float = 0.0, sog: float = 0.0,
           *, source: str = "ais", interval_s: float = 1.0, latlon: bool = False) -> TrackReport:  # fmt: skip
    lat = lon = None
    if latlon:
        lat, lon = ned_to_geodetic(ORIGIN, north_m, east_m)
        north_m = east_m = 0.0
    return TrackReport(
        ident, source, t_s, "simulation", north_m, east_m, cog_deg, sog,
        latitude_deg=lat, longitude_deg=lon, radius_m=2.0, report_interval_s=interval_s,
    )  # fmt: skip


def test_under_100000_ghost_ids_at_1000_per_s_a_real_contact_6_m_ahead_is_an_encounter_at_once():
    table = TrackTable(TrackTableParams(max_age_s=86400.0))
    table.set_own(0.0, 0.0, 1.0, 0.0, ORIGIN)  # own ship at the origin, 1 m/s north
    rng = random.Random(12)
    t = 1000.0
    for i in range(100_000):  # 1,000 ids per second of simulated time, each claiming a day's interval
        r = rng.uniform(2_000.0, 50_000.0)
        a = rng.uniform(0.0, 2.0 * math.pi)
        n, e = r * math.cos(a), r * math.sin(a)
        ghost = report(f"g{i}", t, n, e, rng.uniform(0, 359), 5.0, interval_s=86400.0)
        table.ingest(ghost, t)
        t += 0.001
        assert len(table) <= table.params.max_tracks
    assert len(table) == table.params.max_tracks // 2  # the source's quota, all ghosts
    # the real contact: 6 m ahead, head-on at 1 m/s, reporting every second
    assert table.ingest(report("real", t, 6.0, 0.0, 180.0, 1.0), t), table.recent_rejections[-1]
    assert "ais/real" in table and table.displaced >= 1
    own = OwnShip(0.0, 0.0, 0.0, 1.0, 0.0)
    (enc,) = [e for e in assess(own, table.obstacles_at(t, ORIGIN)) if e.obstacle_id == "ais/real"]
    assert enc.situation is Situation.HEAD_ON
    # the flood goes on for another second: no far ghost evicts the near real contact
    for i in range(100_000, 101_000):
        table.ingest(report(f"g{i}", t, 30_000.0, 0.0, 0.0, 5.0, interval_s=86400.0), t)
        t += 0.001
    assert table.ingest(report("real", t, 5.0, 0.0, 180.0, 1.0), t)
    assert "ais/real" in table


def test_a_flood_from_one_source_stays_within_its_quota_and_other_sources_get_in():
    p = TrackTableParams(max_tracks=100, max_tracks_per_source=60)
    table = TrackTable(p)
    for i in range(500):
        table.ingest(report(f"g{i}", 10.0, 1000.0 + i, 0.0, source="rogue"), 10.0)
    assert len(table) == 60
    assert table.counts["source_quota"] == 440
    for i in range(40):
        assert table.ingest(report(f"r{i}", 10.0, 5000.0 + i, 0.0, source="radar"), 10.0)
    assert len(table) == 100


def test_when_full_a_far_ghost_never_displaces_a_near_contact_but_a_near_one_displaces_the_farthest():
    table = TrackTable(TrackTableParams(max_tracks=10, max_tracks_per_source=20))
    for i in range(10):
        assert table.ingest(report(f"n{i}", 10.0, 10.0 + i, 0.0), 10.0)
    assert not table.ingest(report("far", 10.0, 900.0, 0.0), 10.0)
    assert table.counts["too_many_tracks"] == 1 and table.displaced == 0
    assert table.ingest(report("near", 10.0, 3.0, 0.0), 10.0)
    assert "ais/near" in table and "ais/n9" not in table and table.displaced == 1


def test_the_ranking_is_by_closest_approach_not_by_present_distance():
    table = TrackTable(TrackTableParams(max_tracks=2, max_tracks_per_source=2, priority_horizon_s=120.0))
    table.set_own(0.0, 0.0)
    # 300 m ahead closing at 5 m/s passes within 0 m in 60 s; 100 m abeam opening never closes
    assert table.ingest(report("closing", 10.0, 300.0, 0.0, 180.0, 5.0), 10.0)
    assert table.ingest(report("opening", 10.0, 0.0, 100.0, 90.0, 5.0), 10.0)
    assert table.ingest(report("new", 10.0, 0.0, 50.0), 10.0)
    assert "ais/closing" in table and "ais/opening" not in table


def test_expiry_is_bounded_whatever_report_interval_the_producer_claims():
    table = TrackTable()
    assert table.ingest(report("slow", 10.0, 0.0, 0.0, interval_s=86400.0), 10.0)
    rec = table.get("ais/slow")
    p = table.params
    assert rec.expires_at_s == 10.0 + p.expiry_multiple * p.max_report_interval_s
    assert table.expire(10.0 + 3 * 180.0 + 0.1) == ("ais/slow",)


def test_switching_between_lat_lon_and_north_east_cannot_bypass_the_jump_check():
    for with_origin in (True, False):
        table = TrackTable()
        if with_origin:
            table.set_own(0.0, 0.0, origin=ORIGIN)
        assert table.ingest(report("sw", 10.0, 0.0, 0.0, latlon=True), 10.0)
        assert not table.ingest(report("sw", 11.0, 5000.0, 0.0), 11.0)  # 5 km in 1 s, as north/east
        assert table.counts["jump"] == 1
        assert table.get("ais/sw").latitude_deg is not None  # the stored report is kept
    table = TrackTable()
    table.set_own(0.0, 0.0, origin=ORIGIN)
    assert table.ingest(report("ok", 10.0, 100.0, 0.0, latlon=True), 10.0)
    assert table.ingest(report("ok", 11.0, 101.0, 0.0), 11.0)  # the same place in the other form


def test_the_ingest_queue_is_bounded_in_bytes_and_counts_what_it_drops():
    from guidance_service.bus.subscribers import IngestQueue
    from guidance_service.wire.codec import MAX_PAYLOAD_BYTES, encode_track, track_from_obstacle
    from guidance_service.world import Obstacle

    q = IngestQueue(20_000, max_bytes=8 * MAX_PAYLOAD_BYTES)
    big = b"\x00" * MAX_PAYLOAD_BYTES  # the largest payload the queue takes
    for i in range(20_000):  # 1.2 GiB offered
        q.push(big, "application/protobuf", f"seaguide/tracks/ais/g{i}", float(i))
        assert q.queued_bytes <= q.max_bytes
    real = encode_track(track_from_obstacle(Obstacle("real", 6.0, 0.0, -1.0, 0.0, 2.0), timestamp_s=10.0,
                                            source="ais", report_interval_s=1.0))  # fmt: skip
    q.push(real, "application/protobuf", "seaguide/tracks/ais/real", 20_000.0)
    queued = len(q)
    assert queued <= 8 and q.dropped_overflow == 20_001 - queued
    table = TrackTable()
    assert q.drain(table, 10.0, max_items=100) == queued
    assert "ais/real" in table and q.queued_bytes == 0 and len(q) == 0
    assert table.counts["queue_overflow"] == q.dropped_overflow


def test_set_own_with_non_finite_values_keeps_the_state_but_takes_the_origin():
    table = TrackTable(TrackTableParams(max_tracks=1, max_tracks_per_source=1))
    table.set_own(100.0, 0.0)
    table.set_own(float("nan"), float("nan"), origin=ORIGIN)
    assert table.ingest(report("a", 10.0, 0.0, 0.0, latlon=True), 10.0)  # 100 m from own ship
    assert table.ingest(report("b", 10.0, 99.0, 0.0, latlon=True), 10.0)  # 1 m: displaces a
    assert "ais/b" in table and "ais/a" not in table
