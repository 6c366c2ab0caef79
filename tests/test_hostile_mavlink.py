"""Hostile MAVLink input to the daemon's vessel link: one frame never stops the loop.

Frames are packed by a vessel-side pymavlink instance and go through the link's real
parse-and-accept path (:meth:`MavlinkEndpoint.parse_datagram`) and :meth:`VesselLink.handle`;
the socket parts use loopback UDP.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import time
from pathlib import Path

import pytest

from guidance_service.daemon.config import load_config, resolve
from guidance_service.daemon.loop import _thrust
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.endpoint import MavlinkEndpoint, open_endpoints
from guidance_service.mavlink.inbound import statustext_text
from guidance_service.mavlink.signing import key_file_problem
from guidance_service.mavlink.vessel_link import VesselLink

KEY_HEX = "ab" * 32


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_link(tmp_path: Path | None = None, **mav) -> VesselLink:
    over = {"mavlink.url": f"udpout:127.0.0.1:{_free_port()}"}
    over.update({f"mavlink.{k}": v for k, v in mav.items()})
    return VesselLink(resolve(load_config(None, over)))


def vessel(key: bytes | None = None) -> mavlink.MAVLink:
    mv = mavlink.MAVLink(None, 1, 1)
    if key is not None:
        mv.signing.secret_key = key
        mv.signing.sign_outgoing = True
        mv.signing.link_id = 0
        mv.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    return mv


def feed(link: VesselLink, *msgs, mv=None, wall: float = 100.0) -> list:
    mv = mv or vessel()
    notes: list = []
    for m in msgs:
        rx: list = []
        link.endpoint.parse_datagram(bytes(m.pack(mv)), rx)
        for r in rx:
            link.handle(r, wall, notes)
    return notes


def heartbeat(mode: int = 10, armed: bool = True):
    return mavlink.MAVLink_heartbeat_message(10, 3, 128 if armed else 0, mode, 3, 3)


@pytest.fixture
def link():
    lk = make_link()
    yield lk
    lk.close()


def test_statustext_with_a_degree_sign_is_decoded_and_the_link_keeps_going(link):
    feed(link, heartbeat())
    notes = feed(link, mavlink.MAVLink_statustext_message(6, "water 12°C".encode()))
    assert link.statustexts[-1] == "water 12°C"
    assert [n.fields["text"] for n in notes if n.name == "vessel_text"] == ["water 12°C"]
    notes = feed(link, mavlink.MAVLink_statustext_message(6, b"\xff\xfebad"))
    assert link.statustexts[-1] == "\ufffd\ufffdbad"
    assert link.dropped["handler_error"] == 0


def test_statustext_text_reads_the_raw_bytes_not_pymavlinks_ascii():
    mv = vessel()
    m = mavlink.MAVLink_statustext_message(6, "Ünïcode".encode())
    m.pack(mv)
    assert statustext_text(m) == "Ünïcode"


@pytest.mark.parametrize(
    ("msg", "field"),
    [
        (mavlink.MAVLink_home_position_message(0, 0, 0, math.nan, 0, 0, [1, 0, 0, 0], 0, 0, 0), "x"),
        (mavlink.MAVLink_home_position_message(0, 0, 0, 0, math.inf, 0, [1, 0, 0, 0], 0, 0, 0), "y"),
        (mavlink.MAVLink_home_position_message(95 * 10**7, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), "latitude"),
        (mavlink.MAVLink_gps_global_origin_message(91 * 10**7, 0, 0), "latitude"),
        (mavlink.MAVLink_gps_global_origin_message(0, -181 * 10**7, 0), "longitude"),
        (mavlink.MAVLink_attitude_message(1000, 0, 0, 0.5, 0, 0, 3e38), "yawspeed"),
        (mavlink.MAVLink_attitude_message(1000, 0, 0, math.nan, 0, 0, 0), "yaw"),
        (mavlink.MAVLink_local_position_ned_message(1000, 1e30, 0, 0, 0, 0, 0), "x"),
        (mavlink.MAVLink_local_position_ned_message(1000, 0, 0, 0, 3e38, 0, 0), "vx"),
        (mavlink.MAVLink_global_position_int_message(1000, 0, 0, 0, 0, 0, 0, 0, 40000), "hdg"),
    ],
)
def test_a_field_out_of_range_drops_the_frame_counted_and_noted(link, msg, field):
    feed(link, heartbeat())
    origin = link.origin
    notes = feed(link, msg)
    assert link.dropped["bad_field"] == 1
    assert link.rejected_by_reason()["bad_field"] == 1
    (note,) = [n for n in notes if n.name == "mavlink_rejected"]
    assert note.fields["reason"] == "bad_field" and f".{field}=" in note.fields["detail"]
    assert link.origin == origin  # nothing adopted
    assert link.poses.attitude is None and link.pose is None


def test_rejection_notes_are_rate_limited_but_every_frame_is_counted(link):
    feed(link, heartbeat())
    bad = mavlink.MAVLink_gps_global_origin_message(91 * 10**7, 0, 0)
    notes = feed(link, *[bad] * 50, wall=100.0)
    assert link.dropped["bad_field"] == 50
    assert len([n for n in notes if n.name == "mavlink_rejected"]) == 1
    notes = feed(link, bad, wall=101.5)
    (note,) = [n for n in notes if n.name == "mavlink_rejected"]
    assert note.fields["suppressed"] == 49


def test_a_handler_exception_is_counted_never_raised(link, monkeypatch):
    feed(link, heartbeat())

    def boom(*_a, **_k):
        raise ZeroDivisionError("inside a handler")

    monkeypatch.setattr(type(link.poses), "on_attitude", boom)
    notes = feed(link, mavlink.MAVLink_attitude_message(1000, 0, 0, 0.1, 0, 0, 0.1))
    assert link.dropped["handler_error"] == 1
    assert any("ZeroDivisionError" in n.fields.get("detail", "") for n in notes)


def test_valid_telemetry_still_makes_a_pose(link):
    feed(link, heartbeat())
    feed(
        link,
        mavlink.MAVLink_attitude_message(1000, 0, 0, 0.5, 0, 0, 0.1),
        mavlink.MAVLink_local_position_ned_message(1000, 3.0, 4.0, 0, 1.0, 0, 0),
    )
    assert link.pose is not None and link.pose.state.north_m == pytest.approx(3.0)
    assert sum(link.dropped.values()) == 0


def test_nan_thrust_is_zero_and_saturated_not_an_exception():
    th = _thrust((math.nan, 1.0, -math.inf), (10.0, 10.0, 10.0))
    assert (th.x, th.y, th.r) == (0, 100, 0)
    assert th.saturated


# ---- signing -----------------------------------------------------------------------------


def test_signing_default_allows_only_radio_status_unsigned():
    cfg = resolve(load_config(None))
    assert cfg.mavlink.signing_allow_unsigned == ("RADIO_STATUS",)


def test_an_unsigned_heartbeat_allowed_by_config_is_never_trusted_for_mode_arm_or_link(tmp_path):
    key = tmp_path / "key"
    key.write_text(KEY_HEX)
    key.chmod(0o600)
    link = make_link(signing_key_file=str(key), signing_allow_unsigned=["HEARTBEAT", "RADIO_STATUS"])
    try:
        feed(link, heartbeat(mode=4, armed=False), mv=vessel(bytes.fromhex(KEY_HEX)))
        assert link.heard and link.custom_mode == 4 and not link.armed
        rx_wall = link.last_rx_wall
        feed(link, heartbeat(mode=10, armed=True), wall=200.0)  # forged, unsigned
        assert link.custom_mode == 4 and not link.armed
        assert link.last_rx_wall == rx_wall
        assert link.dropped["unsigned_ignored"] == 1
    finally:
        link.close()


def test_one_replay_state_across_the_endpoints_of_a_process():
    key = bytes.fromhex(KEY_HEX)
    eps = open_endpoints(
        (f"udpin:127.0.0.1:{_free_port()}", f"udpin:127.0.0.1:{_free_port()}"),
        1, 1, key, ("RADIO_STATUS",), 65536,
    )  # fmt: skip
    try:
        assert eps[0].verifier is eps[1].verifier
        frame = bytes(heartbeat().pack(vessel(key)))
        rx: list = []
        assert eps[0].parse_datagram(frame, rx)
        assert not eps[1].parse_datagram(frame, rx)  # the same frame replayed on the other endpoint
        assert eps[1].counters.signature == 1 and len(rx) == 1
    finally:
        for ep in eps:
            ep.close()


def test_a_group_or_world_readable_key_file_is_warned_about(tmp_path):
    key = tmp_path / "key"
    key.write_text(KEY_HEX)
    key.chmod(0o644)
    assert "0644" in key_file_problem(key)
    key.chmod(0o600)
    assert key_file_problem(key) is None
    key.chmod(0o644)
    link = make_link(signing_key_file=str(key))
    try:
        assert link.key_file_warning is not None
    finally:
        link.close()


# ---- sockets -----------------------------------------------------------------------------


def test_udpout_is_bound_to_the_peers_route_and_drops_frames_from_other_addresses(link):
    sock = link.endpoint.conn.port
    assert sock.getsockname()[0] == "127.0.0.1"
    peer_port = link.endpoint.peer[1]
    mv = vessel()
    frame = bytes(heartbeat().pack(mv))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rogue:
        rogue.sendto(frame, sock.getsockname())
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:  # the connected socket never delivers the rogue's frame
            link.wait(0.05)
            link.poll(time.monotonic())
    assert not link.heard and link.frames_in == 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as real:
        real.bind(("127.0.0.1", peer_port))
        real.sendto(frame, sock.getsockname())
        deadline = time.monotonic() + 2.0
        while not link.heard and time.monotonic() < deadline:
            link.wait(0.05)
            link.poll(time.monotonic())
    assert link.heard


def test_udpin_caps_its_peers_and_forgets_silent_ones():
    port = _free_port()
    ep = MavlinkEndpoint.open(0, f"udpin:127.0.0.1:{port}", 1, 1, max_peers=3, peer_timeout_s=0.3)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(6)]
    try:
        frame = bytes(heartbeat().pack(vessel()))
        for s in socks:
            s.sendto(frame, ("127.0.0.1", port))
        rx: list = []
        deadline = time.monotonic() + 2.0
        while ep.counters.frames < 6 and time.monotonic() < deadline:
            time.sleep(0.02)
            ep.poll(rx)
        assert len(ep.conn.clients) == 3 and ep.counters.peer_cap == 3
        time.sleep(0.4)
        socks[5].sendto(frame, ("127.0.0.1", port))
        deadline = time.monotonic() + 2.0
        while ep.counters.frames < 7 and time.monotonic() < deadline:
            time.sleep(0.02)
            ep.poll(rx)
        assert ep.conn.clients == {("127.0.0.1", socks[5].getsockname()[1])}
        assert ep.counters.peers_expired == 3

    finally:
        for s in socks:
            s.close()
        ep.close()


def test_udpin_at_its_cap_makes_room_for_a_signed_peer_over_an_unsigned_one():
    key = bytes.fromhex(KEY_HEX)
    port = _free_port()
    ids = frozenset({0})  # HEARTBEAT allowed unsigned
    ep = MavlinkEndpoint.open(0, f"udpin:127.0.0.1:{port}", 1, 1, key, ids, max_peers=2)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
    try:
        rx: list = []
        for s in socks[:2]:
            s.sendto(bytes(heartbeat().pack(vessel())), ("127.0.0.1", port))
        deadline = time.monotonic() + 2.0
        while ep.counters.frames < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
            ep.poll(rx)
        assert len(ep.conn.clients) == 2
        socks[2].sendto(bytes(heartbeat().pack(vessel(key))), ("127.0.0.1", port))
        while ep.counters.frames < 3 and time.monotonic() < deadline + 2.0:
            time.sleep(0.02)
            ep.poll(rx)
        assert ("127.0.0.1", socks[2].getsockname()[1]) in ep.conn.clients
        assert len(ep.conn.clients) == 2 and ep.counters.peer_cap == 0
    finally:
        for s in socks:
            s.close()
        ep.close()


def test_the_example_key_file_mode_check_ignores_a_missing_file(tmp_path):
    assert key_file_problem(tmp_path / "nope") is None


# ---- the real daemon process over loopback UDP -------------------------------------------


def test_the_daemon_process_survives_hostile_vessel_frames_and_keeps_feeding_its_watchdog(tmp_path):
    import signal
    import subprocess
    import sys

    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify"))
    notify.settimeout(0.05)
    vessel_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vessel_sock.bind(("127.0.0.1", 0))
    vessel_sock.settimeout(0.05)
    port = vessel_sock.getsockname()[1]
    env = dict(os.environ, NOTIFY_SOCKET=str(tmp_path / "notify"), WATCHDOG_USEC="400000")
    cmd = [sys.executable, "-m", "guidance_service.daemon.main", "--config", "/dev/null",
           "--mavlink", f"udpout:127.0.0.1:{port}"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
    mv = vessel()
    hostile = [
        mavlink.MAVLink_statustext_message(6, "water 12°C".encode()),
        mavlink.MAVLink_statustext_message(4, b"\xff\xfe\x80"),
        mavlink.MAVLink_home_position_message(0, 0, 0, math.nan, 0, 0, [1, 0, 0, 0], 0, 0, 0),
        mavlink.MAVLink_gps_global_origin_message(91 * 10**7, 0, 0),
        mavlink.MAVLink_attitude_message(1000, 0, 0, 0.5, 0, 0, 3e38),
    ]
    states: list[bytes] = []
    try:
        daemon_addr = None
        deadline = time.monotonic() + 60.0  # planner kernels load from the cache first
        rounds = 0
        while time.monotonic() < deadline and rounds < 40:
            with contextlib.suppress(TimeoutError):
                states.append(notify.recv(64))
            with contextlib.suppress(TimeoutError):
                _data, daemon_addr = vessel_sock.recvfrom(4096)
            if daemon_addr is not None:
                rounds += 1
                for m in [heartbeat(), *hostile]:
                    vessel_sock.sendto(bytes(m.pack(mv)), daemon_addr)
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert rounds == 40
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=20.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        notify.close()
        vessel_sock.close()
    assert proc.returncode == 0, err
    assert "event=mavlink_rejected" in err and "reason=bad_field" in err
    assert 'text="water 12\\u00b0C"' in err  # logfmt quotes with JSON escapes
    assert states[0] == b"READY=1" and states.count(b"WATCHDOG=1") >= 2


def test_a_mission_item_beyond_the_local_frame_bound_is_skipped_not_a_target():
    from guidance_service.geodesy import GeodeticOrigin
    from guidance_service.mavlink.mission import item_point

    origin = GeodeticOrigin(63.4, 10.4, 0.0)
    far = mavlink.MAVLink_mission_item_message(1, 191, 1, 1, 16, 0, 1, 0, 0, 0, 0, 1e30, 5.0, 0.0)
    near = mavlink.MAVLink_mission_item_message(1, 191, 1, 1, 16, 0, 1, 0, 0, 0, 0, 12.0, 5.0, 0.0)
    assert item_point(far, origin) is None
    assert item_point(near, origin) == (12.0, 5.0)
