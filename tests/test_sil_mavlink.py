"""sil-vessel end to end: the vessel runs as a separate process, clients talk MAVLink 2 over loopback.

Every vessel is ``python -m sil_vessel`` on free ports, sped up (5-10x) so the tests stay short,
and is terminated by the fixture whatever happens. All waits are bounded. Times compared with
the failsafe timeout are *simulated* times read from the vessel's own messages (time_boot_ms).
"""

from __future__ import annotations

import math
import os
import select
import socket
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from sil_vessel.harness.procs import free_port

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from guidance_service.mavlink.dialect import mavlink

pytestmark = [pytest.mark.sil, pytest.mark.timeout(120)]

REPO = Path(__file__).resolve().parents[1]
POS_YAW = 0b1001_1111_1000  # use x, y, yaw
VEL_ONLY = 0b1101_1100_0111  # use vx, vy
KEY = bytes(range(32))


@dataclass
class Vessel:
    proc: subprocess.Popen
    port: int
    log: Path

    def output(self) -> str:
        return self.log.read_text() if self.log.exists() else ""


@pytest.fixture
def start_vessel(tmp_path: Path) -> Iterator[Callable[..., Vessel]]:
    started: list[tuple[subprocess.Popen, object]] = []

    def start(*extra: str, speedup: str = "5", config: str | None = None) -> Vessel:
        n = len(started)
        port = free_port()
        args = [
            sys.executable,
            "-m",
            "sil_vessel",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--speedup",
            speedup,
        ]
        if config is not None:
            path = tmp_path / f"vessel{n}.toml"
            path.write_text(config)
            args += ["--config", str(path)]
        args += list(extra)
        log = tmp_path / f"vessel{n}.log"
        fh = log.open("w")
        proc = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO)
        started.append((proc, fh))
        return Vessel(proc, port, log)

    yield start
    for proc, fh in started:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        fh.close()


