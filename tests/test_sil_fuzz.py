"""The SIL fuzz tier: hostile MAVLink through sil-vessel's real receive, parse and handle path.

A real endpoint (``udpin`` on loopback) and the real I/O loop (:func:`sil_vessel.main.run_loop`,
unpaced) run in a thread; this test sends datagrams to it. Frames are built for every message
type of pymavlink's ardupilotmega dialect (the SIL's parser decodes all of them), most often for
the ones the SIL handles, with random and extreme field values: NaN, +-inf, +-FLT_MAX, denormals,
integer limits, non-UTF-8 and unterminated text, target ids of other systems, commands the SIL
serves with absurd parameters; and junk: random bytes, truncated frames, flipped CRC bytes.

Bounded by count (:data:`FRAMES`) and time (:data:`TIME_LIMIT_S`), seeded (``SEAGUIDE_FUZZ_SEED``
to vary it). It asserts that no exception escaped (the loop thread is alive, the core's
``internal_errors`` and the loop's ``send_errors`` are 0), that the simulation kept stepping
and still obeys a valid command afterwards, and it prints frames tried and rejections by reason.
"""

from __future__ import annotations

import math
import os
import random
import socket
import struct
import threading
import time
from typing import Any

import pytest

from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.endpoint import open_endpoints
from sil_vessel.clock import Pacer
from sil_vessel.config import config_from_mapping
from sil_vessel.core import SilCore
from sil_vessel.main import RunStats, run_loop

pytestmark = pytest.mark.timeout(240)

FRAMES = 100_000
TIME_LIMIT_S = 90.0
#: bytes sent but not yet read by the endpoint, at most (well below any SO_RCVBUF: no loopback drops)
MAX_IN_FLIGHT_B = 32 * 1024
SEED = int(os.environ.get("SEAGUIDE_FUZZ_SEED", "20261222"))

#: message types the SIL acts on (the rest are decoded and counted unsupported/ignored)
HANDLED = (
    "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT", "MANUAL_CONTROL", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ",
    "PARAM_SET", "REQUEST_DATA_STREAM", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK",
    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ITEM_REACHED", "HEARTBEAT", "TIMESYNC",
    "SYSTEM_TIME", "RADIO_STATUS",
)  # fmt: skip
COMMANDS = (400, 176, 20, 192, 300, 510, 511, 512, 520, 410, 224, 16, 21, 183, 246, 0, 65535)
PARAM_NAMES = (
    b"FS_TIMEOUT", b"WP_RADIUS", b"PSC_POS_P", b"PSC_VEL_P", b"ATC_STR_ANG_P", b"SIL_SK_RATE_P",
    b"SIL_SK_SPD_MAX", b"SIL_SK_YRATE_MAX", b"SIL_SP_SPD_MAX", b"SYSID_THISMAV", b"\xff\xfeBAD",
    b"FS_TIMEOUT_AND_MORE", b"",
)  # fmt: skip
FLT_MAX = 3.4028234663852886e38
FLOATS = (
    math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, FLT_MAX, -FLT_MAX, 1e-45, 2.0**31, -(2.0**31),
    2.0**32, 1e12, 3e38, 0.5, 15.0, 10.0, 4.0, 1e-7,
)  # fmt: skip
INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255),
}  # fmt: skip
TEXTS = (b"\xff\xfe\xfd", b"\xc3\x28", b"12\xb0C", b"A" * 60, b"", b"\x00\x00", "12°C".encode())


