"""Configuration of ``guidance-service``: one TOML file, typed with ``field_spec``, every key documented.

Tables (``deploy/guidance-service.example.toml`` lists every key with its default and doc)::

    vessel_id = "cse1"     # top level: the vessel's id (Zenoh keys, logs, own Track)
    [vessel]               # the vessel profile (docs/vessels.md): cse1 (default), otter or a path
    [mavlink]              # the autopilot link (MavlinkConfig)
    [control]              # setpoint mode, control rate, backstepping gains, force maxima
    [guidance]             # planner (registered method), fallback chain, parameters, encounters, paths
    [workspace]            # the planning grid (Table 7.2)
    [origin]               # geodetic origin of the local NED frame
    [mission]              # the targets: from this file or from the vessel's mission
    [replan]               # when the encounter picture counts as changed
    [timeouts]             # telemetry staleness, link loss, command retries, mission transfer
    [clock]                # vessel time (time_boot_ms) or wall time
    [zenoh]                # bus endpoints (ZenohParams, shared with sil-vessel)
    [tracks]               # tracks in (TrackTableParams of guidance_service.tracks)
    [telemetry]            # telemetry out
    [logging]              # log level and format, tlog, run summary
    [ais_out]              # the tracks to the ground station as AIS_VESSEL (mavlink.ais_out)

:func:`load_config` builds :class:`DaemonConfig` from a file plus dotted-key overrides (the
command-line flags) and raises :class:`~guidance_service.params.schema.ParamError` - one line
naming the key - for unknown keys and bad values. :func:`to_toml` prints the effective
configuration as TOML that :func:`load_config` reads back unchanged (``--check-config``).

Time: every duration below is in seconds of **vessel time** when ``clock.source = "vessel"``
(the default): the autopilot's ``time_boot_ms``, which a software-in-the-loop vessel advances at
its speedup. See :mod:`guidance_service.daemon.loop` for the clock.
"""

from __future__ import annotations

import json
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from guidance_service.bus.keys import DEFAULT_VESSELS_PREFIX
from guidance_service.bus.session import ZenohParams
from guidance_service.control.params import ControllerParams
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.identifiers import check_chunk, check_prefix
from guidance_service.mavlink.ais_out import AisOutParams
from guidance_service.mavlink.dialect import check_message_names
from guidance_service.mavlink.endpoint import check_connection_string
from guidance_service.params.load import read_toml
from guidance_service.params.profile import VesselConfig
from guidance_service.params.schema import ParamError, describe, field_spec, from_mapping, to_mapping
from guidance_service.planners import registry
from guidance_service.tracks.params import TrackTableParams
from guidance_service.world import Workspace

