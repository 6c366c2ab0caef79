"""Pose and origin decoding of the vessel's telemetry (pure: no I/O).

LOCAL_POSITION_NED (x, y, vx, vy) with ATTITUDE (yaw, yawspeed) at its time (heading
extrapolated by the yaw rate when ATTITUDE is up to 0.25 s older); BODY velocities
``nu = R(psi)^T (vx, vy)``, ``r = yawspeed`` (eq. (4.5)). ``position_source = "global"``, or
``"auto"`` while no LOCAL_POSITION_NED has arrived for 2 s, uses GLOBAL_POSITION_INT mapped into
the local frame through the origin. Origins: GPS_GLOBAL_ORIGIN as sent; HOME_POSITION's
geodetic position shifted by minus its local (x, y). Non-finite samples are counted and dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from guidance_service.autopilot.records import Pose
from guidance_service.frames import ned_to_body, wrap_pi
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from guidance_service.models.cse1 import VesselState

ATTITUDE_MAX_AGE_S = 0.25
LOCAL_FALLBACK_AFTER_S = 2.0
#: degrees x 1e7 in GLOBAL_POSITION_INT, GPS_GLOBAL_ORIGIN, HOME_POSITION and MISSION_ITEM_INT
GLOBAL_SCALE = 1e7
#: GLOBAL_POSITION_INT.hdg when the heading is unknown
HDG_UNKNOWN = 65535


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


def global_position(msg: Any) -> tuple[float, float, float, float, float | None]:
    """``(lat_deg, lon_deg, vn_mps, ve_mps, heading_rad or None)`` of a GLOBAL_POSITION_INT."""
    hdg = None if msg.hdg == HDG_UNKNOWN else wrap_pi(math.radians(msg.hdg / 100.0))
    return msg.lat / GLOBAL_SCALE, msg.lon / GLOBAL_SCALE, msg.vx / 100.0, msg.vy / 100.0, hdg


def origin_from_gps_global_origin(msg: Any) -> GeodeticOrigin:
    """The vessel's local-frame origin from GPS_GLOBAL_ORIGIN (altitude mm -> m)."""
    return GeodeticOrigin(msg.latitude / GLOBAL_SCALE, msg.longitude / GLOBAL_SCALE, msg.altitude / 1000.0)


def origin_from_home_position(msg: Any) -> GeodeticOrigin:
    """The local-frame origin implied by HOME_POSITION: home's geodetic position moved by
    ``(-x, -y)`` metres (home sits at local ``(x, y)``)."""
    home = GeodeticOrigin(msg.latitude / GLOBAL_SCALE, msg.longitude / GLOBAL_SCALE, msg.altitude / 1000.0)
    lat, lon = ned_to_geodetic(home, -float(msg.x), -float(msg.y))
    return GeodeticOrigin(lat, lon, home.altitude_m)
