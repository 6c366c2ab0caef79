"""The daemon's MAVLink 2 link to its autopilot: heartbeat, link epochs, receive and dispatch.

Standard MAVLink / ArduPilot conventions only (ArduPilot Rover, or ``sil-vessel``). Own HEARTBEAT
at ``mavlink.heartbeat_hz``, every 0.05 s until the vessel is first heard. The vessel is
``target_system``/``target_component``; mode (``custom_mode``, Rover numbering), armed
(``base_mode`` bit 7) and failsafe (``system_status`` CRITICAL or EMERGENCY) come from its
HEARTBEAT. A new *epoch* starts at the first HEARTBEAT, when the link comes back after
``timeouts.link_lost_s`` of silence, and at a vessel reboot; at each epoch the streams and
origins are requested again (repeated every ``timeouts.command_retry_s`` while the pose arrives
below 80 % of the control rate, at most 5 times; in lockstep, with the streams it never reads
switched off) and the vessel mission is downloaded again.
The mission is also downloaded again when MISSION_CURRENT's ``total`` changes, when the vessel
says "Flight plan received", or every ``mission.refresh_interval_s``.

Hostile input (docs/security.md): every accepted frame is handled in isolation
(:meth:`VesselLink.handle`): each field used is checked against :data:`~.inbound.FIELD_LIMITS`
(finite, in range; text decoded from the raw frame as UTF-8 with replacement) and a frame that
fails, or whose handling raises, is counted by reason (``bad_field``, ``handler_error``) and
dropped, with a rate-limited ``mavlink_rejected`` note; nothing raised by one frame reaches the
loop. With signing on, a frame accepted unsigned (the allow-list) is never trusted: it does not
set mode, arm state or link liveness (counted ``unsigned_ignored``).

Parts: :mod:`.clock` (time), :mod:`.pose` (pose and origins), :mod:`.mission` (download),
:mod:`.commands` (what is sent), :mod:`.tlog` (recording), :mod:`.endpoint` and :mod:`.signing`
(transport), :mod:`.inbound` (field checks).
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from guidance_service.autopilot.modes import MODE_HOLD
from guidance_service.autopilot.records import (
    MissionPlan,
    Pose,
    PositionSetpoint,
    ThrustSetpoint,
    VesselStatus,
)
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.mavlink import commands
from guidance_service.mavlink.clock import VesselClock
from guidance_service.mavlink.dialect import message_id
from guidance_service.mavlink.endpoint import MavlinkEndpoint, Received
from guidance_service.mavlink.inbound import RateLimiter, check_fields, statustext_text
from guidance_service.mavlink.mission import MissionDownload, targets_from_items
from guidance_service.mavlink.pose import (
    PoseTracker,
    global_position,
    origin_from_gps_global_origin,
    origin_from_home_position,
)
from guidance_service.mavlink.signing import key_file_problem, read_signing_key
from guidance_service.mavlink.tlog import TlogWriter

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_STATE_CRITICAL = 5
MAV_STATE_EMERGENCY = 6
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_RESULT_ACCEPTED = 0
STREAM_REQUESTS_PER_EPOCH = 5
#: telemetry streams of an ArduPilot-like vessel the link does not read (SYS_STATUS, GPS_RAW_INT,
#: SERVO_OUTPUT_RAW, VFR_HUD, BATTERY_STATUS, EXTENDED_SYS_STATE, NAMED_VALUE_INT,
#: ACTUATOR_OUTPUT_STATUS); in lockstep they are switched off at each stream request
UNREAD_STREAMS = (1, 24, 36, 74, 147, 245, 252, 375)
FLIGHT_PLAN_TEXT = "flight plan received"
DISCOVERY_PERIOD_S = 0.05
#: NAMED_VALUE_INT of a lockstep simulator: its traffic reports published so far
LOCKSTEP_TRACKS = "LS_TRACKS"


def _name(raw: Any) -> str:
    b = raw.encode("latin-1") if isinstance(raw, str) else bytes(raw)
    return b.split(b"\0", 1)[0].decode("ascii", "replace")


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
        self.clock = VesselClock(cfg.clock.source, cfg.clock.max_rate, lockstep=cfg.clock.lockstep)
        self.poses = PoseTracker(m.position_source)
        key = read_signing_key(m.signing_key_file) if m.signing_key_file else None
        #: a warning about the key file (group/world readable), for the daemon to log
        self.key_file_warning = key_file_problem(m.signing_key_file) if m.signing_key_file else None
        allow = frozenset(message_id(n) for n in m.signing_allow_unsigned)
        self.endpoint = MavlinkEndpoint.open(
            0, m.url, m.system_id, m.component_id, key, allow, m.udp_receive_buffer_bytes,
            max_peers=m.udpin_max_peers, peer_timeout_s=m.udpin_peer_timeout_s,
        )  # fmt: skip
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
        #: frames dropped by the link itself, by reason (bad_field, handler_error, unsigned_ignored)
        self.dropped: dict[str, int] = {"bad_field": 0, "handler_error": 0, "unsigned_ignored": 0}
        self._reject_notes = RateLimiter(period_s=1.0)
        self._unix_time = unix_time
        self._received: list[Any] = []
        #: lockstep: the vessel's count of traffic reports published (NAMED_VALUE_INT LS_TRACKS)
        self.lockstep_tracks = 0
        #: the last message sent (lockstep: is the setpoint the answer?)
        self.last_sent: Any = None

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
        """Rejected frames by reason (signature, bad_data, unknown, recv_error, foreign_peer,
        peer_cap, pose, bad_field, handler_error, unsigned_ignored)."""
        c = self.endpoint.counters
        return {
            "signature": c.signature,
            "bad_data": c.bad_data,
            "unknown": c.unknown,
            "recv_error": c.recv_errors,
            "foreign_peer": c.foreign_peer,
            "peer_cap": c.peer_cap,
            "pose": self.poses.rejected,
            **self.dropped,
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
        self.last_sent = msg
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())

    def _send_all(self, msgs: list[Any]) -> None:
        for msg in msgs:
            self.send(msg)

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
            if self.tlog is not None:
                self.tlog.write(r.msg.get_msgbuf())
            self.handle(r, self.clock.wall(wall_s), notes)  # in lockstep: this message's vessel time
        if self.last_rx_wall is not None:
            age = self.clock.age(self.last_rx_wall, wall_s)
            if self.link_up and age > self.link_lost_s:
                self.link_up = False
                notes.append(LinkNote("link_lost", {"age_s": round(age, 3)}))
        return notes

    def handle(self, r: Received, wall_s: float, notes: list[LinkNote]) -> None:
        """Handle one accepted frame in isolation (module docstring): never raises ``Exception``."""
        msg = r.msg
        self.frames_in += 1
        try:
            if (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
                self.foreign += 1
                return
            if not r.trusted:
                self._drop("unsigned_ignored", msg, "accepted unsigned: not trusted", wall_s, notes)
                return
            bad = check_fields(msg)
            if bad is not None:
                self._drop("bad_field", msg, bad, wall_s, notes)
                return
            self._handle(msg, wall_s, notes)
        except Exception as exc:  # one frame never stops the loop
            self._drop("handler_error", msg, f"{type(exc).__name__}: {exc}", wall_s, notes)

    def _drop(self, reason: str, msg: Any, detail: str, wall_s: float, notes: list[LinkNote]) -> None:
        self.dropped[reason] += 1
        suppressed = self._reject_notes.allow(reason, wall_s)
        if suppressed is not None:
            try:
                mtype = str(msg.get_type())
            except Exception:
                mtype = "?"
            notes.append(
                LinkNote(
                    "mavlink_rejected",
                    {"reason": reason, "type": mtype, "detail": detail[:160], "suppressed": suppressed},
                )
            )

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
            lat, lon, vn, ve, hdg = global_position(msg)
            if self.poses.on_global(ts, lat, lon, vn, ve, hdg, self.origin) is not None:
                self.new_pose = True
        elif t == "GPS_GLOBAL_ORIGIN":
            o = origin_from_gps_global_origin(msg)
            if o != self.vessel_origin:
                self.vessel_origin = o
                notes.append(
                    LinkNote(
                        "origin",
                        {"source": "GPS_GLOBAL_ORIGIN", "lat": o.latitude_deg, "lon": o.longitude_deg},
                    )
                )
        elif t == "HOME_POSITION":
            o = origin_from_home_position(msg)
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
            s = statustext_text(msg)
            self.statustexts = [*self.statustexts[-19:], s]
            notes.append(LinkNote("vessel_text", {"severity": int(msg.severity), "text": s}))
            if self.use_vessel_mission and FLIGHT_PLAN_TEXT in s.lower():
                self._download_wanted = True
        elif t == "NAMED_VALUE_INT" and _name(msg.name) == LOCKSTEP_TRACKS:
            self.lockstep_tracks = int(msg.value)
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
            self.send(commands.heartbeat())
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
                self._send_all(commands.origin_requests(self.target))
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
        p = self.poses
        requests = commands.stream_requests(
            self.target, self.stream_rate_hz, p.source, p.global_used, self.use_vessel_mission
        )
        if self.cfg.clock.lockstep:  # the simulator: the streams the link never reads, off
            requests += [
                commands.command_long(self.target, commands.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1)
                for msg_id in UNREAD_STREAMS
            ]
        self._send_all(requests)

    # ---- commands ---------------------------------------------------------------------
    def send_mode(self, custom_mode: int) -> None:
        self.send(commands.set_mode(self.target, custom_mode))

    def send_arm(self, arm: bool) -> None:
        self.send(commands.arm(self.target, arm))

    def send_hold(self) -> None:
        self.send_mode(MODE_HOLD)

    def send_setpoint(self, sp: PositionSetpoint, now_s: float) -> None:
        self.send(commands.position_target(self.target, sp, now_s))

    def send_thrust(self, th: ThrustSetpoint) -> None:
        self.send(commands.manual_control(self.target, th))

    def report_reached(self, seq: int, next_seq: int | None) -> None:
        """MISSION_ITEM_REACHED(seq), then DO_SET_MISSION_CURRENT(next_seq) when there is one."""
        self._send_all(commands.item_reached(self.target, seq, next_seq))
