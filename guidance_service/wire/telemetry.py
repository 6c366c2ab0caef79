"""Pure builders of the telemetry messages of ``proto/seaguide/v1/telemetry.proto`` (no Zenoh).

Each builder turns core objects (the CSE1 :class:`~guidance_service.models.cse1.VesselState`,
the stepwise :class:`~guidance_service.guidance.stepwise.GuidanceState`,
:class:`~guidance_service.encounters.types.Encounter` tuples, counters) into one protobuf message,
converting radians to degrees at this edge (through :mod:`guidance_service.frames`) and checking
that no field is NaN/infinite (``ValueError`` naming the field).

Enumerations accept the proto value or a lower-case name: ``time_base`` "simulation" /
"unix_utc"; ``guidance_mode`` "idle", "following", "arrived", "hold", "manual", "failsafe";
``setpoint_mode`` "none", "position", "velocity", "position_velocity", "thrust". The autopilot
mode is derived from the ArduPilot Rover ``custom_mode`` (0 MANUAL, 4 HOLD, 10 AUTO, 15 GUIDED).
"""

from __future__ import annotations

import json
import math
import operator
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.frames import body_to_ned, course_rad, deg, wrap_2pi, wrap_pi
from guidance_service.geodesy import GeodeticOriginLike, ned_to_geodetic
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.paths.path import Path
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import WireDecodeError, check_finite, track_from_obstacle
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track
from guidance_service.world import Obstacle

TIME_BASES = {
    "unspecified": TimeBase.TIME_BASE_UNSPECIFIED,
    "simulation": TimeBase.TIME_BASE_SIMULATION,
    "unix_utc": TimeBase.TIME_BASE_UNIX_UTC,
}
GUIDANCE_MODES = {
    "unspecified": pb.GUIDANCE_MODE_UNSPECIFIED,
    "idle": pb.GUIDANCE_MODE_IDLE,
    "following": pb.GUIDANCE_MODE_FOLLOWING,
    "arrived": pb.GUIDANCE_MODE_ARRIVED,
    "hold": pb.GUIDANCE_MODE_HOLD,
    "manual": pb.GUIDANCE_MODE_MANUAL,
    "failsafe": pb.GUIDANCE_MODE_FAILSAFE,
}
SETPOINT_MODES = {
    "unspecified": pb.SETPOINT_MODE_UNSPECIFIED,
    "none": pb.SETPOINT_MODE_NONE,
    "position": pb.SETPOINT_MODE_POSITION,
    "velocity": pb.SETPOINT_MODE_VELOCITY,
    "position_velocity": pb.SETPOINT_MODE_POSITION_VELOCITY,
    "thrust": pb.SETPOINT_MODE_THRUST,
}
#: ArduPilot Rover custom_mode -> AutopilotMode
ROVER_CUSTOM_MODES = {
    0: pb.AUTOPILOT_MODE_MANUAL,
    4: pb.AUTOPILOT_MODE_HOLD,
    10: pb.AUTOPILOT_MODE_AUTO,
    15: pb.AUTOPILOT_MODE_GUIDED,
}
_SITUATIONS = {
    Situation.NONE: pb.SITUATION_NONE,
    Situation.HEAD_ON: pb.SITUATION_HEAD_ON,
    Situation.CROSSING: pb.SITUATION_CROSSING,
    Situation.OVERTAKING: pb.SITUATION_OVERTAKING,
    Situation.OVERTAKEN: pb.SITUATION_OVERTAKEN,
}
_ROLES = {Role.NONE: pb.ROLE_NONE, Role.GIVE_WAY: pb.ROLE_GIVE_WAY, Role.STAND_ON: pb.ROLE_STAND_ON}
_SIDES = {
    Side.AHEAD: pb.SIDE_AHEAD,
    Side.PORT: pb.SIDE_PORT,
    Side.STARBOARD: pb.SIDE_STARBOARD,
    Side.ASTERN: pb.SIDE_ASTERN,
}
TimeBaseLike = int | str


