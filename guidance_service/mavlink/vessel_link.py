"""The MAVLink 2 edge of ``guidance-service``: the link to the vessel's autopilot (pymavlink).

Standard MAVLink / ArduPilot conventions only, so the daemon works against any autopilot that
follows them (ArduPilot Rover, or ``sil-vessel``):

* **Heartbeat.** Own HEARTBEAT at ``mavlink.heartbeat_hz`` (1 Hz wall),
  ``MAV_TYPE_ONBOARD_CONTROLLER``, ``MAV_AUTOPILOT_INVALID``; every 0.05 s until the vessel is
  first heard (an autopilot listening on UDP answers only peers it has heard from). The vessel is the system
  ``target_system``/``target_component``; until its first HEARTBEAT the daemon only sends its
  own. Mode (``custom_mode``, ArduPilot Rover numbering), armed (``base_mode`` bit 7) and
  failsafe (``system_status`` CRITICAL or EMERGENCY) come from its HEARTBEAT.
* **Link epochs.** A new *epoch* starts at the first HEARTBEAT, when the link comes back after
  ``timeouts.link_lost_s`` without any message, and when the vessel's ``time_boot_ms`` jumps back
  by more than a second (a reboot). At each epoch the streams are requested again
  (``MAV_CMD_SET_MESSAGE_INTERVAL``: ATTITUDE and LOCAL_POSITION_NED at the control rate,
  GLOBAL_POSITION_INT too when the global position is used, MISSION_CURRENT at 1 Hz for vessel
  missions, HEARTBEAT at 4 Hz - an autopilot may refuse that one -; ``MAV_CMD_REQUEST_MESSAGE``
  for GPS_GLOBAL_ORIGIN and HOME_POSITION), the vessel's
  mission is downloaded again, and the loop re-engages. While the pose arrives at less than 80 %
  of the requested rate the interval requests are repeated every ``timeouts.command_retry_s``
  (at most 5 times per epoch).
* **Pose.** LOCAL_POSITION_NED (x, y, vx, vy) with ATTITUDE (yaw, yawspeed) at its time
  (heading extrapolated by the yaw rate when ATTITUDE is up to 0.25 s older); BODY velocities
  ``nu = R(psi)^T (vx, vy)``, ``r = yawspeed`` (eq. (4.5)). ``position_source = "global"``, or
  ``"auto"`` while no LOCAL_POSITION_NED has arrived for 2 s, uses GLOBAL_POSITION_INT mapped
  into the local frame through the origin: the vessel's GPS_GLOBAL_ORIGIN, else its
  HOME_POSITION (home's geodetic position shifted by its local x, y), else ``[origin]``.
* **Commands.** Mode by ``MAV_CMD_DO_SET_MODE`` (param1 = CUSTOM_MODE_ENABLED, param2 = the
  custom mode), arming by ``MAV_CMD_COMPONENT_ARM_DISARM``; ``position`` mode streams
  SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with position, velocity, yaw and yaw
  rate (type_mask ignores z, vz and the accelerations); ``thrust`` mode streams MANUAL_CONTROL
  with ``x`` surge, ``y`` sway, ``r`` yaw (+-1000 = the configured force maxima) and ``z`` =
  INT16_MAX (the MAVLink "axis not used" value).
* **Mission.** :class:`MissionDownload` is the ground-station side of the mission protocol
  (MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT ... ->
  MISSION_ACK), with a repeat after ``timeouts.mission_item_s`` and ``timeouts.mission_retries``
  repeats. Each MAV_CMD_NAV_WAYPOINT becomes a target; global frames are mapped to NED through
  the origin, MAV_FRAME_LOCAL_NED items are metres x 1e4. Item 0 of an ArduPilot mission is home
  and is skipped. A mission is downloaded again when MISSION_CURRENT's ``total`` changes, when the
  vessel says "Flight plan received" (ArduPilot's STATUSTEXT after an upload), or every
  ``mission.refresh_interval_s``. Progress is reported as MISSION_ITEM_REACHED(seq) and
  ``MAV_CMD_DO_SET_MISSION_CURRENT`` (the next item).
* **Signing.** ``mavlink.signing_key_file`` in the key-file format shared with ``sil-vessel``
  (:func:`guidance_service.mavlink.endpoint.read_signing_key`): outgoing frames are signed; incoming
  frames are verified signature-first (:class:`guidance_service.mavlink.endpoint.SignatureVerifier`), only
  ``signing_allow_unsigned`` types are accepted unsigned; rejections are counted.
* **Recording.** ``mavlink.tlog_file``: every frame received and sent, as a ``.tlog``
  (big-endian 64-bit microseconds since the epoch + the raw frame, the format of pymavlink's
  ``setup_logfile`` and MAVProxy, read by ``mavutil.mavlink_connection(path)``/``mavlogdump.py``).

Time (:class:`VesselClock`): with ``clock.source = "vessel"`` the daemon's clock is the vessel's
``time_boot_ms``, extrapolated between samples at the observed rate of vessel time to wall time
(1 for a real vessel, the speedup for a simulated one). Staleness, link loss and the control
step are all measured on it, so a SIL at 20x behaves as in real time. With ``"wall"`` the
monotonic wall clock is used and samples are stamped when received.

The transport and signature checks are :class:`guidance_service.mavlink.endpoint.MavlinkEndpoint`
(one implementation of the raw-frame signing policy for both ends of the link, shared with
``sil-vessel``).
"""

