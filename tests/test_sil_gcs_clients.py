"""sil-vessel driven by two real ground-station clients nobody here wrote, over loopback UDP.

* MAVSDK (the native ``mavsdk`` binding from PyPI, libmavsdk inside the wheel): connect, health
  all ok, GPS info, landed state, battery, params, identification, arm, goto_location, RTL,
  mission upload/download (MissionRaw, exact round trip), start mission, offboard.
* MAVProxy (``mavproxy`` from PyPI, as a child process reading commands on stdin): connect, the
  parameter download, param show/set, arm, modes, waypoint upload/download, AUTO to the end of
  the mission; and no false alarm ("fence breach") in what it prints.

The vessel runs sped up (5x) as its own process; every wait is bounded by a deadline and judged
on what the client reports (positions, modes, texts), never on wall-clock durations.
"""

from __future__ import annotations

import math
import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from sil_vessel.harness.procs import free_port

pytestmark = [pytest.mark.sil, pytest.mark.timeout(180)]

REPO = Path(__file__).resolve().parents[1]
ORIGIN = GeodeticOrigin()  # the SIL's default [origin]; home = the start position (0, 0)
# the longest setpoint failsafe: MAVSDK streams offboard setpoints at 20 Hz of wall time (4 Hz of
# simulated time at 5x), and a loaded machine may stall the client for a second or more
SIL_CONFIG = "[autopilot]\nsetpoint_timeout_s = 10.0\n"


@pytest.fixture
def vessel(tmp_path: Path) -> Iterator[int]:
    """A sil-vessel on a free udpin port at 5x; yields the port, terminated afterwards."""
    port = free_port()
    cfg = tmp_path / "vessel.toml"
    cfg.write_text(SIL_CONFIG)
    log = (tmp_path / "vessel.log").open("w")
    args = [sys.executable, "-m", "sil_vessel", "--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", "5"]
    proc = subprocess.Popen([*args, "--config", str(cfg)], stdout=log, stderr=subprocess.STDOUT, cwd=REPO)
    try:
        yield port
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()
        text = (tmp_path / "vessel.log").read_text()
        assert "internal errors 0" in text, text[-2000:]


