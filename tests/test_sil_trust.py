"""sil-vessel with signing on trusts only signed frames: an allow-listed unsigned frame (a
HEARTBEAT from a ground station that cannot sign, or a forger; an unsigned arm command) is never
handled, and it neither makes nor keeps a controller link live - the lockstep start does not
happen on it - while a signed HEARTBEAT does start it. An unsigned watcher still receives the
telemetry (the allow-list's purpose: read-only). Without signing, the same unsigned frames are
handled and start the run (the other side).

A real udpin endpoint on loopback and the real I/O loop (:func:`sil_vessel.main.run_loop`, in
lockstep) in a thread; every wait is bounded and judged on steps, datagrams and counters.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from guidance_service.mavlink.dialect import mavlink, message_id
from guidance_service.mavlink.endpoint import MavlinkEndpoint
from sil_vessel.clock import Lockstep, Pacer
from sil_vessel.config import config_from_mapping
from sil_vessel.core import SilCore
from sil_vessel.harness.procs import free_port
from sil_vessel.main import LinkTrust, RunStats, run_loop

pytestmark = pytest.mark.timeout(60)

KEY = bytes.fromhex("cd" * 32)
PEER_TIMEOUT_S = 1.0
ALLOWED = frozenset({message_id("HEARTBEAT"), message_id("COMMAND_LONG")})


def gcs(key: bytes | None = None) -> mavlink.MAVLink:
    """A ground station's MAVLink encoder (sysid 255), signing with ``key`` when given."""
    mv = mavlink.MAVLink(None, 255, 190)
    if key is not None:
        mv.signing.secret_key = key
        mv.signing.sign_outgoing = True
        mv.signing.link_id = 3
        mv.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    return mv


def heartbeat(mv: mavlink.MAVLink) -> bytes:
    return bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mv))


def arm(mv: mavlink.MAVLink) -> bytes:
    return bytes(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mv))


@contextmanager
def vessel(key: bytes | None) -> Iterator[tuple[SilCore, int, dict]]:
    """A SilCore behind one udpin endpoint (HEARTBEAT and COMMAND_LONG allow-listed unsigned when
    ``key``), its loop in lockstep on that link in a thread (speedup max, 20 ms answer timeout);
    yields (core, port, result)."""
    port = free_port()
    ids = ALLOWED if key else frozenset()
    ep = MavlinkEndpoint.open(0, f"udpin:127.0.0.1:{port}", 1, 1, key, ids, peer_timeout_s=PEER_TIMEOUT_S)
    core = SilCore(config_from_mapping({}))
    stop = threading.Event()
    result: dict = {}

    def loop() -> None:
        lockstep = Lockstep(0, 0.02)
        result["stats"] = run_loop(core, [ep], Pacer(core.dt_s, math.inf), None, 0, stop, lockstep)

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    try:
        yield core, port, result
    finally:
        stop.set()
        th.join(10.0)
        ep.close()


def feed_and_count(sock: socket.socket, port: int, frames, seconds: float) -> int:
    """Send ``frames()`` every 0.1 s for ``seconds`` of wall time; the datagrams received meanwhile."""
    got = 0
    end = time.monotonic() + seconds
    sock.settimeout(0.02)
    while time.monotonic() < end:
        for f in frames():
            sock.sendto(f, ("127.0.0.1", port))
        t_next = time.monotonic() + 0.1
        while time.monotonic() < t_next:
            try:
                sock.recv(65535)
                got += 1
            except TimeoutError:
                pass
    return got


def test_with_signing_unsigned_frames_are_never_handled_and_never_start_the_run():
    forger, legit = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    plain = gcs()
    try:
        with vessel(KEY) as (core, port, result):
            # unsigned HEARTBEATs and an unsigned arm (both allow-listed): no start, no arm
            feed_and_count(forger, port, lambda: [heartbeat(plain), arm(plain)], 1.5)
            assert core.step_index == 0 and not core.ap.armed
            # one signed HEARTBEAT: the controller link is live, the run starts
            signed = gcs(KEY)
            got = feed_and_count(legit, port, lambda: [heartbeat(signed)], 1.0)
            assert core.step_index > 100 and got > 5
            # the unsigned sender may watch (telemetry to every peer), never command
            assert feed_and_count(forger, port, lambda: [arm(plain)], 0.5) > 0
            assert not core.ap.armed
        stats: RunStats = result["stats"]
        assert stats.untrusted_ignored >= 20  # every unsigned frame counted, none handled
    finally:
        forger.close()
        legit.close()


def test_without_signing_the_same_frames_are_handled_and_start_the_run():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    plain = gcs()
    try:
        with vessel(None) as (core, port, result):
            assert feed_and_count(sock, port, lambda: [heartbeat(plain)], 1.0) > 5
            assert core.step_index > 100
            feed_and_count(sock, port, lambda: [arm(plain)], 0.5)
            assert core.ap.armed
        assert result["stats"].untrusted_ignored == 0
    finally:
        sock.close()


class _Ep:
    def __init__(self, signed: bool, has_peer: bool = True) -> None:
        self.verifier = object() if signed else None
        self.has_peer = has_peer
        self.peer_timeout_s = 2.0


class _Rx:
    def __init__(self, link: int, trusted: bool) -> None:
        self.link, self.trusted = link, trusted


def test_link_trust_counts_only_trusted_frames_within_the_peer_timeout():
    trust = LinkTrust([_Ep(True), _Ep(False), _Ep(True, has_peer=False)])
    assert trust.live(0.0) == [False, True, False]
    trust.saw([_Rx(0, False), _Rx(2, True)], 10.0)
    assert trust.live(10.0) == [False, True, False]  # untrusted: no; no peer: no
    trust.saw([_Rx(0, True)], 11.0)
    assert trust.live(12.9) == [True, True, False]
    assert trust.live(13.1) == [False, True, False]  # 2.1 s after its last trusted frame