def _enum(value: int | str, names: Mapping[str, int], what: str) -> int:
    if isinstance(value, str):
        try:
            return names[value]
        except KeyError:
            raise ValueError(f"unknown {what} {value!r} (allowed: {', '.join(names)})") from None
    if isinstance(value, bool) or not isinstance(value, int) or value not in names.values():
        raise ValueError(f"unknown {what} {value!r}")
    return int(value)


def time_base_value(time_base: TimeBaseLike) -> int:
    """``TimeBase`` value of a name ("simulation", "unix_utc") or value."""
    return _enum(time_base, TIME_BASES, "time base")


def guidance_mode_value(mode: int | str) -> int:
    """``GuidanceMode`` value of a name ("following", ...) or value."""
    return _enum(mode, GUIDANCE_MODES, "guidance mode")


def setpoint_mode_value(mode: int | str) -> int:
    """``SetpointMode`` value of a name ("position", "thrust", ...) or value."""
    return _enum(mode, SETPOINT_MODES, "setpoint mode")


def autopilot_mode_from_custom(custom_mode: int | None) -> int:
    """``AutopilotMode`` of an ArduPilot Rover ``custom_mode`` (None: UNSPECIFIED)."""
    if custom_mode is None:
        return pb.AUTOPILOT_MODE_UNSPECIFIED
    return ROVER_CUSTOM_MODES.get(int(custom_mode), pb.AUTOPILOT_MODE_OTHER)


def _deg_0_360(angle_rad: float) -> float:
    d = deg(wrap_2pi(angle_rad))
    return 0.0 if d >= 360.0 else d


def _deg_pm180(angle_rad: float) -> float:
    d = deg(wrap_pi(angle_rad))
    return -180.0 if d >= 180.0 else d


def _checked(msg: Any) -> Any:
    try:
        check_finite(msg)
    except WireDecodeError as exc:
        raise ValueError(f"{msg.DESCRIPTOR.name}: {exc.detail}") from None
    return msg


def _stamp(msg: Any, vessel_id: str, timestamp_s: float, time_base: TimeBaseLike) -> None:
    msg.vessel_id = vessel_id
    msg.timestamp_s = float(timestamp_s)
    msg.time_base = time_base_value(time_base)


# --------------------------------------------------------------------------- state


@dataclass(frozen=True, slots=True)
class SetpointValues:
    """The setpoint last sent to the autopilot (NED pose/velocity, BODY forces), SI units."""

    north_m: float = 0.0
    east_m: float = 0.0
    heading_rad: float = 0.0
    velocity_north_mps: float = 0.0
    velocity_east_mps: float = 0.0
    yaw_rate_rps: float = 0.0
    surge_force_n: float = 0.0
    sway_force_n: float = 0.0
    yaw_moment_nm: float = 0.0


def setpoint_message(sp: SetpointValues) -> pb.Setpoint:
    """``Setpoint`` of a :class:`SetpointValues` (heading in [0, 360) deg, yaw rate in deg/s)."""
    return _checked(
        pb.Setpoint(
            north_m=sp.north_m,
            east_m=sp.east_m,
            heading_deg=_deg_0_360(sp.heading_rad),
            velocity_north_mps=sp.velocity_north_mps,
            velocity_east_mps=sp.velocity_east_mps,
            yaw_rate_dps=deg(sp.yaw_rate_rps),
            surge_force_n=sp.surge_force_n,
            sway_force_n=sp.sway_force_n,
            yaw_moment_nm=sp.yaw_moment_nm,
        )
    )


def segment_progress(path: Path | None, sigma: float) -> tuple[int, float]:
    """``(k, s)``: index of the segment holding the global path variable ``sigma`` and the local
    ``s = sigma - k`` in [0, 1] (eq. (3.1)); ``(0, 0.0)`` without a path."""
    if path is None:
        return 0, 0.0
    k = path.segment_index(sigma)
    return k, min(max(sigma - k, 0.0), 1.0)