def _int_value(rng: random.Random, t: str, name: str) -> int:
    lo, hi = INT_RANGES[t]
    if name in ("target_system", "target", "target_component"):
        return rng.choice((1, 1, 1, 0, 2, 255, rng.randint(lo, hi)))
    if name == "command":
        return rng.choice(COMMANDS)
    if name in ("seq", "count", "param_index", "start_stop"):
        return rng.choice((0, 1, 2, 3, -1 if lo < 0 else 0, hi, rng.randint(lo, hi)))
    if name in ("base_mode",):
        return rng.choice((1, 0, 129, hi))
    if name in ("custom_mode",):
        return rng.choice((0, 4, 10, 11, 15, 3, hi))
    if name in ("coordinate_frame", "frame"):
        return rng.choice((0, 1, 3, 5, 6, 11, 2, hi))
    if name in ("param_type",):
        return rng.choice((9, 6, 4, 1, 0, hi))
    if name in ("type_mask",):
        masks = (0b1101_1111_1100, 0b1101_1100_0111, 0b1001_1111_1111, 0, 0xFFFF)
        return rng.choice((*masks, rng.randint(lo, hi)))
    if name in ("lat_int", "lon_int", "x", "y") and t == "int32_t":
        return rng.choice((634400000, 104000000, 0, lo, hi, 91 * 10**7, rng.randint(lo, hi)))
    return rng.choice((lo, hi, 0, 1, lo + 1, hi - 1, rng.randint(lo, hi)))


def _float_value(rng: random.Random, t: str) -> float:
    if rng.random() < 0.7:
        return rng.choice(FLOATS)
    v = rng.uniform(-1e6, 1e6) if rng.random() < 0.5 else rng.uniform(-20.0, 20.0)
    return v if t == "double" else struct.unpack("<f", struct.pack("<f", v))[0]


def _field_value(rng: random.Random, cls: Any, i: int) -> Any:
    name = cls.fieldnames[i]
    t = cls.fieldtypes[i]
    n = cls.array_lengths[cls.orders[i]]
    if t == "char":
        if name == "param_id":
            return rng.choice(PARAM_NAMES)[:n]
        return (rng.choice(TEXTS) if rng.random() < 0.6 else rng.randbytes(rng.randint(0, n)))[:n]
    if t in ("float", "double"):
        return [_float_value(rng, t) for _ in range(n)] if n else _float_value(rng, t)
    if n:
        return [_int_value(rng, t, name) for _ in range(n)]
    return _int_value(rng, t, name)


def _message(rng: random.Random, cls: Any) -> Any:
    return cls(*[_field_value(rng, cls, i) for i in range(len(cls.fieldnames))])


