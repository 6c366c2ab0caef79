"""The tracks the daemon plans against, to the ground station as MAVLink ``AIS_VESSEL`` (301).

Pure parts: :func:`ais_vessel_fields` (one track -> the message fields) and :class:`AisRateLimiter`
(which tracks are sent when); :class:`AisForwarder` is the thin part the daemon calls each loop
iteration with its vessel link and track table.

Fields (MAVLink common.xml; units degE7, cdeg, cm/s, ddeg/s), each flagged valid only when known:

* position: the track predicted to now at constant velocity, as the planners see it: from its
  latitude/longitude by dead reckoning on a sphere of radius :data:`EARTH_RADIUS_M`
  (:func:`predict_geodetic`), or from its north/east through the daemon's origin when it has no
  geodetic position; ``AIS_FLAGS_POSITION_ACCURACY`` is never set (accuracy unknown).
* COG (``VALID_COG`` when SOG > 0), velocity (``VALID_VELOCITY``; ``HIGH_VELOCITY`` above
  52.5765 m/s, the AIS limit 102.2 kn, the value then clamped), turn rate (``VALID_TURN_RATE``;
  ``TURN_RATE_SIGN_ONLY`` when |rate| exceeds the int8 range, clamped to +-127).
* heading: 36000 when unknown (MAVLink has no valid-heading flag; 36000 is outside [0, 35999]).
* dimensions: a Track carries length and beam only, so the reference point is taken at the centre
  (bow = stern = length/2, port = starboard = beam/2; ``VALID_DIMENSIONS`` when both are known,
  the ``LARGE_*`` flags above the AIS field limits 511 m and 63 m, the value then clamped).
* MMSI: the track's; a track without one (simulated traffic) gets a stable synthetic number
  ``900000000 + crc32(key) mod 10^8`` (the 9xx range is no ship's maritime identification digits)
  when ``non_ais_tracks`` is on. Name, callsign and type are not in a Track: empty / unknown.
* ``tslc``: seconds since the track's latest report, on the daemon's track clock.

Rate limit: nearest first (distance from the own vessel, else from the origin), at most
``max_targets`` tracks, each at most once per ``period_s``, and at most ``max_rate_hz`` messages
per second overall (a token bucket of one second's worth).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from guidance_service.geodesy import GeodeticOriginLike, ned_to_geodetic
from guidance_service.params.schema import field_spec

FLAG_POSITION_ACCURACY = 1
FLAG_VALID_COG = 2
FLAG_VALID_VELOCITY = 4
FLAG_HIGH_VELOCITY = 8
FLAG_VALID_TURN_RATE = 16
FLAG_TURN_RATE_SIGN_ONLY = 32
FLAG_VALID_DIMENSIONS = 64
FLAG_LARGE_BOW = 128
FLAG_LARGE_STERN = 256
FLAG_LARGE_PORT = 512
FLAG_LARGE_STARBOARD = 1024
HEADING_UNKNOWN_CDEG = 36000
HIGH_VELOCITY_MPS = 52.5765
AIS_NAV_UNKNOWN = 15
#: mean Earth radius (IUGG), for dead reckoning over seconds
EARTH_RADIUS_M = 6_371_008.8


@dataclass(frozen=True, slots=True)
class AisOutParams:
    """``[ais_out]``: AIS_VESSEL messages of the tracks to the vessel link (ground stations)."""

    enabled: bool = field_spec(True, doc="send AIS_VESSEL (301) for the tracks planned against")
    max_targets: int = field_spec(20, lo=1, hi=1000, doc="the nearest tracks sent, at most")
    period_s: float = field_spec(
        2.0, lo=0.1, hi=3600.0, unit="s (wall)", doc="each track is sent at most once per period"
    )
    max_rate_hz: float = field_spec(10.0, lo=0.1, hi=1000.0, unit="Hz (wall)", doc="AIS_VESSEL per second")
    non_ais_tracks: bool = field_spec(
        True, doc="also send tracks without an MMSI (simulated traffic), with a synthetic 9xxxxxxxx MMSI"
    )


class Target(NamedTuple):
    """One track as the forwarder sees it (position already predicted to ``t_s``)."""

    key: str
    mmsi: int | None
    north_m: float
    east_m: float
    course_deg: float
    speed_mps: float
    heading_deg: float | None
    rate_of_turn_dps: float | None
    navigational_status: int
    length_m: float
    beam_m: float
    report_t_s: float
    latitude_deg: float | None = None
    """Geodetic position predicted to now, when the track has one."""
    longitude_deg: float | None = None


def predict_geodetic(
    lat_deg: float, lon_deg: float, vn_mps: float, ve_mps: float, dt_s: float
) -> tuple[float, float]:
    """Dead reckoning: ``lat + vn dt / R``, ``lon + ve dt / (R cos lat)`` (degrees; longitude wrapped)."""
    lat = lat_deg + math.degrees(vn_mps * dt_s / EARTH_RADIUS_M)
    c = math.cos(math.radians(lat_deg))
    lon = lon_deg + (math.degrees(ve_mps * dt_s / (EARTH_RADIUS_M * c)) if c > 1e-9 else 0.0)
    lat = max(-90.0, min(90.0, lat))
    return lat, (lon + 180.0) % 360.0 - 180.0


def synthetic_mmsi(key: str) -> int:
    """A stable 9-digit number in 900000000..999999999 for a track without an MMSI."""
    return 900_000_000 + zlib.crc32(key.encode("utf-8")) % 100_000_000


def _half(size_m: float, limit: int, flag: int) -> tuple[int, int]:
    v = round(size_m / 2.0)
    return (limit, flag) if v > limit else (max(0, v), 0)


def ais_vessel_fields(target: Target, origin: GeodeticOriginLike, now_s: float, mmsi: int) -> dict[str, Any]:
    """Keyword arguments of ``MAVLink_ais_vessel_message`` for one target (module docstring)."""
    if target.latitude_deg is not None and target.longitude_deg is not None:
        lat, lon = target.latitude_deg, target.longitude_deg
    else:
        lat, lon = ned_to_geodetic(origin, target.north_m, target.east_m)
    flags = 0
    sog = max(0.0, target.speed_mps)
    if sog > HIGH_VELOCITY_MPS:
        flags |= FLAG_HIGH_VELOCITY
        sog = HIGH_VELOCITY_MPS
    flags |= FLAG_VALID_VELOCITY
    if sog > 0.0:
        flags |= FLAG_VALID_COG
    turn = 0
    if target.rate_of_turn_dps is not None:
        flags |= FLAG_VALID_TURN_RATE
        turn = round(target.rate_of_turn_dps * 10.0)
        if abs(turn) > 127:
            flags |= FLAG_TURN_RATE_SIGN_ONLY
            turn = 127 if turn > 0 else -127
    bow = stern = port = starboard = 0
    if target.length_m > 0.0 and target.beam_m > 0.0:
        flags |= FLAG_VALID_DIMENSIONS
        bow, f1 = _half(target.length_m, 511, FLAG_LARGE_BOW)
        stern, f2 = _half(target.length_m, 511, FLAG_LARGE_STERN)
        port, f3 = _half(target.beam_m, 63, FLAG_LARGE_PORT)
        starboard, f4 = _half(target.beam_m, 63, FLAG_LARGE_STARBOARD)
        flags |= f1 | f2 | f3 | f4
    heading = (
        HEADING_UNKNOWN_CDEG if target.heading_deg is None else round(target.heading_deg * 100.0) % 36000
    )
    status = target.navigational_status if 0 <= target.navigational_status <= 15 else AIS_NAV_UNKNOWN
    return {
        "MMSI": mmsi,
        "lat": round(lat * 1e7),
        "lon": round(lon * 1e7),
        "COG": round(target.course_deg % 360.0 * 100.0) % 36000,
        "heading": heading,
        "velocity": min(65535, round(sog * 100.0)),
        "turn_rate": turn,
        "navigational_status": status,
        "type": 0,
        "dimension_bow": bow,
        "dimension_stern": stern,
        "dimension_port": port,
        "dimension_starboard": starboard,
        "callsign": b"",
        "name": b"",
        "tslc": int(min(65535.0, max(0.0, now_s - target.report_t_s))),
        "flags": flags,
    }


class AisRateLimiter:
    """Which targets to send now (module docstring); ``wall_s`` is a monotonic clock."""

    def __init__(self, params: AisOutParams) -> None:
        self.p = params
        self._last: dict[str, float] = {}
        self._tokens = params.max_rate_hz
        self._t: float | None = None

    def select(self, targets: Sequence[Target], own_ne: tuple[float, float], wall_s: float) -> list[Target]:
        """The targets due, nearest first (the token bucket and per-target period applied)."""
        p = self.p
        if self._t is not None:
            self._tokens = min(p.max_rate_hz, self._tokens + (wall_s - self._t) * p.max_rate_hz)
        self._t = wall_s
        n0, e0 = own_ne
        nearest = sorted(targets, key=lambda t: (math.hypot(t.north_m - n0, t.east_m - e0), t.key))[
            : p.max_targets
        ]
        out = []
        for t in nearest:
            if self._tokens < 1.0:
                break
            if wall_s - self._last.get(t.key, -math.inf) < p.period_s:
                continue
            self._last[t.key] = wall_s
            self._tokens -= 1.0
            out.append(t)
        live = {t.key for t in targets}
        for k in [k for k in self._last if k not in live]:
            del self._last[k]
        return out


class AisForwarder:
    """Sends AIS_VESSEL for the track table's tracks over the vessel link (the daemon's hook).

    ``sent`` counts the messages, ``errors`` the send failures (never raised)."""

    def __init__(self, params: AisOutParams) -> None:
        self.params = params
        self.limiter = AisRateLimiter(params)
        self.sent = 0
        self.errors = 0
        self.last_error = ""

    def tick(self, link: Any, table: Any, stamp_s: float, wall_s: float) -> int:
        """Send what is due; returns how many were sent."""
        from guidance_service.mavlink.dialect import mavlink

        try:
            origin = link.origin
            targets = self._targets(table, stamp_s, origin)
            pose = link.pose
            own = (pose.state.north_m, pose.state.east_m) if pose is not None else (0.0, 0.0)
            n = 0
            for t in self.limiter.select(targets, own, wall_s):
                mmsi = t.mmsi if t.mmsi is not None else synthetic_mmsi(t.key)
                link.send(mavlink.MAVLink_ais_vessel_message(**ais_vessel_fields(t, origin, stamp_s, mmsi)))
                n += 1
        except Exception as exc:  # the planning loop never stops for a ground-station message
            self.errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            return 0
        self.sent += n
        return n

    def _targets(self, table: Any, stamp_s: float, origin: GeodeticOriginLike) -> list[Target]:
        out = []
        for ob in table.obstacles_at(stamp_s, origin):
            rec = table.get(ob.id)
            if rec is None or (rec.mmsi is None and not self.params.non_ais_tracks):
                continue
            lat = lon = None
            if rec.latitude_deg is not None and rec.longitude_deg is not None:
                lat, lon = predict_geodetic(
                    rec.latitude_deg, rec.longitude_deg, rec.velocity_north_mps, rec.velocity_east_mps,
                    stamp_s - rec.timestamp_s,
                )  # fmt: skip
            out.append(
                Target(
                    ob.id,
                    rec.mmsi,
                    ob.north_m,
                    ob.east_m,
                    rec.course_over_ground_deg,
                    rec.speed_over_ground_mps,
                    rec.heading_deg,
                    rec.rate_of_turn_dps,
                    rec.navigational_status,
                    rec.length_m,
                    rec.beam_m,
                    rec.timestamp_s,
                    lat,
                    lon,
                )
            )
        return out