SETPOINT_MODES = ("position", "thrust")
MISSION_SOURCES = ("config", "vessel")
POSITION_SOURCES = ("auto", "local", "global")
CLOCK_SOURCES = ("vessel", "wall")
LOG_LEVELS = ("debug", "info", "warning", "error")
LOG_FORMATS = ("logfmt", "json")
#: minimum control rate per setpoint mode (issue 5: >= 10 Hz position, >= 20 Hz thrust)
MIN_RATE_HZ = {"position": 10.0, "thrust": 20.0}


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """``[mavlink]``: the link to the autopilot (MAVLink 2)."""

    url: str = field_spec(
        "udpout:127.0.0.1:14550",
        doc="pymavlink connection string: udpout:HOST:PORT (autopilot listens), udpin:HOST:PORT, "
        "tcp:HOST:PORT, or a serial device /dev/ttyACM0,115200",
    )
    system_id: int = field_spec(
        1,
        lo=1,
        hi=255,
        doc="own system id (a companion computer shares the autopilot's, ArduPilot convention)",
    )
    component_id: int = field_spec(
        191, lo=1, hi=255, doc="own component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER)"
    )
    target_system: int = field_spec(1, lo=1, hi=255, doc="the autopilot's system id")
    target_component: int = field_spec(1, lo=1, hi=255, doc="the autopilot's component id (1 = AUTOPILOT1)")
    signing_key_file: str = field_spec(
        "",
        doc="MAVLink 2 signing key file, same format as sil-vessel: 64 hex chars (the secret) or a "
        "passphrase (secret = SHA-256 of it); '' = signing off",
    )
    signing_allow_unsigned: tuple[str, ...] = field_spec(
        ("RADIO_STATUS",),
        doc="message types accepted unsigned while signing is on (never trusted for mode, arm or "
        "link state; ArduPilot accepts only RADIO_STATUS)",
    )
    heartbeat_hz: float = field_spec(1.0, lo=0.1, hi=10.0, unit="Hz (wall)", doc="own HEARTBEAT rate")
    position_source: str = field_spec(
        "auto",
        choices=POSITION_SOURCES,
        doc="pose from LOCAL_POSITION_NED (local), GLOBAL_POSITION_INT mapped through the origin "
        "(global), or local with global as fallback when no local frame is reported (auto)",
    )
    tlog_file: str = field_spec(
        "", doc="record all MAVLink traffic to this .tlog (pymavlink/MAVProxy format); '' = off"
    )
    udp_receive_buffer_bytes: int = field_spec(
        4 * 1024 * 1024, lo=65536, hi=1 << 30, unit="B", doc="SO_RCVBUF asked for on UDP links"
    )
    udpin_max_peers: int = field_spec(8, lo=1, hi=1024, doc="udpin: peers sent to at most (new ones refused)")
    udpin_peer_timeout_s: float = field_spec(
        10.0, lo=0.1, hi=3600.0, unit="s (wall)", doc="udpin: a peer silent this long is forgotten"
    )

    def validate(self) -> None:
        try:
            check_connection_string(self.url)
        except ValueError as exc:
            raise ParamError("url", str(exc)) from None
        check_message_names(self.signing_allow_unsigned, "signing_allow_unsigned")


@dataclass(frozen=True, slots=True)
class BacksteppingGains:
    """``[control.backstepping]``: the maneuvering controller of section 6.1 (thrust mode, and the
    update law (6.10) of the path variable in both modes). The path speed is ``guidance.speed_mps``."""

    k1: tuple[float, float, float] = field_spec(
        (0.5, 0.5, 0.8), lo=0.0, lo_open=True, hi=100.0, length=3, unit="1/s", doc="K1 of (6.8)"
    )
    k2: tuple[float, float, float] = field_spec(
        (30.0, 45.0, 12.0), lo=0.0, lo_open=True, hi=1000.0, length=3, unit="kg/s, kg/s, kg m^2/s",
        doc="K2 of (6.13)",
    )  # fmt: skip
    mu: float = field_spec(0.5, lo=0.0, hi=100.0, unit="1/(m s)", doc="update-law gain of (6.10)")
    end_ramp_m: float = field_spec(0.5, lo=0.0, hi=100.0, unit="m", doc="speed falls over the last metres")
    end_speed_mps: float = field_spec(0.02, lo=0.0, lo_open=True, hi=5.0, unit="m/s", doc="speed at the end")
    start_ramp_s: float = field_spec(
        5.0, lo=0.0, hi=1000.0, unit="s", doc="speed rises over the first seconds"
    )
    disturbance_estimate: bool = field_spec(
        False, doc="thrust mode: estimate a constant NED disturbance and cancel it (docs/environment.md)"
    )
    disturbance_gain: tuple[float, float, float] = field_spec(
        (3.0, 5.0, 1.5), lo=0.0, lo_open=True, hi=1000.0, length=3, unit="kg/s^2, kg/s^2, kg m^2/s^2",
        doc="Gamma of b_hat_dot = Gamma R z2 (north, east, yaw)",
    )  # fmt: skip
    disturbance_max: tuple[float, float, float] = field_spec(
        (2.0, 2.0, 1.0), lo=0.0, lo_open=True, hi=1e4, length=3, unit="N, N, N m",
        doc="box the estimate is kept in (north force, east force, yaw moment)",
    )  # fmt: skip

    def controller(self, speed_mps: float) -> ControllerParams:
        """The :class:`ControllerParams` with path speed ``speed_mps``."""
        p = replace(
            ControllerParams(
                self.k1, self.k2, self.mu, speed_mps, self.end_ramp_m, min(self.end_speed_mps, speed_mps),
                self.start_ramp_s,
            ),
            disturbance_estimate=self.disturbance_estimate,
            disturbance_gain=self.disturbance_gain,
            disturbance_max=self.disturbance_max,
        )  # fmt: skip
        p.validate()
        return p


