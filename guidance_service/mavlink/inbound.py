"""Field checks of inbound MAVLink messages (pure: no I/O).

:data:`FIELD_LIMITS` lists, per message type the daemon reads, every numeric field it uses and
the closed range a credible value lies in (MAVLink units: degE7, mm, cm/s, m, rad, rad/s).
:func:`check_fields` returns the first violation (a non-number, NaN, +-inf or a value outside
its range) or None; the link drops a violating frame whole (docs/security.md).
:func:`statustext_text` decodes STATUSTEXT from the raw frame bytes as UTF-8 with replacement
(pymavlink's own ``text`` has already replaced every non-ASCII byte).
"""

from __future__ import annotations

import math
from typing import Any

_DEG_E7_LAT = 90 * 10_000_000
_DEG_E7_LON = 180 * 10_000_000
#: a local frame larger than this (metres from its origin) is not a harbour
MAX_LOCAL_M = 1.0e7
#: a surface vessel's speed bound for telemetry (m/s)
MAX_SPEED_MPS = 100.0
#: yaw rate bound (rad/s): ~1150 deg/s, far above any hull
MAX_YAW_RATE_RPS = 20.0
#: altitude bounds (mm) of origins: -1 km .. 10 km
ALT_MM = (-1_000_000, 10_000_000)

#: message type -> ((field, lo, hi), ...); ``hi`` may also be an exact allowed sentinel below
FIELD_LIMITS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "HEARTBEAT": (("custom_mode", 0, 0xFFFFFFFF), ("base_mode", 0, 255), ("system_status", 0, 255)),
    "ATTITUDE": (
        ("time_boot_ms", 0, 0xFFFFFFFF),
        ("yaw", -2.0 * math.pi, 2.0 * math.pi),
        ("yawspeed", -MAX_YAW_RATE_RPS, MAX_YAW_RATE_RPS),
    ),
    "LOCAL_POSITION_NED": (
        ("time_boot_ms", 0, 0xFFFFFFFF),
        ("x", -MAX_LOCAL_M, MAX_LOCAL_M),
        ("y", -MAX_LOCAL_M, MAX_LOCAL_M),
        ("vx", -MAX_SPEED_MPS, MAX_SPEED_MPS),
        ("vy", -MAX_SPEED_MPS, MAX_SPEED_MPS),
    ),
    "GLOBAL_POSITION_INT": (
        ("time_boot_ms", 0, 0xFFFFFFFF),
        ("lat", -_DEG_E7_LAT, _DEG_E7_LAT),
        ("lon", -_DEG_E7_LON, _DEG_E7_LON),
        ("vx", -100 * MAX_SPEED_MPS, 100 * MAX_SPEED_MPS),
        ("vy", -100 * MAX_SPEED_MPS, 100 * MAX_SPEED_MPS),
        ("hdg", 0, 65535),
    ),
    "GPS_GLOBAL_ORIGIN": (
        ("latitude", -_DEG_E7_LAT, _DEG_E7_LAT),
        ("longitude", -_DEG_E7_LON, _DEG_E7_LON),
        ("altitude", *ALT_MM),
    ),
    "HOME_POSITION": (
        ("latitude", -_DEG_E7_LAT, _DEG_E7_LAT),
        ("longitude", -_DEG_E7_LON, _DEG_E7_LON),
        ("altitude", *ALT_MM),
        ("x", -MAX_LOCAL_M, MAX_LOCAL_M),
        ("y", -MAX_LOCAL_M, MAX_LOCAL_M),
    ),
    "MISSION_CURRENT": (("seq", 0, 65535),),
    "MISSION_COUNT": (("count", 0, 65535),),
    "MISSION_ITEM_INT": (("seq", 0, 65535), ("command", 0, 65535), ("frame", 0, 255)),
    "MISSION_ITEM": (("seq", 0, 65535), ("command", 0, 65535), ("frame", 0, 255)),
    "MISSION_ACK": (("type", 0, 255),),
    "STATUSTEXT": (("severity", 0, 7),),
    "COMMAND_ACK": (("command", 0, 65535), ("result", 0, 255)),
}
#: GLOBAL_POSITION_INT.hdg is centi-degrees [0, 35999] or 65535 (unknown)
_HDG_MAX = 35999
_HDG_UNKNOWN = 65535


def _bad(name: str, value: Any, lo: float, hi: float) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"{name}={value!r} is not a number"
    if not math.isfinite(value):
        return f"{name}={value!r} is not finite"
    if not lo <= value <= hi:
        return f"{name}={value!r} not in [{lo:g}, {hi:g}]"
    return None


def check_fields(msg: Any) -> str | None:
    """The first field of ``msg`` (a parsed pymavlink message) outside :data:`FIELD_LIMITS`, or None."""
    mtype = msg.get_type()
    for name, lo, hi in FIELD_LIMITS.get(mtype, ()):
        bad = _bad(f"{mtype}.{name}", getattr(msg, name, None), lo, hi)
        if bad is not None:
            return bad
    if mtype == "GLOBAL_POSITION_INT" and _HDG_MAX < msg.hdg < _HDG_UNKNOWN:
        return f"GLOBAL_POSITION_INT.hdg={msg.hdg} not in [0, {_HDG_MAX}] or {_HDG_UNKNOWN}"
    return None


def statustext_text(msg: Any) -> str:
    """STATUSTEXT's text up to its first NUL, UTF-8 decoded with replacement (module docstring)."""
    raw = b""
    try:
        buf = bytes(msg.get_msgbuf())
    except Exception:
        buf = b""
    if len(buf) >= 2 and buf[0] == 0xFD:  # MAVLink 2: 10-byte header, payload (zero-truncated)
        raw = buf[10 : 10 + buf[1]][1:51]
    elif len(buf) >= 2 and buf[0] == 0xFE:  # MAVLink 1: 6-byte header
        raw = buf[6 : 6 + buf[1]][1:51]
    else:
        text = getattr(msg, "text", b"")
        raw = text.encode("utf-8", "replace") if isinstance(text, str) else bytes(text)
    return raw.split(b"\0", 1)[0].decode("utf-8", "replace")


class RateLimiter:
    """At most one event per key per ``period_s``; :meth:`allow` returns how many were suppressed
    since the last one allowed, or None while suppressing."""

    __slots__ = ("_last", "_suppressed", "period_s")

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def allow(self, key: str, now_s: float) -> int | None:
        last = self._last.get(key)
        if last is not None and now_s - last < self.period_s:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return None
        self._last[key] = now_s
        return self._suppressed.pop(key, 0)