def state_message(
    vessel_id: str,
    timestamp_s: float,
    state: VesselState,
    *,
    time_base: TimeBaseLike = "simulation",
    origin: GeodeticOriginLike | None = None,
    path_parameter: float = 0.0,
    path_parameter_rate_per_s: float = 0.0,
    segment_index: int = 0,
    guidance_mode: int | str = "idle",
    autopilot_custom_mode: int | None = None,
    armed: bool = False,
    setpoint_mode: int | str = "none",
    setpoint: SetpointValues | None = None,
) -> pb.VesselState:
    """``VesselState`` telemetry: pose eta and velocity nu of eq. (4.3), the motion over ground
    ``R(psi) nu`` (4.2)/(4.5), path progress ``s``, ``s_dot`` (3.1) and the modes."""
    vn, ve = body_to_ned(state.surge_mps, state.sway_mps, state.heading_rad)
    sog = math.hypot(vn, ve)
    msg = pb.VesselState(
        north_m=state.north_m,
        east_m=state.east_m,
        heading_deg=_deg_0_360(state.heading_rad),
        surge_mps=state.surge_mps,
        sway_mps=state.sway_mps,
        yaw_rate_dps=deg(state.yaw_rate_rps),
        course_over_ground_deg=_deg_0_360(course_rad(vn, ve)) if sog > 0.0 else 0.0,
        speed_over_ground_mps=sog,
        path_parameter=float(path_parameter),
        path_parameter_rate_per_s=float(path_parameter_rate_per_s),
        segment_index=int(segment_index),
        guidance_mode=guidance_mode_value(guidance_mode),
        autopilot_mode=autopilot_mode_from_custom(autopilot_custom_mode),
        armed=bool(armed),
        setpoint_mode=setpoint_mode_value(setpoint_mode),
    )
    _stamp(msg, vessel_id, timestamp_s, time_base)
    if origin is not None:
        msg.latitude_deg, msg.longitude_deg = ned_to_geodetic(origin, state.north_m, state.east_m)
    if autopilot_custom_mode is not None:
        msg.autopilot_custom_mode = int(autopilot_custom_mode)
    if setpoint is not None:
        msg.setpoint.CopyFrom(setpoint_message(setpoint))
    return _checked(msg)


# --------------------------------------------------------------------------- plan


def _ned(point: Sequence[float]) -> pb.NedPoint:
    return pb.NedPoint(north_m=float(point[0]), east_m=float(point[1]))


def plan_message(
    vessel_id: str,
    timestamp_s: float,
    guidance: GuidanceState,
    *,
    planner: str,
    sigma: float | None = None,
    target_reached: bool = False,
    time_base: TimeBaseLike = "simulation",
) -> pb.Plan:
    """``Plan`` telemetry: the waypoints WP_1..WP_k so far, the target, and the current segment
    (index k and its control points P_{0..7,k}, eq. (5.28)) at global path variable ``sigma``.

    The next waypoint is the current segment's end point (the last planned waypoint when there
    is no path or no ``sigma``); absent when ``target_reached``.
    """
    msg = pb.Plan(planner=planner, target_reached=bool(target_reached))
    _stamp(msg, vessel_id, timestamp_s, time_base)
    msg.waypoints.extend(_ned(w) for w in guidance.waypoints)
    msg.target.CopyFrom(_ned(guidance.target))
    path = guidance.path
    if path is not None:
        k = path.segment_index(sigma) if sigma is not None else path.n_segments - 1
        seg = path.segments[k]
        msg.segment_index = k
        msg.control_points.extend(_ned(p) for p in seg.points)
        next_wp = seg.points[-1] if sigma is not None else guidance.next_waypoint
    else:
        next_wp = guidance.next_waypoint
    if not target_reached:
        msg.next_waypoint.CopyFrom(_ned(next_wp))
    return _checked(msg)


# --------------------------------------------------------------------------- encounters


