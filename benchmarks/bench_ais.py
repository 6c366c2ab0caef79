"""ais-bridge core: sentences per second through decode + merge (issue 13: >= 20,000 sentences/s),
side by side with pyais' bare decode of the same lines.

The corpus is the real sample of tests/data/ais (pyais' test data: class A and B position reports,
empty sentences, unfinished multi-sentence messages, corrupted lines), fed line by line; figures
are per sentence. ``feed_many`` is the bridge's path (batches of 64 lines, positions converted to
north/east through ``--origin`` in one vectorised call); ``+ Track encode`` adds what publishing
costs besides the Zenoh put.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import pyais

from benchmarks.harness import Case
from guidance_service.ais.merge import BridgeCore
from guidance_service.ais.publish import track_message
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.wire.codec import encode_track

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "ais"
LINES = [
    ln.strip()
    for name in ("nmea_data_sample.txt", "ais_test_messages.txt")
    for ln in (DATA / name).read_bytes().splitlines()
    if ln.strip()
]
N = len(LINES)
BARE = "pyais.decode (bare, no checksum)"
#: 20,000 sentences/s
TARGET_US = 50.0


def cases() -> list[Case]:
    core = BridgeCore(origin=GeodeticOrigin(63.44, 10.40, 0.0))
    t0 = time.time()

    items = [(ln, t0, i * 1e-3) for i, ln in enumerate(LINES)]
    batches = [items[i : i + 64] for i in range(0, N, 64)]  # what the bridge drains at a time
    plain = BridgeCore()

    def bridge() -> None:
        for b in batches:
            core.feed_many(b)

    def bridge_no_origin() -> None:
        feed = plain.feed
        for i, ln in enumerate(LINES):
            feed(ln, t0, i * 1e-3)

    def bridge_and_encode() -> None:
        for b in batches:
            for r in core.feed_many(b):
                encode_track(track_message(r))

    def pyais_bare() -> None:
        decode = pyais.decode
        for ln in LINES:
            with contextlib.suppress(Exception):  # empty payloads, fragments, junk lines
                decode(ln)

    kw = {"number": 20, "repeat": 9, "unit_scale": float(N)}
    return [
        Case(BARE, pyais_bare, **kw),
        Case("decode + merge, feed, no origin", bridge_no_origin, target_us=TARGET_US, baseline=BARE, **kw),
        Case("decode + merge + north/east, feed_many", bridge, target_us=TARGET_US, baseline=BARE, **kw),
        Case("... + Track encode", bridge_and_encode, target_us=TARGET_US, **kw),
    ]
