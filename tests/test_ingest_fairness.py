"""The track ingest queue is fair under a flood (guidance_service/bus/subscribers.py), judged on
counts, never on wall time: latest wins per key, sources are drained in turn, and when full the
source holding the most pays; every sample pushed is accounted for."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from guidance_service.bus.subscribers import IngestQueue
from guidance_service.tracks.table import TrackTable
from guidance_service.wire.codec import MAX_PAYLOAD_BYTES, encode_track, track_from_obstacle
from guidance_service.world import Obstacle

PB = "application/protobuf"


def good(source: str, track_id: str, t: float, north_m: float = 6.0) -> tuple[bytes, str, str]:
    obstacle = Obstacle(track_id, north_m, 0.0, -1.0, 0.0, 2.0)
    payload = encode_track(track_from_obstacle(obstacle, timestamp_s=t, source=source, report_interval_s=1.0))
    return payload, PB, f"seaguide/tracks/{source}/{track_id}"


def test_good_tracks_behind_a_flood_of_malformed_ones_are_read_at_the_first_drain():
    q = IngestQueue(maxlen=50_000)
    for i in range(20_000):  # malformed payloads on 5,000 keys of one source, queued first
        q.push(b"\xff\x00junk" + i.to_bytes(4, "little"), PB, f"seaguide/tracks/evil/x{i % 5000}", 0.0)
    for src, tid in (("sil", "ts1"), ("sil", "ts2"), ("sil", "buoy"), ("ais", "257000000")):
        q.push(*good(src, tid, 10.0), 0.0)
    assert len(q) == 5004 and q.superseded == 15_000  # latest wins on each junk key
    table = TrackTable()
    # one small drain: the sources take turns (evil, sil, ais, evil, sil, ...), so the four good
    # tracks are in the table after 8 samples, not after the 5,000 junk samples queued before them
    assert q.drain(table, 10.0, max_items=8) == 8
    assert {r.identity for r in table.snapshot()} == {"ts1", "ts2", "buoy", "257000000"}
    assert len(table) == 4 and table.counts["protobuf"] == 4 and table.counts["superseded"] == 15_000
    while q.drain(table, 10.0, max_items=1000):
        pass
    assert table.counts["protobuf"] == 5000 and len(q) == 0 and q.queued_bytes == 0


def test_latest_wins_per_key_in_place():
    q = IngestQueue(maxlen=100)
    q.push(*good("sil", "a", 1.0), 0.0)
    q.push(*good("sil", "b", 1.0), 0.0)
    for k in range(1, 1000):  # a burst on one key: only its newest is read, in its first turn
        q.push(*good("sil", "a", 1.0 + k * 0.01, north_m=6.0 + k * 0.001), 0.0)
    assert len(q) == 2 and q.superseded == 999 and q.superseded_by_source == {"sil": 999}
    table = TrackTable()
    assert q.drain(table, 11.0, max_items=1) == 1
    stored = table.get("sil/a")
    assert stored is not None and stored.timestamp_s == 1.0 + 999 * 0.01 and "sil/b" not in table
    assert table.counts.as_dict() == {"superseded": 999}


def test_a_full_queue_drops_from_the_source_holding_the_most():
    q = IngestQueue(maxlen=100)
    for tid in ("ts1", "ts2", "ts3"):
        q.push(*good("sil", tid, 1.0), 0.0)
    for i in range(10_000):  # ghost ids, each a new key
        q.push(b"\x08\x01", PB, f"seaguide/tracks/evil/g{i}", 0.0)
    assert q.queued_by_source() == {"sil": 3, "evil": 97}
    assert q.dropped_overflow == 10_000 - 97
    # a good source arriving at the full queue still gets in, at the flooder's expense
    q.push(*good("ais", "257000000", 1.0), 0.0)
    assert q.queued_by_source() == {"sil": 3, "evil": 96, "ais": 1}
    table = TrackTable()
    q.drain(table, 2.0, max_items=6)
    assert {r.identity for r in table.snapshot()} == {"ts1", "ts2", "ts3", "257000000"}
    assert len(table) == 4 and table.counts["queue_overflow"] == 10_000 - 96


ops = st.lists(
    st.one_of(
        st.tuples(
            st.just("push"),
            st.sampled_from(["a", "b", "c"]),
            st.integers(0, 6),
            st.sampled_from([1, 100, MAX_PAYLOAD_BYTES // 2, MAX_PAYLOAD_BYTES, MAX_PAYLOAD_BYTES + 1]),
        ),
        st.tuples(st.just("drain"), st.integers(0, 5)),
    ),
    max_size=60,
)


@given(ops=ops, maxlen=st.integers(1, 8))
def test_bounds_and_accounting_hold_for_any_sequence(ops, maxlen):
    q = IngestQueue(maxlen=maxlen, max_bytes=2 * MAX_PAYLOAD_BYTES)
    table = TrackTable()
    for op in ops:
        if op[0] == "push":
            _, src, k, size = op
            q.push(b"\x00" * size, PB, f"seaguide/tracks/{src}/k{k}", 0.0)
        else:
            q.drain(table, 1.0, max_items=op[1])
        assert len(q) <= maxlen and q.queued_bytes <= 2 * MAX_PAYLOAD_BYTES
        by_source = q.queued_by_source()
        assert sum(by_source.values()) == len(q) and all(n > 0 for n in by_source.values())
        assert q.pushed == q.drained + len(q) + q.superseded + q.dropped_overflow + q.dropped_too_large
    while q.drain(table, 1.0):
        pass
    assert q.queued_bytes == 0 and len(q) == 0
    counts = table.counts
    lost = counts["superseded"] + counts["queue_overflow"] + counts["too_large"]
    assert table.received + lost == q.pushed