class Client:
    """A ground station / companion on ``udpout`` to the vessel's ``udpin`` port."""

    def __init__(
        self,
        port: int,
        sysid: int = 255,
        compid: int = 190,
        key: bytes | None = None,
        link_id: int = 0,
        url: str | None = None,
    ):
        self.conn = mavutil.mavlink_connection(
            url or f"udpout:127.0.0.1:{port}",
            source_system=sysid,
            source_component=compid,
            dialect="ardupilotmega",
        )
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
        self.mav = self.conn.mav
        self.latest: dict[str, object] = {}
        self.seen: list[object] = []
        self.queue: deque = deque()  # received, not yet looked at by wait()

    def close(self) -> None:
        self.conn.close()

    def pump(self, timeout_s: float = 0.02) -> list:
        """Everything that arrives within ``timeout_s`` (at least one select)."""
        out = []
        deadline = time.monotonic() + timeout_s
        while True:
            m = self.conn.recv_msg()
            if m is not None:
                if m.get_type() != "BAD_DATA":
                    out.append(m)
                    self.latest[m.get_type()] = m
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            select.select([self.conn.port], [], [], remaining)
        self.seen.extend(out)
        self.queue.extend(out)
        return out

    def wait(self, pred: Callable, timeout_s: float, every: Callable | None = None, period_s: float = 0.04):
        """First message satisfying ``pred`` (None on timeout); calls ``every()`` each ``period_s``."""
        deadline = time.monotonic() + timeout_s
        next_tick = 0.0
        while time.monotonic() < deadline:
            now = time.monotonic()
            if every is not None and now >= next_tick:
                every()
                next_tick = now + period_s
            if not self.queue:
                self.pump(0.01)
            while self.queue:
                m = self.queue.popleft()
                if pred(m):
                    return m
        return None

    def wait_type(self, name: str, timeout_s: float = 5.0, pred: Callable = lambda m: True, **kw):
        return self.wait(lambda m: m.get_type() == name and pred(m), timeout_s, **kw)

    def connect(self, timeout_s: float = 20.0):
        hb = self.wait_type(
            "HEARTBEAT", timeout_s, every=lambda: self.mav.heartbeat_send(6, 8, 0, 0, 0), period_s=0.1
        )
        assert hb is not None, "no HEARTBEAT from the vessel"
        return hb

    def command(self, command: int, *params: float):
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.mav.command_long_send(1, 1, command, 0, *p)

    def command_ack(self, command: int, *params: float, timeout_s: float = 5.0):
        self.command(command, *params)
        return self.wait_type("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def setpoint(self, mask: int, x=0.0, y=0.0, vx=0.0, vy=0.0, yaw=0.0) -> None:
        self.mav.set_position_target_local_ned_send(0, 1, 1, 1, mask, x, y, 0, vx, vy, 0, 0, 0, 0, yaw, 0)

    def speed(self) -> float:
        m = self.latest["LOCAL_POSITION_NED"]
        return math.hypot(m.vx, m.vy)


@pytest.fixture
def clients() -> Iterator[Callable[..., Client]]:
    made: list[Client] = []

    def make(*args, **kwargs) -> Client:
        c = Client(*args, **kwargs)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


def arm_and_mode(c: Client, mode: int) -> None:
    ack = c.command_ack(400, 1.0)
    assert ack is not None and ack.result == 0
    ack = c.command_ack(176, 1.0, float(mode))
    assert ack is not None and ack.result == 0


# ------------------------------------------------------------------------------- GUIDED


def test_client_sees_heartbeat_arms_sets_guided_and_the_vessel_converges(start_vessel, clients):
    v = start_vessel(speedup="10", config="[autopilot]\nsetpoint_timeout_s = 5.0\n")
    c = clients(v.port)
    hb = c.connect()
    assert (hb.type, hb.autopilot, hb.custom_mode) == (11, 3, 0)
    assert hb.base_mode & 1 and not hb.base_mode & 128 and hb.system_status == 3
    arm_and_mode(c, 15)
    target = (2.0, -1.0)

    def near(m):
        return m.get_type() == "LOCAL_POSITION_NED" and math.hypot(m.x - target[0], m.y - target[1]) < 0.05

    got = c.wait(near, 30.0, every=lambda: c.setpoint(POS_YAW, *target, yaw=0.5))
    assert got is not None, f"did not converge; last {c.latest.get('LOCAL_POSITION_NED')}\n{v.output()}"
    att = c.wait_type(
        "ATTITUDE",
        5.0,
        lambda m: abs(m.yaw - 0.5) < 0.05,
        every=lambda: c.setpoint(POS_YAW, *target, yaw=0.5),
    )
    assert att is not None
    hb = c.wait_type("HEARTBEAT", 5.0)
    assert hb.custom_mode == 15 and hb.base_mode & 128 and hb.base_mode & 8 and hb.system_status == 4
    gpi = c.wait_type("GLOBAL_POSITION_INT", 5.0)
    assert gpi.lat > 63.44e7 and gpi.lon < 10.40e7  # 2 m north, 1 m west of the origin


# ------------------------------------------------------------------------------- MANUAL


def test_manual_control_moves_the_vessel(start_vessel, clients):
    v = start_vessel(config="[autopilot]\nsetpoint_timeout_s = 3.0\n")
    c = clients(v.port)
    c.connect()
    arm_and_mode(c, 0)
    push = lambda: c.mav.manual_control_send(1, 1000, 0, 0, 0, 0)  # noqa: E731  full surge
    got = c.wait_type("LOCAL_POSITION_NED", 20.0, lambda m: m.x > 1.0, every=push)
    assert got is not None and got.vx > 0.1 and abs(got.y) < 0.2
    servo = c.wait_type("SERVO_OUTPUT_RAW", 5.0, every=push)
    assert servo.servo1_raw > 1500 and servo.servo3_raw > 1500  # both VSPs push forward
    hb = c.latest["HEARTBEAT"]
    assert hb.custom_mode == 0 and hb.base_mode & 128


# ------------------------------------------------------------------------------- failsafe


def test_failsafe_fires_within_1_2_s_of_setpoint_loss_and_the_vessel_stops(start_vessel, clients):
    v = start_vessel()
    c = clients(v.port)
    c.connect()
    ack = c.command_ack(511, 30.0, 10_000.0)  # ATTITUDE every plant step: a fine sim clock
    assert ack is not None and ack.result == 0
    arm_and_mode(c, 15)
    cruise = lambda: c.setpoint(VEL_ONLY, vx=0.3)  # noqa: E731
    fast = c.wait_type("LOCAL_POSITION_NED", 30.0, lambda m: m.vx > 0.25, every=cruise)
    assert fast is not None, v.output()
    cruise()
    c.command(512, 30.0)  # REQUEST_MESSAGE(ATTITUDE): stamped no earlier than the last setpoint
    c.wait_type("COMMAND_ACK", 5.0, lambda m: m.command == 512)
    t_loss = c.wait_type("ATTITUDE", 5.0).time_boot_ms / 1000.0
    text = c.wait_type("STATUSTEXT", 10.0, lambda m: "Failsafe" in m.text)
    assert text is not None, v.output()
    t_fs = c.wait_type("ATTITUDE", 5.0).time_boot_ms / 1000.0 - 0.01
    assert 0.8 <= t_fs - t_loss <= 1.2
    hb = c.wait_type("HEARTBEAT", 5.0)
    assert hb.custom_mode == 4 and hb.system_status == 5  # HOLD, CRITICAL (ArduPilot in failsafe)
    stopped = c.wait_type("LOCAL_POSITION_NED", 30.0, lambda m: math.hypot(m.vx, m.vy) < 0.01)
    assert stopped is not None
    # a setpoint does not leave HOLD; a mode command does
    c.setpoint(VEL_ONLY, vx=0.3)
    assert c.wait_type("HEARTBEAT", 5.0).custom_mode == 4
    assert c.command_ack(176, 1.0, 15.0).result == 0
    assert c.wait_type("HEARTBEAT", 5.0, lambda m: m.custom_mode == 15) is not None


# ------------------------------------------------------------------------------- junk


def test_junk_and_malformed_frames_do_nothing(start_vessel, clients):
    v = start_vessel()
    c = clients(v.port)
    c.connect()
    arm_and_mode(c, 15)
    good = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, POS_YAW, 5.0, 5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    ).pack(c.mav)
    bad_crc = bytes(good[:-1]) + bytes([good[-1] ^ 0xFF])
    nan_sp = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, POS_YAW, math.nan, 5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    ).pack(c.mav)
    body_frame = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 8, POS_YAW, 5.0, 5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    ).pack(c.mav)
    huge_manual = mavlink.MAVLink_manual_control_message(1, 32767, 0, 0, 0, 0).pack(c.mav)

    def junk():
        for frame in (b"\x00\x13\x37garbage" * 3, bad_crc, nan_sp, body_frame, huge_manual, b"\xfd\x09"):
            c.conn.write(frame)

    hb = c.wait_type("HEARTBEAT", 20.0, lambda m: m.custom_mode == 4, every=junk)
    assert hb is not None, "junk must not refresh the failsafe timer"
    pos = c.wait_type("LOCAL_POSITION_NED", 5.0)
    assert math.hypot(pos.x, pos.y) < 1e-3  # never moved towards (5, 5)
    st = c.wait_type("SYS_STATUS", 10.0, lambda m: m.errors_count1 > 0 and m.errors_count3 > 0, every=junk)
    assert st is not None and st.errors_comm >= st.errors_count1
    nv = c.wait_type("NAMED_VALUE_INT", 15.0, lambda m: m.name == "REJ_JUNK" and m.value > 0)
    assert nv is not None