def encounter_message(enc: Encounter) -> pb.Encounter:
    """``Encounter`` of one assessment (angles in degrees, bearings in [-180, 180))."""
    return pb.Encounter(
        obstacle_id=enc.obstacle_id,
        situation=_SITUATIONS[enc.situation],
        role=_ROLES[enc.role],
        rule=enc.rule,
        side=_SIDES[enc.side],
        distance_m=enc.distance_m,
        relative_bearing_deg=_deg_pm180(enc.relative_bearing_rad),
        aspect_deg=_deg_pm180(enc.aspect_rad),
        course_difference_deg=deg(enc.course_difference_rad),
        cpa_m=enc.cpa_m,
        tcpa_s=enc.tcpa_s,
        risk=bool(enc.risk),
    )


def encounters_message(
    vessel_id: str,
    timestamp_s: float,
    encounters: Iterable[Encounter] | Mapping[str, Encounter],
    *,
    time_base: TimeBaseLike = "simulation",
) -> pb.Encounters:
    """``Encounters`` telemetry, one entry per obstacle, ordered by obstacle id."""
    items = encounters.values() if isinstance(encounters, Mapping) else encounters
    msg = pb.Encounters()
    _stamp(msg, vessel_id, timestamp_s, time_base)
    msg.encounters.extend(encounter_message(e) for e in sorted(items, key=lambda e: e.obstacle_id))
    return _checked(msg)


# --------------------------------------------------------------------------- health and status


@dataclass(frozen=True, slots=True)
class LinkStatus:
    """Health of one input link ("mavlink", "tracks", ...); ages in seconds."""

    up: bool
    last_message_age_s: float | None = None
    messages_received: int = 0
    messages_rejected: int = 0


def duration_stats(samples_ms: Sequence[float], count: int | None = None) -> pb.DurationStats:
    """``DurationStats`` of recent durations (ms, oldest first): last, mean, p95 (nearest rank),
    max. ``count`` is the total number of durations ever measured (default ``len(samples_ms)``)."""
    n = len(samples_ms)
    msg = pb.DurationStats(count=n if count is None else int(count))
    if n:
        ordered = sorted(float(x) for x in samples_ms)
        msg.last_ms = float(samples_ms[-1])
        msg.mean_ms = math.fsum(ordered) / n
        msg.p95_ms = ordered[max(0, math.ceil(0.95 * n) - 1)]
        msg.max_ms = ordered[-1]
    return _checked(msg)


def _count(value: int, name: str) -> int:
    """``value`` as a non-negative ``int`` (numpy integers too); ``ValueError`` naming ``name``."""
    try:
        n = operator.index(value)
    except TypeError:
        n = -1
    if isinstance(value, bool) or n < 0:
        raise ValueError(f"Health.{name} must be a non-negative integer, got {value!r}")
    return n


def health_message(
    vessel_id: str,
    timestamp_s: float,
    *,
    time_base: TimeBaseLike = "simulation",
    links: Mapping[str, LinkStatus] | None = None,
    rejected_tracks_by_reason: Mapping[str, int] | None = None,
    rejected_mavlink_frames_by_reason: Mapping[str, int] | None = None,
    rejected_mavlink_frames: int | None = None,
    planner_step_ms: Sequence[float] = (),
    planner_step_count: int | None = None,
    qp_fallbacks: int = 0,
    bus_up: bool = False,
    bus_publish_failures: int = 0,
    stuck_fallbacks: int | None = None,
    planner_steps: int | None = None,
) -> pb.Health:
    """``Health`` telemetry. ``rejected_mavlink_frames`` defaults to the sum by reason;
    ``planner_step_ms`` are recent planner step times (see :func:`duration_stats`).

    ``stuck_fallbacks`` and ``planner_steps`` are the stepwise guidance's counters
    (:class:`~guidance_service.guidance.stepwise.GuidanceState`); ``None`` leaves the field absent
    (a receiver shows "unknown", not 0). ``ValueError`` for a negative count.
    """
    msg = pb.Health(
        qp_fallbacks=int(qp_fallbacks), bus_up=bool(bus_up), bus_publish_failures=int(bus_publish_failures)
    )
    _stamp(msg, vessel_id, timestamp_s, time_base)
    if stuck_fallbacks is not None:
        msg.stuck_fallbacks = _count(stuck_fallbacks, "stuck_fallbacks")
    if planner_steps is not None:
        msg.planner_steps = _count(planner_steps, "planner_steps")
    for name, link in (links or {}).items():
        entry = msg.links[name]
        entry.up = bool(link.up)
        entry.messages_received = int(link.messages_received)
        entry.messages_rejected = int(link.messages_rejected)
        if link.last_message_age_s is not None:
            entry.last_message_age_s = float(link.last_message_age_s)
    for reason, n in (rejected_tracks_by_reason or {}).items():
        msg.rejected_tracks_by_reason[reason] = int(n)
    by_reason = rejected_mavlink_frames_by_reason or {}
    for reason, n in by_reason.items():
        msg.rejected_mavlink_frames_by_reason[reason] = int(n)
    msg.rejected_mavlink_frames = (
        sum(int(n) for n in by_reason.values())
        if rejected_mavlink_frames is None
        else int(rejected_mavlink_frames)
    )
    msg.planner_step_time.CopyFrom(duration_stats(planner_step_ms, planner_step_count))
    return _checked(msg)