@dataclass(frozen=True, slots=True)
class ControlConfig:
    """``[control]``: how the vessel is commanded."""

    setpoint_mode: str = field_spec(
        "position",
        choices=SETPOINT_MODES,
        doc="position: GUIDED + SET_POSITION_TARGET_LOCAL_NED along the Bézier segment; thrust: MANUAL + "
        "MANUAL_CONTROL carrying the backstepping controller's generalised force",
    )
    rate_hz: float = field_spec(
        20.0, lo=1.0, hi=200.0, unit="Hz", doc="control / setpoint rate (>= 10 position, >= 20 thrust); "
        "the pose streams are requested at this rate",
    )  # fmt: skip
    max_forces_n: tuple[float, ...] = field_spec(
        (),
        lo=0.0,
        unit="N, N, N m",
        doc="X, Y, N that MANUAL_CONTROL x, y, r = +-1000 stand for; empty = the vessel profile's maxima "
        "(allocation.max_generalised_forces), which sil-vessel uses; 0 = axis not actuated",
    )
    arrival_radius_m: float = field_spec(
        0.25, lo=0.0, lo_open=True, hi=100.0, unit="m", doc="the final target is reached this close"
    )
    max_step_s: float = field_spec(
        0.5, lo=0.01, hi=10.0, unit="s", doc="largest time step integrated for the path variable"
    )
    position_leash_m: float = field_spec(
        1.0,
        lo=0.01,
        hi=100.0,
        unit="m",
        doc="position mode: the reference moves at the path speed while the vessel is this close, "
        "slows to a stop at twice this distance",
    )
    arm: bool = field_spec(
        True, doc="arm the vessel when following starts (else wait for an operator to arm)"
    )
    disarm_on_exit: bool = field_spec(False, doc="on SIGTERM/SIGINT: disarm after commanding HOLD")
    backstepping: BacksteppingGains = field_spec(BacksteppingGains(), doc="controller gains")

    def validate(self) -> None:
        lo = MIN_RATE_HZ[self.setpoint_mode]
        if self.rate_hz < lo:
            raise ParamError(
                "rate_hz", f"must be >= {lo:g} Hz in {self.setpoint_mode} mode, got {self.rate_hz:g}"
            )
        if self.max_forces_n and len(self.max_forces_n) != 3:
            raise ParamError(
                "max_forces_n", f"expected 3 values (X, Y, N) or none, got {len(self.max_forces_n)}"
            )
        if self.setpoint_mode == "thrust" and any(f == 0.0 for f in self.max_forces_n):
            raise ParamError("max_forces_n", "thrust mode needs every axis actuated (no 0)")


@dataclass(frozen=True, slots=True)
class OriginConfig:
    """``[origin]``: geodetic origin of the local NED frame (tracks' lat/lon, global mission items)."""

    latitude_deg: float = field_spec(63.44, lo=-90.0, hi=90.0, unit="deg", doc="WGS-84 latitude")
    longitude_deg: float = field_spec(10.40, lo=-180.0, hi=180.0, unit="deg", doc="WGS-84 longitude")
    altitude_m: float = field_spec(0.0, lo=-1000.0, hi=10000.0, unit="m", doc="height above the ellipsoid")
    prefer_vessel: bool = field_spec(
        True,
        doc="use the vessel's GPS_GLOBAL_ORIGIN (else HOME_POSITION) once received; this table until then",
    )