from __future__ import annotations

import hashlib
import math
import select
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from guidance_service.autopilot.modes import MODE_HOLD
from guidance_service.autopilot.records import (
    MissionPlan,
    Pose,
    PositionSetpoint,
    Target,
    ThrustSetpoint,
    VesselStatus,
)
from guidance_service.frames import ned_to_body, wrap_pi
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from guidance_service.mavlink.dialect import mavlink, message_id
from guidance_service.mavlink.endpoint import MavlinkEndpoint
from guidance_service.mavlink.signing import read_signing_key
from guidance_service.models.cse1 import VesselState

MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
MAV_STATE_EMERGENCY = 6
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_LOCAL_NED = 1
GLOBAL_FRAMES = frozenset({0, 3, 5, 6})
MAV_MISSION_ACCEPTED = 0
MAV_RESULT_ACCEPTED = 0
MSG_HEARTBEAT = 0
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_MISSION_CURRENT = 42
MSG_GPS_GLOBAL_ORIGIN = 49
MSG_HOME_POSITION = 242
#: ignore z, vz, afx, afy, afz (bits 2, 5, 6, 7, 8): position, velocity, yaw and yaw rate are used
POSITION_TYPE_MASK = (1 << 2) | (1 << 5) | (1 << 6) | (1 << 7) | (1 << 8)
INT16_MAX = 32767
LOCAL_SCALE = 1e4
GLOBAL_SCALE = 1e7
ATTITUDE_MAX_AGE_S = 0.25
LOCAL_FALLBACK_AFTER_S = 2.0
REBOOT_JUMP_S = 1.0
STREAM_REQUESTS_PER_EPOCH = 5
FLIGHT_PLAN_TEXT = "flight plan received"
DISCOVERY_PERIOD_S = 0.05
#: HEARTBEAT rate asked for (ArduPilot keeps 1 Hz and refuses; mode changes are then confirmed later)
HEARTBEAT_REQUEST_HZ = 4.0


# --------------------------------------------------------------------------- clock


@dataclass(slots=True)
class VesselClock:
    """The daemon's clock (module docstring). Wall times are passed in; no clock is read here.

    ``observe(vessel_t, wall)`` for every timestamped sample; ``vessel_now(wall)`` extrapolates
    the latest sample at the estimated ``rate`` (vessel seconds per wall second, estimated over at
    least 0.2 s and at most ~2 s of wall time, clamped to ``[1 / max_rate, max_rate]``).
    ``observe`` returns True when vessel time jumped back by more than ``reboot_jump_s``.
    """

    source: str = "vessel"
    max_rate: float = 1000.0
    reboot_jump_s: float = REBOOT_JUMP_S
    rate: float = 1.0
    last_vessel_s: float | None = None
    last_wall_s: float = 0.0
    anchor: tuple[float, float] | None = None

    def observe(self, vessel_t_s: float, wall_s: float) -> bool:
        reset = self.last_vessel_s is not None and vessel_t_s < self.last_vessel_s - self.reboot_jump_s
        if reset or self.anchor is None:
            self.anchor = (vessel_t_s, wall_s)
        else:
            v0, w0 = self.anchor
            dw = wall_s - w0
            if dw >= 0.2 and vessel_t_s > v0:
                r = (vessel_t_s - v0) / dw
                self.rate = min(max(r, 1.0 / self.max_rate), self.max_rate)
                if dw >= 2.0:
                    self.anchor = (vessel_t_s, wall_s)
        if self.last_vessel_s is None or reset or vessel_t_s >= self.last_vessel_s:
            self.last_vessel_s = vessel_t_s
            self.last_wall_s = wall_s
        return reset

    def sample_time(self, vessel_t_s: float, wall_s: float) -> float:
        """The daemon-clock time of a sample stamped ``vessel_t_s`` and received at ``wall_s``."""
        return wall_s if self.source == "wall" else vessel_t_s

    def now(self, wall_s: float) -> float:
        """Current time on the daemon clock: the wall clock, or (``"vessel"``) :meth:`vessel_now`."""
        return wall_s if self.source == "wall" else self.vessel_now(wall_s)

    def vessel_now(self, wall_s: float) -> float:
        """The vessel's time now: the latest sample extrapolated at ``rate`` (it steps back when a
        late sample shows that vessel time advanced less, e.g. a paused simulator). Tracked in
        both modes (simulated track timestamps are on it)."""
        if self.last_vessel_s is None:
            return 0.0
        return self.last_vessel_s + max(0.0, wall_s - self.last_wall_s) * self.rate

    def age(self, wall_then_s: float, wall_now_s: float) -> float:
        """Daemon-clock seconds between two wall instants."""
        dw = max(0.0, wall_now_s - wall_then_s)
        return dw if self.source == "wall" else dw * self.rate


