"""The NMEA sources of ais-bridge on loopback and a pseudo-terminal (UDP, TCP with reconnection,
serial, file replay) and the bridge run in-process from a file to a Zenoh subscriber."""

from __future__ import annotations

import io
import json
import os
import socket
import threading
import time
from pathlib import Path

import pytest

from guidance_service.ais.sources import LineQueue, Source, parse_source
from guidance_service.cli.ais_bridge import AisBridgeConfig, run
from guidance_service.params.schema import from_mapping
from guidance_service.recording.__main__ import describe
from guidance_service.wire.codec import decode_track

DATA = Path(__file__).parent / "data" / "ais"
A = b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23"
B = b"!AIVDM,1,1,,A,133sVfPP00PD>hRMDH@jNOvN20S8,0*7F"


def _wait(pred, timeout_s: float = 10.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def _lines(q: LineQueue, n: int) -> list[bytes]:
    got: list[bytes] = []
    _wait(lambda: len(got.extend(x[0] for x in q.get_all(0.05)) or got) >= n)
    return got


def test_udp_binds_port_0_and_splits_datagrams_into_lines():
    q = LineQueue()
    src = Source(parse_source("udp:127.0.0.1:0"), q)
    src.start()
    try:
        host, port = src.address.rsplit(":", 1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(A + b"\r\n" + B + b"\r\n", (host, int(port)))
            s.sendto(A, (host, int(port)))  # no line end: a datagram is a line
        assert _lines(q, 3) == [A, B, A]
    finally:
        src.stop()


def test_tcp_reconnects_after_the_server_closes():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve() -> None:
        for payload in (A + b"\n" + B[:20], B[20:] + b"\n"):  # a line split across two connections
            conn, _ = server.accept()
            conn.sendall(payload)
            conn.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    q = LineQueue()
    src = Source(parse_source(f"tcp:127.0.0.1:{port}"), q)
    src.start()
    try:
        # the unfinished tail of a closed connection is dropped, not glued to the next connection's
        # first line (which arrives as the broken half it is, for the core to reject)
        assert _lines(q, 2) == [A, B[20:]] and src.connects >= 2
    finally:
        src.stop()
        server.close()


def test_tcp_without_a_server_keeps_retrying_and_counts_the_errors():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    src = Source(parse_source(f"tcp:127.0.0.1:{port}"), LineQueue())
    src.start()
    try:
        assert _wait(lambda: src.errors >= 2, 5.0) and "connect" in src.last_error and not src.done.is_set()
    finally:
        src.stop()


def test_serial_reads_a_pseudo_terminal():
    pytest.importorskip("serial")
    master, slave = os.openpty()
    q = LineQueue()
    src = Source(parse_source(f"serial:{os.ttyname(slave)},38400"), q)
    src.start()
    try:
        os.write(master, A + b"\r\n" + B + b"\r\n")
        assert _lines(q, 2) == [A, B]
    finally:
        src.stop()
        os.close(master)
        os.close(slave)


def test_file_replay_at_recorded_pace_waits_for_the_tag_block_time(tmp_path):
    f = tmp_path / "rec.nmea"
    f.write_bytes(b"\\c:1000*00\\" + A + b"\n" + b"\\c:1100*00\\" + B + b"\n")
    q = LineQueue()
    src = Source(parse_source(f"file:{f}"), q, pace="recorded")
    src.start()
    try:
        assert _lines(q, 1)[0].endswith(A)
        assert not src.done.is_set() and len(q) == 0  # the second line is due 100 s later
    finally:
        src.stop()
    src = Source(parse_source(f"file:{f}"), q, pace="max")
    src.start()
    assert _wait(src.done.is_set) and len(_lines(q, 2)) == 2


def test_a_missing_file_fails_at_start(tmp_path):
    with pytest.raises(OSError, match="no such file"):
        Source(parse_source(f"file:{tmp_path / 'nope'}"), LineQueue()).start()


def test_the_bridge_replays_a_file_to_zenoh_and_records_it(tmp_path):
    zenoh = pytest.importorskip("zenoh")
    from guidance_service.bus.session import open_session

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    listener = open_session("peer", [ep], [])
    got: dict[str, bytes] = {}
    sub = listener.declare_subscriber(
        "seaguide/tracks/ais/*", lambda s: got.__setitem__(str(s.key_expr), s.payload.to_bytes())
    )
    try:
        cfg = from_mapping(
            AisBridgeConfig,
            {"sources": [f"file:{DATA / 'ais_test_messages.txt'}"], "status_interval_s": 0.0,
             "record_mcap": str(tmp_path / "b.mcap"), "zenoh": {"connect": [ep]}},
        )  # fmt: skip
        out, err = io.StringIO(), io.StringIO()
        time.sleep(0.5)  # let the bridge's session find the listener before the file is read
        assert run(cfg, threading.Event(), out, err) == 0  # ends with the file
        assert out.getvalue().startswith("ready: file=")
        summary = json.loads(err.getvalue().rsplit("summary ", 1)[1])
        assert (summary["published"], summary["rejected"]["bad_checksum"]) == (6, 0)
        assert _wait(lambda: len(got) >= 5, 5.0)
        for key, payload in got.items():
            t = decode_track(payload)
            assert key.endswith(f"{t.mmsi:09d}") and t.source == "ais"
        assert "seaguide.v1.Track" in describe(str(tmp_path / "b.mcap"))
    finally:
        sub.undeclare()
        listener.close()
    del zenoh


def test_serial_without_pyserial_is_a_clear_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    with pytest.raises(ValueError, match="needs pyserial"):
        Source(parse_source("serial:/dev/ttyUSB0,38400"), LineQueue()).start()


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_a_redrawn_status_line_and_a_bad_recording_path_exits_1(tmp_path):
    pytest.importorskip("zenoh")
    f = tmp_path / "x.nmea"
    f.write_bytes(A + b"\n" + A[:-1] + b"0\n" + b"\n".join([B] * 20) + b"\n")

    def cfg(**kw):
        base = {"sources": [f"file:{f}"], "zenoh": {"mode": "peer", "connect": []}}
        return from_mapping(AisBridgeConfig, base | kw)

    err = _Tty()
    assert run(cfg(), threading.Event(), io.StringIO(), err) == 0
    text = err.getvalue()
    assert text.startswith("\rsentences=")  # drawn over itself with a carriage return
    summary = json.loads(text.rsplit("summary ", 1)[1])
    assert (summary["sentences"], summary["published"], summary["rejected"]["bad_checksum"]) == (22, 21, 1)
    bad = io.StringIO()
    assert (
        run(cfg(record_mcap=str(tmp_path / "no" / "dir" / "x.mcap")), threading.Event(), io.StringIO(), bad)
        == 1
    )
    assert "cannot write" in bad.getvalue()
