"""Track ingest (decode + validate + update) and prediction of the track table.

Target (issue 5): track ingest >= 20,000 updates/s on one core, i.e. <= 50 us per update, with
100 live tracks, and 10,000 malformed payloads must not slow the planning loop. The ingest cases
feed a table with 100 live tracks reporting round-robin (with latitude/longitude, as the SIL
sends them); each call ingests one round of 100 payloads and the figure is per payload. The
flood case rejects 10,000 mixed junk payloads in one call (per call); the queue case is what one
planning step pays for draining 1000 queued junk payloads (push from a "callback" included).
"""

from __future__ import annotations

import math
import random

from benchmarks.harness import Case
from guidance_service.bus.subscribers import IngestQueue
from guidance_service.geodesy import GeodeticOrigin, ned_to_geodetic
from guidance_service.tracks import TrackTable, TrackTableParams
from guidance_service.wire.codec import encode_track_json, track_from_obstacle
from guidance_service.wire.reports import read_report
from guidance_service.wire.track_pb2 import Track
from guidance_service.world import Obstacle

ORIGIN = GeodeticOrigin()
PB = "application/protobuf;seaguide.v1.Track"
JS = "application/json"
N_TRACKS = 100
ROUNDS = 400


def _base_tracks(n: int, seed: int = 1) -> list[tuple[Track, float, float]]:
    """n tracks at t = 0 with lat/lon, plus their per-second lat/lon rates."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        c = rng.uniform(0.0, 2.0 * math.pi)
        u = rng.uniform(0.5, 8.0)
        ob = Obstacle(
            f"ts{i}", rng.uniform(-2000, 2000), rng.uniform(-2000, 2000), u * math.cos(c), u * math.sin(c)
        )
        tr = track_from_obstacle(ob, timestamp_s=0.0, origin=ORIGIN, heading_rad=c, report_interval_s=1.0)
        lat1, lon1 = ned_to_geodetic(
            ORIGIN, ob.north_m + ob.velocity_north_mps, ob.east_m + ob.velocity_east_mps
        )
        out.append((tr, lat1 - tr.latitude_deg, lon1 - tr.longitude_deg))
    return out


def _rounds(n: int, rounds: int, *, json: bool = False) -> list[list[tuple[bytes, str, str, float]]]:
    """``rounds`` rounds of one report per track (1 s apart), as (payload, encoding, key, now_s)."""
    base = _base_tracks(n)
    out = []
    for k in range(rounds):
        batch = []
        for tr0, dlat, dlon in base:
            tr = Track()
            tr.CopyFrom(tr0)
            tr.timestamp_s = float(k)
            v_n = tr.speed_over_ground_mps * math.cos(math.radians(tr.course_over_ground_deg))
            v_e = tr.speed_over_ground_mps * math.sin(math.radians(tr.course_over_ground_deg))
            tr.north_m += v_n * k
            tr.east_m += v_e * k
            tr.latitude_deg += dlat * k
            tr.longitude_deg += dlon * k
            payload = encode_track_json(tr) if json else tr.SerializeToString()
            batch.append((payload, JS if json else PB, f"seaguide/tracks/sil/{tr.id}", k + 0.05))
        out.append(batch)
    return out


def _junk(n: int, seed: int = 2) -> list[tuple[bytes, str, str, float]]:
    """A mix of malformed payloads: random bytes, bad JSON, NaN, sentinels, bad keys, old ones."""
    rng = random.Random(seed)
    good = _base_tracks(1)[0][0]
    good.timestamp_s = 499.0

    def variant(**fields: float) -> bytes:
        t = Track()
        t.CopyFrom(good)
        for name, value in fields.items():
            setattr(t, name, value)
        return t.SerializeToString()

    kinds = [
        lambda: (rng.randbytes(rng.randint(1, 120)), PB, "seaguide/tracks/x/y"),
        lambda: (b'{"id": "ts0", "north_m": ', JS, "seaguide/tracks/sil/ts0"),
        lambda: (variant(east_m=math.nan), PB, "seaguide/tracks/sil/ts0"),
        lambda: (variant(latitude_deg=91.0), PB, "seaguide/tracks/sil/ts0"),
        lambda: (variant(speed_over_ground_mps=52.6278), PB, "seaguide/tracks/sil/ts0"),
        lambda: (variant(), PB, "seaguide/tracks/sil/other"),
        lambda: (variant(timestamp_s=0.0), PB, "seaguide/tracks/sil/ts0"),  # too old at 500 s
        lambda: (rng.randbytes(40), "text/html", "seaguide/tracks/x/y"),
    ]
    return [(*kinds[i % len(kinds)](), 500.0) for i in range(n)]


class _Feeder:
    """Ingests one round per call; starts a fresh table when the rounds run out."""

    def __init__(self, rounds: list[list[tuple[bytes, str, str, float]]], junk: list | None = None) -> None:
        self.rounds = rounds
        self.junk = junk or []
        self.k = 0
        self.table = TrackTable(TrackTableParams(max_age_s=86400.0))

    def __call__(self) -> int:
        if self.k == len(self.rounds):
            self.k = 0
            self.table = TrackTable(TrackTableParams(max_age_s=86400.0))
        ingest = self.table.ingest
        n = 0
        for payload, enc, key, now in self.rounds[self.k]:
            n += ingest(read_report(payload, enc), now, key)
        for payload, enc, key, _now in self.junk:
            ingest(read_report(payload, enc), self.rounds[self.k][0][3], key)
        self.k += 1
        return n


def _table_with(n: int, origin: bool) -> TrackTable:
    table = TrackTable(TrackTableParams(max_tracks=max(1000, n), max_age_s=86400.0))
    for payload, enc, key, now in _rounds(n, 1)[0]:
        table.ingest(read_report(payload, enc), now, key)
    if origin:
        table.obstacles_at(0.5, ORIGIN)  # fills the geodetic cache, as the second step onwards sees
    return table


def cases() -> list[Case]:
    valid = _rounds(N_TRACKS, ROUNDS)
    json_rounds = _rounds(N_TRACKS, 40, json=True)
    junk = _junk(10_000)
    mixed_rounds = [r[:80] for r in valid]  # 80 valid + 20 junk per call
    mixed_junk = junk[:20]

    feeder = _Feeder(valid)
    mixed = _Feeder(mixed_rounds, mixed_junk)
    json_feeder = _Feeder(json_rounds)
    flood_table = _table_with(N_TRACKS, origin=False)

    def flood() -> None:
        ingest = flood_table.ingest
        for payload, enc, key, now in junk:
            ingest(read_report(payload, enc), now, key)

    junk_pb = [j for j in junk if j[1] == PB][:1000]
    junk_table = TrackTable()

    def junk_only() -> None:
        ingest = junk_table.ingest
        for payload, enc, key, now in junk_pb:
            ingest(read_report(payload, enc), now, key)

    queue = IngestQueue(maxlen=20_000)
    queue_table = _table_with(N_TRACKS, origin=False)
    step_junk = junk[:1000]

    def queue_step() -> None:
        push = queue.push
        for payload, enc, key, now in step_junk:
            push(payload, enc, key, now)
        queue.drain(queue_table, 500.0, max_items=1000)

    budget_queue = IngestQueue(maxlen=20_000)
    budget_table = _table_with(N_TRACKS, origin=False)
    for payload, enc, key, now in junk:
        budget_queue.push(payload, enc, key, now)

    def budget_step() -> None:  # a flood keeps the queue full; the step drains for 2 ms at most
        push = budget_queue.push
        for payload, enc, key, now in step_junk[:300]:
            push(payload, enc, key, now)
        budget_queue.drain(budget_table, 500.0, max_items=1000, time_budget_s=0.002)

    ghost_table = TrackTable(TrackTableParams(max_age_s=86400.0))
    ghost_table.set_own(0.0, 0.0, 1.0, 0.0, ORIGIN)
    rng = random.Random(3)
    ghost_calls: list[list[tuple[bytes, str]]] = []
    for c in range(18):  # 1000 new far ids per call, each claiming a day's report interval
        call = []
        for i in range(1000):
            r, a = rng.uniform(2000.0, 50_000.0), rng.uniform(0.0, 2.0 * math.pi)
            ob = Obstacle(f"g{c}_{i}", r * math.cos(a), r * math.sin(a), 3.0, -2.0, 2.0)
            tr = track_from_obstacle(ob, timestamp_s=0.0, source="ais", report_interval_s=86400.0)
            call.append((tr.SerializeToString(), f"seaguide/tracks/ais/g{c}_{i}"))
        ghost_calls.append(call)
    ghost_t = [1.0]

    def ghost_flood() -> None:  # the table full (its source at quota): each ghost displaces one
        call = ghost_calls.pop() if ghost_calls else ghost_calls_done[0]
        ingest = ghost_table.ingest
        t = ghost_t[0]
        for payload, key in call:
            ingest(read_report(payload, PB), t, key)
            t += 0.001
        ghost_t[0] = t

    ghost_calls_done = [ghost_calls[0]]
    for _ in range(2):
        ghost_flood()  # fill the source's quota first

    t100 = _table_with(100, origin=False)
    t100g = _table_with(100, origin=True)
    t1000 = _table_with(1000, origin=False)
    t1000g = _table_with(1000, origin=True)

    def full_expire_pass() -> object:
        t1000._next_expiry_s = -math.inf  # force the O(n) pass (nothing is due)
        return t1000.expire(0.5)

    return [
        Case(
            "ingest valid protobuf, 100 live tracks (per update)",
            feeder,
            number=20,
            unit_scale=N_TRACKS,
            target_us=50.0,
        ),
        Case("ingest 80% valid + 20% junk (per payload)", mixed, number=20, unit_scale=100, target_us=50.0),
        Case("ingest valid JSON, 100 live tracks (per update)", json_feeder, number=2, unit_scale=N_TRACKS),
        Case(
            "reject junk protobuf bytes (per payload)",
            junk_only,
            number=2,
            unit_scale=len(junk_pb),
            target_us=50.0,
        ),
        Case("reject 10,000 mixed junk payloads (per flood)", flood, number=1, repeat=7),
        Case("queue push + drain 1000 junk (one planning step)", queue_step, number=2, repeat=15),
        Case("drain under flood, time_budget_s = 2 ms (one step)", budget_step, number=5, repeat=15),
        Case(
            "ghost flood into a full table, far ids (per payload)",
            ghost_flood,
            number=1,
            repeat=15,
            unit_scale=1000,
            target_us=40.0,
        ),
        Case("obstacles_at, 100 tracks, NED", lambda: t100.obstacles_at(3.0), number=200),
        Case(
            "obstacles_at, 100 tracks, geodetic (cached)", lambda: t100g.obstacles_at(3.0, ORIGIN), number=200
        ),
        Case("obstacles_at, 1000 tracks, NED", lambda: t1000.obstacles_at(3.0), number=20),
        Case(
            "obstacles_at, 1000 tracks, geodetic (cached)",
            lambda: t1000g.obstacles_at(3.0, ORIGIN),
            number=20,
        ),
        Case("expire, 1000 tracks, nothing due (shortcut)", lambda: t1000.expire(0.5), number=5000),
        Case("expire, 1000 tracks, full pass", full_expire_pass, number=50),
    ]