# --------------------------------------------------------------------------- pose


@dataclass(slots=True)
class PoseTracker:
    """Combines LOCAL_POSITION_NED (or GLOBAL_POSITION_INT) with ATTITUDE into a :class:`Pose`."""

    source: str = "auto"
    attitude: tuple[float, float, float] | None = None  # (t, yaw, yawspeed)
    last_local_t: float | None = None
    pose: Pose | None = None
    samples: int = 0
    rate_window: list[float] = field(default_factory=list)
    global_used: bool = False
    rejected: int = 0

    def reset(self) -> None:
        self.attitude = None
        self.last_local_t = None
        self.pose = None
        self.rate_window.clear()

    def on_attitude(self, t: float, yaw: float, yawspeed: float) -> None:
        if math.isfinite(yaw) and math.isfinite(yawspeed):
            self.attitude = (t, yaw, yawspeed)
        else:
            self.rejected += 1

    def _make(
        self, t: float, n: float, e: float, vn: float, ve: float, fallback_heading: float | None
    ) -> Pose | None:
        att = self.attitude
        if att is not None and abs(t - att[0]) <= ATTITUDE_MAX_AGE_S:
            heading = wrap_pi(att[1] + att[2] * (t - att[0]))
            r = att[2]
        elif fallback_heading is not None:
            heading, r = fallback_heading, 0.0
        else:
            return None
        if not all(math.isfinite(x) for x in (n, e, vn, ve)):
            self.rejected += 1
            return None
        u, v = ned_to_body(vn, ve, heading)
        pose = Pose(t, VesselState(n, e, heading, u, v, r))
        self.pose = pose
        self.samples += 1
        w = self.rate_window
        w.append(t)
        if len(w) > 64:
            del w[:-64]
        return pose

    def on_local(self, t: float, x: float, y: float, vx: float, vy: float) -> Pose | None:
        self.last_local_t = t
        if self.source == "global":
            return None
        self.global_used = False
        return self._make(t, x, y, vx, vy, None)

    def on_global(
        self, t: float, lat: float, lon: float, vn: float, ve: float, hdg_rad: float | None, origin: Any
    ) -> Pose | None:
        if self.source == "local":
            return None
        if (
            self.source == "auto"
            and self.last_local_t is not None
            and t - self.last_local_t < LOCAL_FALLBACK_AFTER_S
        ):
            return None
        n, e = geodetic_to_ned(origin, lat, lon)
        self.global_used = True
        return self._make(t, n, e, vn, ve, hdg_rad)

    def sample_rate_hz(self, window_s: float = 2.0) -> float:
        """Pose samples per second of daemon-clock time over the last ``window_s``."""
        w = self.rate_window
        if len(w) < 2:
            return 0.0
        t_end = w[-1]
        recent = [t for t in w if t >= t_end - window_s]
        if len(recent) < 2 or recent[-1] <= recent[0]:
            return 0.0
        return (len(recent) - 1) / (recent[-1] - recent[0])


# --------------------------------------------------------------------------- mission download


