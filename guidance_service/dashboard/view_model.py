"""Telemetry messages -> the dashboard's JSON-able view model (pure: no clock, no I/O, no Zenoh).

:class:`DashboardModel` accumulates what the bus delivers - ``VesselState``, ``Plan``,
``Encounters``, ``Health`` under ``seaguide/vessels/<vessel_id>/<topic>`` and ``Track`` under
``seaguide/tracks/<source>/<id>`` (``proto/README.md``) - and turns it into plain dicts, lists,
strings and numbers that ``json.dumps`` takes as they are. Like the daemon's track table it is a
mutable object owned by one thread at a time (the server holds a lock); every time-dependent
value is computed from the ``now_s`` the caller passes (the receive clock: wall-clock seconds of
the dashboard, since the telemetry's own ``timestamp_s`` may be simulated time at any speedup).

View model (``view(now_s)``; ``tick(now_s)`` is the same with only the new history points)::

    {"seq", "now_s", "vessels": [vessel...], "tracks": [track...], "rejected": {reason: n},
     "received": {topic: n}, "palette": {...}}

    vessel = {"id", "color", "status": "waiting"|"live"|"stale"|"lost", "age_s",
              "t_s", "pose": {north_m, east_m, heading_deg, cog_deg, sog_mps, ...} | None,
              "history": [[n, e], ...], "history_end", "history_epoch",
              "plan": {planner, waypoints, next_waypoint, target, target_reached,
                       segment_index, control_points, segment, age_s} | None,
              "encounters": [{obstacle_id, situation, role, rule, side, distance_m, cpa_m,
                              tcpa_s, risk, level, color, label, ...}],
              "follow": {center: [n, e], half_m} | None,
              "panel": {mode, autopilot, armed, setpoint_mode, planner, speed_mps,
                        distance_to_target_m, links: [{name, up, age_s, ...}],
                        rejected_tracks, rejected_frames, planner_step_ms, qp_fallbacks,
                        stuck_fallbacks, planner_steps, stuck_fallback_fraction, ...}}
    track = {"key", "source", "id", "north_m", "east_m", "velocity_north_mps",
             "velocity_east_mps", "sog_mps", "cog_deg", "heading_deg", "radius_m",
             "age_s", "status": "live"|"stale", "vessel": vessel id | None}

Staleness: a vessel whose last ``state`` arrived more than ``stale_after_s`` before ``now_s``
is ``stale``, after ``lost_after_s`` ``lost`` (its age is always in the view: never frozen
silently). A track is ``stale`` after ``track_stale_after_s`` and dropped after
``track_drop_after_s`` (by :meth:`DashboardModel.expire`, which :meth:`tick` calls).

Following: when everything shown spans more than ``follow_span_m`` (open water: kilometres of
track, traffic far away) the map centres on the first live vessel's ``follow`` box
(:func:`follow_box`: its current segment, next waypoint and the tracks of its encounters) instead
of fitting everything; in the basin (20 m) it fits everything as before.

History: each vessel keeps its last ``history_points`` positions, a point being appended when
the vessel moved ``history_min_step_m`` from the previous one. ``history_end`` counts every
point ever appended (a client holding the full view appends the tail of a tick's ``history``
beyond its own count); ``history_epoch`` changes when the history is cleared (the vessel's
clock went back: a new run), telling a client to start over.

The current Bézier segment (degree 7, control points ``P_{0..7,k}`` of eq. (5.28)) is sampled
at ``segment_samples`` equally spaced ``s`` with :class:`~guidance_service.paths.bezier.BezierCurve`.

Risk levels of an encounter (colours in :data:`RISK_COLORS`):

=========  ====================================================================================
level      condition
=========  ====================================================================================
danger     ``risk`` and (``0 <= tcpa_s <= danger_tcpa_s`` or inside the obstacle's radius)
risk       ``risk`` (the daemon's risk of collision: CPA below the safety distance, soon)
watch      a COLREGs situation is labelled but there is no risk (yet, or any more)
clear      no situation
=========  ====================================================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from google.protobuf.message import Message

from guidance_service.bus.keys import (
    DEFAULT_TRACKS_PREFIX,
    DEFAULT_VESSELS_PREFIX,
    TELEMETRY_TOPICS,
    check_chunk,
    check_prefix,
    parse_track_key,
)
from guidance_service.frames import rad
from guidance_service.params.schema import ParamError, field_spec
from guidance_service.paths.bezier import BezierCurve
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import WireDecodeError, decode_message, decode_track, track_identity
from guidance_service.wire.track_pb2 import TimeBase, Track

RISK_LEVELS = ("clear", "watch", "risk", "danger")
RISK_COLORS = {"clear": "#6b8f71", "watch": "#d9a21b", "risk": "#ec7a1c", "danger": "#e03131"}
STATUS_COLORS = {"waiting": "#8a94a6", "live": "#2f9e44", "stale": "#e8890c", "lost": "#868e96"}
#: telemetry topic -> message class (``status`` is a queryable, not subscribed to)
TOPIC_TYPES: dict[str, type[Message]] = {
    "state": pb.VesselState,
    "plan": pb.Plan,
    "encounters": pb.Encounters,
    "health": pb.Health,
}
_SITUATION_LABELS = {"head_on": "head-on"}
_SETPOINT_LABELS = {"position_velocity": "pos + vel"}


@dataclass(frozen=True, slots=True)
class DashboardParams:
    """Thresholds and bounds of the view model (ages are seconds on the receive clock)."""

    stale_after_s: float = field_spec(
        2.0, lo=0.0, lo_open=True, hi=3600.0, unit="s", doc="a vessel without state this long is stale"
    )
    lost_after_s: float = field_spec(
        10.0, lo=0.0, lo_open=True, hi=86400.0, unit="s", doc="a vessel without state this long is lost"
    )
    vessel_drop_after_s: float = field_spec(
        300.0, lo=0.0, hi=1e7, unit="s", doc="forget a vessel silent this long; 0 = never (shown as lost)"
    )
    max_vessels: int = field_spec(
        64, lo=1, hi=10_000, doc="vessels kept; telemetry of more new ones is rejected"
    )
    track_stale_after_s: float = field_spec(
        5.0, lo=0.0, lo_open=True, hi=3600.0, unit="s", doc="a track not reported this long is stale"
    )
    track_drop_after_s: float = field_spec(
        60.0, lo=0.0, lo_open=True, hi=86400.0, unit="s", doc="a track not reported this long is removed"
    )
    max_tracks: int = field_spec(2000, lo=1, hi=100_000, doc="tracks kept; more new ones are rejected")
    history_points: int = field_spec(3000, lo=2, hi=1_000_000, doc="positions kept per vessel")
    history_min_step_m: float = field_spec(
        0.05, lo=0.0, hi=1e4, unit="m", doc="a position is appended once the vessel moved this far"
    )
    segment_samples: int = field_spec(33, lo=2, hi=1000, doc="points of the current Bézier segment")
    danger_tcpa_s: float = field_spec(
        20.0, lo=0.0, hi=3600.0, unit="s", doc="a risky encounter closer in time than this is 'danger'"
    )
    default_radius_m: float = field_spec(
        1.5, lo=0.0, hi=1e4, unit="m", doc="safety circle of a track whose radius_m is 0 (unknown)"
    )
    follow_span_m: float = field_spec(
        200.0,
        lo=0.0,
        lo_open=True,
        hi=1e7,
        unit="m",
        doc="the map follows a vessel (its follow box) when everything shown spans more than this",
    )
    follow_min_half_m: float = field_spec(
        10.0, lo=0.0, lo_open=True, hi=1e6, unit="m", doc="follow box: smallest half-width"
    )
    follow_max_half_m: float = field_spec(
        3000.0, lo=0.0, lo_open=True, hi=1e7, unit="m", doc="follow box: largest half-width"
    )
    vessels_prefix: str = field_spec(DEFAULT_VESSELS_PREFIX, doc="telemetry keys <prefix>/<vessel>/<topic>")
    tracks_prefix: str = field_spec(DEFAULT_TRACKS_PREFIX, doc="track keys <prefix>/<source>/<id>")

    def validate(self) -> None:
        """Raise ``ParamError`` naming the key for inconsistent thresholds or bad prefixes."""
        if self.lost_after_s <= self.stale_after_s:
            raise ParamError("lost_after_s", f"must be > stale_after_s ({self.stale_after_s})")
        if self.track_drop_after_s <= self.track_stale_after_s:
            raise ParamError(
                "track_drop_after_s", f"must be > track_stale_after_s ({self.track_stale_after_s})"
            )
        if self.follow_max_half_m < self.follow_min_half_m:
            raise ParamError("follow_max_half_m", f"must be >= follow_min_half_m ({self.follow_min_half_m})")
        if 0.0 < self.vessel_drop_after_s <= self.lost_after_s:
            raise ParamError("vessel_drop_after_s", f"must be 0 or > lost_after_s ({self.lost_after_s})")
        for key in ("vessels_prefix", "tracks_prefix"):
            try:
                check_prefix(getattr(self, key), key)
            except ValueError as exc:
                raise ParamError(key, str(exc)) from None


# --------------------------------------------------------------------------- pure helpers


def _r(x: float, nd: int = 3) -> float:
    return round(float(x), nd)


def enum_label(enum: Any, value: int, prefix: str) -> str:
    """Lower-case name of a proto enum value without its prefix (``SITUATION_HEAD_ON`` ->
    ``head_on``); ``unknown(<n>)`` for a number this schema does not know."""
    try:
        name = enum.Name(value)
    except ValueError:
        return f"unknown({value})"
    return name.removeprefix(prefix).lower()


def parse_vessel_key(key: str, prefix: str = DEFAULT_VESSELS_PREFIX) -> tuple[str, str]:
    """``(vessel_id, topic)`` of ``<prefix>/<vessel_id>/<topic>``; ``ValueError`` otherwise
    (not under ``prefix``, wrong depth, bad vessel id or a topic not in ``TELEMETRY_TOPICS``)."""
    head = check_prefix(prefix) + "/"
    key = str(key)
    if not key.startswith(head):
        raise ValueError(f"key {key!r} is not under {prefix!r}")
    parts = key[len(head) :].split("/")
    if len(parts) != 2:
        raise ValueError(f"key {key!r} is not {prefix}/<vessel_id>/<topic>")
    vessel_id, topic = parts
    check_chunk(vessel_id, "vessel id")
    if topic not in TELEMETRY_TOPICS:
        raise ValueError(f"key {key!r}: unknown telemetry topic {topic!r}")
    return vessel_id, topic


def staleness(age_s: float | None, stale_after_s: float, lost_after_s: float) -> str:
    """``waiting`` (never heard: ``age_s`` None), ``live``, ``stale`` (age > stale_after_s) or
    ``lost`` (age > lost_after_s)."""
    if age_s is None:
        return "waiting"
    if age_s > lost_after_s:
        return "lost"
    if age_s > stale_after_s:
        return "stale"
    return "live"


def risk_level(
    situation: str,
    risk: bool,
    distance_m: float,
    tcpa_s: float,
    *,
    radius_m: float | None = None,
    danger_tcpa_s: float = 20.0,
) -> str:
    """Colour class of an encounter (module docstring table)."""
    if risk:
        imminent = 0.0 <= tcpa_s <= danger_tcpa_s
        inside = radius_m is not None and distance_m <= radius_m
        return "danger" if imminent or inside else "risk"
    if situation not in ("none", "unspecified") and not situation.startswith("unknown"):
        return "watch"
    return "clear"


def bezier_polyline(control_points: list[list[float]], samples: int) -> list[list[float]]:
    """``samples`` points ``B(s_j)``, ``s_j = j / (samples - 1)``, of the Bézier curve with these
    control points (eq. (5.28)); ``[]`` for fewer than two points or non-finite ones."""
    if len(control_points) < 2 or samples < 2:
        return []
    try:
        curve = BezierCurve(tuple((p[0], p[1]) for p in control_points))
    except ValueError:
        return []
    last = samples - 1
    out = []
    for j in range(samples):
        n, e = curve.position(j / last)
        out.append([_r(n), _r(e)])
    return out


def follow_box(
    pose: Mapping[str, Any] | None,
    points: list[list[float]],
    circles: list[tuple[float, float, float]],
    min_half_m: float,
    max_half_m: float,
) -> dict[str, Any] | None:
    """The area the map shows when it follows a vessel: centred on its pose, half-width the
    largest distance (per axis) from the pose to ``points`` (its current segment, next waypoint)
    and to the edge of ``circles`` ``(north, east, radius)`` (its encounters' tracks), clamped to
    ``[min_half_m, max_half_m]``; ``None`` without a pose."""
    if pose is None:
        return None
    n0, e0 = pose["north_m"], pose["east_m"]
    half = 0.0
    for n, e in points:
        half = max(half, abs(n - n0), abs(e - e0))
    for n, e, r in circles:
        half = max(half, abs(n - n0) + r, abs(e - e0) + r)
    return {"center": [_r(n0), _r(e0)], "half_m": _r(min(max(half, min_half_m), max_half_m), 2)}


def _ned(p: pb.NedPoint) -> list[float]:
    return [_r(p.north_m), _r(p.east_m)]


def _duration(d: pb.DurationStats) -> dict[str, float | int]:
    return {
        "count": int(d.count),
        "last": _r(d.last_ms),
        "mean": _r(d.mean_ms),
        "p95": _r(d.p95_ms),
        "max": _r(d.max_ms),
    }


def state_fields(msg: pb.VesselState) -> dict[str, Any]:
    """The view of a ``VesselState``: pose, motion, path progress and modes (degrees kept)."""
    sp = msg.setpoint
    mode = enum_label(pb.SetpointMode, msg.setpoint_mode, "SETPOINT_MODE_")
    return {
        "pose": {
            "north_m": _r(msg.north_m),
            "east_m": _r(msg.east_m),
            "heading_deg": _r(msg.heading_deg, 2),
            "cog_deg": _r(msg.course_over_ground_deg, 2),
            "sog_mps": _r(msg.speed_over_ground_mps),
            "surge_mps": _r(msg.surge_mps),
            "sway_mps": _r(msg.sway_mps),
            "yaw_rate_dps": _r(msg.yaw_rate_dps, 2),
        },
        "t_s": _r(msg.timestamp_s),
        "time_base": enum_label(TimeBase, msg.time_base, "TIME_BASE_"),
        "mode": enum_label(pb.GuidanceMode, msg.guidance_mode, "GUIDANCE_MODE_"),
        "autopilot": enum_label(pb.AutopilotMode, msg.autopilot_mode, "AUTOPILOT_MODE_"),
        "autopilot_custom_mode": msg.autopilot_custom_mode if msg.HasField("autopilot_custom_mode") else None,
        "armed": bool(msg.armed),
        "setpoint_mode": _SETPOINT_LABELS.get(mode, mode),
        "setpoint": [_r(sp.north_m), _r(sp.east_m), _r(sp.heading_deg, 2)]
        if msg.HasField("setpoint")
        else None,
        "path_parameter": _r(msg.path_parameter),
        "segment_index": int(msg.segment_index),
    }


def plan_fields(msg: pb.Plan, segment_samples: int) -> dict[str, Any]:
    """The view of a ``Plan``: waypoints, next waypoint, target and the sampled current segment."""
    cps = [_ned(p) for p in msg.control_points]
    return {
        "planner": msg.planner,
        "waypoints": [_ned(p) for p in msg.waypoints],
        "next_waypoint": _ned(msg.next_waypoint) if msg.HasField("next_waypoint") else None,
        "target": _ned(msg.target) if msg.HasField("target") else None,
        "target_reached": bool(msg.target_reached),
        "segment_index": int(msg.segment_index),
        "control_points": cps,
        "segment": bezier_polyline(cps, segment_samples),
        "t_s": _r(msg.timestamp_s),
    }


def encounter_fields(msg: pb.Encounter) -> dict[str, Any]:
    """The view of one ``Encounter`` with its map label (level and colour are added by the view,
    which knows the obstacle's radius)."""
    situation = enum_label(pb.Situation, msg.situation, "SITUATION_")
    role = enum_label(pb.Role, msg.role, "ROLE_")
    fields = {
        "obstacle_id": msg.obstacle_id,
        "situation": situation,
        "situation_label": _SITUATION_LABELS.get(situation, situation),
        "role": role,
        "role_label": role.replace("_", " "),
        "rule": msg.rule,
        "side": enum_label(pb.Side, msg.side, "SIDE_"),
        "distance_m": _r(msg.distance_m, 2),
        "relative_bearing_deg": _r(msg.relative_bearing_deg, 1),
        "cpa_m": _r(msg.cpa_m, 2),
        "tcpa_s": _r(msg.tcpa_s, 1),
        "risk": bool(msg.risk),
    }
    fields["label"] = encounter_label(fields)
    return fields


def encounter_label(enc: Mapping[str, Any]) -> str:
    """Map label of an encounter: ``"head-on · give way · Rule 14 | CPA 1.20 m  TCPA 23 s"``."""
    head = [str(enc["situation_label"])]
    if enc["role"] not in ("none", "unspecified"):
        head.append(str(enc["role_label"]))
    if enc["rule"]:
        head.append(str(enc["rule"]))
    tcpa = float(enc["tcpa_s"])
    tcpa_text = f"{tcpa:.0f} s" if tcpa >= 0.0 else "past"
    return " · ".join(head) + f" | CPA {float(enc['cpa_m']):.2f} m  TCPA {tcpa_text}"


def health_fields(msg: pb.Health) -> dict[str, Any]:
    """The view of a ``Health`` (link ages as published; the view adds the health's own age).

    ``stuck_fallbacks`` / ``planner_steps`` are ``None`` when the publisher does not send them (an
    older daemon); ``stuck_fallback_fraction`` is their ratio, ``None`` without them or without a
    planner step yet.
    """
    links = []
    for name in sorted(msg.links):
        link = msg.links[name]
        links.append(
            {
                "name": name,
                "up": bool(link.up),
                "age_s": _r(link.last_message_age_s) if link.HasField("last_message_age_s") else None,
                "received": int(link.messages_received),
                "rejected": int(link.messages_rejected),
            }
        )
    tracks_by = {k: int(v) for k, v in sorted(msg.rejected_tracks_by_reason.items())}
    frames_by = {k: int(v) for k, v in sorted(msg.rejected_mavlink_frames_by_reason.items())}
    stuck = int(msg.stuck_fallbacks) if msg.HasField("stuck_fallbacks") else None
    steps = int(msg.planner_steps) if msg.HasField("planner_steps") else None
    fraction = _r(stuck / steps, 4) if stuck is not None and steps else None
    return {
        "links": links,
        "rejected_tracks": {"total": sum(tracks_by.values()), "by_reason": tracks_by},
        "rejected_frames": {"total": int(msg.rejected_mavlink_frames), "by_reason": frames_by},
        "planner_step_ms": _duration(msg.planner_step_time),
        "qp_fallbacks": int(msg.qp_fallbacks),
        "stuck_fallbacks": stuck,
        "planner_steps": steps,
        "stuck_fallback_fraction": fraction,
        "bus_up": bool(msg.bus_up),
        "bus_publish_failures": int(msg.bus_publish_failures),
    }


def track_fields(track: Track, default_radius_m: float) -> dict[str, Any]:
    """The view of a (validated) ``Track``: position, velocity ``SOG (cos COG, sin COG)``, radius."""
    cog = rad(track.course_over_ground_deg)
    sog = track.speed_over_ground_mps
    radius = track.radius_m if track.radius_m > 0.0 else default_radius_m
    identity = track_identity(track)
    return {
        "key": f"{track.source}/{identity}" if track.source else identity,
        "source": track.source,
        "id": identity,
        "north_m": _r(track.north_m),
        "east_m": _r(track.east_m),
        "velocity_north_mps": _r(sog * math.cos(cog), 4),
        "velocity_east_mps": _r(sog * math.sin(cog), 4),
        "sog_mps": _r(sog),
        "cog_deg": _r(track.course_over_ground_deg, 1),
        "heading_deg": _r(track.heading_deg, 1) if track.HasField("heading_deg") else None,
        "radius_m": _r(radius),
        "radius_default": track.radius_m <= 0.0,
        "t_s": _r(track.timestamp_s),
    }


def _age(now_s: float, rx_s: float | None) -> float | None:
    return None if rx_s is None else _r(max(0.0, now_s - rx_s), 2)


# --------------------------------------------------------------------------- the model


class _Vessel:
    __slots__ = (
        "color",
        "encounters",
        "encounters_rx_s",
        "health",
        "health_rx_s",
        "history",
        "history_end",
        "history_epoch",
        "history_sent",
        "id",
        "last_rx_s",
        "plan",
        "plan_rx_s",
        "state",
        "state_rx_s",
    )

    def __init__(self, vessel_id: str, color: int) -> None:
        self.id = vessel_id
        self.color = color
        self.state: dict[str, Any] | None = None
        self.state_rx_s: float | None = None
        self.plan: dict[str, Any] | None = None
        self.plan_rx_s: float | None = None
        self.encounters: list[dict[str, Any]] = []
        self.encounters_rx_s: float | None = None
        self.health: dict[str, Any] | None = None
        self.health_rx_s: float | None = None
        self.history: list[list[float]] = []
        self.history_end = 0
        self.history_epoch = 0
        self.history_sent = 0
        self.last_rx_s = 0.0


class DashboardModel:
    """What the dashboard knows (module docstring). Not thread-safe: one owner at a time.

    Counters: ``received`` (accepted messages per topic, ``track`` for tracks), ``rejected``
    (undecodable or invalid payloads and unusable keys, by reason: the codec's
    ``WireDecodeError.reason``, ``bad_key``, ``too_many_tracks``).
    """

    def __init__(self, params: DashboardParams | None = None) -> None:
        self.params = params or DashboardParams()
        self.params.validate()
        self.vessels: dict[str, _Vessel] = {}
        self.tracks: dict[str, dict[str, Any]] = {}
        self._track_rx: dict[str, float] = {}
        self.received: dict[str, int] = dict.fromkeys((*TOPIC_TYPES, "track"), 0)
        self.rejected: dict[str, int] = {}
        self.seq = 0
        self._colors = 0

    # ------------------------------------------------------------------ ingest (raw)

    def _reject(self, reason: str) -> bool:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return False

    def ingest(self, key: str, payload: object, encoding: object, now_s: float) -> bool:
        """Decode and store one sample from the bus (a vessel topic or a track, by key prefix).
        Returns False (counted in ``rejected``) for a key or payload that is not usable."""
        key = str(key)
        p = self.params
        if key.startswith(p.tracks_prefix + "/"):
            try:
                source, track_id = parse_track_key(key, p.tracks_prefix)
            except ValueError:
                return self._reject("bad_key")
            try:
                track = decode_track(payload, encoding)
            except WireDecodeError as exc:
                return self._reject(exc.reason)
            if not track.source:
                track.source = source
            if track.source != source or track_identity(track) != track_id:
                return self._reject("key_mismatch")
            return self.ingest_track(track, now_s)
        try:
            vessel_id, topic = parse_vessel_key(key, p.vessels_prefix)
        except ValueError:
            return self._reject("bad_key")
        cls = TOPIC_TYPES.get(topic)
        if cls is None:  # status: a queryable's reply, not telemetry
            return self._reject("bad_key")
        try:
            msg = decode_message(cls, payload, encoding)
        except WireDecodeError as exc:
            return self._reject(exc.reason)
        if msg.vessel_id and msg.vessel_id != vessel_id:  # type: ignore[attr-defined]
            return self._reject("key_mismatch")
        msg.vessel_id = vessel_id  # type: ignore[attr-defined]
        return self.ingest_message(msg, now_s)

    # ------------------------------------------------------------------ ingest (decoded)

    def _vessel(self, vessel_id: str, now_s: float) -> _Vessel:
        v = self.vessels.get(vessel_id)
        if v is None:
            v = _Vessel(check_chunk(vessel_id, "vessel id"), self._colors)
            self._colors += 1
            self.vessels[vessel_id] = v
        v.last_rx_s = now_s
        return v

    def ingest_message(self, msg: Message, now_s: float) -> bool:
        """Store a decoded ``VesselState``, ``Plan``, ``Encounters`` or ``Health`` received at
        ``now_s`` (its ``vessel_id`` names the vessel); False (``too_many_vessels``) for a new
        vessel while ``max_vessels`` are kept. ``ValueError`` for another message type, an empty
        vessel id or a non-finite ``now_s``."""
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        vessel_id = getattr(msg, "vessel_id", "")
        if not vessel_id:
            raise ValueError(f"{type(msg).__name__} without vessel_id")
        if vessel_id not in self.vessels and len(self.vessels) >= self.params.max_vessels:
            return self._reject("too_many_vessels")
        if isinstance(msg, pb.VesselState):
            v = self._vessel(vessel_id, now_s)
            fields = state_fields(msg)
            if v.state is not None and fields["t_s"] < v.state["t_s"] - 1.0:  # clock went back: new run
                v.history.clear()
                v.history_end = v.history_sent = 0
                v.history_epoch += 1
                v.plan = None
                v.encounters = []
            v.state, v.state_rx_s = fields, now_s
            self._append_history(v, fields["pose"]["north_m"], fields["pose"]["east_m"])
            topic = "state"
        elif isinstance(msg, pb.Plan):
            v = self._vessel(vessel_id, now_s)
            v.plan, v.plan_rx_s = plan_fields(msg, self.params.segment_samples), now_s
            topic = "plan"
        elif isinstance(msg, pb.Encounters):
            v = self._vessel(vessel_id, now_s)
            v.encounters = [encounter_fields(e) for e in msg.encounters]
            v.encounters_rx_s = now_s
            topic = "encounters"
        elif isinstance(msg, pb.Health):
            v = self._vessel(vessel_id, now_s)
            v.health, v.health_rx_s = health_fields(msg), now_s
            topic = "health"
        else:
            raise ValueError(f"not a vessel telemetry message: {type(msg).__name__}")
        self.received[topic] += 1
        return True

    def _append_history(self, v: _Vessel, north_m: float, east_m: float) -> None:
        h = v.history
        if h:
            last = h[-1]
            if math.hypot(north_m - last[0], east_m - last[1]) < self.params.history_min_step_m:
                return
        h.append([north_m, east_m])
        v.history_end += 1
        keep = self.params.history_points
        if len(h) > 2 * keep:  # amortised trim: tail slices stay O(new points)
            del h[: len(h) - keep]

    def ingest_track(self, track: Track, now_s: float) -> bool:
        """Store a (validated) ``Track`` received at ``now_s``; False (``too_many_tracks``) for a
        new track while ``max_tracks`` are stored."""
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        fields = track_fields(track, self.params.default_radius_m)
        key = fields["key"]
        if key not in self.tracks and len(self.tracks) >= self.params.max_tracks:
            return self._reject("too_many_tracks")
        self.tracks[key] = fields
        self._track_rx[key] = now_s
        self.received["track"] += 1
        return True

    # ------------------------------------------------------------------ expiry

    def expire(self, now_s: float) -> tuple[str, ...]:
        """Remove tracks silent for ``track_drop_after_s`` and vessels silent for
        ``vessel_drop_after_s`` (when > 0); returns the removed track keys and vessel ids."""
        p = self.params
        gone = [k for k, rx in self._track_rx.items() if now_s - rx > p.track_drop_after_s]
        for k in gone:
            del self.tracks[k]
            del self._track_rx[k]
        if p.vessel_drop_after_s > 0.0:
            quiet = [vid for vid, v in self.vessels.items() if now_s - v.last_rx_s > p.vessel_drop_after_s]
            for vid in quiet:
                del self.vessels[vid]
            gone += quiet
        return tuple(gone)

    # ------------------------------------------------------------------ views

    def _vessel_view(self, v: _Vessel, now_s: float, history: list[list[float]]) -> dict[str, Any]:
        p = self.params
        age = _age(now_s, v.state_rx_s)
        status = staleness(age, p.stale_after_s, p.lost_after_s)
        st = v.state
        pose = st["pose"] if st is not None else None
        plan = None
        if v.plan is not None:
            plan = dict(v.plan)
            plan["age_s"] = _age(now_s, v.plan_rx_s)
        encounters = []
        for enc in v.encounters:
            track = self.tracks.get(enc["obstacle_id"])
            radius = track["radius_m"] if track is not None else None
            level = risk_level(
                enc["situation"], enc["risk"], enc["distance_m"], enc["tcpa_s"],
                radius_m=radius, danger_tcpa_s=p.danger_tcpa_s,
            )  # fmt: skip
            e = dict(enc)
            e["level"] = level
            e["color"] = RISK_COLORS[level]
            e["tracked"] = track is not None
            encounters.append(e)
        circles = []
        for e in encounters:
            track = self.tracks.get(e["obstacle_id"])
            if track is not None and e["level"] != "clear":
                circles.append((track["north_m"], track["east_m"], track["radius_m"]))
        ahead = (
            []
            if plan is None
            else [*plan["segment"], *([plan["next_waypoint"]] if plan["next_waypoint"] else [])]
        )
        follow = follow_box(pose, ahead, circles, p.follow_min_half_m, p.follow_max_half_m)
        distance_to_target = None
        target = plan["target"] if plan is not None else None
        if pose is not None and target is not None:
            distance_to_target = _r(math.hypot(pose["north_m"] - target[0], pose["east_m"] - target[1]), 2)
        health = v.health
        health_age = _age(now_s, v.health_rx_s)
        links = []
        if health is not None:
            for link in health["links"]:
                item = dict(link)
                if item["age_s"] is not None and health_age is not None:
                    item["age_s"] = _r(item["age_s"] + health_age, 2)  # age now, not at publish time
                links.append(item)
        panel = {
            "mode": st["mode"] if st else None,
            "autopilot": st["autopilot"] if st else None,
            "armed": st["armed"] if st else None,
            "setpoint_mode": st["setpoint_mode"] if st else None,
            "planner": plan["planner"] if plan else None,
            "speed_mps": pose["sog_mps"] if pose else None,
            "heading_deg": pose["heading_deg"] if pose else None,
            "distance_to_target_m": distance_to_target,
            "path_parameter": st["path_parameter"] if st else None,
            "segment_index": st["segment_index"] if st else None,
            "state_age_s": age,
            "plan_age_s": plan["age_s"] if plan else None,
            "encounters_age_s": _age(now_s, v.encounters_rx_s),
            "health_age_s": health_age,
            "links": links,
            "rejected_tracks": health["rejected_tracks"] if health else None,
            "rejected_frames": health["rejected_frames"] if health else None,
            "planner_step_ms": health["planner_step_ms"] if health else None,
            "qp_fallbacks": health["qp_fallbacks"] if health else None,
            "stuck_fallbacks": health["stuck_fallbacks"] if health else None,
            "planner_steps": health["planner_steps"] if health else None,
            "stuck_fallback_fraction": health["stuck_fallback_fraction"] if health else None,
            "bus_up": health["bus_up"] if health else None,
            "bus_publish_failures": health["bus_publish_failures"] if health else None,
        }
        return {
            "id": v.id,
            "color": v.color,
            "status": status,
            "status_color": STATUS_COLORS[status],
            "age_s": age,
            "t_s": st["t_s"] if st else None,
            "time_base": st["time_base"] if st else None,
            "pose": pose,
            "setpoint": st["setpoint"] if st else None,
            "history": history,
            "history_end": v.history_end,
            "history_epoch": v.history_epoch,
            "plan": plan,
            "encounters": encounters,
            "follow": follow,
            "panel": panel,
        }

    def _tracks_view(self, now_s: float) -> list[dict[str, Any]]:
        stale_after = self.params.track_stale_after_s
        vessels = self.vessels
        out = []
        for key in sorted(self.tracks):
            t = dict(self.tracks[key])
            age = _age(now_s, self._track_rx[key])
            t["age_s"] = age
            t["status"] = "stale" if age is not None and age > stale_after else "live"
            t["vessel"] = t["id"] if t["id"] in vessels else None
            out.append(t)
        return out

    def _view(self, now_s: float, tail: bool) -> dict[str, Any]:
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        keep = self.params.history_points
        vessels = []
        for vid in sorted(self.vessels):
            v = self.vessels[vid]
            if tail:
                new = min(v.history_end - v.history_sent, len(v.history))
                history = v.history[len(v.history) - new :] if new > 0 else []
                v.history_sent = v.history_end
            else:
                history = v.history[-keep:]
            vessels.append(self._vessel_view(v, now_s, history))
        return {
            "seq": self.seq,
            "now_s": _r(now_s),
            "full": not tail,
            "vessels": vessels,
            "tracks": self._tracks_view(now_s),
            "received": dict(self.received),
            "rejected": dict(sorted(self.rejected.items())),
            "params": {
                "stale_after_s": self.params.stale_after_s,
                "lost_after_s": self.params.lost_after_s,
                "history_points": keep,
                "follow_span_m": self.params.follow_span_m,
            },
        }

    def view(self, now_s: float) -> dict[str, Any]:
        """The whole view model at ``now_s`` (full histories). Does not change the model."""
        return self._view(now_s, tail=False)

    def tick(self, now_s: float) -> dict[str, Any]:
        """The next periodic update: :meth:`expire`, then the view with each vessel's
        ``history`` holding only the points appended since the previous tick."""
        self.expire(now_s)
        self.seq += 1
        return self._view(now_s, tail=True)