@dataclass(frozen=True, slots=True)
class MissionConfig:
    """``[mission]``: the targets and progress."""

    source: str = field_spec(
        "config",
        choices=MISSION_SOURCES,
        doc="config: waypoints_m below; vessel: the autopilot's mission (NAV_WAYPOINT items), downloaded "
        "with the mission protocol and again when the vessel reports a change",
    )
    waypoints_m: tuple[tuple[float, float], ...] = field_spec(
        ((-8.0, 0.0),), lo=-1e6, hi=1e6, unit="m", doc="targets [north, east] in order (source = config)"
    )
    state_file: str = field_spec(
        "", doc="progress file for resuming after a restart (see daemon.mission_store); '' = none"
    )
    report_progress: bool = field_spec(
        True,
        doc="vessel missions: send MISSION_ITEM_REACHED and MAV_CMD_DO_SET_MISSION_CURRENT on progress",
    )
    exit_when_complete: bool = field_spec(False, doc="exit (status 0) once the last target is reached")
    settle_s: float = field_spec(
        1.5,
        lo=0.0,
        hi=600.0,
        unit="s",
        doc="after a mission is adopted or the link re-established, wait this long before engaging and "
        "planning the first leg, for the tracks to arrive (at least one report interval of the traffic)",
    )
    refresh_interval_s: float = field_spec(
        0.0,
        lo=0.0,
        hi=86400.0,
        unit="s",
        doc="vessel missions: download again this often; 0 = only on change",
    )

    def validate(self) -> None:
        if self.source == "config" and not self.waypoints_m:
            raise ParamError("waypoints_m", 'at least one target is required when source = "config"')


@dataclass(frozen=True, slots=True)
class ReplanConfig:
    """``[replan]``: when the leg after the current one is planned again (besides waypoint arrival)."""

    enabled: bool = field_spec(True, doc="replan the future leg when the encounter picture changes")
    check_interval_s: float = field_spec(
        0.5, lo=0.05, hi=60.0, unit="s", doc="how often the encounter picture is assessed for changes"
    )
    min_interval_s: float = field_spec(1.0, lo=0.0, hi=600.0, unit="s", doc="at most one replan this often")
    deviation_m: float = field_spec(
        0.5,
        lo=0.0,
        lo_open=True,
        hi=1e4,
        unit="m",
        doc="a track this far off the prediction of the last plan",
    )
    restart_distance_m: float = field_spec(
        1.0,
        lo=0.0,
        lo_open=True,
        hi=1e4,
        unit="m",
        doc="on resuming, a vessel this far from the path reference restarts the leg from where it is",
    )


@dataclass(frozen=True, slots=True)
class TimeoutsConfig:
    """``[timeouts]``."""

    telemetry_s: float = field_spec(
        1.0, lo=0.05, hi=60.0, unit="s", doc="pose older than this: hold, report, resume when fresh"
    )
    link_lost_s: float = field_spec(
        3.0, lo=0.1, hi=600.0, unit="s", doc="nothing from the autopilot this long: link lost"
    )
    command_retry_s: float = field_spec(
        1.0, lo=0.05, hi=60.0, unit="s", doc="repeat an unacknowledged mode/arm command or stream request"
    )
    mission_item_s: float = field_spec(
        1.0, lo=0.05, hi=60.0, unit="s (wall)", doc="mission download: repeat a request after this"
    )
    mission_retries: int = field_spec(
        5, lo=0, hi=100, doc="mission download: give up after this many repeats"
    )
    shutdown_s: float = field_spec(
        1.5,
        lo=0.1,
        hi=10.0,
        unit="s (wall)",
        doc="on SIGTERM/SIGINT: time allowed for hold/disarm before exit",
    )


@dataclass(frozen=True, slots=True)
class ClockConfig:
    """``[clock]``: which time the daemon runs on."""

    source: str = field_spec(
        "vessel",
        choices=CLOCK_SOURCES,
        doc="vessel: the autopilot's time_boot_ms, extrapolated at the observed rate (correct at any "
        "simulation speedup); wall: the monotonic wall clock (a real vessel whose boot time is unreliable)",
    )
    max_rate: float = field_spec(
        1000.0, lo=1.0, hi=1e5, doc="largest vessel-time / wall-time rate believed (a simulation speedup)"
    )
    time_base: str = field_spec(
        "simulation",
        choices=("simulation", "unix_utc"),
        doc="clock of track timestamps and published telemetry: simulation = the daemon clock (a SIL's "
        "simulated seconds); unix_utc = UNIX time (real AIS, real vessels)",
    )
    lockstep: bool = field_spec(
        False,
        doc="lockstep with a simulator (sil-vessel --lockstep): vessel time is the only clock; every "
        "pose sample is answered (docs/lockstep.md)",
    )
    lockstep_track_source: str = field_spec(
        "sil", doc="lockstep: the track source whose reports the vessel counts (LS_TRACKS)"
    )
    lockstep_tracks_timeout_s: float = field_spec(
        1.0, lo=0.001, hi=60.0, unit="s (wall)", doc="lockstep: longest wait for the counted track reports"
    )

    def validate(self) -> None:
        try:
            check_chunk(self.lockstep_track_source, "lockstep_track_source")
        except ValueError as exc:
            raise ParamError("lockstep_track_source", str(exc)) from None


