"""Decoded AIS messages -> :class:`~guidance_service.tracks.report.TrackReport`, per MMSI.

Static data (message 5, 19, 24 part A/B: length, beam, name, ship type) is kept per MMSI in a
bounded store and merged into every later position report (1, 2, 3, 18, 19, 27) of that MMSI.
Units: SOG knots -> m/s (1 kn = 1852/3600 m/s), rate of turn degrees per minute (pyais' value,
the inverse of ROT_AIS = 4.733 sqrt(ROT)) -> degrees per second.

"Not available" values (ITU-R M.1371-5) never become numbers:

===================  ======================  =============================================
field                not available           effect
===================  ======================  =============================================
latitude/longitude   91 / 181                rejected ``no_position`` (no report)
SOG                  102.3 kn (63 kn in 27)  rejected ``no_speed`` (velocity unknown)
COG                  360 (511 in 27)         SOG <= ``drift_kn``: reported stationary (SOG 0,
                                             COG 0; a notice ``course_unknown_drifting``),
                                             else rejected ``no_course``
heading              511                     absent (``heading_deg`` None)
rate of turn         -128, +-127 (no TI)     absent (``rate_of_turn_dps`` None)
length, beam         0                       0 (the Track convention for "unknown")
===================  ======================  =============================================

Other message-level reasons: ``bad_mmsi`` (0 or more than 9 digits), ``bad_position``
(latitude outside [-90, 90], longitude outside [-180, 180]), ``own_vessel`` (``!AIVDO``),
``too_far`` (beyond ``max_range_m`` of the origin).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from typing import Any, NamedTuple

from guidance_service.ais.decode import (
    ASSEMBLY_REASONS,
    POSITION_TYPES,
    SENTENCE_REASONS,
    Assembler,
    Decoded,
    Rejected,
)
from guidance_service.ais.interval import report_interval_s
from guidance_service.geodesy import GeodeticOriginLike, geodetic_to_ned, geodetic_to_ned_many
from guidance_service.tracks.report import AIS_STATUS_NOT_DEFINED, TrackReport

KNOT_MPS = 1852.0 / 3600.0
#: below this SOG (knots) a vessel without a course is reported stationary
DRIFT_KN = 0.5
MAX_MMSI = 999_999_999
MESSAGE_REASONS = (
    "bad_mmsi",
    "no_position",
    "bad_position",
    "no_speed",
    "no_course",
    "own_vessel",
    "too_far",
)
#: every reason a line or a message can be rejected for (the counters' keys)
REASONS = (*SENTENCE_REASONS, *ASSEMBLY_REASONS, *MESSAGE_REASONS)


class StaticData(NamedTuple):
    """Static data of one MMSI (0 / "" = not reported)."""

    length_m: float = 0.0
    beam_m: float = 0.0
    name: str = ""
    ship_type: int = 0


def _dimension(a: Any, b: Any) -> float:
    """Sum of two AIS reference-point distances (metres), 0 when either is unknown (0)."""
    a = int(a or 0)
    b = int(b or 0)
    return float(a + b) if a > 0 and b > 0 else 0.0


def static_update(old: StaticData, msg_type: int, msg: Any) -> StaticData:
    """``old`` with what a message 5, 19 or 24 (part A: name; part B: type and dimensions) says."""
    name, ship_type, length, beam = old.name, old.ship_type, old.length_m, old.beam_m
    has_dims = msg_type in (5, 19)
    if msg_type == 24:
        if getattr(msg, "partno", 0) == 0:
            name = str(getattr(msg, "shipname", "") or "").strip() or name
        else:
            ship_type = int(getattr(msg, "ship_type", 0) or 0) or ship_type
            # an auxiliary craft (MMSI 98MIDXXXX) sends its mothership's MMSI instead of dimensions
            has_dims = not hasattr(msg, "mothership_mmsi")
    else:
        name = str(getattr(msg, "shipname", "") or "").strip() or name
        ship_type = int(getattr(msg, "ship_type", 0) or 0) or ship_type
    if has_dims:
        length = _dimension(msg.to_bow, msg.to_stern) or length
        beam = _dimension(msg.to_port, msg.to_starboard) or beam
    return StaticData(length, beam, name, ship_type)


def _turn_dps(turn: Any) -> float | None:
    if turn is None:
        return None
    v = float(turn)
    if not math.isfinite(v) or abs(v) >= 127.0:
        return None
    return v / 60.0


def position_report(
    msg_type: int,
    msg: Any,
    now_s: float,
    static: StaticData = StaticData(),  # noqa: B008 - an immutable tuple
    *,
    origin: GeodeticOriginLike | None = None,
    max_range_m: float = 0.0,
    source: str = "ais",
    drift_kn: float = DRIFT_KN,
) -> TrackReport | Rejected:
    """The report of one decoded position message (1, 2, 3, 18, 19, 27) received at ``now_s``
    (UNIX seconds), or why there is none (module docstring). North/east from the origin, else 0.
    A vessel drifting (SOG <= ``drift_kn``) without a course is reported stationary: its position
    is known, its velocity is not, and a real corpus has many such reports at 0.1-0.3 kn."""
    mmsi = int(msg.mmsi)
    if not 0 < mmsi <= MAX_MMSI:
        return Rejected("bad_mmsi", f"mmsi {mmsi}")
    lat = float(msg.lat)
    lon = float(msg.lon)
    if lat == 91.0 or lon == 181.0:
        return Rejected("no_position", f"mmsi {mmsi}")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return Rejected("bad_position", f"mmsi {mmsi}: {lat}, {lon}")
    sog_kn = float(msg.speed)
    course = float(msg.course)
    if msg_type == 27:
        sog_na, course_na = sog_kn >= 63.0, course >= 360.0
    else:
        sog_na, course_na = sog_kn >= 102.3 - 1e-9, not course < 360.0
    if sog_na:
        return Rejected("no_speed", f"mmsi {mmsi}")
    if course_na:
        if sog_kn > drift_kn:
            return Rejected("no_course", f"mmsi {mmsi}")
        course = sog_kn = 0.0
    north = east = 0.0
    if origin is not None:
        north, east = geodetic_to_ned(origin, lat, lon)
        if max_range_m > 0.0 and math.hypot(north, east) > max_range_m:
            return Rejected("too_far", f"mmsi {mmsi}: {math.hypot(north, east) / 1000.0:.1f} km")
    heading_raw = getattr(msg, "heading", 511)
    heading = float(heading_raw) if heading_raw is not None and 0 <= int(heading_raw) < 360 else None
    rot = _turn_dps(getattr(msg, "turn", None)) if msg_type in (1, 2, 3) else None
    status = int(getattr(msg, "status", AIS_STATUS_NOT_DEFINED)) if msg_type in (1, 2, 3, 27) else 15
    interval = report_interval_s(
        msg_type,
        sog_kn,
        status,
        changing_course=rot is not None and rot != 0.0,
        carrier_sense=bool(getattr(msg, "cs", True)),
    )
    return TrackReport(
        "", source, now_s, "unix_utc", north, east, course, sog_kn * KNOT_MPS, lat, lon, heading, rot, mmsi,
        static.length_m, static.beam_m, 0.0, status, interval,
    )  # fmt: skip


class BridgeCore:
    """Lines in, reports out: :class:`~guidance_service.ais.decode.Assembler` + the per-MMSI merge.

    No I/O and no clock: :meth:`feed` takes the line, its receive time on UNIX seconds (the
    report timestamp) and a monotonic time (fragment timeouts); :meth:`feed_many` takes a batch
    and converts the positions to north/east in one vectorised call (the same results, the
    bridge's path: a conversion per report would cost more than the decoding). Counters:
    ``sentences`` (lines fed), ``messages`` (complete messages), ``by_type``, ``rejected``
    (reason -> count, every reason of :data:`REASONS`), ``reports`` (position reports returned).
    """

    def __init__(
        self,
        *,
        origin: GeodeticOriginLike | None = None,
        max_range_m: float = 0.0,
        source: str = "ais",
        max_static: int = 100_000,
        max_pending: int = 64,
        fragment_timeout_s: float = 2.0,
    ) -> None:
        if max_range_m > 0.0 and origin is None:
            raise ValueError("max_range_m needs an origin")
        self.origin = origin
        self.max_range_m = max_range_m
        self.source = source
        self.max_static = max_static
        self.assembler = Assembler(max_pending=max_pending, timeout_s=fragment_timeout_s)
        self.static: OrderedDict[int, StaticData] = OrderedDict()
        self.sentences = 0
        self.messages = 0
        self.reports = 0
        self.by_type: dict[int, int] = {}
        self._rejected = dict.fromkeys(REASONS, 0)
        self.notices = {"course_unknown_drifting": 0}
        self.last_rejection: Rejected | None = None

    @property
    def rejected(self) -> dict[str, int]:
        """Reason -> count (fragment drops of the assembler included)."""
        out = dict(self._rejected)
        for k, v in self.assembler.dropped.items():
            out[k] += v
        return out

    def _reject(self, r: Rejected) -> None:
        self._rejected[r.reason] += 1
        self.last_rejection = r

    def feed(self, line: bytes, now_s: float, mono_s: float) -> TrackReport | None:
        """One line; the report it completes, or None (counted). Never raises."""
        self.sentences += 1
        out = self.assembler.feed(line, mono_s)
        if out is None:
            return None
        if isinstance(out, Rejected):
            self._reject(out)
            return None
        return self.message(out, now_s)

    def feed_many(self, items: Iterable[tuple[bytes, float, float]]) -> list[TrackReport]:
        """``(line, unix_s, mono_s)`` items; the reports they complete, in order (as :meth:`feed`)."""
        origin = self.origin
        out: list[TrackReport] = []
        assembler_feed = self.assembler.feed
        for line, unix_s, mono_s in items:
            self.sentences += 1
            d = assembler_feed(line, mono_s)
            if d is None:
                continue
            if isinstance(d, Rejected):
                self._reject(d)
                continue
            r = self.message(d, unix_s, origin=None)
            if r is not None:
                out.append(r)
        if origin is None or not out:
            return out
        north, east = geodetic_to_ned_many(
            origin, [r.latitude_deg for r in out], [r.longitude_deg for r in out]
        )
        kept = []
        for r, n, e in zip(out, north, east, strict=True):
            if self.max_range_m > 0.0 and math.hypot(n, e) > self.max_range_m:
                self.reports -= 1
                self._reject(Rejected("too_far", f"mmsi {r.mmsi}: {math.hypot(n, e) / 1000.0:.1f} km"))
                continue
            kept.append(r._replace(north_m=n, east_m=e))
        return kept

    def message(self, d: Decoded, now_s: float, *, origin: Any = ...) -> TrackReport | None:
        """One complete message (static data stored; a position report merged). Never raises.
        ``origin=None`` leaves north/east 0 and the range unchecked (:meth:`feed_many` does both)."""
        if origin is ...:
            origin = self.origin
        self.messages += 1
        self.by_type[d.msg_type] = self.by_type.get(d.msg_type, 0) + 1
        if d.msg is None:
            return None
        if d.own:
            self._reject(Rejected("own_vessel", f"VDO type {d.msg_type}"))
            return None
        try:
            mmsi = int(d.msg.mmsi)
            if d.msg_type not in POSITION_TYPES or d.msg_type == 19:
                if not 0 < mmsi <= MAX_MMSI:
                    self._reject(Rejected("bad_mmsi", f"mmsi {mmsi} (type {d.msg_type})"))
                    return None
                self._store(mmsi, static_update(self.static.get(mmsi, StaticData()), d.msg_type, d.msg))
                if d.msg_type != 19:
                    return None
            r = position_report(
                d.msg_type, d.msg, now_s, self.static.get(mmsi, StaticData()),
                origin=origin, max_range_m=self.max_range_m, source=self.source,
            )  # fmt: skip
        except Exception as exc:  # defensive: a decoded field of an unexpected type
            self._reject(Rejected("decode_error", f"{type(exc).__name__}: {str(exc)[:80]}"))
            return None
        if isinstance(r, Rejected):
            self._reject(r)
            return None
        if r.course_over_ground_deg == 0.0 and r.speed_over_ground_mps == 0.0 and float(d.msg.speed) > 0.0:
            self.notices["course_unknown_drifting"] += 1
        self.reports += 1
        return r

    def _store(self, mmsi: int, data: StaticData) -> None:
        self.static[mmsi] = data
        self.static.move_to_end(mmsi)
        while len(self.static) > self.max_static:
            self.static.popitem(last=False)

    def expire(self, mono_s: float) -> int:
        """Drop fragment groups that timed out (counted); how many."""
        return self.assembler.expire(mono_s)
