"""The track table: validated, expiring reports of other vessels, predicted to the planning time.

Pure: no clock (the caller passes ``now_s``), no I/O, no logging. The input is a
:class:`~guidance_service.tracks.report.TrackReport` (the wire layer reads it,
:mod:`guidance_service.wire.reports`), or an
:class:`~guidance_service.tracks.report.UnreadableReport` counted under its reason.
:class:`TrackTable` is owned by one thread (the planning thread); it is not thread-safe.

Time base
---------
A Track's ``timestamp_s`` is read on the clock its ``time_base`` names (simulated seconds, or
Unix UTC seconds). The caller passes ``now_s`` on *the same* clock as its vessel link: the
simulated time of the SIL's messages, or the wall clock (Unix UTC) on a real vessel.
``params.time_base`` says which (``"any"``: not checked); a track whose ``time_base`` is
specified and differs is rejected (``time_base_mismatch``); an unspecified one is judged by its
timestamp only. When the vessel link's clock restarts (a new simulation), call :meth:`clear`.

Identity and keys
-----------------
A track is identified by ``(source, identity)`` where identity is the id, or the 9-digit MMSI
when the id is empty (:attr:`~guidance_service.tracks.report.TrackReport.identity`). The table key and the
:class:`~guidance_service.world.Obstacle` id are ``"<source>/<identity>"`` (just the identity
when there is no source), so two producers reporting the same id never merge.
When a Zenoh key is given it must be ``<key_prefix>/<source>/<id>`` (else ``bad_key``); its last
chunk must equal the track identity and its source chunk the payload's ``source`` (else
``key_mismatch``); a payload without ``source`` takes the key's.

Validation (each rejection counted under one stable reason, first failing check wins)
-------------------------------------------------------------------------------------
===========================  ==============================================================
reason                       condition
===========================  ==============================================================
bad_key                      key not ``<key_prefix>/<source>/<id>``
payload, encoding,           the wire reader's reasons (:mod:`guidance_service.wire.reports`):
too_large, protobuf, json,   undecodable, no id, NaN/inf, a 10-digit MMSI, latitude without
missing_id, bad_id,          longitude; and ``out_of_range``: a number outside
non_finite, out_of_range     ``REPORT_LIMITS`` without its own reason below (e.g. ``length_m``)
not_available_position       AIS "not available" latitude 91 or longitude 181
out_of_range_latitude        latitude outside [-90, 90] or ``latitude_range_deg``
out_of_range_longitude       longitude outside [-180, 180] or ``longitude_range_deg``
not_available_speed          AIS "not available" speed 102.3 kn (52.6278 m/s, +-1 mm/s)
out_of_range_speed           speed outside the schema or ``speed_range_mps``
not_available_course         AIS "not available" course 360 while the speed is > 0
out_of_range_course          course outside [0, 360)
out_of_range_heading         heading outside [0, 360) and not the AIS 511
key_mismatch                 key and payload disagree on id or source
own_vessel                   identity (or 9-digit MMSI) listed in ``own_ids``
time_base_mismatch           see above
future_timestamp             ``timestamp_s > now_s + max_future_s``
too_old                      ``now_s - timestamp_s`` above ``max_age_s`` or the track's expiry
stale_update                 older than the stored report of that track (out of order)
duplicate                    same timestamp as the stored report
jump                         displacement > ``max_speed_mps * dt + jump_tolerance_m``
too_many_tracks              a new track while ``max_tracks`` are stored, none has expired
                             and none ranks below it (see "Capacity")
source_quota                 the same within the ``max_tracks_per_source`` of its source
queue_overflow               (counted by the ingest queue: payloads dropped before ingest)
superseded                   (counted by the ingest queue: a newer payload on the same key
                             arrived before this one was read; latest wins)
===========================  ==============================================================

AIS "not available" sentinels (ITU-R M.1371), per field:

* heading 511: the field is dropped, the track kept (heading is informative only: prediction
  uses course and speed over ground); counted in :attr:`TrackTable.notices`.
* rate of turn -128 (the raw AIS byte forwarded as deg/s): dropped, track kept; counted.
* course 360: at speed 0 the course is irrelevant, it becomes 0 (counted); when moving, the
  velocity is unknown: rejected (``not_available_course``).
* speed 102.3 kn: the velocity is unknown: rejected (``not_available_speed``).
* latitude 91 / longitude 181: the position is unknown: rejected (``not_available_position``).

The jump check compares a new report with the *stored* one of the same track in one position
representation: geodetic distance (equirectangular) when both carry latitude/longitude,
north/east when neither does, and both mapped to north/east through the origin of
:meth:`TrackTable.set_own` when they differ (without an origin a switch is a ``jump``); a
rejected jump leaves the stored report in place.

Capacity
--------
A new track when the table holds ``max_tracks`` (or its source ``max_tracks_per_source``) first
takes the place of the least recently updated track if that one has expired; else it takes the
place of the track (of its source, for the quota) that matters least, if that one matters less
than the new one. What matters is the *threat distance*: the least distance to own ship (the
state of :meth:`TrackTable.set_own`; the origin at rest before the first call) over the next
``priority_horizon_s`` under constant velocity, ``min_{0<=tau<=H} |p_rel + v_rel tau|``. A far
ghost therefore never displaces a near contact. The ranking is rebuilt at most once per second
of ``now_s``.

Expiry and prediction
---------------------
A track expires ``clamp(expiry_multiple * interval, min_expiry_s, max_expiry_s)`` seconds after
its report's timestamp, ``interval`` being its ``report_interval_s`` (at most
``max_report_interval_s``, whatever the producer claims) or ``default_report_interval_s`` when 0.
:meth:`TrackTable.obstacles_at` predicts every stored track to the planning time under constant
velocity (thesis section 4.6): ``p(t) = p(t_k) + v (t - t_k)`` with ``v = SOG (cos COG, sin COG)``;
the position ``p(t_k)`` comes from latitude/longitude through the given origin when both exist
(the geodetic position is authoritative across producers), else from ``north_m``/``east_m``.
The radius is the track's ``radius_m`` or ``default_radius_m``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from guidance_service.geodesy import GeodeticOriginLike, geodetic_to_ned
from guidance_service.identifiers import check_chunk
from guidance_service.tracks.params import TrackTableParams
from guidance_service.tracks.report import (
    TrackReport,
    UnreadableReport,
    number_outside,
    out_of_range,
)
from guidance_service.world import Obstacle

#: AIS "not available" values as they appear in a Track (SI units where the schema has them)
AIS_HEADING_NOT_AVAILABLE_DEG = 511.0
AIS_SPEED_NOT_AVAILABLE_MPS = 102.3 * 1852.0 / 3600.0  # 102.3 kn = 52.6278 m/s
AIS_SPEED_TOLERANCE_MPS = 1e-3
AIS_COURSE_NOT_AVAILABLE_DEG = 360.0
AIS_LATITUDE_NOT_AVAILABLE_DEG = 91.0
AIS_LONGITUDE_NOT_AVAILABLE_DEG = 181.0
AIS_RATE_OF_TURN_NOT_AVAILABLE = -128.0
_EARTH_RADIUS_M = 6371008.8
_DEG = math.pi / 180.0
_DETAIL_CHARS = 200
_RANK_TTL_S = 1.0

#: every reason the table counts (the codec's and its own), in the order of the docstring
REASONS = (
    "bad_key",
    "payload",
    "encoding",
    "too_large",
    "protobuf",
    "json",
    "missing_id",
    "bad_id",
    "non_finite",
    "out_of_range",
    "not_available_position",
    "out_of_range_latitude",
    "out_of_range_longitude",
    "not_available_speed",
    "out_of_range_speed",
    "not_available_course",
    "out_of_range_course",
    "out_of_range_heading",
    "key_mismatch",
    "own_vessel",
    "time_base_mismatch",
    "future_timestamp",
    "too_old",
    "stale_update",
    "duplicate",
    "jump",
    "too_many_tracks",
    "source_quota",
    "queue_overflow",
    "superseded",
)
#: fields dropped (or fixed) with the track kept, counted in ``TrackTable.notices``
NOTICES = ("heading_not_available", "rate_of_turn_not_available", "course_not_available_at_rest")


class RejectionCounts(Mapping[str, int]):
    """Immutable snapshot ``reason -> count``; a reason never seen reads as 0."""

    __slots__ = ("_counts",)

    def __init__(self, counts: Mapping[str, int] | None = None) -> None:
        self._counts = {k: int(v) for k, v in (counts or {}).items() if v}

    def __getitem__(self, reason: str) -> int:
        return self._counts.get(reason, 0)

    def __contains__(self, reason: object) -> bool:
        return reason in self._counts

    def __iter__(self) -> Iterator[str]:
        return iter(self._counts)

    def __len__(self) -> int:
        return len(self._counts)

    @property
    def total(self) -> int:
        """All rejections."""
        return sum(self._counts.values())

    def as_dict(self) -> dict[str, int]:
        """A plain dict (e.g. for ``Health.rejected_tracks_by_reason``), sorted by reason."""
        return dict(sorted(self._counts.items()))

    def __repr__(self) -> str:
        return f"RejectionCounts({self.as_dict()!r})"


@dataclass(frozen=True, slots=True)
class Rejection:
    """One rejected payload, for logs and the health message. ``seq`` numbers rejections from 1."""

    seq: int
    reason: str
    detail: str
    key: str
    now_s: float


@dataclass(frozen=True, slots=True)
class TrackRecord:
    """The stored (latest accepted) report of one track; see the module docstring."""

    key: str
    source: str
    identity: str
    timestamp_s: float
    time_base: str
    """``"unspecified"``, ``"simulation"`` or ``"unix_utc"``."""
    north_m: float
    east_m: float
    latitude_deg: float | None
    longitude_deg: float | None
    course_over_ground_deg: float
    speed_over_ground_mps: float
    heading_deg: float | None
    rate_of_turn_dps: float | None
    radius_m: float
    """Effective keep-out radius (the default when the track gave 0)."""
    report_interval_s: float
    """Effective report interval (the default when the track gave 0)."""
    expires_at_s: float
    mmsi: int | None
    navigational_status: int
    """AIS navigational status code 0-15."""
    length_m: float
    beam_m: float
    updates: int
    """Accepted reports of this track so far."""
    accepted_at_s: float
    """``now_s`` of the call that accepted the latest report."""

    @property
    def velocity_north_mps(self) -> float:
        return self.speed_over_ground_mps * math.cos(self.course_over_ground_deg * _DEG)

    @property
    def velocity_east_mps(self) -> float:
        return self.speed_over_ground_mps * math.sin(self.course_over_ground_deg * _DEG)


class _Entry:
    """Mutable per-track state, private to the table (plus a cache of the geodetic conversion)."""

    __slots__ = (
        "accepted_at_s",
        "beam_m",
        "cog_deg",
        "east_m",
        "expiry_s",
        "heading_deg",
        "identity",
        "interval_s",
        "lat",
        "length_m",
        "lon",
        "mmsi",
        "ned_e",
        "ned_n",
        "ned_origin",
        "north_m",
        "radius_m",
        "rot_dps",
        "sog",
        "source",
        "status",
        "time_base",
        "timestamp_s",
        "updates",
        "ve",
        "vn",
    )

    def record(self, key: str) -> TrackRecord:
        return TrackRecord(
            key=key,
            source=self.source,
            identity=self.identity,
            timestamp_s=self.timestamp_s,
            time_base=self.time_base,
            north_m=self.north_m,
            east_m=self.east_m,
            latitude_deg=self.lat,
            longitude_deg=self.lon,
            course_over_ground_deg=self.cog_deg,
            speed_over_ground_mps=self.sog,
            heading_deg=self.heading_deg,
            rate_of_turn_dps=self.rot_dps,
            radius_m=self.radius_m,
            report_interval_s=self.interval_s,
            expires_at_s=self.timestamp_s + self.expiry_s,
            mmsi=self.mmsi,
            navigational_status=self.status,
            length_m=self.length_m,
            beam_m=self.beam_m,
            updates=self.updates,
            accepted_at_s=self.accepted_at_s,
        )


def _finite_or_raise(name: str, value: float) -> float:
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


class TrackTable:
    """Validated tracks keyed by ``"<source>/<identity>"`` (module docstring). One thread only.

    :meth:`ingest` returns True when the report was stored, False when it was rejected (and
    counted); it never raises on a bad report. ``now_s`` must be finite
    (``ValueError`` otherwise: that is a caller bug, not bad input).
    """

    def __init__(self, params: TrackTableParams | None = None) -> None:
        p = params if params is not None else TrackTableParams()
        p.validate()
        self.params = p
        self._prefix_slash = p.key_prefix + "/"
        self._own = frozenset(p.own_ids)
        self._want_tb = None if p.time_base == "any" else p.time_base
        self._entries: dict[str, _Entry] = {}
        self._order: list[str] | None = None
        self._next_expiry_s = math.inf
        self._counts: dict[str, int] = {}
        self._per_source: dict[str, int] = {}
        self._own_state = (0.0, 0.0, 0.0, 0.0)
        self._own_origin: GeodeticOriginLike | None = None
        self._rank: list[tuple[float, str]] = []
        self._rank_t = -math.inf
        self._notices: dict[str, int] = {}
        self._recent: deque[Rejection] = deque(maxlen=p.recent_rejections)
        self._seq = 0
        #: ingest calls (payloads and tracks) seen
        self.received = 0
        #: reports stored (new tracks and updates)
        self.accepted = 0
        #: new tracks created
        self.inserted = 0
        #: tracks removed by :meth:`expire`
        self.expired = 0
        #: expired tracks removed to make room for a new one
        self.evicted = 0
        #: live tracks displaced by a new one that matters more (see "Capacity")
        self.displaced = 0
        #: ``now_s`` of the last accepted report (None before the first)
        self.last_accepted_s: float | None = None

    # ------------------------------------------------------------------ introspection

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: object) -> bool:
        return key in self._entries

    @property
    def counts(self) -> RejectionCounts:
        """Rejections so far by reason (a snapshot)."""
        return RejectionCounts(self._counts)

    @property
    def notices(self) -> RejectionCounts:
        """Sentinel fields dropped from otherwise accepted tracks, by :data:`NOTICES` name."""
        return RejectionCounts(self._notices)

    @property
    def rejected(self) -> int:
        """Total rejections so far."""
        return self._seq

    @property
    def recent_rejections(self) -> tuple[Rejection, ...]:
        """The last ``params.recent_rejections`` rejections, oldest first."""
        return tuple(self._recent)

    def rejections_after(self, seq: int) -> tuple[Rejection, ...]:
        """The kept rejections with ``seq`` above ``seq`` (to log each one once)."""
        return tuple(r for r in self._recent if r.seq > seq)

    def get(self, key: str) -> TrackRecord | None:
        """The stored report of the track with table key ``key``, or None."""
        e = self._entries.get(key)
        return None if e is None else e.record(key)

    def snapshot(self) -> tuple[TrackRecord, ...]:
        """Every stored track, ordered by key."""
        return tuple(self._entries[k].record(k) for k in self._sorted_keys())

    def clear(self) -> None:
        """Forget every track (counters are kept), e.g. when the vessel link's clock restarts."""
        self._entries.clear()
        self._per_source.clear()
        self._rank = []
        self._order = None
        self._next_expiry_s = math.inf

    def set_own(
        self,
        north_m: float,
        east_m: float,
        velocity_north_mps: float = 0.0,
        velocity_east_mps: float = 0.0,
        origin: GeodeticOriginLike | None = None,
    ) -> None:
        """Own ship's local position and velocity (NED) and the local frame's origin, for the
        capacity ranking and the jump check across representations (module docstring).
        Non-finite values are ignored (the previous state is kept)."""
        vals = (north_m, east_m, velocity_north_mps, velocity_east_mps)
        if all(isinstance(v, int | float) and math.isfinite(v) for v in vals):
            self._own_state = tuple(float(v) for v in vals)  # type: ignore[assignment]
        if origin is not None:
            self._own_origin = origin

    def _remove(self, key: str) -> None:
        e = self._entries.pop(key)
        n = self._per_source.get(e.source, 0) - 1
        if n > 0:
            self._per_source[e.source] = n
        else:
            self._per_source.pop(e.source, None)
        self._order = None

    # ------------------------------------------------------------------ rejections

    def _reject(self, reason: str, detail: str, key: object, now_s: float) -> bool:
        self._counts[reason] = self._counts.get(reason, 0) + 1
        self._seq += 1
        self._recent.append(
            Rejection(self._seq, reason, detail[:_DETAIL_CHARS], "" if key is None else str(key)[:200], now_s)
        )
        return False

    def count_rejection(
        self, reason: str, now_s: float, *, n: int = 1, detail: str = "", key: str = ""
    ) -> None:
        """Count ``n`` payloads lost before they reached the table (e.g. ``queue_overflow``)."""
        if n <= 0:
            return
        self._counts[reason] = self._counts.get(reason, 0) + n
        self._seq += n
        self._recent.append(Rejection(self._seq, reason, detail[:_DETAIL_CHARS], key[:200], now_s))

    # ------------------------------------------------------------------ ingest

    def ingest(self, report: TrackReport | UnreadableReport, now_s: float, key: str | None = None) -> bool:
        """Validate and store one report, its bus ``key`` checked when given (module docstring).

        An :class:`UnreadableReport` (or anything that is not a report) is counted under its
        reason after the key check."""
        now_s = _finite_or_raise("now_s", now_s)
        self.received += 1
        key_source = key_id = None
        if key is not None:
            parsed = self._parse_key(key, now_s)
            if parsed is None:
                return False
            key_source, key_id = parsed
        if not isinstance(report, TrackReport):
            if isinstance(report, UnreadableReport):
                return self._reject(report.reason, report.detail, key, now_s)
            return self._reject("payload", f"not a TrackReport: {type(report).__name__}", key, now_s)
        if out_of_range(report) is not None:
            report, found = self._sanitize(report)
            if found is None:
                again = out_of_range(report)
                found = None if again is None else ("out_of_range", again[1])
            if found is not None:
                return self._reject(found[0], found[1], key, now_s)
        return self._admit(report, key_source, key_id, key, now_s)

    def _parse_key(self, key: object, now_s: float) -> tuple[str, str] | None:
        text = key if isinstance(key, str) else str(key)
        if not text.startswith(self._prefix_slash):
            self._reject("bad_key", f"not under {self.params.key_prefix!r}", text, now_s)
            return None
        source, sep, kid = text[len(self._prefix_slash) :].partition("/")
        if not sep or not source or not kid or "/" in kid:
            self._reject("bad_key", f"not {self.params.key_prefix}/<source>/<id>", text, now_s)
            return None
        return source, kid

    def _sanitize(self, r: TrackReport) -> tuple[TrackReport, tuple[str, str] | None]:
        """Sentinel policy and per-field reasons for a report with a number out of range.

        Returns the report (harmless sentinels dropped) and ``(reason, detail)`` of a rejection
        or None.
        """
        lat, lon = r.latitude_deg, r.longitude_deg
        if lat is not None and lon is not None:
            if lat == AIS_LATITUDE_NOT_AVAILABLE_DEG or lon == AIS_LONGITUDE_NOT_AVAILABLE_DEG:
                return r, ("not_available_position", f"AIS not-available position ({lat}, {lon})")
            if outside := number_outside("latitude_deg", lat):
                return r, ("out_of_range_latitude", outside)
            if outside := number_outside("longitude_deg", lon):
                return r, ("out_of_range_longitude", outside)
        sog = r.speed_over_ground_mps
        if abs(sog - AIS_SPEED_NOT_AVAILABLE_MPS) <= AIS_SPEED_TOLERANCE_MPS:
            return r, ("not_available_speed", f"AIS not-available speed {sog} m/s (102.3 kn)")
        if outside := number_outside("speed_over_ground_mps", sog):
            return r, ("out_of_range_speed", outside)
        changes: dict[str, float | None] = {}
        cog = r.course_over_ground_deg
        if cog == AIS_COURSE_NOT_AVAILABLE_DEG:
            if sog != 0.0:
                return r, ("not_available_course", f"AIS not-available course 360 at {sog} m/s")
            changes["course_over_ground_deg"] = 0.0
            self._notice("course_not_available_at_rest")
        elif outside := number_outside("course_over_ground_deg", cog):
            return r, ("out_of_range_course", outside)
        hdg = r.heading_deg
        if hdg is not None:
            if hdg == AIS_HEADING_NOT_AVAILABLE_DEG:
                changes["heading_deg"] = None
                self._notice("heading_not_available")
            elif outside := number_outside("heading_deg", hdg):
                return r, ("out_of_range_heading", outside)
        return (r._replace(**changes) if changes else r), None

    def _notice(self, name: str) -> None:
        self._notices[name] = self._notices.get(name, 0) + 1

    def _admit(
        self, t: TrackReport, key_source: str | None, key_id: str | None, key: object, now_s: float
    ) -> bool:
        """Checks of an in-range report against the table; store it when they pass."""
        p = self.params
        ident = t.id if t.id else f"{t.mmsi:09d}"
        source = t.source
        if key_source is not None:
            if key_id != ident:
                return self._reject("key_mismatch", f"key id {key_id!r} != track {ident!r}", key, now_s)
            if source:
                if source != key_source:
                    return self._reject(
                        "key_mismatch", f"key source {key_source!r} != track {source!r}", key, now_s
                    )
            else:
                try:
                    check_chunk(key_source, "key source")
                except ValueError as exc:
                    return self._reject("bad_key", str(exc), key, now_s)
                source = key_source
        own = self._own
        if own and (ident in own or (t.mmsi is not None and f"{t.mmsi:09d}" in own)):
            return self._reject("own_vessel", f"own vessel {ident!r}", key, now_s)
        tb = t.time_base
        if self._want_tb is not None and tb != "unspecified" and tb != self._want_tb:
            return self._reject("time_base_mismatch", f"track on {tb}, table on {p.time_base}", key, now_s)
        ts = t.timestamp_s
        if ts > now_s + p.max_future_s:
            return self._reject(
                "future_timestamp", f"timestamp {ts} > now {now_s} + {p.max_future_s}", key, now_s
            )
        interval = (
            min(t.report_interval_s, p.max_report_interval_s)
            if t.report_interval_s > 0.0
            else p.default_report_interval_s
        )
        expiry = min(max(p.expiry_multiple * interval, p.min_expiry_s), p.max_expiry_s)
        age = now_s - ts
        if age > p.max_age_s or age > expiry:
            return self._reject("too_old", f"age {age:.3f} s > {min(p.max_age_s, expiry):.3f} s", key, now_s)
        sog = t.speed_over_ground_mps
        if abs(sog - AIS_SPEED_NOT_AVAILABLE_MPS) <= AIS_SPEED_TOLERANCE_MPS:
            return self._reject("not_available_speed", f"AIS not-available speed {sog} m/s", key, now_s)
        lo, hi = p.speed_range_mps
        if not lo <= sog <= hi:
            return self._reject("out_of_range_speed", f"speed {sog} m/s not in [{lo}, {hi}]", key, now_s)
        lat, lon = t.latitude_deg, t.longitude_deg  # both or neither (the wire format)
        if lat is not None and lon is not None:
            lo, hi = p.latitude_range_deg
            if not lo <= lat <= hi:
                return self._reject(
                    "out_of_range_latitude", f"latitude {lat} not in [{lo}, {hi}]", key, now_s
                )
            lo, hi = p.longitude_range_deg
            if not lo <= lon <= hi:
                return self._reject(
                    "out_of_range_longitude", f"longitude {lon} not in [{lo}, {hi}]", key, now_s
                )
        rot = t.rate_of_turn_dps
        if rot == AIS_RATE_OF_TURN_NOT_AVAILABLE:
            rot = None
            self._notice("rate_of_turn_not_available")
        tkey = f"{source}/{ident}" if source else ident
        entries = self._entries
        e = entries.get(tkey)
        north, east = t.north_m, t.east_m
        if e is not None:
            prev_ts = e.timestamp_s
            if ts < prev_ts:
                return self._reject("stale_update", f"timestamp {ts} < stored {prev_ts}", key, now_s)
            if ts == prev_ts:
                return self._reject("duplicate", f"timestamp {ts} already stored", key, now_s)
            dist = self._jump_distance(e, lat, lon, north, east)
            if dist is None:
                return self._reject(
                    "jump", "position representation changed and no origin to compare in", key, now_s
                )
            allowed = p.max_speed_mps * (ts - prev_ts) + p.jump_tolerance_m
            if dist > allowed:
                return self._reject(
                    "jump", f"moved {dist:.1f} m in {ts - prev_ts:.3f} s (> {allowed:.1f} m)", key, now_s
                )
            del entries[tkey]  # re-inserted below: dict order = least recently updated first
        else:
            why = self._make_room(source, self._threat_m(lat, lon, north, east, t, now_s), now_s)
            if why is not None:
                return self._reject(why[0], why[1], key, now_s)
            e = _Entry()
            e.updates = 0
            e.source = source
            e.identity = ident
            self._per_source[source] = self._per_source.get(source, 0) + 1
            self._order = None
            self.inserted += 1
        cog = t.course_over_ground_deg
        e.timestamp_s = ts
        e.time_base = tb
        e.north_m = north
        e.east_m = east
        e.lat = lat
        e.lon = lon
        e.cog_deg = cog
        e.sog = sog
        e.vn = sog * math.cos(cog * _DEG)
        e.ve = sog * math.sin(cog * _DEG)
        e.heading_deg = t.heading_deg
        e.rot_dps = rot
        e.radius_m = t.radius_m if t.radius_m > 0.0 else p.default_radius_m
        e.interval_s = interval
        e.expiry_s = expiry
        e.mmsi = t.mmsi
        e.status = t.navigational_status
        e.length_m = t.length_m
        e.beam_m = t.beam_m
        e.updates += 1
        e.accepted_at_s = now_s
        e.ned_origin = None
        entries[tkey] = e
        deadline = ts + expiry
        if deadline < self._next_expiry_s:
            self._next_expiry_s = deadline
        self.accepted += 1
        self.last_accepted_s = now_s
        return True

    def _ned(
        self, lat: float | None, lon: float | None, north: float, east: float
    ) -> tuple[float, float] | None:
        """Local north/east of a position (lat/lon through the own origin); None without one."""
        if lat is None or lon is None:
            return north, east
        if self._own_origin is None:
            return None
        return geodetic_to_ned(self._own_origin, lat, lon)

    def _jump_distance(
        self, e: _Entry, lat: float | None, lon: float | None, north: float, east: float
    ) -> float | None:
        """Distance from the stored report in one representation (module docstring)."""
        if lat is not None and lon is not None and e.lat is not None:
            dlon = lon - e.lon
            if dlon > 180.0:  # across the antimeridian
                dlon -= 360.0
            elif dlon < -180.0:
                dlon += 360.0
            dn = (lat - e.lat) * _DEG * _EARTH_RADIUS_M
            de = dlon * _DEG * _EARTH_RADIUS_M * math.cos(0.5 * (lat + e.lat) * _DEG)
            return math.hypot(dn, de)
        if lat is None and e.lat is None:
            return math.hypot(north - e.north_m, east - e.east_m)
        a = self._ned(lat, lon, north, east)
        b = self._ned(e.lat, e.lon, e.north_m, e.east_m)
        if a is None or b is None:
            return None
        return math.hypot(a[0] - b[0], a[1] - b[1])

    def _threat(self, n: float, e: float, vn: float, ve: float) -> float:
        """``min_{0<=tau<=H} |p_rel + v_rel tau|`` against own ship (module docstring, Capacity)."""
        on, oe, ovn, ove = self._own_state
        rn, re_ = n - on, e - oe
        wn, we = vn - ovn, ve - ove
        w2 = wn * wn + we * we
        tau = 0.0 if w2 < 1e-12 else min(max(-(rn * wn + re_ * we) / w2, 0.0), self.params.priority_horizon_s)
        return math.hypot(rn + wn * tau, re_ + we * tau)

    def _threat_m(
        self, lat: float | None, lon: float | None, north: float, east: float, t: TrackReport, now_s: float
    ) -> float:
        pos = self._ned(lat, lon, north, east)
        if pos is None:
            return math.inf
        sog, cog = t.speed_over_ground_mps, t.course_over_ground_deg * _DEG
        vn, ve = sog * math.cos(cog), sog * math.sin(cog)
        dt = now_s - t.timestamp_s
        return self._threat(pos[0] + vn * dt, pos[1] + ve * dt, vn, ve)

    def _entry_threat(self, e: _Entry, now_s: float) -> float:
        pos = self._ned(e.lat, e.lon, e.north_m, e.east_m)
        if pos is None:
            return math.inf
        dt = now_s - e.timestamp_s
        return self._threat(pos[0] + e.vn * dt, pos[1] + e.ve * dt, e.vn, e.ve)

    def _make_room(self, source: str, threat_m: float, now_s: float) -> tuple[str, str] | None:
        """Room for a new track of ``source`` (module docstring, Capacity); ``(reason, detail)`` if none."""
        p = self.params
        full = len(self._entries) >= p.max_tracks
        over = self._per_source.get(source, 0) >= p.max_tracks_per_source
        if not (full or over):
            return None
        if not over and self._evict_one(now_s):
            return None
        if now_s - self._rank_t > _RANK_TTL_S or not self._rank:
            ranked = sorted(
                ((self._entry_threat(e, now_s), k) for k, e in self._entries.items()), reverse=True
            )
            self._rank = ranked[::-1]  # nearest first: pop() takes the one that matters least
            self._rank_t = now_s
        rank = self._rank
        skipped: list[tuple[float, str]] = []
        victim = None
        while rank:
            d, k = rank[-1]
            e = self._entries.get(k)
            if e is None:
                rank.pop()
                continue
            if d <= threat_m:
                break
            if over and e.source != source:
                skipped.append(rank.pop())
                continue
            rank.pop()
            victim = k
            break
        rank.extend(reversed(skipped))
        if victim is None:
            reason = "source_quota" if over else "too_many_tracks"
            n = self._per_source.get(source, 0) if over else len(self._entries)
            return reason, f"{n} tracks stored, none farther than {threat_m:.1f} m"
        self._remove(victim)
        self.displaced += 1
        return None

    def _evict_one(self, now_s: float) -> bool:
        """Remove the least recently updated track if it has expired at ``now_s``."""
        k = next(iter(self._entries))
        e = self._entries[k]
        if now_s - e.timestamp_s <= e.expiry_s:
            return False
        self._remove(k)
        self.evicted += 1
        return True

    # ------------------------------------------------------------------ expiry and prediction

    def expire(self, now_s: float) -> tuple[str, ...]:
        """Remove tracks not updated within their expiry (module docstring); returns their keys."""
        now_s = _finite_or_raise("now_s", now_s)
        if now_s <= self._next_expiry_s:
            return ()
        gone = [k for k, e in self._entries.items() if now_s - e.timestamp_s > e.expiry_s]
        for k in gone:
            self._remove(k)
        if gone:
            self._order = None
            self.expired += len(gone)
        self._next_expiry_s = min(
            (e.timestamp_s + e.expiry_s for e in self._entries.values()), default=math.inf
        )
        return tuple(gone)

    def _sorted_keys(self) -> list[str]:
        if self._order is None:
            self._order = sorted(self._entries)
        return self._order

    def obstacles_at(self, t_s: float, origin: GeodeticOriginLike | None = None) -> tuple[Obstacle, ...]:
        """Every stored track as an :class:`Obstacle` predicted to ``t_s`` (module docstring),
        ordered by key. Call :meth:`expire` first to drop stale tracks."""
        t_s = _finite_or_raise("t_s", t_s)
        okey = None if origin is None else (origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
        entries = self._entries
        out = []
        for k in self._sorted_keys():
            e = entries[k]
            if okey is not None and e.lat is not None:
                if e.ned_origin != okey:
                    e.ned_n, e.ned_e = geodetic_to_ned(origin, e.lat, e.lon)  # type: ignore[arg-type]
                    e.ned_origin = okey
                n, east = e.ned_n, e.ned_e
            else:
                n, east = e.north_m, e.east_m
            dt = t_s - e.timestamp_s
            vn, ve = e.vn, e.ve
            out.append(Obstacle(k, n + vn * dt, east + ve * dt, vn, ve, e.radius_m))
        return tuple(out)