@dataclass(frozen=True, slots=True)
class TelemetryConfig:
    """``[telemetry]``: what is published under ``<key_prefix>/<vessel_id>/`` (wall-clock rates)."""

    key_prefix: str = field_spec(
        DEFAULT_VESSELS_PREFIX, doc="telemetry keys <key_prefix>/<vessel_id>/<topic>"
    )
    state_hz: float = field_spec(5.0, lo=0.0, hi=100.0, unit="Hz (wall)", doc="state; 0 = off")
    plan_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz (wall)", doc="plan (and on every change)")
    encounters_hz: float = field_spec(2.0, lo=0.0, hi=100.0, unit="Hz (wall)", doc="encounters; 0 = off")
    health_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz (wall)", doc="health; 0 = off")
    own_track_hz: float = field_spec(
        1.0, lo=0.0, hi=100.0, unit="Hz (wall)", doc="the own vessel as a Track (id = vessel_id); 0 = off"
    )
    own_track_source: str = field_spec("seaguide", doc="Track.source and key chunk of the own Track")
    own_radius_m: float = field_spec(1.5, lo=0.0, hi=1e4, unit="m", doc="keep-out radius in the own Track")

    def validate(self) -> None:
        for key, check in (
            ("key_prefix", lambda: check_prefix(self.key_prefix, "key_prefix")),
            ("own_track_source", lambda: check_chunk(self.own_track_source, "own_track_source")),
        ):
            try:
                check()
            except ValueError as exc:
                raise ParamError(key, str(exc)) from None


@dataclass(frozen=True, slots=True)
class LoggingConfig:
    """``[logging]``: one line per event on stderr, always with the vessel id."""

    level: str = field_spec("info", choices=LOG_LEVELS, doc="least severe level printed")
    format: str = field_spec(
        "logfmt", choices=LOG_FORMATS, doc="logfmt (key=value) or json (one object a line)"
    )
    progress_interval_s: float = field_spec(
        10.0, lo=0.0, hi=3600.0, unit="s", doc="a 'progress' event this often while following; 0 = off"
    )
    summary_file: str = field_spec(
        "", doc="write a JSON run summary (waypoints, Bézier control points, counters) here at exit"
    )
    mcap_file: str = field_spec(
        "", doc="record the Zenoh traffic (tracks in, telemetry out) to this MCAP file; '' = off"
    )


@dataclass(frozen=True, slots=True)
class DaemonConfig:
    """The whole ``guidance-service`` configuration."""

    vessel_id: str = field_spec("cse1", doc="the vessel's id: Zenoh key chunk, log field, own Track id")
    vessel: VesselConfig = field_spec(VesselConfig(), doc="vessel profile")
    mavlink: MavlinkConfig = field_spec(MavlinkConfig(), doc="autopilot link")
    control: ControlConfig = field_spec(ControlConfig(), doc="commanding the vessel")
    guidance: GuidanceParams = field_spec(GuidanceParams(), doc="stepwise guidance")
    workspace: Workspace = field_spec(
        Workspace(), doc="planning grid (Table 7.2), or mode = follow: one placed per planning step"
    )
    origin: OriginConfig = field_spec(OriginConfig(), doc="local frame origin")
    mission: MissionConfig = field_spec(MissionConfig(), doc="targets")
    replan: ReplanConfig = field_spec(ReplanConfig(), doc="replanning")
    timeouts: TimeoutsConfig = field_spec(TimeoutsConfig(), doc="timeouts")
    clock: ClockConfig = field_spec(ClockConfig(), doc="time base")
    zenoh: ZenohParams = field_spec(ZenohParams(), doc="Zenoh bus; no endpoints = no bus")
    tracks: TrackTableParams = field_spec(TrackTableParams(), doc="tracks in (guidance_service.tracks)")
    telemetry: TelemetryConfig = field_spec(TelemetryConfig(), doc="telemetry out")
    logging: LoggingConfig = field_spec(LoggingConfig(), doc="logs")
    ais_out: AisOutParams = field_spec(AisOutParams(), doc="tracks to the ground station as AIS_VESSEL")

    def validate(self) -> None:
        try:
            check_chunk(self.vessel_id, "vessel_id")
        except ValueError as exc:
            raise ParamError("vessel_id", str(exc)) from None
        registry.get(self.guidance.method, "guidance.method")  # a registered planner, else ParamError
        profile = self.vessel.load()  # errors name vessel.profile
        if self.control.setpoint_mode == "thrust" and not profile.fully_actuated:
            raise ParamError(
                "control.setpoint_mode",
                f"thrust mode needs a fully actuated vessel; profile {profile.name!r} is {profile.actuation} "
                '(no sway force): use setpoint_mode = "position"',
            )
        if self.mission.source == "config" and not self.workspace.follows:  # follow: a grid per leg
            for i, (n, e) in enumerate(self.mission.waypoints_m):
                if not self.workspace.contains(n, e):
                    raise ParamError(
                        f"mission.waypoints_m[{i}]", f"[{n:g}, {e:g}] lies outside the workspace"
                    )

    @property
    def controller(self) -> ControllerParams:
        """Controller parameters at the guidance path speed, the speed assignment's yaw-rate limit
        the vessel profile's turning ability (``max_yaw_rate_rps``; CSE1: 0.25 rad/s as before)."""
        p = self.control.backstepping.controller(self.guidance.speed_mps)
        return replace(p, max_yaw_rate_rps=self.vessel.load().max_yaw_rate_rps)