@dataclass(slots=True)
class MissionDownload:
    """Ground-station side of a mission download (module docstring). No I/O, wall time passed in."""

    target_system: int
    target_component: int
    item_timeout_s: float = 1.0
    max_retries: int = 5
    state: str = "idle"  # idle, count, items, done, failed
    count: int = 0
    expected: int = 0
    items: list[Any] = field(default_factory=list)
    last_request_s: float = 0.0
    retries: int = 0
    error: str = ""

    def _request(self, now_s: float) -> list[Any]:
        self.last_request_s = now_s
        if self.state == "count":
            return [
                mavlink.MAVLink_mission_request_list_message(self.target_system, self.target_component, 0)
            ]
        return [
            mavlink.MAVLink_mission_request_int_message(
                self.target_system, self.target_component, self.expected, 0
            )
        ]

    def start(self, now_s: float) -> list[Any]:
        self.state = "count"
        self.count = self.expected = self.retries = 0
        self.items = []
        self.error = ""
        return self._request(now_s)

    @property
    def active(self) -> bool:
        return self.state in ("count", "items")

    def on_message(self, msg: Any, now_s: float) -> list[Any]:
        """Feed a mission message from the vessel; returns what to send."""
        t = msg.get_type()
        if getattr(msg, "mission_type", 0) != 0:
            return []
        if t == "MISSION_COUNT" and self.state == "count":
            self.count = int(msg.count)
            self.retries = 0
            if self.count == 0:
                self.state = "done"
                return [self._ack()]
            self.state = "items"
            self.expected = 0
            return self._request(now_s)
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.state == "items":
            if int(msg.seq) != self.expected:
                return self._request(now_s)
            self.items.append(msg)
            self.expected += 1
            self.retries = 0
            if self.expected >= self.count:
                self.state = "done"
                return [self._ack()]
            return self._request(now_s)
        if t == "MISSION_ACK" and self.active and msg.type != MAV_MISSION_ACCEPTED:
            self.state = "failed"
            self.error = f"vessel answered MISSION_ACK type {msg.type}"
        return []

    def _ack(self) -> Any:
        return mavlink.MAVLink_mission_ack_message(self.target_system, self.target_component, 0, 0)

    def tick(self, now_s: float) -> list[Any]:
        """Repeat an unanswered request, or give up after ``max_retries``."""
        if not self.active or now_s - self.last_request_s < self.item_timeout_s:
            return []
        if self.retries >= self.max_retries:
            self.state = "failed"
            self.error = (
                f"no answer after {self.max_retries} repeats ({'count' if self.count == 0 else 'items'})"
            )
            return []
        self.retries += 1
        return self._request(now_s)


def item_point(item: Any, origin: Any) -> tuple[float, float] | None:
    """NED ``(north, east)`` of a NAV_WAYPOINT item (MISSION_ITEM_INT or MISSION_ITEM); None for
    other commands or unsupported frames."""
    if int(item.command) != MAV_CMD_NAV_WAYPOINT:
        return None
    frame = int(item.frame)
    is_int = item.get_type() == "MISSION_ITEM_INT"
    if frame in GLOBAL_FRAMES:
        lat = item.x / GLOBAL_SCALE if is_int else float(item.x)
        lon = item.y / GLOBAL_SCALE if is_int else float(item.y)
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
            return None
        return geodetic_to_ned(origin, lat, lon)
    if frame == MAV_FRAME_LOCAL_NED:
        n = item.x / LOCAL_SCALE if is_int else float(item.x)
        e = item.y / LOCAL_SCALE if is_int else float(item.y)
        return (n, e) if math.isfinite(n) and math.isfinite(e) else None
    return None


def mission_signature(items: list[tuple[int, int, int, float, float]]) -> str:
    """A short stable id of a mission: SHA-256 over (seq, frame, command, x, y) of its items."""
    h = hashlib.sha256()
    for row in items:
        h.update(repr(row).encode())
    return h.hexdigest()[:16]


def targets_from_items(
    items: list[Any], origin: Any, skip_home: bool
) -> tuple[tuple[Target, ...], list[str], str]:
    """Targets of a downloaded mission, notes on skipped items, and the mission's signature."""
    targets: list[Target] = []
    notes: list[str] = []
    rows: list[tuple[int, int, int, float, float]] = []
    for it in items:
        seq = int(it.seq)
        rows.append((seq, int(it.frame), int(it.command), float(it.x), float(it.y)))
        if skip_home and seq == 0:
            continue
        p = item_point(it, origin)
        if p is None:
            notes.append(f"item {seq}: command {int(it.command)} frame {int(it.frame)} skipped")
            continue
        targets.append(Target(seq, p[0], p[1]))
    return tuple(targets), notes, mission_signature(rows)


# --------------------------------------------------------------------------- tlog