def wait_for(pred: Callable[[], object], timeout_s: float, period_s: float = 0.1) -> object:
    """The first truthy ``pred()`` within ``timeout_s`` (None on timeout)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(period_s)
    return None


# --------------------------------------------------------------------------------- MAVSDK


def _ned(position) -> tuple[float, float]:
    return geodetic_to_ned(ORIGIN, position.latitude_deg, position.longitude_deg)


def test_mavsdk_drives_the_sil_like_an_ardupilot_rover(vessel):
    mavsdk = pytest.importorskip("mavsdk", minversion="4")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.offboard import Offboard, PositionNedYaw
    from mavsdk.plugins.param import Param, ParamError
    from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection(f"udpout://127.0.0.1:{vessel}") == mavsdk.ConnectionResult.SUCCESS
        system = sdk.first_autopilot(30.0)
        assert system is not None, "MAVSDK found no autopilot"
        assert system.autopilot_type() == mavsdk.Autopilot.ARDUPILOT
        tel, act, par, info = Telemetry(system), Action(system), Param(system), Info(system)
        mission, offboard = MissionRaw(system), Offboard(system)

        # health, GPS, landed state, battery
        assert wait_for(tel.health_all_ok, 15.0), tel.health()
        assert tel.set_rate_gps_info(2.0) is not None  # SET_MESSAGE_INTERVAL GPS_RAW_INT accepted
        gps = wait_for(lambda: (g := tel.gps_info()).fix_type == 3 and g, 10.0)
        assert gps and gps.num_satellites >= 6
        assert wait_for(lambda: tel.landed_state() == LandedState.ON_GROUND, 10.0)
        assert tel.in_air() is False
        battery = wait_for(lambda: (b := tel.battery()).remaining_percent > 0 and b, 10.0)
        assert battery and 0 < battery.remaining_percent <= 100 and 10.0 < battery.voltage_v < 13.0

        # identification and version: a uid from the system id, a release version
        ident = info.get_identification()
        assert ident.hardware_uid.startswith(b"SEAGSIL\x01".hex())
        version = info.get_version()
        assert (version.flight_sw_major, version.flight_sw_minor) == (0, 1)

        # parameters
        assert par.get_param_float("FS_TIMEOUT") == pytest.approx(10.0)
        par.set_param_float("WP_RADIUS", 1.5)
        assert par.get_param_float("WP_RADIUS") == pytest.approx(1.5)
        with pytest.raises(ParamError):  # beyond the failsafe timeout's sane maximum
            par.set_param_float("FS_TIMEOUT", 600.0)
        assert par.get_param_float("FS_TIMEOUT") == pytest.approx(10.0)

        # arm, goto_location (DO_REPOSITION): GUIDED, there without a setpoint stream
        act.arm()
        assert wait_for(tel.armed, 5.0)
        lat, lon = ned_to_geodetic(ORIGIN, 6.0, 0.0)
        act.goto_location(lat, lon, 0.0, math.nan)
        assert wait_for(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 5.0)  # GUIDED, as MAVSDK names it
        assert wait_for(lambda: math.dist(_ned(tel.position()), (6.0, 0.0)) < 1.5, 40.0), _ned(tel.position())

        # RTL: back home (the start position)
        act.return_to_launch()
        assert wait_for(lambda: tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 5.0)
        assert wait_for(lambda: math.dist(_ned(tel.position()), (0.0, 0.0)) < 1.5, 40.0), _ned(tel.position())

        # mission upload / download (exact round trip) and start
        act.hold()
        assert wait_for(lambda: tel.flight_mode() == FlightMode.HOLD, 5.0)
        items = []
        for seq, (n, e) in enumerate([(0.0, 0.0), (0.0, 4.0), (4.0, 4.0)]):
            la, lo = ned_to_geodetic(ORIGIN, n, e)
            x, y = round(la * 1e7), round(lo * 1e7)
            items.append(MissionItem(seq, 6, 16, int(seq == 1), 1, 0.0, 0.0, 0.0, 0.0, x, y, 0.0, 0))
        mission.upload_mission(items)
        down = mission.download_mission()
        assert [(i.seq, i.frame, i.command, i.x, i.y) for i in down[1:]] == [
            (i.seq, i.frame, i.command, i.x, i.y) for i in items[1:]
        ]
        mission.start_mission()
        assert wait_for(lambda: tel.flight_mode() == FlightMode.MISSION, 5.0)
        assert wait_for(mission.is_mission_finished, 60.0), mission.mission_progress()
        assert math.dist(_ned(tel.position()), (4.0, 4.0)) < 2.5
        assert wait_for(lambda: tel.flight_mode() == FlightMode.HOLD, 5.0)  # HOLD after the last item

        # offboard: position setpoints streamed by MAVSDK (SET_POSITION_TARGET_LOCAL_NED in GUIDED)
        offboard.set_position_ned(PositionNedYaw(1.0, 1.0, 0.0, 0.0))
        offboard.start()
        assert wait_for(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 5.0)
        assert wait_for(lambda: math.dist(_ned(tel.position()), (1.0, 1.0)) < 0.7, 40.0), _ned(tel.position())
        offboard.stop()
        act.disarm()
        assert wait_for(lambda: not tel.armed(), 5.0)
    finally:
        sdk.destroy()


# ------------------------------------------------------------------------------- MAVProxy


#: MAVProxy's default modules less ``ftp`` (the SIL has no MAVLink FTP: MAVProxy would wait for its
#: parameter download over FTP to time out before falling back to PARAM_REQUEST_LIST)
MAVPROXY_MODULES = (
    "log,signing,wp,rally,fence,param,relay,tuneopt,arm,mode,calibration,rc,auxopt,misc,cmdlong,"
    "battery,terrain,output,adsb,layout"
)


class MavProxy:
    """MAVProxy as a child process: commands on stdin, every output line collected."""

    def __init__(self, port: int, workdir: Path) -> None:
        exe = Path(sys.executable).with_name("mavproxy.py")
        cmd = [sys.executable, str(exe)] if exe.exists() else [sys.executable, "-m", "MAVProxy.mavproxy"]
        self.proc = subprocess.Popen(
            [
                *cmd,
                f"--master=udpout:127.0.0.1:{port}",
                f"--state-basedir={workdir}",
                "--no-state",
                f"--default-modules={MAVPROXY_MODULES}",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=workdir,
            env={**os.environ, "MAVLINK20": "1"},
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 30.0) -> re.Match[str]:
        """The first new line matching ``pattern`` (AssertionError with the output on timeout)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"MAVProxy never printed {pattern!r}:\n" + "\n".join(self.lines[-60:]))
            try:
                line = self._q.get(timeout=remaining)
            except queue.Empty:
                continue
            self.lines.append(line)
            m = rx.search(line)
            if m:
                return m

    def expect_all(self, patterns: list[str], timeout_s: float) -> dict[str, re.Match[str]]:
        """Every pattern matched by some new line, in any order (MAVProxy's threads print unordered)."""
        found: dict[str, re.Match[str]] = {}
        deadline = time.monotonic() + timeout_s
        start = len(self.lines)
        while len(found) < len(patterns):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                missing = [p for p in patterns if p not in found]
                raise AssertionError(f"MAVProxy never printed {missing!r}:\n" + "\n".join(self.lines[-60:]))
            try:
                line = self._q.get(timeout=remaining)
            except queue.Empty:
                continue
            self.lines.append(line)
            for p in patterns:
                m = re.search(p, line)
                if p not in found and m:
                    found[p] = m
        assert len(self.lines) > start
        return found

    def until(self, command: str, pattern: str, tries: int = 10, each_s: float = 1.5) -> re.Match[str]:
        """Send ``command`` until a line matching ``pattern`` follows (a reply may lag a PARAM_SET)."""
        for _ in range(tries - 1):
            self.send(command)
            try:
                return self.expect(pattern, each_s)
            except AssertionError:
                continue
        self.send(command)
        return self.expect(pattern, each_s)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(5)
        while not self._q.empty():
            self.lines.append(self._q.get_nowait())


