"""Fuzz tier (``-m fuzz``) of the daemon side: hostile MAVLink frames and track payloads through
the real parse-and-handle paths. Count-bounded AND time-bounded: each campaign stops by itself.

MAVLink: for every message type the vessel link reads (:data:`~guidance_service.mavlink.inbound.FIELD_LIMITS`)
and a sample of the rest of pymavlink's ardupilotmega dialect, frames with random and extreme
field values (NaN, +-inf, type limits, non-UTF-8 text, wrong source and target ids), a tenth of
them with corrupted bytes, are packed by a vessel-side pymavlink instance and go through
:meth:`MavlinkEndpoint.parse_datagram` and :meth:`VesselLink.handle`, with the link's ``tick``
(heartbeat, requests, mission download) in between. No handler may raise (``handler_error`` is
the escape count: it must stay 0), no pose may hold a non-finite number, and valid telemetry
must still make a pose afterwards. Tracks: protobuf mutations, random JSON and oversize payloads
through the wire reader into the table. Figures are printed (README "Hostile input").
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import socket
import struct
import time
from collections import Counter

import pytest

from guidance_service.daemon.config import load_config, resolve
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.inbound import FIELD_LIMITS
from guidance_service.mavlink.vessel_link import VesselLink
from guidance_service.tracks import TrackTable
from guidance_service.wire.codec import encode_track, track_from_obstacle
from guidance_service.wire.reports import read_report
from guidance_service.world import Obstacle

pytestmark = pytest.mark.fuzz

MAVLINK_FRAMES = 100_000
MAVLINK_BUDGET_S = 45.0
TRACK_PAYLOADS = 30_000
TRACK_BUDGET_S = 15.0

_INT_LIMITS = {
    "int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1), "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1),
    "uint8_t_mavlink_version": (0, 255),
}  # fmt: skip
_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 3e38, -3e38, 3.4028235e38, 1e-45, 1.0, -1.0, 6.3, 1e7)


def _float(rng: random.Random) -> float:
    if rng.random() < 0.5:
        return rng.choice(_FLOATS)
    return rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-3, 9)


def _int(rng: random.Random, ftype: str) -> int:
    lo, hi = _INT_LIMITS[ftype]
    r = rng.random()
    if r < 0.4:
        return rng.choice((lo, hi, 0, 1, hi // 2))
    if r < 0.6:
        return rng.choice((1, 0, 255))  # the link's own and the target's ids
    return rng.randint(lo, hi)


def _text(rng: random.Random, n: int) -> bytes:
    pick = rng.random()
    if pick < 0.3:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, n)))
    if pick < 0.6:
        return ("12°C Ünï " * 8).encode()[: rng.randint(0, n)]
    if pick < 0.8:
        return b"Flight plan received"[:n]
    return b"\xff\xfe\xc3" * (n // 3)


def _value(rng: random.Random, ftype: str, length: int):
    if ftype == "char":
        return _text(rng, max(length, 1))
    one = (lambda: _float(rng)) if ftype in ("float", "double") else (lambda: _int(rng, ftype))
    return [one() for _ in range(length)] if length else one()


def _message(rng: random.Random, cls):
    args = [_value(rng, t, n) for t, n in zip(cls.fieldtypes, cls.array_lengths, strict=True)]
    return cls(*args)


def _link() -> VesselLink:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = resolve(load_config(None, {"mavlink.url": f"udpout:127.0.0.1:{port}", "mission.source": "vessel"}))
    return VesselLink(cfg)


def _types(rng: random.Random) -> list:
    by_name = {cls.msgname: cls for cls in mavlink.mavlink_map.values()}
    read = [by_name[n] for n in FIELD_LIMITS]
    rest = sorted((c for n, c in by_name.items() if n not in FIELD_LIMITS), key=lambda c: c.msgname)
    return read * 6 + rng.sample(rest, 40)  # the types the link reads, weighted 6:1


def test_fuzz_mavlink_frames_never_escape_and_the_link_keeps_working():
    rng = random.Random(20261222)
    link = _link()
    types = _types(rng)
    vessels = [mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 7, 3)]
    tried = packed_fail = 0
    notes: list = []
    wall = 1000.0
    t_end = time.perf_counter() + MAVLINK_BUDGET_S
    try:
        while tried < MAVLINK_FRAMES and time.perf_counter() < t_end:
            cls = rng.choice(types)
            try:
                v1 = rng.random() < 0.05
                frame = bytearray(_message(rng, cls).pack(rng.choice(vessels), force_mavlink1=v1))
            except (struct.error, TypeError, ValueError, OverflowError):
                packed_fail += 1  # pymavlink refuses to pack it (not a frame anyone could send)
                continue
            if rng.random() < 0.1:
                for _ in range(rng.randint(1, 4)):
                    frame[rng.randrange(len(frame))] = rng.randrange(256)
                if rng.random() < 0.3:
                    del frame[rng.randrange(len(frame)) :]
            tried += 1
            rx: list = []
            link.endpoint.parse_datagram(bytes(frame), rx)
            for r in rx:
                link.handle(r, wall, notes)
            if tried % 50 == 0:
                wall += 0.05
                notes += link.tick(wall)
                notes.clear()
            if tried % 1000 == 0 and link.pose is not None:
                assert all(math.isfinite(x) for x in dataclasses.astuple(link.pose.state)), link.pose
        c = link.endpoint.counters
        reasons = {k: v for k, v in link.rejected_by_reason().items() if v}
        print(
            f"\nfuzz mavlink: {tried} frames tried ({packed_fail} unpackable skipped), "
            f"{c.frames} accepted by the endpoint, {link.foreign} foreign source, "
            f"rejected by reason {reasons}, escapes {link.dropped['handler_error']}"
        )
        assert tried == MAVLINK_FRAMES or time.perf_counter() >= t_end
        assert tried >= 20_000, "the time budget allowed too few frames to mean anything"
        assert link.dropped["handler_error"] == 0, "a handler raised (an unvalidated field)"
        assert link.dropped["bad_field"] > 0 and c.bad_data > 0
        # valid telemetry after the storm still makes a pose
        mv = mavlink.MAVLink(None, 1, 1)
        ok = [
            mavlink.MAVLink_heartbeat_message(10, 3, 128, 10, 4, 3),
            mavlink.MAVLink_attitude_message(4_000_000_000, 0, 0, 0.5, 0, 0, 0.1),
            mavlink.MAVLink_local_position_ned_message(4_000_000_000, 3.0, 4.0, 0, 1.0, 0, 0),
        ]
        for m in ok:
            rx = []
            link.endpoint.parse_datagram(bytes(m.pack(mv)), rx)
            for r in rx:
                link.handle(r, wall + 1.0, notes)
        assert link.link_up and link.pose is not None
        assert link.pose.state.north_m == pytest.approx(3.0)
    finally:
        link.close()


def _mutations(rng: random.Random, base: bytes) -> bytes:
    b = bytearray(base)
    for _ in range(rng.randint(1, 8)):
        op = rng.random()
        if op < 0.5 and b:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif op < 0.75:
            b.insert(rng.randrange(len(b) + 1), rng.randrange(256))
        elif b:
            del b[rng.randrange(len(b))]
    return bytes(b)


def _json(rng: random.Random) -> bytes:
    keys = ["id", "source", "timestampS", "northM", "eastM", "speedOverGroundMps", "courseOverGroundDeg",
            "latitudeDeg", "longitudeDeg", "mmsi", "reportIntervalS", "radiusM", "headingDeg",
            "timeBase"]  # fmt: skip
    vals = [None, True, "x", "ü\udcff"[:1], 1e309, -1, 0, 91.0, 511, 2**64, [], {}, "NaN", "Infinity", 1.5]
    obj = {rng.choice(keys): rng.choice(vals) for _ in range(rng.randint(0, 8))}
    obj.setdefault("id", rng.choice(["a", "", "x" * 300, "a/b", 7]))
    return json.dumps(obj, allow_nan=True).encode("utf-8", "surrogatepass")


def test_fuzz_track_payloads_never_escape_the_reader_or_the_table():
    rng = random.Random(7)
    table = TrackTable()
    base = [
        encode_track(track_from_obstacle(Obstacle(f"t{i}", 10.0 * i, 5.0, 1.0, 0.5, 2.0), timestamp_s=100.0,
                                         source="ais", report_interval_s=1.0))
        for i in range(20)
    ]  # fmt: skip
    tried = 0
    kinds: Counter[str] = Counter()
    t_end = time.perf_counter() + TRACK_BUDGET_S
    while tried < TRACK_PAYLOADS and time.perf_counter() < t_end:
        r = rng.random()
        if r < 0.6:
            payload, enc, kind = _mutations(rng, rng.choice(base)), "application/protobuf", "protobuf"
        elif r < 0.9:
            payload, enc, kind = _json(rng), "application/json", "json"
        elif r < 0.95:
            payload, enc, kind = bytes(70_000), "application/protobuf", "oversize"
        else:
            enc = rng.choice(["", "text/plain", "zz"])
            payload, kind = rng.randbytes(rng.randint(0, 64)), "other"
        kinds[kind] += 1
        tried += 1
        key = f"seaguide/tracks/ais/t{rng.randrange(25)}" if rng.random() < 0.8 else "seaguide/tracks/x"
        table.ingest(read_report(payload, enc), 100.0 + tried * 1e-3, key)
        assert len(table) <= table.params.max_tracks
    print(
        f"\nfuzz tracks: {tried} payloads tried {dict(kinds)}, accepted {table.accepted}, "
        f"rejected by reason {table.counts.as_dict()}, escapes 0"
    )
    assert table.received == tried
    assert table.accepted + table.counts.total == tried  # every payload stored or counted once
    assert tried >= 5_000