class TlogWriter:
    """Appends frames to a ``.tlog`` (8-byte big-endian UNIX microseconds + raw frame)."""

    def __init__(self, path: str, unix_time: Callable[[], float] = time.time) -> None:
        self._fh = open(path, "ab")  # noqa: SIM115 - kept open for the daemon's lifetime
        self._time = unix_time
        self.frames = 0

    def write(self, frame: bytes | bytearray) -> None:
        self._fh.write(struct.pack(">Q", int(self._time() * 1e6)) + bytes(frame))
        self.frames += 1

    def close(self) -> None:
        try:
            self._fh.flush()
        finally:
            self._fh.close()


# --------------------------------------------------------------------------- the link


@dataclass(slots=True)
class LinkNote:
    """Something the link noticed that the daemon should log or act on."""

    name: str
    fields: dict[str, Any] = field(default_factory=dict)


class VesselLink:
    """The autopilot link (module docstring). Owned by the daemon's main thread.

    ``poll(wall)`` reads everything available, updates :attr:`status`, :attr:`pose`,
    :attr:`clock` and the mission, and returns notes; ``tick(wall)`` sends the heartbeat and the
    periodic requests; ``send_*`` send commands. ``wall`` is ``time.monotonic()`` of the caller.
    """

    def __init__(self, cfg: Any, *, unix_time: Callable[[], float] = time.time) -> None:
        m = cfg.mavlink
        self.cfg = cfg
        self.target = (m.target_system, m.target_component)
        self.clock = VesselClock(cfg.clock.source, cfg.clock.max_rate)
        self.poses = PoseTracker(m.position_source)
        key = read_signing_key(m.signing_key_file) if m.signing_key_file else None
        allow = frozenset(message_id(n) for n in m.signing_allow_unsigned)
        self.endpoint = MavlinkEndpoint.open(
            0, m.url, m.system_id, m.component_id, key, allow, m.udp_receive_buffer_bytes
        )
        self.signing = key is not None
        self.tlog = TlogWriter(m.tlog_file, unix_time) if m.tlog_file else None
        self.stream_rate_hz = float(cfg.control.rate_hz)
        self.use_vessel_mission = cfg.mission.source == "vessel"
        t = cfg.timeouts
        self.link_lost_s = t.link_lost_s
        self.retry_s = t.command_retry_s
        self.download = MissionDownload(*self.target, t.mission_item_s, t.mission_retries)
        o = cfg.origin
        self.config_origin = GeodeticOrigin(o.latitude_deg, o.longitude_deg, o.altitude_m)
        self.vessel_origin: GeodeticOrigin | None = None
        self.home_origin: GeodeticOrigin | None = None
        self.prefer_vessel_origin = o.prefer_vessel
        # status
        self.epoch = 0
        self.heard = False
        self.link_up = False
        self.last_rx_wall: float | None = None
        self.heartbeat: Any = None
        self.heartbeat_wall: float | None = None
        self.autopilot_type: int | None = None
        self.custom_mode: int | None = None
        self.armed = False
        self.failsafe = False
        self.new_pose = False
        self.mission_current: Any = None
        self.mission_total: int | None = None
        self.mission: MissionPlan | None = None
        self.mission_signature = ""
        self.mission_changed = False
        self.mission_notes: list[str] = []
        self.vessel_current_seq: int | None = None
        self.last_mission_refresh_wall = -math.inf
        self._download_wanted = False
        # scheduling
        self._next_heartbeat_wall = -math.inf
        self._stream_requests = 0
        self._next_stream_check_wall = math.inf
        self._origin_requested = False
        # counters
        self.frames_in = 0
        self.frames_out = 0
        self.foreign = 0
        self.acks: dict[int, int] = {}
        self.statustexts: list[str] = []
        self._unix_time = unix_time
        self._received: list[Any] = []

    # ---- properties -------------------------------------------------------------------
    @property
    def origin(self) -> GeodeticOrigin:
        """The origin of the local frame in use (module docstring)."""
        if self.prefer_vessel_origin:
            if self.vessel_origin is not None:
                return self.vessel_origin
            if self.home_origin is not None:
                return self.home_origin
        return self.config_origin

    def status_at(self, wall_s: float) -> VesselStatus:
        """The vessel's status; ``heartbeat_t`` on the daemon clock as of ``wall_s``."""
        hb = self.heartbeat_wall
        hb_t = -math.inf if hb is None else self.clock.now(wall_s) - self.clock.age(hb, wall_s)
        return VesselStatus(self.link_up, self.custom_mode, self.armed, self.failsafe, self.epoch, hb_t)

    @property
    def pose(self) -> Pose | None:
        return self.poses.pose

    def rejected_by_reason(self) -> dict[str, int]:
        """Rejected frames by reason (signature, bad_data, unknown, recv_error, pose)."""
        c = self.endpoint.counters
        return {
            "signature": c.signature,
            "bad_data": c.bad_data,
            "unknown": c.unknown,
            "recv_error": getattr(c, "recv_errors", 0),
            "pose": self.poses.rejected,
        }

    @property
    def rejected_frames(self) -> int:
        return sum(self.rejected_by_reason().values())

    def last_message_age_s(self, wall_s: float) -> float | None:
        return None if self.last_rx_wall is None else self.clock.age(self.last_rx_wall, wall_s)

    def fileno(self) -> int | None:
        fd = getattr(self.endpoint.conn, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    # ---- I/O --------------------------------------------------------------------------
    def wait(self, timeout_s: float) -> None:
        """Block until the link is readable or ``timeout_s`` (wall) has passed."""
        fd = self.fileno()
        if timeout_s <= 0.0:
            return
        if fd is None:
            time.sleep(timeout_s)
            return
        try:
            select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            time.sleep(timeout_s)

    def send(self, msg: Any) -> None:
        self.endpoint.send(msg)
        self.frames_out += 1
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())

    def _command(self, command: int, *params: float) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(*self.target, command, 0, *p))

    def close(self) -> None:
        self.endpoint.close()
        if self.tlog is not None:
            self.tlog.close()
            self.tlog = None

    # ---- receive ----------------------------------------------------------------------
    def poll(self, wall_s: float) -> list[LinkNote]:
        """Read and handle everything available; returns notes (new epoch, link lost, ...)."""
        notes: list[LinkNote] = []
        self.new_pose = False
        rx = self._received
        rx.clear()
        self.endpoint.poll(rx)
        for r in rx:
            msg = r.msg
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf())
            self.frames_in += 1
            if (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
                self.foreign += 1
                continue
            self._handle(msg, wall_s, notes)
        if self.last_rx_wall is not None:
            age = self.clock.age(self.last_rx_wall, wall_s)
            if self.link_up and age > self.link_lost_s:
                self.link_up = False
                notes.append(LinkNote("link_lost", {"age_s": round(age, 3)}))
        return notes

    def _new_epoch(self, wall_s: float, notes: list[LinkNote], reason: str) -> None:
        self.epoch += 1
        self.poses.reset()
        self._stream_requests = 0
        self._next_stream_check_wall = -math.inf
        self._origin_requested = False
        self._download_wanted = self.use_vessel_mission
        notes.append(LinkNote("link_epoch", {"epoch": self.epoch, "reason": reason}))

    def _handle(self, msg: Any, wall_s: float, notes: list[LinkNote]) -> None:
        t = msg.get_type()
        was_up = self.link_up
        self.last_rx_wall = wall_s
        if t == "HEARTBEAT":
            self.heartbeat = msg
            self.heartbeat_wall = wall_s
            self.autopilot_type = int(msg.autopilot)
            self.custom_mode = int(msg.custom_mode)
            self.armed = bool(int(msg.base_mode) & MAV_MODE_FLAG_SAFETY_ARMED)
            self.failsafe = int(msg.system_status) in (MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY)
            if not self.heard:
                self.heard = True
                self.link_up = True
                notes.append(
                    LinkNote("vessel_heard", {"autopilot": self.autopilot_type, "mode": self.custom_mode})
                )
                self._new_epoch(wall_s, notes, "first heartbeat")
                return
        if not self.heard:
            return
        if not was_up:
            self.link_up = True
            notes.append(LinkNote("link_restored", {}))
            self._new_epoch(wall_s, notes, "link restored")
        if t == "ATTITUDE":
            ts = self._stamp(msg.time_boot_ms, wall_s, notes)
            self.poses.on_attitude(ts, float(msg.yaw), float(msg.yawspeed))
        elif t == "LOCAL_POSITION_NED":
            ts = self._stamp(msg.time_boot_ms, wall_s, notes)
            if self.poses.on_local(ts, float(msg.x), float(msg.y), float(msg.vx), float(msg.vy)) is not None:
                self.new_pose = True
        elif t == "GLOBAL_POSITION_INT":
            ts = self._stamp(msg.time_boot_ms, wall_s, notes)
            hdg = None if msg.hdg == 65535 else math.radians(msg.hdg / 100.0)
            pose = self.poses.on_global(
                ts, msg.lat / GLOBAL_SCALE, msg.lon / GLOBAL_SCALE, msg.vx / 100.0, msg.vy / 100.0,
                None if hdg is None else wrap_pi(hdg), self.origin,
            )  # fmt: skip
            if pose is not None:
                self.new_pose = True
        elif t == "GPS_GLOBAL_ORIGIN":
            o = GeodeticOrigin(
                msg.latitude / GLOBAL_SCALE, msg.longitude / GLOBAL_SCALE, msg.altitude / 1000.0
            )
            if o != self.vessel_origin:
                self.vessel_origin = o
                notes.append(
                    LinkNote(
                        "origin",
                        {"source": "GPS_GLOBAL_ORIGIN", "lat": o.latitude_deg, "lon": o.longitude_deg},
                    )
                )
        elif t == "HOME_POSITION":
            home = GeodeticOrigin(
                msg.latitude / GLOBAL_SCALE, msg.longitude / GLOBAL_SCALE, msg.altitude / 1000.0
            )
            lat, lon = ned_to_geodetic(home, -float(msg.x), -float(msg.y))
            o = GeodeticOrigin(lat, lon, home.altitude_m)
            if self.home_origin is None or abs(o.latitude_deg - self.home_origin.latitude_deg) > 1e-7:
                self.home_origin = o
        elif t == "MISSION_CURRENT":
            self.mission_current = msg
            self.vessel_current_seq = int(msg.seq)
            total = int(getattr(msg, "total", 0) or 0)
            if (
                self.use_vessel_mission
                and self.mission_total is not None
                and total != self.mission_total
                and total != 0xFFFF
            ):
                self._download_wanted = True
                notes.append(LinkNote("mission_total_changed", {"total": total}))
            if total != 0xFFFF and self.mission_total is None:
                self.mission_total = total
        elif t == "STATUSTEXT":
            text = bytes(msg.text, "latin-1") if isinstance(msg.text, str) else bytes(msg.text)
            s = text.split(b"\0", 1)[0].decode("utf-8", "replace")
            self.statustexts = [*self.statustexts[-19:], s]
            notes.append(LinkNote("vessel_text", {"severity": int(msg.severity), "text": s}))
            if self.use_vessel_mission and FLIGHT_PLAN_TEXT in s.lower():
                self._download_wanted = True
        elif t == "COMMAND_ACK":
            self.acks[int(msg.command)] = int(msg.result)
            if int(msg.result) != MAV_RESULT_ACCEPTED:
                notes.append(
                    LinkNote("command_rejected", {"command": int(msg.command), "result": int(msg.result)})
                )
        elif t in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"):
            if getattr(msg, "target_system", 0) not in (0, self.cfg.mavlink.system_id):
                return
            was = self.download.state
            for out in self.download.on_message(msg, wall_s):
                self.send(out)
            if was != "done" and self.download.state == "done":
                self._mission_downloaded(notes)
            elif was != "failed" and self.download.state == "failed":
                notes.append(LinkNote("mission_download_failed", {"error": self.download.error}))

    def _stamp(self, time_boot_ms: int, wall_s: float, notes: list[LinkNote]) -> float:
        vt = time_boot_ms / 1000.0
        if self.clock.observe(vt, wall_s):
            notes.append(LinkNote("vessel_reboot", {"time_boot_s": vt}))
            self._new_epoch(wall_s, notes, "vessel rebooted (time_boot_ms went back)")
        return self.clock.sample_time(vt, wall_s)

    def _mission_downloaded(self, notes: list[LinkNote]) -> None:
        skip_home = self.autopilot_type == MAV_AUTOPILOT_ARDUPILOTMEGA
        targets, skipped, sig = targets_from_items(self.download.items, self.origin, skip_home)
        self.mission_notes = skipped
        self.mission_total = max(0, self.download.count - (1 if skip_home else 0))
        notes.append(
            LinkNote(
                "mission_downloaded",
                {"items": self.download.count, "targets": len(targets), "signature": sig},
            )
        )
        for s in skipped:
            notes.append(LinkNote("mission_item_skipped", {"detail": s}))
        if sig != self.mission_signature:
            self.mission_signature = sig
            self.mission = MissionPlan(
                targets, 0, "vessel", (self.mission.revision + 1) if self.mission else 1
            )
            self.mission_changed = True

    def take_mission(self) -> MissionPlan | None:
        """The newly downloaded vessel mission, once (None when unchanged)."""
        if not self.mission_changed:
            return None
        self.mission_changed = False
        return self.mission

    # ---- periodic ---------------------------------------------------------------------
    def tick(self, wall_s: float) -> list[LinkNote]:
        """Heartbeat, stream requests, origin requests, mission download and its retries."""
        notes: list[LinkNote] = []
        if wall_s >= self._next_heartbeat_wall:
            self.send(
                mavlink.MAVLink_heartbeat_message(
                    MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE, 3
                )
            )
            period = 1.0 / self.cfg.mavlink.heartbeat_hz
            # until the vessel answers, probe 5x faster: a udpin autopilot replies only to peers it
            # has heard, so the first contact waits for our next heartbeat
            self._next_heartbeat_wall = wall_s + (period if self.heard else min(period, DISCOVERY_PERIOD_S))
        if not self.heard or not self.link_up:
            return notes
        retry_wall = (
            self.retry_s / max(self.clock.rate, 1e-9) if self.clock.source == "vessel" else self.retry_s
        )
        if wall_s >= self._next_stream_check_wall:
            self._next_stream_check_wall = wall_s + retry_wall
            rate = self.poses.sample_rate_hz()
            if self._stream_requests < STREAM_REQUESTS_PER_EPOCH and rate < 0.8 * self.stream_rate_hz:
                self._request_streams()
                self._stream_requests += 1
                notes.append(
                    LinkNote("streams_requested", {"pose_hz": round(rate, 2), "want_hz": self.stream_rate_hz})
                )
            if not self._origin_requested or (self.vessel_origin is None and self._stream_requests <= 2):
                self._command(MAV_CMD_REQUEST_MESSAGE, MSG_GPS_GLOBAL_ORIGIN)
                self._command(MAV_CMD_REQUEST_MESSAGE, MSG_HOME_POSITION)
                self._origin_requested = True
        if self.use_vessel_mission:
            refresh = self.cfg.mission.refresh_interval_s
            if refresh > 0 and self.clock.age(self.last_mission_refresh_wall, wall_s) >= refresh:
                self._download_wanted = True
            if self._download_wanted and not self.download.active:
                self._download_wanted = False
                self.last_mission_refresh_wall = wall_s
                for out in self.download.start(wall_s):
                    self.send(out)
            was = self.download.state
            for out in self.download.tick(wall_s):
                self.send(out)
            if was != "failed" and self.download.state == "failed":
                notes.append(LinkNote("mission_download_failed", {"error": self.download.error}))
        return notes

    def _request_streams(self) -> None:
        interval_us = 1e6 / self.stream_rate_hz
        self._command(MAV_CMD_SET_MESSAGE_INTERVAL, MSG_HEARTBEAT, 1e6 / HEARTBEAT_REQUEST_HZ)
        self._command(MAV_CMD_SET_MESSAGE_INTERVAL, MSG_ATTITUDE, interval_us)
        if self.poses.source != "global":
            self._command(MAV_CMD_SET_MESSAGE_INTERVAL, MSG_LOCAL_POSITION_NED, interval_us)
        if self.poses.source == "global" or (self.poses.source == "auto" and self.poses.global_used):
            self._command(MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, interval_us)
        if self.use_vessel_mission:
            self._command(MAV_CMD_SET_MESSAGE_INTERVAL, MSG_MISSION_CURRENT, 1e6)

    # ---- commands ---------------------------------------------------------------------
    def send_mode(self, custom_mode: int) -> None:
        self._command(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)

    def send_arm(self, arm: bool) -> None:
        self._command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def send_hold(self) -> None:
        self.send_mode(MODE_HOLD)

    def send_setpoint(self, sp: PositionSetpoint, now_s: float) -> None:
        self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                int(now_s * 1000.0) & 0xFFFFFFFF, *self.target, MAV_FRAME_LOCAL_NED, POSITION_TYPE_MASK,
                sp.north_m, sp.east_m, 0.0, sp.velocity_north_mps, sp.velocity_east_mps, 0.0,
                0.0, 0.0, 0.0, sp.heading_rad, sp.yaw_rate_rps,
            )
        )  # fmt: skip

    def send_thrust(self, th: ThrustSetpoint) -> None:
        self.send(mavlink.MAVLink_manual_control_message(self.target[0], th.x, th.y, INT16_MAX, th.r, 0))

    def report_reached(self, seq: int, next_seq: int | None) -> None:
        """MISSION_ITEM_REACHED(seq), then DO_SET_MISSION_CURRENT(next_seq) when there is one."""
        self.send(mavlink.MAVLink_mission_item_reached_message(seq))
        if next_seq is not None:
            self._command(MAV_CMD_DO_SET_MISSION_CURRENT, next_seq)