class FrameSource:
    """Seeded frames: valid MAVLink 2 frames of fuzzed messages, and junk, with a tally by kind."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.classes = [c for c in mavlink.mavlink_map.values() if c.fieldnames is not None]
        by_name = {c.msgname: c for c in self.classes}
        self.handled = [by_name[n] for n in HANDLED]
        self.senders = [mavlink.MAVLink(None, s, c) for s, c in ((255, 190), (1, 1), (7, 158), (255, 0))]
        for m in self.senders:
            m.robust_parsing = True
        self.kinds = {"message": 0, "junk": 0, "truncated": 0, "bad_crc": 0, "unpackable": 0}
        self.types: set[str] = set()  # message types sent as well-formed frames

    def next(self) -> bytes:
        rng = self.rng
        r = rng.random()
        if r < 0.03:
            self.kinds["junk"] += 1
            return rng.randbytes(rng.randint(1, 300))
        cls = rng.choice(self.handled) if rng.random() < 0.8 else rng.choice(self.classes)
        msg = _message(rng, cls)
        try:
            buf = bytearray(msg.pack(rng.choice(self.senders)))
        except (struct.error, TypeError, ValueError, OverflowError):
            self.kinds["unpackable"] += 1  # a value the wire cannot carry: never reaches the SIL
            return b""
        if r < 0.06:
            self.kinds["truncated"] += 1
            return bytes(buf[: rng.randint(1, max(1, len(buf) - 1))])
        if r < 0.09:
            self.kinds["bad_crc"] += 1
            buf[-1] ^= 0x5A
            return bytes(buf)
        self.kinds["message"] += 1
        self.types.add(cls.msgname)
        return bytes(buf)


def test_fuzzed_frames_never_stop_the_sil_and_every_rejection_is_counted(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    cfg = config_from_mapping({"mavlink": {"endpoints": [f"udpin:127.0.0.1:{port}"]}})
    endpoints = open_endpoints(cfg.mavlink.endpoints, 1, 1, None, (), 1 << 22)
    ep = endpoints[0]
    core = SilCore(cfg, n_links=1)
    stop = threading.Event()
    result: dict[str, Any] = {}

    def loop() -> None:
        try:
            result["stats"] = run_loop(core, endpoints, Pacer(core.dt_s, math.inf), None, 0, stop)
        except BaseException as exc:  # an escape: recorded and asserted below
            result["error"] = exc

    thread = threading.Thread(target=loop, daemon=True)
    src = FrameSource(SEED)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 16)  # the vessel's replies: dropped
    sent = bytes_sent = 0
    t0 = time.monotonic()
    thread.start()
    try:
        while sent < FRAMES and time.monotonic() - t0 < TIME_LIMIT_S and thread.is_alive():
            data = src.next()
            if not data:
                continue
            tx.sendto(data, ("127.0.0.1", port))
            sent += 1
            bytes_sent += len(data)
            if sent % 64 == 0:  # do not outrun the loop (loopback drops what the buffer cannot hold)
                deadline = time.monotonic() + 5.0
                while ep.counters.bytes_in < bytes_sent - MAX_IN_FLIGHT_B and time.monotonic() < deadline:
                    time.sleep(0.001)
        elapsed = time.monotonic() - t0
        steps_after_fuzz = core.step_index
        # the vessel still obeys a valid command: arm, then DO_SET_MODE HOLD
        good = mavlink.MAVLink(None, 255, 190)
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not (core.ap.armed and int(core.ap.mode) == 4):
            for cmd, p1, p2 in ((400, 1.0, 0.0), (176, 1.0, 4.0)):
                msg = mavlink.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0)
                tx.sendto(msg.pack(good), ("127.0.0.1", port))
            time.sleep(0.05)
    finally:
        stop.set()
        thread.join(30.0)
        tx.close()
        for e in endpoints:
            e.close()

    assert "error" not in result, f"escaped the loop: {result.get('error')!r}"
    assert not thread.is_alive()
    stats: RunStats = result["stats"]
    c = ep.counters
    counts = core.counts()
    report = {
        "seed": SEED,
        "frames_sent": sent,
        "by_kind": src.kinds,
        "types": f"{len(src.types)}/{len(src.classes)}",
        "seconds": round(elapsed, 1),
        "frames_decoded": c.frames,
        "bad_data": c.bad_data,
        "unknown": c.unknown,
        "rejected": counts,
        "param_rejected": core.params.counters.rejected,
        "param_unknown": core.params.counters.unknown,
        "mission_rejected": core.mission.rejected,
        "internal_errors": core.internal_errors,
        "send_errors": stats.send_errors,
        "steps": stats.steps,
    }
    with capsys.disabled():
        print(f"\nSIL fuzz: {report}")
    assert sent >= FRAMES, f"only {sent} frames within {TIME_LIMIT_S} s"
    assert src.types == {c.msgname for c in src.classes}  # every message type of the dialect
    assert core.internal_errors == 0
    assert stats.send_errors == 0
    assert c.frames > 0.95 * src.kinds["message"]  # (almost) every datagram arrived and decoded
    assert counts["REJ_MALF"] > 0 and counts["IGN_TARGET"] > 0 and counts["REJ_UNSUP"] > 0
    assert c.bad_data > 0  # junk and broken CRCs counted as bad frames
    assert stats.steps > steps_after_fuzz > 0  # kept stepping during and after the fuzz
    assert core.ap.armed and int(core.ap.mode) == 4
    s = core.state
    assert all(math.isfinite(v) for v in (s.north_m, s.east_m, s.heading_rad, s.surge_mps, s.sway_mps))