# --------------------------------------------------------------------------- loading


def merge_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with dotted-key ``overrides`` (``"zenoh.listen": [...]``) applied (deep copy of the path)."""
    out = _deep_copy(data)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = out
        for p in parts[:-1]:
            sub = node.get(p)
            if not isinstance(sub, dict):
                sub = {}
                node[p] = sub
            node = sub
        node[parts[-1]] = value
    return out


def _deep_copy(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_deep_copy(v) if isinstance(v, Mapping) else v) for k, v in data.items()}


def config_from_mapping(data: Mapping[str, Any]) -> DaemonConfig:
    """Validate a parsed TOML mapping into a :class:`DaemonConfig`. Without ``guidance.speed_mps``
    the path speed is the vessel profile's service speed (CSE1: 0.2 m/s, the thesis' U), without
    ``guidance.max_yaw_rate_rps`` its turning ability (CSE1: 0.25 rad/s)."""
    if not isinstance(data, Mapping):
        raise ParamError("", "expected a table")
    guidance = data.get("guidance", {})
    if isinstance(guidance, Mapping) and not {"speed_mps", "max_yaw_rate_rps"} <= set(guidance):
        profile = from_mapping(VesselConfig, data.get("vessel", {}), "vessel").load()
        defaults = {"speed_mps": profile.service_speed_mps, "max_yaw_rate_rps": profile.max_yaw_rate_rps}
        data = {**data, "guidance": {**defaults, **guidance}}
    control = data.get("control")
    if isinstance(control, Mapping):
        bs = control.get("backstepping")
        if isinstance(bs, Mapping) and "speed_mps" in bs:
            raise ParamError(
                "control.backstepping.speed_mps", "unknown key: the path speed is guidance.speed_mps"
            )
    return from_mapping(DaemonConfig, data)


def load_config(path: str | Path | None, overrides: Mapping[str, Any] | None = None) -> DaemonConfig:
    """Read ``path`` (None: defaults only), apply dotted-key ``overrides``, validate."""
    data: Mapping[str, Any] = read_toml(path) if path else {}
    return config_from_mapping(merge_overrides(data, overrides or {}))


def resolve(cfg: DaemonConfig) -> DaemonConfig:
    """Fill the derived values: the vessel profile's force maxima when ``control.max_forces_n`` is
    empty, and ``vessel_id`` in ``tracks.own_ids`` (the own Track is never an obstacle)."""
    if not cfg.control.max_forces_n:
        from guidance_service.allocation import max_generalised_forces

        forces = tuple(round(f, 6) for f in max_generalised_forces(cfg.vessel.load().thrusters))
        cfg = replace(cfg, control=replace(cfg.control, max_forces_n=forces))
    if cfg.vessel_id not in cfg.tracks.own_ids:
        cfg = replace(cfg, tracks=replace(cfg.tracks, own_ids=(*cfg.tracks.own_ids, cfg.vessel_id)))
    return cfg


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: VALUE is a TOML value (``3``, ``"x"``, ``[1, 2]``, ``true``), or a
    bare string when it does not parse as one. ``ValueError`` without ``=``."""
    import tomllib

    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not p for p in key.split(".")):
        raise ValueError(f"--set expects KEY=VALUE with a dotted key, got {text!r}")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