# ------------------------------------------------------------------------------- signing


def test_signing_rejects_unsigned_and_forged_frames_but_not_the_legitimate_sender(
    start_vessel, clients, tmp_path
):
    keyfile = tmp_path / "key.hex"
    keyfile.write_text(KEY.hex())
    v = start_vessel("--signing-key-file", str(keyfile))
    plain = clients(v.port, sysid=254)
    plain.connect()  # HEARTBEAT is allow-listed, so the vessel talks to it
    plain.command(400, 1.0)
    assert plain.wait_type("COMMAND_ACK", 1.5) is None
    assert not plain.wait_type("HEARTBEAT", 5.0).base_mode & 128

    legit = clients(v.port, key=KEY, link_id=7)
    hb = legit.connect()
    assert hb.get_signed()  # the vessel signs; this client's parser checks and would drop unsigned frames
    assert legit.command_ack(400, 1.0).result == 0
    # the attack: same stream (link 7, 255/190), a timestamp far ahead, the wrong key
    forger = mavlink.MAVLink(None, 255, 190)
    forger.signing.secret_key = bytes(32)
    forger.signing.sign_outgoing = True
    forger.signing.link_id = 7
    forger.signing.timestamp = legit.mav.signing.timestamp + 10**12
    forged = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0.0, 0, 0, 0, 0, 0, 0).pack(forger)  # disarm
    legit.conn.write(forged)
    assert legit.wait_type("COMMAND_ACK", 1.0) is None
    ack = legit.command_ack(176, 1.0, 15.0)
    assert ack is not None and ack.result == 0, "the legitimate sender was locked out"
    hb = legit.wait_type("HEARTBEAT", 5.0, lambda m: m.custom_mode == 15)
    assert hb is not None and hb.base_mode & 128  # still armed: the forged disarm did nothing
    st = legit.wait_type("SYS_STATUS", 10.0, lambda m: m.errors_count2 >= 2)
    assert st is not None


