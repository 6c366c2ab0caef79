"""The MAVLink mission protocol server, as ArduPilot serves it. No I/O, no clocks.

:class:`MissionServer` consumes decoded mission messages and returns the replies as
``(link, message)`` pairs (``link = None``: every link; a negative ``link``: every link but
``-1 - link``). Time comes in as an argument
(``now_s``); the SIL passes its *wall* clock here, because retry/timeout of a transfer is
about the partner on the wire, not about the simulated vessel (the mission never changes
the trajectory by itself).

Conventions (ArduPilot):

* seq 0 is the home position. A download always starts with the home item (the configured
  home, MAV_FRAME_GLOBAL); an uploaded item 0 is validated and then replaced by home. An
  "empty" mission therefore has count 1.
* Upload: MISSION_COUNT -> MISSION_REQUEST_INT(0..count-1) -> MISSION_ITEM_INT (or the
  deprecated MISSION_ITEM) -> MISSION_ACK. The new mission replaces the old one atomically
  when the last item has arrived. An item with the wrong seq is ignored and the expected one
  requested again; a request is repeated every ``retry_s`` without answer, and after
  ``max_retries`` the transfer is cancelled (MISSION_ACK OPERATION_CANCELLED). A new
  MISSION_COUNT from the same partner restarts the transfer; from another partner it is
  DENIED while one is in progress.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT,
  MISSION_REQUEST(seq) -> MISSION_ITEM (ArduPilot answers the deprecated request in kind).
* MISSION_CLEAR_ALL -> MISSION_ACK ACCEPTED. MISSION_SET_CURRENT and
  MAV_CMD_DO_SET_MISSION_CURRENT set the current item. MISSION_ITEM_REACHED from a companion
  computer (the guidance daemon drives the vessel in GUIDED and reports progress) marks that
  item reached, makes the next one current and is relayed to the other links.
* Items: MAV_CMD_NAV_WAYPOINT only (else MAV_MISSION_UNSUPPORTED); frames MAV_FRAME_GLOBAL,
  GLOBAL_INT, GLOBAL_RELATIVE_ALT, GLOBAL_RELATIVE_ALT_INT (x, y = lat, lon in 1e-7 deg) and
  MAV_FRAME_LOCAL_NED (x, y = north, east in 1e-4 m in MISSION_ITEM_INT, metres in MISSION_ITEM)
  (else MAV_MISSION_UNSUPPORTED_FRAME). param1-4 may be NaN ("use default", as MAVLink allows)
  but not infinite; x, y, z must be finite and in range. Only MAV_MISSION_TYPE_MISSION is
  stored: fence and rally lists download as empty, uploads of them are UNSUPPORTED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from guidance_service.mavlink.dialect import mavlink

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
GLOBAL_FRAMES = frozenset(
    {MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
SUPPORTED_FRAMES = GLOBAL_FRAMES | {MAV_FRAME_LOCAL_NED}
MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY = 0, 1, 2

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_UNSUPPORTED_FRAME = 2
MAV_MISSION_UNSUPPORTED = 3
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_INVALID_PARAM1 = 6
MAV_MISSION_INVALID_PARAM5_X = 10
MAV_MISSION_INVALID_PARAM6_Y = 11
MAV_MISSION_INVALID_PARAM7 = 12
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_DENIED = 14
MAV_MISSION_OPERATION_CANCELLED = 15

MISSION_STATE_NO_MISSION = 1
MISSION_STATE_NOT_STARTED = 2
MISSION_STATE_ACTIVE = 3
MISSION_STATE_COMPLETE = 5

LOCAL_SCALE = 1e4  # MISSION_ITEM_INT local x/y: metres * 1e4
GLOBAL_SCALE = 1e7  # degrees * 1e7

Out = list[tuple[int | None, Any]]


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One stored item, MISSION_ITEM_INT fields (x, y scaled integers)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def latitude_deg(self) -> float:
        """Latitude of a global-frame item."""
        return self.x / GLOBAL_SCALE

    @property
    def longitude_deg(self) -> float:
        """Longitude of a global-frame item."""
        return self.y / GLOBAL_SCALE

    @property
    def north_m(self) -> float:
        """North of a MAV_FRAME_LOCAL_NED item."""
        return self.x / LOCAL_SCALE

    @property
    def east_m(self) -> float:
        """East of a MAV_FRAME_LOCAL_NED item."""
        return self.y / LOCAL_SCALE


def _finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def item_from_message(msg: Any, max_local_m: float = 1e5) -> tuple[MissionItem | None, int]:
    """Validate a MISSION_ITEM_INT / MISSION_ITEM: ``(item, MAV_MISSION_ACCEPTED)`` or ``(None, error)``."""
    if msg.command != MAV_CMD_NAV_WAYPOINT:
        return None, MAV_MISSION_UNSUPPORTED
    if msg.frame not in SUPPORTED_FRAMES:
        return None, MAV_MISSION_UNSUPPORTED_FRAME
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    for i, v in enumerate(params):
        if not isinstance(v, int | float) or math.isinf(v):
            return None, MAV_MISSION_INVALID_PARAM1 + i
    is_int = msg.get_type() == "MISSION_ITEM_INT"
    glob = msg.frame in GLOBAL_FRAMES
    scale = GLOBAL_SCALE if glob else LOCAL_SCALE
    if is_int:
        x, y = int(msg.x), int(msg.y)
    else:
        if not (_finite(msg.x) and _finite(msg.y)):
            return None, MAV_MISSION_INVALID_PARAM5_X if not _finite(msg.x) else MAV_MISSION_INVALID_PARAM6_Y
        x, y = round(msg.x * scale), round(msg.y * scale)
    if glob:
        if abs(x) > 90 * GLOBAL_SCALE:
            return None, MAV_MISSION_INVALID_PARAM5_X
        if abs(y) > 180 * GLOBAL_SCALE:
            return None, MAV_MISSION_INVALID_PARAM6_Y
    else:
        if abs(x) > max_local_m * LOCAL_SCALE:
            return None, MAV_MISSION_INVALID_PARAM5_X
        if abs(y) > max_local_m * LOCAL_SCALE:
            return None, MAV_MISSION_INVALID_PARAM6_Y
    if not _finite(msg.z):
        return None, MAV_MISSION_INVALID_PARAM7
    item = MissionItem(
        int(msg.seq), int(msg.frame), int(msg.command), int(msg.current), int(msg.autocontinue),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), x, y, float(msg.z),
    )  # fmt: skip
    return item, MAV_MISSION_ACCEPTED


@dataclass(slots=True)
class _Upload:
    link: int
    partner: tuple[int, int]
    count: int
    expected: int
    items: list[MissionItem]
    last_request_s: float
    retries: int


class MissionServer:
    """Mission storage and the upload/download transactions (see the module docstring)."""

    def __init__(
        self,
        home: tuple[float, float, float],
        max_items: int = 1000,
        retry_s: float = 1.0,
        max_retries: int = 5,
    ) -> None:
        """``home`` = (latitude_deg, longitude_deg, altitude_m) reported as item 0."""
        self.home = home
        self.max_items = max_items
        self.retry_s = retry_s
        self.max_retries = max_retries
        self.items: tuple[MissionItem, ...] = (self._home_item(),)
        self.current = 0
        self.reached = -1
        self.upload: _Upload | None = None
        self.rejected = 0
        self.active = False  # the vessel runs the mission (AUTO): MISSION_CURRENT says ACTIVE

    # ---- storage -----------------------------------------------------------------------
    def _home_item(self) -> MissionItem:
        lat, lon, alt = self.home
        return MissionItem(
            0, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
            round(lat * GLOBAL_SCALE), round(lon * GLOBAL_SCALE), float(alt),
        )  # fmt: skip

    @property
    def count(self) -> int:
        """Items on the vehicle including home (>= 1)."""
        return len(self.items)

    @property
    def waypoints(self) -> tuple[MissionItem, ...]:
        """The mission proper (items 1..count-1)."""
        return self.items[1:]

    def mission_current(self) -> Any:
        """MISSION_CURRENT for the current state (total excludes home; UINT16_MAX: no mission)."""
        n = self.count - 1
        if n == 0:
            return mavlink.MAVLink_mission_current_message(self.current, 0xFFFF, MISSION_STATE_NO_MISSION, 0)
        if self.reached >= n:
            state = MISSION_STATE_COMPLETE
        elif self.reached >= 1 or self.active:
            state = MISSION_STATE_ACTIVE
        else:
            state = MISSION_STATE_NOT_STARTED
        return mavlink.MAVLink_mission_current_message(self.current, n, state, 0)

    # ---- message handling --------------------------------------------------------------
    def handle(self, link: int, msg: Any, now_s: float) -> Out:
        """Handle one mission-protocol message arriving on ``link``; returns the replies."""
        t = msg.get_type()
        fn = getattr(self, "_on_" + t.lower(), None)
        if fn is None:
            return []
        return fn(link, msg, now_s)

    MESSAGES = frozenset(
        {
            "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
            "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
            "MISSION_SET_CURRENT", "MISSION_ITEM_REACHED",
        }
    )  # fmt: skip

    @staticmethod
    def _src(msg: Any) -> tuple[int, int]:
        return (msg.get_srcSystem(), msg.get_srcComponent())

    def _ack(self, link: int, partner: tuple[int, int], result: int, mission_type: int = 0) -> Out:
        return [(link, mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type))]

    def _request(self, up: _Upload, now_s: float) -> Out:
        up.last_request_s = now_s
        msg = mavlink.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], up.expected, 0)
        return [(up.link, msg)]

    def _on_mission_count(self, link: int, msg: Any, now_s: float) -> Out:
        src = self._src(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype != MISSION_TYPE_MISSION:
            self.rejected += 1
            return self._ack(link, src, MAV_MISSION_UNSUPPORTED, mtype)
        up = self.upload
        if up is not None and (up.link, up.partner) != (link, src):
            return self._ack(link, src, MAV_MISSION_DENIED)
        count = int(msg.count)
        if count > self.max_items:
            self.upload = None
            return self._ack(link, src, MAV_MISSION_NO_SPACE)
        if count == 0:
            self.upload = None
            self._clear()
            return self._ack(link, src, MAV_MISSION_ACCEPTED)
        self.upload = _Upload(link, src, count, 0, [], now_s, 0)
        return self._request(self.upload, now_s)

    def _on_mission_item_int(self, link: int, msg: Any, now_s: float) -> Out:
        up = self.upload
        if up is None or (up.link, up.partner) != (link, self._src(msg)):
            return []
        if getattr(msg, "mission_type", 0) != MISSION_TYPE_MISSION:
            return []
        if msg.seq != up.expected:
            return self._request(up, now_s)
        item, result = item_from_message(msg)
        if item is None:
            self.upload = None
            self.rejected += 1
            return self._ack(link, up.partner, result)
        up.items.append(item)
        up.expected += 1
        up.retries = 0
        if up.expected < up.count:
            return self._request(up, now_s)
        self.upload = None
        self.items = (self._home_item(), *up.items[1:])
        self.current = 1 if self.count > 1 else 0
        self.reached = -1
        out = self._ack(link, up.partner, MAV_MISSION_ACCEPTED)
        out.append((None, mavlink.MAVLink_statustext_message(6, b"Flight plan received")))
        return out

    _on_mission_item = _on_mission_item_int

    def _on_mission_request_list(self, link: int, msg: Any, now_s: float) -> Out:
        src = self._src(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype == MISSION_TYPE_MISSION:
            n = self.count
        elif mtype in (MISSION_TYPE_FENCE, MISSION_TYPE_RALLY):
            n = 0
        else:
            self.rejected += 1
            return self._ack(link, src, MAV_MISSION_UNSUPPORTED, mtype)
        return [(link, mavlink.MAVLink_mission_count_message(src[0], src[1], n, mtype))]

    def _send_item(self, link: int, msg: Any, as_int: bool) -> Out:
        src = self._src(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype != MISSION_TYPE_MISSION or not 0 <= msg.seq < self.count:
            self.rejected += 1
            return self._ack(link, src, MAV_MISSION_INVALID_SEQUENCE, mtype)
        it = self.items[msg.seq]
        current = 1 if it.seq == self.current else 0
        common = (src[0], src[1], it.seq, it.frame, it.command, current, it.autocontinue)
        params = (it.param1, it.param2, it.param3, it.param4)
        if as_int:
            out = mavlink.MAVLink_mission_item_int_message(*common, *params, it.x, it.y, it.z, 0)
        else:
            scale = GLOBAL_SCALE if it.is_global else LOCAL_SCALE
            out = mavlink.MAVLink_mission_item_message(*common, *params, it.x / scale, it.y / scale, it.z, 0)
        return [(link, out)]

    def _on_mission_request_int(self, link: int, msg: Any, now_s: float) -> Out:
        return self._send_item(link, msg, True)

    def _on_mission_request(self, link: int, msg: Any, now_s: float) -> Out:
        return self._send_item(link, msg, False)

    def _on_mission_ack(self, link: int, msg: Any, now_s: float) -> Out:
        up = self.upload
        if (
            up is not None
            and (up.link, up.partner) == (link, self._src(msg))
            and msg.type != MAV_MISSION_ACCEPTED
        ):
            self.upload = None  # the partner cancelled its upload
        return []

    def _clear(self) -> None:
        self.items = (self._home_item(),)
        self.current = 0
        self.reached = -1

    def _on_mission_clear_all(self, link: int, msg: Any, now_s: float) -> Out:
        mtype = getattr(msg, "mission_type", 0)
        if mtype == MISSION_TYPE_MISSION:
            self.upload = None
            self._clear()
        return self._ack(link, self._src(msg), MAV_MISSION_ACCEPTED, mtype)

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` current (False if out of range)."""
        if not 0 <= seq < self.count:
            self.rejected += 1
            return False
        self.current = seq
        return True

    def _on_mission_set_current(self, link: int, msg: Any, now_s: float) -> Out:
        if not self.set_current(int(msg.seq)):
            return [(link, mavlink.MAVLink_statustext_message(4, b"Mission: bad MISSION_SET_CURRENT seq"))]
        return [(None, self.mission_current())]

    def mark_reached(self, seq: int) -> bool:
        """Item ``seq`` reached: the next one (or the last) becomes current. False if out of range."""
        if not 1 <= seq < self.count:
            self.rejected += 1
            return False
        self.reached = seq
        self.current = min(seq + 1, self.count - 1)
        return True

    @property
    def complete(self) -> bool:
        """Whether the last item has been reached."""
        return self.count > 1 and self.reached >= self.count - 1

    def _on_mission_item_reached(self, link: int, msg: Any, now_s: float) -> Out:
        seq = int(msg.seq)
        if not self.mark_reached(seq):
            return []
        relay = mavlink.MAVLink_mission_item_reached_message(seq)
        return [(-1 - link, relay), (None, self.mission_current())]

    # ---- timeouts ----------------------------------------------------------------------
    def tick(self, now_s: float) -> Out:
        """Repeat an unanswered item request, or cancel the upload after ``max_retries``."""
        up = self.upload
        if up is None or now_s - up.last_request_s < self.retry_s:
            return []
        if up.retries >= self.max_retries:
            self.upload = None
            return self._ack(up.link, up.partner, MAV_MISSION_OPERATION_CANCELLED)
        up.retries += 1
        return self._request(up, now_s)
