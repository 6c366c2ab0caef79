"""A ground-station link to the vessel's monitor endpoint that records the trajectory of a SIL run."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from guidance_service.frames import ned_to_body, wrap_pi
from guidance_service.models.cse1 import VesselState

#: the monitor's telemetry rate (simulated Hz)
RECORD_HZ = 10.0


# --------------------------------------------------------------------------- recorder


@dataclass(slots=True)
class Sample:
    """One recorded pose: simulated time and the state (BODY velocities from NED ones)."""

    t_s: float
    state: VesselState


class Recorder(threading.Thread):
    """A ground-station link to the vessel's monitor endpoint, recording in a thread.

    Requests LOCAL_POSITION_NED, ATTITUDE and HEARTBEAT at ``rate_hz`` (simulated) on its own
    link. Thread-safe accessors: :meth:`samples`, :attr:`heartbeats` (``(t_sim, custom_mode,
    armed, system_status)`` at the time of the latest pose), :attr:`texts`.
    """

    def __init__(
        self, url: str, rate_hz: float = RECORD_HZ, system_id: int = 255, component_id: int = 190
    ) -> None:
        super().__init__(daemon=True, name="sil-recorder")
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(
            url, source_system=system_id, source_component=component_id, dialect="ardupilotmega"
        )
        self.rate_hz = rate_hz
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._local: dict[int, tuple[float, float, float, float]] = {}
        self._att: dict[int, tuple[float, float]] = {}
        self.heartbeats: list[tuple[float, int, bool, int]] = []
        self.texts: list[tuple[float, str]] = []
        self.mission_current: tuple[int, int] | None = None
        #: AIS_VESSEL reports forwarded by the vessel: MMSI -> (t_sim, lat_deg, lon_deg)
        self.ais_vessels: dict[int, tuple[float, float, float]] = {}
        self.last_time_s = 0.0
        self.last_wall = 0.0
        self.messages = 0
        self._inbox: list[Any] = []
        self._want_inbox = False
        self.error = ""

    # ---- thread -------------------------------------------------------------------------
    def run(self) -> None:
        mav = self.conn.mav
        next_hb = 0.0
        next_req = 0.0
        requests = 0
        try:
            while not self._halt.is_set():
                w = time.monotonic()
                if w >= next_hb:
                    mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS, invalid autopilot, active
                    next_hb = w + 0.25
                if w >= next_req and requests < 20:
                    for msg_id in (30, 32, 0):  # ATTITUDE, LOCAL_POSITION_NED, HEARTBEAT
                        mav.command_long_send(1, 1, 511, 0, msg_id, 1e6 / self.rate_hz, 0, 0, 0, 0, 0)
                    requests += 1
                    next_req = w + (1.0 if self.messages == 0 else 5.0)
                m = self.conn.recv_match(blocking=True, timeout=0.02)
                while m is not None:
                    self._on(m, time.monotonic())
                    m = self.conn.recv_match(blocking=False)
        except Exception as exc:  # never kill the test process from a thread
            self.error = f"{type(exc).__name__}: {exc}"

    def _on(self, m: Any, wall: float) -> None:
        t = m.get_type()
        if m.get_srcSystem() != 1:
            return
        self.messages += 1
        with self._lock:
            if self._want_inbox and (t.startswith("MISSION") or t == "COMMAND_ACK"):
                self._inbox.append(m)
            if t == "LOCAL_POSITION_NED":
                ts = m.time_boot_ms / 1000.0
                self._local[m.time_boot_ms] = (m.x, m.y, m.vx, m.vy)
                self.last_time_s, self.last_wall = ts, wall
            elif t == "ATTITUDE":
                self._att[m.time_boot_ms] = (m.yaw, m.yawspeed)
            elif t == "HEARTBEAT":
                self.heartbeats.append(
                    (self.last_time_s, int(m.custom_mode), bool(m.base_mode & 128), int(m.system_status))
                )
            elif t == "STATUSTEXT":
                self.texts.append((self.last_time_s, str(m.text)))
            elif t == "AIS_VESSEL":
                self.ais_vessels[int(m.MMSI)] = (self.last_time_s, m.lat * 1e-7, m.lon * 1e-7)
            elif t == "MISSION_CURRENT":
                self.mission_current = (int(m.seq), int(getattr(m, "total", 0)))

    def stop(self) -> None:
        self._halt.set()
        if self.is_alive():
            self.join(2.0)
        with contextlib.suppress(OSError):
            self.conn.close()

    # ---- data ---------------------------------------------------------------------------
    def samples(self) -> list[Sample]:
        """Poses at the times where both LOCAL_POSITION_NED and ATTITUDE were recorded (ATTITUDE
        up to 0.1 s older is extrapolated with its yaw rate), in time order."""
        with self._lock:
            local = dict(self._local)
            att = dict(self._att)
        att_times = sorted(att)
        out: list[Sample] = []
        j = 0
        for tb in sorted(local):
            while j + 1 < len(att_times) and att_times[j + 1] <= tb:
                j += 1
            if not att_times or att_times[j] > tb or tb - att_times[j] > 100:
                continue
            yaw, r = att[att_times[j]]
            heading = wrap_pi(yaw + r * (tb - att_times[j]) / 1000.0)
            x, y, vx, vy = local[tb]
            u, v = ned_to_body(vx, vy, heading)
            out.append(Sample(tb / 1000.0, VesselState(x, y, heading, u, v, r)))
        return out

    # ---- ground-station actions -----------------------------------------------------------
    def upload_mission(
        self,
        points_ned: Sequence[tuple[float, float]],
        timeout_s: float = 10.0,
        origin: tuple[float, float, float] | None = None,
    ) -> bool:
        """Upload NAV_WAYPOINTs as a ground station does (item 0: a home placeholder); True when
        the vessel acknowledged it. Without ``origin`` the items are MAV_FRAME_LOCAL_NED; with
        the geodetic ``origin`` (lat, lon, alt) of the vessel's local frame they are
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT at the points' latitude/longitude (what QGroundControl
        and Mission Planner upload)."""
        if origin is not None:
            from guidance_service.geodesy import GeodeticOrigin, ned_to_geodetic

            o = GeodeticOrigin(*origin)
            points = [ned_to_geodetic(o, n, e) for n, e in points_ned]
        else:
            points = list(points_ned)
        items = [(0.0, 0.0), *points]
        mav = self.conn.mav
        with self._lock:
            self._inbox.clear()
            self._want_inbox = True
        try:
            mav.mission_count_send(1, 1, len(items), 0)
            t_end = time.monotonic() + timeout_s
            while time.monotonic() < t_end:
                with self._lock:
                    box, self._inbox = self._inbox, []
                for m in box:
                    t = m.get_type()
                    if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                        seq = int(m.seq)
                        a, b = items[seq]
                        if seq == 0:
                            frame, x, y = 0, round(63.44 * 1e7), round(10.40 * 1e7)
                        elif origin is not None:
                            frame, x, y = 6, round(a * 1e7), round(b * 1e7)
                        else:
                            frame, x, y = 1, round(a * 1e4), round(b * 1e4)
                        mav.mission_item_int_send(1, 1, seq, frame, 16, 0, 1, 0, 0, 0, 0, x, y, 0.0, 0)
                    elif t == "MISSION_ACK":
                        return int(m.type) == 0
                time.sleep(0.005)
            return False
        finally:
            with self._lock:
                self._want_inbox = False