def _wpl(points: list[tuple[float, float]]) -> str:
    """A QGC WPL 110 file: home, then NAV_WAYPOINTs at the NED points."""
    rows = ["QGC WPL 110"]
    for seq, (n, e) in enumerate([(0.0, 0.0), *points]):
        lat, lon = ned_to_geodetic(ORIGIN, n, e)
        frame = 0 if seq == 0 else 3
        rows.append(f"{seq}\t{int(seq == 0)}\t{frame}\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t0\t1")
    return "\n".join(rows) + "\n"


FALSE_ALARMS = re.compile(r"fence breach|fence present|Failsafe|PreArm|Bad|unhealthy|no GPS", re.IGNORECASE)


def test_mavproxy_connects_downloads_params_flies_a_mission_and_raises_no_false_alarm(vessel, tmp_path):
    pytest.importorskip("MAVProxy")
    mp = MavProxy(vessel, tmp_path)
    try:
        got = mp.expect_all([r"online system 1", r"Received (\d+) parameters"], 60.0)
        assert int(got[r"Received (\d+) parameters"].group(1)) >= 18
        mp.until("param show FS_TIMEOUT", r"FS_TIMEOUT\s+10(\.0+)?\b", each_s=5.0)
        mp.send("param set WP_RADIUS 1.5")
        mp.until("param show WP_RADIUS", r"WP_RADIUS\s+1\.5", each_s=5.0)
        mp.send("param set FS_TIMEOUT 600")
        refused = r"Failed to set FS_TIMEOUT to 600 \(invalid returned value 10\.0\)"
        mp.expect_all([r"Param out of range \(FS_TIMEOUT\)", refused], 30.0)

        mp.send("mode HOLD")
        mp.expect(r"Mode HOLD")
        mp.send("arm throttle")
        mp.expect(r"(?<!DIS)ARMED$")  # after a prompt ("HOLD> ARMED") or alone

        plan = tmp_path / "mission.txt"
        plan.write_text(_wpl([(4.0, 0.0), (4.0, 4.0)]))
        mp.send(f"wp load {plan}")
        mp.expect(r"Loaded 3 waypoints")
        mp.expect(r"Flight plan received")  # the vessel's STATUSTEXT once the upload is complete
        mp.until("wp list", r"Requesting 3 waypoints", tries=3, each_s=20.0)
        mp.send("mode AUTO")
        start = len(mp.lines)
        mp.expect(r"Mission Complete", 90.0)
        mp.expect(r"Mode HOLD")  # HOLD after the last item, as ArduPilot Rover
        auto = "\n".join(mp.lines[start:])  # MAVProxy prints "Mode AUTO" when it next sees a HEARTBEAT
        assert "Mode AUTO" in auto
        assert 0 <= auto.index("Reached waypoint #1") < auto.index("Reached waypoint #2")

        mp.send("mode RTL")
        mp.expect(r"Mode RTL")
        mp.send("disarm")
        mp.expect(r"DISARMED$")
        # a few more SYS_STATUS cycles for the fence and battery modules to judge
        mp.send("status SYS_STATUS")
        mp.expect(r"SYS_STATUS")
        time.sleep(1.0)
    finally:
        mp.close()
    alarms = [line for line in mp.lines if FALSE_ALARMS.search(line)]
    assert alarms == [], alarms