# ------------------------------------------------------------------------------- two vessels


def test_two_instances_on_different_ports_do_not_interfere(start_vessel, clients):
    va = start_vessel(config="[autopilot]\nsetpoint_timeout_s = 3.0\n")
    vb = start_vessel(config="[autopilot]\nsetpoint_timeout_s = 3.0\n")
    a, b = clients(va.port), clients(vb.port)
    a.connect()
    b.connect()
    arm_and_mode(a, 0)
    push = lambda: a.mav.manual_control_send(1, 1000, 0, 0, 0, 0)  # noqa: E731
    assert a.wait_type("LOCAL_POSITION_NED", 20.0, lambda m: m.x > 0.5, every=push) is not None
    b.pump(0.5)
    hb = b.latest["HEARTBEAT"]
    assert not hb.base_mode & 128 and hb.custom_mode == 0
    pos = b.wait_type("LOCAL_POSITION_NED", 5.0)
    assert (pos.x, pos.y) == (0.0, 0.0)
    assert not any(m.get_type() == "COMMAND_ACK" for m in b.seen)


def test_udp_and_tcp_endpoints_serve_two_clients_like_sitl_ports(start_vessel, clients):
    tcp_port = free_port(socket.SOCK_STREAM)
    v = start_vessel("--mavlink", f"tcpin:127.0.0.1:{tcp_port}")
    gcs = clients(v.port)
    gcs.connect()  # the vessel is up: its tcpin endpoint listens
    companion = clients(0, url=f"tcp:127.0.0.1:{tcp_port}", sysid=1, compid=191)
    companion.connect()
    assert companion.command_ack(400, 1.0).result == 0
    assert gcs.wait_type("HEARTBEAT", 5.0, lambda m: m.base_mode & 128) is not None  # both see the state
    assert any(m.get_type() == "STATUSTEXT" and "armed" in m.text for m in gcs.seen)  # broadcast
    assert not any(m.get_type() == "COMMAND_ACK" for m in gcs.seen)  # the ack went to the sender only


# ------------------------------------------------------------------------------- mission