def config_json(config: Mapping[str, Any] | str) -> str:
    """Compact, key-sorted JSON of the effective configuration (a string is checked and kept).

    ``ValueError`` for NaN/infinite numbers or text that is not a JSON object.
    """
    if isinstance(config, str):
        try:
            parsed = json.loads(config)
        except ValueError as exc:
            raise ValueError(f"config_json is not JSON: {exc}") from None
        if not isinstance(parsed, dict):
            raise ValueError("config_json must be a JSON object")
        return config
    try:
        return json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)
    except ValueError as exc:
        raise ValueError(f"configuration cannot be JSON: {exc}") from None


def status_message(
    vessel_id: str,
    timestamp_s: float,
    *,
    config: Mapping[str, Any] | str,
    guidance_mode: int | str,
    health: pb.Health | None = None,
    time_base: TimeBaseLike = "simulation",
    software_version: str = "",
) -> pb.Status:
    """Reply of the ``status`` queryable: effective configuration (JSON object) and health."""
    msg = pb.Status(
        software_version=software_version,
        config_json=config_json(config),
        guidance_mode=guidance_mode_value(guidance_mode),
    )
    _stamp(msg, vessel_id, timestamp_s, time_base)
    if health is not None:
        msg.health.CopyFrom(health)
    return _checked(msg)


# --------------------------------------------------------------------------- own track


def own_track_message(
    vessel_id: str,
    timestamp_s: float,
    state: VesselState,
    *,
    time_base: TimeBaseLike = "simulation",
    origin: GeodeticOriginLike | None = None,
    source: str = "seaguide",
    radius_m: float = 1.5,
    report_interval_s: float = 0.0,
    length_m: float = 0.0,
    beam_m: float = 0.0,
    mmsi: int | None = None,
    navigational_status: int = NavigationalStatus.NAVIGATIONAL_STATUS_UNDER_WAY_USING_ENGINE,
) -> Track:
    """The own vessel as a ``Track`` (id = ``vessel_id``): position, ``R(psi) nu`` over ground,
    heading and yaw rate, keep-out radius. ``ValueError`` if it does not make a valid Track."""
    vn, ve = body_to_ned(state.surge_mps, state.sway_mps, state.heading_rad)
    ob = Obstacle(vessel_id, state.north_m, state.east_m, vn, ve, radius_m)
    return track_from_obstacle(
        ob,
        timestamp_s=timestamp_s,
        source=source,
        time_base=time_base_value(time_base),
        origin=origin,
        heading_rad=state.heading_rad,
        yaw_rate_rps=state.yaw_rate_rps,
        navigational_status=navigational_status,
        report_interval_s=report_interval_s,
        length_m=length_m,
        beam_m=beam_m,
        mmsi=mmsi,
    )
