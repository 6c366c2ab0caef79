"""Mission download, ground-station side (pure: wall time passed in; returns what to send).

MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT ... ->
MISSION_ACK, a request repeated after ``item_timeout_s``, at most ``max_retries`` times. Each
MAV_CMD_NAV_WAYPOINT becomes a target; global frames are mapped to NED through the origin
(degrees x 1e7 in MISSION_ITEM_INT), MAV_FRAME_LOCAL_NED items are metres x 1e4. Item 0 of an
ArduPilot mission is home and is skipped.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any

from guidance_service.autopilot.records import Target
from guidance_service.geodesy import geodetic_to_ned
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.inbound import MAX_LOCAL_M
from guidance_service.mavlink.pose import GLOBAL_SCALE

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_LOCAL_NED = 1
GLOBAL_FRAMES = frozenset({0, 3, 5, 6})
MAV_MISSION_ACCEPTED = 0
LOCAL_SCALE = 1e4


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
    other commands, unsupported frames and positions off the globe or beyond ``MAX_LOCAL_M``."""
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
        ok = math.isfinite(n) and math.isfinite(e) and abs(n) <= MAX_LOCAL_M and abs(e) <= MAX_LOCAL_M
        return (n, e) if ok else None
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