def test_mission_upload_and_download_over_udp(start_vessel, clients):
    v = start_vessel()
    c = clients(v.port)
    c.connect()
    wps = [(63.44, 10.40), (63.4401, 10.4002), (63.4403, 10.4001)]
    c.mav.mission_count_send(1, 1, len(wps), 0)
    for _ in wps:
        req = c.wait_type("MISSION_REQUEST_INT", 5.0)
        assert req is not None
        lat, lon = wps[req.seq]
        c.mav.mission_item_int_send(
            1, 1, req.seq, 6, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0, 0
        )
    ack = c.wait_type("MISSION_ACK", 5.0)
    assert ack is not None and ack.type == 0
    c.mav.mission_request_list_send(1, 1, 0)
    count = c.wait_type("MISSION_COUNT", 5.0)
    assert count.count == 3
    c.mav.mission_request_int_send(1, 1, 2, 0)
    item = c.wait_type("MISSION_ITEM_INT", 5.0)
    assert (item.seq, item.x, item.y, item.frame) == (2, 634403000, 104001000, 6)
    c.mav.mission_item_reached_send(1)
    cur = c.wait_type("MISSION_CURRENT", 5.0, lambda m: m.seq == 2)
    assert cur is not None and cur.total == 2


# ------------------------------------------------------------------------------- zenoh traffic


def test_zenoh_subscriber_receives_the_traffic_tracks(start_vessel, tmp_path):
    pytest.importorskip("zenoh")
    from guidance_service.bus.session import open_session
    from guidance_service.wire.codec import decode_track

    scenario = tmp_path / "traffic.toml"
    scenario.write_text(
        'name = "two-ships"\n[own]\nstart_m = [8.0, 0.0]\nheading_deg = 180.0\n'
        '[[obstacles]]\nid = "ts1"\nposition_m = [-2.0, 0.5]\nvelocity_mps = [0.1, 0.0]\nradius_m = 1.5\n'
        '[[obstacles]]\nid = "buoy"\nposition_m = [0.0, 5.0]\nvelocity_mps = [0.0, 0.0]\nradius_m = 0.5\n'
    )
    zport = free_port(socket.SOCK_STREAM)
    zenoh_args = ("--scenario", str(scenario), "--zenoh-listen", f"tcp/127.0.0.1:{zport}")
    v = start_vessel(*zenoh_args, config="[traffic]\npublish_own = true\n")
    got: dict[str, object] = {}
    session = None
    deadline = time.monotonic() + 20.0
    try:
        while session is None and time.monotonic() < deadline:
            try:
                session = open_session("client", connect=[f"tcp/127.0.0.1:{zport}"])
            except Exception:
                time.sleep(0.2)
        assert session is not None, v.output()
        sub = session.declare_subscriber(
            "seaguide/tracks/sil/*", lambda s: got.setdefault(str(s.key_expr), s)
        )
        while time.monotonic() < deadline and len(got) < 3:
            time.sleep(0.05)
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
    assert set(got) == {"seaguide/tracks/sil/ts1", "seaguide/tracks/sil/buoy", "seaguide/tracks/sil/own"}, (
        v.output()
    )
    track = decode_track(bytes(got["seaguide/tracks/sil/ts1"].payload.to_bytes()))
    assert track.id == "ts1" and track.source == "sil"
    own = decode_track(bytes(got["seaguide/tracks/sil/own"].payload.to_bytes()))
    assert own.id == "own"


# ------------------------------------------------------------------------------- CLI


def test_bad_config_is_one_line_naming_the_key_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[autopilot]\nsetpoint_timeout = 1.0\n")
    r = subprocess.run(
        [sys.executable, "-m", "sil_vessel", "--config", str(bad)],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=REPO,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "autopilot.setpoint_timeout" in lines[0]
    r = subprocess.run(
        [sys.executable, "-m", "sil_vessel", "--speedup", "warp"],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=REPO,
    )
    assert r.returncode == 2 and "--speedup" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_udp_port_in_use_is_refused(start_vessel):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        r = subprocess.run(
            [sys.executable, "-m", "sil_vessel", "--mavlink", f"udpin:127.0.0.1:{port}", "--duration", "1"],
            capture_output=True,
            text=True,
            timeout=30,
            cwd=REPO,
        )
    assert r.returncode == 1 and "in use" in r.stderr