# --------------------------------------------------------------------------- printing


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number to TOML: {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):  # an entry of an array of tables (zenoh.access_control.rules)
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_lines(data: Mapping[str, Any], prefix: str, lines: list[str], docs: Mapping[str, str]) -> None:
    scalars = [(k, v) for k, v in data.items() if not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, Mapping)]
    if prefix and (scalars or not tables):
        if lines:
            lines.append("")
        lines.append(f"[{prefix}]")
    for k, v in scalars:
        key = f"{prefix}.{k}" if prefix else k
        doc = docs.get(key)
        if doc:
            lines.append(f"# {doc}")
        # an unset optional key (None, e.g. guidance.fallback) has no TOML value: shown commented out
        lines.append(f"# {k} = (unset)" if v is None else f"{k} = {_toml_value(v)}")
    for k, v in tables:
        _toml_lines(v, f"{prefix}.{k}" if prefix else k, lines, docs)


def to_toml(cfg: DaemonConfig, comments: bool = False) -> str:
    """The configuration as TOML (``--check-config``); with ``comments``, each key's doc and range
    above it."""
    docs: dict[str, str] = {}
    if comments:
        for key, _default, rng, doc in describe(DaemonConfig):
            docs[key] = "; ".join(x for x in (doc, rng and f"range: {rng}") if x)
    lines: list[str] = []
    _toml_lines(to_mapping(cfg), "", lines, docs)
    return "\n".join(lines) + "\n"


def config_keys() -> list[str]:
    """Every leaf key of :class:`DaemonConfig` (dotted)."""
    return [row[0] for row in describe(DaemonConfig)]


def _is_param_class(tp: Any) -> bool:
    return is_dataclass(tp) and isinstance(tp, type)


def table_names(cls: type = DaemonConfig, prefix: str = "") -> list[str]:
    """Dotted names of every table (nested parameter class) of ``cls``."""
    out: list[str] = []
    hints = typing.get_type_hints(cls)
    for f in fields(cls):
        tp = hints[f.name]
        if _is_param_class(tp):
            name = f"{prefix}.{f.name}" if prefix else f.name
            out.append(name)
            out.extend(table_names(tp, name))
    return out


EXAMPLE_HEADER = """\
# guidance-service example configuration: every key, with its documentation and default.
# Run:    guidance-service --config deploy/guidance-service.example.toml
# Check:  guidance-service --check-config FILE   (prints the effective configuration)
# Flags override keys: --mavlink (mavlink.url), --zenoh-listen / --zenoh-connect
# (zenoh.listen / zenoh.connect), --set KEY=VALUE (any key, VALUE in TOML syntax).
# An unknown key or a bad value stops the program with one line naming the key (exit 2).
# Times are seconds of vessel time (the autopilot's time_boot_ms) unless marked "wall".
# Regenerate with:  python -m guidance_service.daemon.config > deploy/guidance-service.example.toml
# (a Markdown table of every key for the README: python -m guidance_service.daemon.config --markdown)
"""


def example_toml() -> str:
    """The commented example configuration of ``deploy/`` (every key, its doc and default)."""
    return EXAMPLE_HEADER + "\n" + to_toml(DaemonConfig(), comments=True)


def markdown_keys() -> str:
    """Every key as a Markdown table (key, default, range/unit, meaning), e.g. for the README."""
    lines = ["| Key | Default | Range / unit | Meaning |", "|---|---|---|---|"]
    for key, default, rng, doc in describe(DaemonConfig):
        cells = [f"`{key}`", f"`{default}`", rng, doc]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import sys

    sys.stdout.write(markdown_keys() if sys.argv[1:] == ["--markdown"] else example_toml())
