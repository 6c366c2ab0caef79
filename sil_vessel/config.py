"""Typed configuration of ``sil-vessel`` (TOML tables, validated by ``params.schema``).

Every table is a frozen dataclass declared with :func:`~guidance_service.params.schema.field_spec`;
:func:`load_config` builds :class:`SilConfig` from a TOML file plus command-line overrides and
raises :class:`~guidance_service.params.ParamError` (one line naming the key) for unknown keys and
bad values. ``deploy/sil-vessel.example.toml`` documents every key with its default.

Tables: ``[mavlink]`` (endpoints, ids, signing), ``[origin]`` (geodetic origin of the local NED
frame, :class:`~guidance_service.geodesy.GeodeticOrigin`), ``[sim]`` (speedup, plant/control
rates, start pose, scenario), ``[autopilot]`` (failsafe and setpoint limits),
``[vessel]`` (the vessel profile, :class:`~guidance_service.params.profile.VesselConfig`:
``profile = "cse1"`` (default), ``"otter"`` or a path; a scenario's ``[vessel]`` wins),
``[station_keeping]`` (the onboard DP controller of a fully actuated vessel, see
:mod:`sil_vessel.station_keeping`), ``[steering]`` (the heading-and-speed steering of an
underactuated one, :class:`~guidance_service.control.steering.SteeringParams`),
``[telemetry]`` (default stream rates), ``[battery]`` (the simulated battery), ``[zenoh]``
(:class:`~guidance_service.bus.session.ZenohParams`, shared with ``guidance-service``)
and ``[traffic]`` (:class:`~sil_vessel.traffic.TrafficParams`, the simulated AIS-like tracks).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from guidance_service.bus.session import ZenohParams
from guidance_service.control.steering import SteeringParams
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.mavlink.dialect import check_message_names
from guidance_service.mavlink.endpoint import check_connection_string
from guidance_service.params.load import read_toml
from guidance_service.params.profile import VesselConfig
from guidance_service.params.schema import ParamError, field_spec, from_mapping
from sil_vessel.traffic import TrafficParams

#: the largest setpoint failsafe timeout (``FS_TIMEOUT``) [s]: a vessel left without setpoints
#: for longer than this must hold station, whatever a PARAM_SET asks
FS_TIMEOUT_MAX_S = 10.0


def parse_speedup(value: Any) -> float:
    """``"max"`` -> ``inf``; a positive finite number (or its string) -> that float."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "max":
            return math.inf
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f'must be a positive number or "max", got {value!r}') from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'must be a positive number or "max", got {value!r}')
    x = float(value)
    if not (math.isfinite(x) and 0.0 < x <= 1e6):
        raise ValueError(f'must be a positive number in (0, 1e6] or "max", got {value!r}')
    return x


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """``[mavlink]``: endpoints (:func:`~guidance_service.mavlink.endpoint.check_connection_string`), identity
    and MAVLink 2 signing."""

    endpoints: tuple[str, ...] = field_spec(
        ("udpin:127.0.0.1:14550",), doc="pymavlink connection strings; each is one link (like SITL's ports)"
    )
    system_id: int = field_spec(1, lo=1, hi=255, doc="our MAVLink system id")
    component_id: int = field_spec(1, lo=1, hi=255, doc="our MAVLink component id (1 = autopilot)")
    signing_key_file: str = field_spec(
        "",
        doc="file holding the signing secret (64 hex chars, or a passphrase hashed with SHA-256); '' = off",
    )
    signing_allow_unsigned: tuple[str, ...] = field_spec(
        ("HEARTBEAT", "RADIO_STATUS"), doc="message names accepted unsigned while signing is on"
    )
    udp_receive_buffer_bytes: int = field_spec(
        4 * 1024 * 1024, lo=65536, hi=1 << 30, unit="B", doc="SO_RCVBUF requested on UDP endpoints"
    )

    def validate(self) -> None:
        if not self.endpoints:
            raise ParamError("endpoints", "at least one endpoint is required")
        for i, url in enumerate(self.endpoints):
            try:
                check_connection_string(url)
            except ValueError as exc:
                raise ParamError(f"endpoints[{i}]", str(exc)) from None
        check_message_names(self.signing_allow_unsigned, "signing_allow_unsigned")


@dataclass(frozen=True, slots=True)
class SimConfig:
    """``[sim]``: time and the initial pose (a scenario file overrides the pose)."""

    speedup: str = field_spec("1", doc='real-time factor: a positive number (1 = real time) or "max"')
    plant_rate_hz: int = field_spec(100, lo=10, hi=1000, unit="Hz", doc="fixed plant (RK4) step rate")
    control_rate_hz: int = field_spec(
        50, lo=1, hi=1000, unit="Hz", doc="controller + allocator rate; must divide plant_rate_hz"
    )
    duration_s: float = field_spec(
        0.0, lo=0.0, unit="s", doc="stop after this simulated time; 0 = run forever"
    )
    scenario: str = field_spec("", doc="scenario TOML (start pose and traffic); '' = none")
    start_north_m: float = field_spec(0.0, lo=-1e6, hi=1e6, unit="m", doc="start position without scenario")
    start_east_m: float = field_spec(0.0, lo=-1e6, hi=1e6, unit="m", doc="start position without scenario")
    start_heading_deg: float = field_spec(0.0, lo=-360.0, hi=360.0, unit="deg", doc="clockwise from north")
    lockstep: bool = field_spec(
        False,
        doc="lockstep: after each LOCAL_POSITION_NED sample on the lockstep link, wait for its answer "
        "(SYSTEM_TIME or SET_POSITION_TARGET_LOCAL_NED stamped with the sample's time_boot_ms)",
    )
    lockstep_link: int = field_spec(0, lo=0, hi=63, doc="index of the MAVLink endpoint lockstep runs on")
    barrier_members: int = field_spec(
        0, lo=0, hi=64, doc="fleet: sil-vessel processes kept in step over Zenoh (0 = no barrier)"
    )
    barrier_id: str = field_spec("", doc="fleet: this vessel's member id in the barrier")
    barrier_timeout_s: float = field_spec(
        5.0, lo=0.01, hi=600.0, unit="s (wall)", doc="fleet: longest wait for the other members"
    )
    trajectory_file: str = field_spec(
        "", doc="CSV of the true state every 0.1 s of simulated time (exact floats); '' = none"
    )
    lockstep_timeout_s: float = field_spec(
        1.0, lo=0.001, hi=600.0, unit="s (wall)", doc="lockstep: go on without the answer after this long"
    )

    @property
    def speedup_factor(self) -> float:
        """The speedup as a float; ``inf`` for ``"max"``."""
        return parse_speedup(self.speedup)

    @property
    def plant_dt_s(self) -> float:
        """Fixed plant step ``1 / plant_rate_hz``."""
        return 1.0 / self.plant_rate_hz

    def validate(self) -> None:
        try:
            parse_speedup(self.speedup)
        except ValueError as exc:
            raise ParamError("speedup", str(exc)) from None
        if self.barrier_members == 1:
            raise ParamError("barrier_members", "a barrier needs at least 2 members (0 = off), got 1")
        if self.barrier_members and not self.barrier_id:
            raise ParamError("barrier_id", "required with barrier_members")
        if self.plant_rate_hz % self.control_rate_hz != 0:
            raise ParamError(
                "control_rate_hz",
                f"must divide plant_rate_hz ({self.plant_rate_hz}), got {self.control_rate_hz}",
            )


@dataclass(frozen=True, slots=True)
class AutopilotConfig:
    """``[autopilot]``: modes, failsafe and the limits a setpoint must respect to be applied."""

    initial_mode: str = field_spec("MANUAL", choices=("MANUAL", "HOLD", "GUIDED"), doc="mode at boot")
    setpoint_timeout_s: float = field_spec(
        1.0, lo=0.01, hi=FS_TIMEOUT_MAX_S, unit="s (sim)",
        doc="armed in GUIDED/MANUAL without a valid setpoint this long -> HOLD",
    )  # fmt: skip
    max_setpoint_distance_m: float = field_spec(
        10000.0, lo=0.0, lo_open=True, hi=100000.0, unit="m",
        doc="|x|, |y| of a position setpoint beyond this: rejected",
    )  # fmt: skip
    max_setpoint_speed_mps: float = field_spec(
        5.0, lo=0.0, lo_open=True, hi=20.0, unit="m/s",
        doc="|(vx, vy)| of a velocity setpoint beyond this: rejected",
    )  # fmt: skip
    max_setpoint_yaw_rate_rps: float = field_spec(
        3.0, lo=0.0, lo_open=True, hi=10.0, unit="rad/s", doc="|yaw_rate| of a setpoint beyond this: rejected"
    )
    waypoint_radius_m: float = field_spec(
        2.0, lo=0.1, hi=1000.0, unit="m",
        doc="AUTO/RTL/goto: a waypoint is reached within this distance (ArduPilot WP_RADIUS)",
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class BatteryConfig:
    """``[battery]``: the simulated battery (BATTERY_STATUS, SYS_STATUS): a linear discharge model.

    Power ``P = idle_power_w + power_per_newton_w * sum_i |f_i|`` (f_i the rectangular thrust
    components); remaining ``1 - E_used / capacity_wh``; voltage linear from full to empty.
    """

    capacity_wh: float = field_spec(100.0, lo=0.0, lo_open=True, hi=1e6, unit="W h", doc="usable energy")
    voltage_full_v: float = field_spec(12.6, lo=0.0, lo_open=True, hi=1000.0, unit="V", doc="at 100 %")
    voltage_empty_v: float = field_spec(10.5, lo=0.0, lo_open=True, hi=1000.0, unit="V", doc="at 0 %")
    idle_power_w: float = field_spec(5.0, lo=0.0, hi=1e5, unit="W", doc="drawn whatever the thrust")
    power_per_newton_w: float = field_spec(
        10.0, lo=0.0, hi=1e5, unit="W/N", doc="drawn per newton of rectangular thrust"
    )

    def validate(self) -> None:
        if self.voltage_empty_v >= self.voltage_full_v:
            raise ParamError("voltage_empty_v", f"must be below voltage_full_v ({self.voltage_full_v})")


@dataclass(frozen=True, slots=True)
class StationKeepingConfig:
    """``[station_keeping]``: gains of the cascaded DP/heading controller (GUIDED and HOLD) of a
    fully actuated vessel (an underactuated profile is steered with ``[steering]``).

    Position loop ``v_d = v_ff + sat(k_pos e_ned, max_speed)``, velocity loop
    ``tau = M k_vel (nu_d - nu) + D nu_d``; with ``k_vel = 4 k_pos`` each axis is a critically
    damped second-order system of natural frequency ``sqrt(k_pos k_vel)``.
    """

    position_gain_1ps: float = field_spec(0.2, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_pos")
    velocity_gain_1ps: float = field_spec(0.8, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_vel")
    heading_gain_1ps: float = field_spec(0.5, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_psi")
    yaw_rate_gain_1ps: float = field_spec(2.0, lo=0.0, lo_open=True, hi=100.0, unit="1/s", doc="k_r")
    max_speed_mps: float = field_spec(
        0.5, lo=0.0, lo_open=True, hi=20.0, unit="m/s", doc="speed limit of the position loop's output"
    )
    max_yaw_rate_rps: float = field_spec(
        0.5, lo=0.0, lo_open=True, hi=10.0, unit="rad/s", doc="yaw-rate limit of the heading loop's output"
    )


@dataclass(frozen=True, slots=True)
class TelemetryConfig:
    """``[telemetry]``: default stream rates per link (0 = off); SET_MESSAGE_INTERVAL overrides them."""

    heartbeat_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz", doc="HEARTBEAT")
    sys_status_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz", doc="SYS_STATUS")
    attitude_hz: float = field_spec(10.0, lo=0.0, hi=100.0, unit="Hz", doc="ATTITUDE")
    local_position_ned_hz: float = field_spec(10.0, lo=0.0, hi=100.0, unit="Hz", doc="LOCAL_POSITION_NED")
    global_position_int_hz: float = field_spec(5.0, lo=0.0, hi=100.0, unit="Hz", doc="GLOBAL_POSITION_INT")
    vfr_hud_hz: float = field_spec(2.0, lo=0.0, hi=100.0, unit="Hz", doc="VFR_HUD")
    home_position_hz: float = field_spec(0.2, lo=0.0, hi=100.0, unit="Hz", doc="HOME_POSITION")
    gps_global_origin_hz: float = field_spec(0.2, lo=0.0, hi=100.0, unit="Hz", doc="GPS_GLOBAL_ORIGIN")
    servo_output_raw_hz: float = field_spec(5.0, lo=0.0, hi=100.0, unit="Hz", doc="SERVO_OUTPUT_RAW")
    actuator_output_status_hz: float = field_spec(
        5.0, lo=0.0, hi=100.0, unit="Hz", doc="ACTUATOR_OUTPUT_STATUS"
    )
    mission_current_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz", doc="MISSION_CURRENT")
    counters_hz: float = field_spec(
        0.2, lo=0.0, hi=100.0, unit="Hz", doc="NAMED_VALUE_INT rejection counters (one message per counter)"
    )
    gps_raw_int_hz: float = field_spec(5.0, lo=0.0, hi=100.0, unit="Hz", doc="GPS_RAW_INT (3D fix)")
    battery_status_hz: float = field_spec(1.0, lo=0.0, hi=100.0, unit="Hz", doc="BATTERY_STATUS")
    extended_sys_state_hz: float = field_spec(
        1.0, lo=0.0, hi=100.0, unit="Hz", doc="EXTENDED_SYS_STATE (landed state ON_GROUND: afloat)"
    )
    autopilot_version_hz: float = field_spec(
        0.0, lo=0.0, hi=100.0, unit="Hz", doc="AUTOPILOT_VERSION (normally requested, not streamed)"
    )


@dataclass(frozen=True, slots=True)
class SilConfig:
    """The whole ``sil-vessel`` configuration."""

    mavlink: MavlinkConfig = field_spec(MavlinkConfig())
    vessel: VesselConfig = field_spec(VesselConfig())
    origin: GeodeticOrigin = field_spec(GeodeticOrigin())
    sim: SimConfig = field_spec(SimConfig())
    autopilot: AutopilotConfig = field_spec(AutopilotConfig())
    station_keeping: StationKeepingConfig = field_spec(StationKeepingConfig())
    steering: SteeringParams = field_spec(SteeringParams())
    telemetry: TelemetryConfig = field_spec(TelemetryConfig())
    battery: BatteryConfig = field_spec(BatteryConfig())
    zenoh: ZenohParams = field_spec(ZenohParams())
    traffic: TrafficParams = field_spec(TrafficParams())


def _normalise_speedup(data: dict[str, Any]) -> None:
    sim = data.get("sim")
    if isinstance(sim, dict) and "speedup" in sim:
        value = sim["speedup"]
        if isinstance(value, int | float) and not isinstance(value, bool):
            sim["speedup"] = str(value)


def config_from_mapping(data: Mapping[str, Any]) -> SilConfig:
    """Validate a parsed TOML mapping (``speedup`` may be ``"max"``); the vessel profile is loaded
    once to check it."""
    if not isinstance(data, Mapping):
        raise ParamError("", "expected a table")
    copy = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    _normalise_speedup(copy)
    cfg = from_mapping(SilConfig, copy)
    cfg.vessel.load()  # a missing or bad profile file: ParamError naming vessel.profile
    return cfg


def merge_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``data`` with dotted-key ``overrides`` (``"sim.speedup": "max"``) applied."""
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for dotted, value in overrides.items():
        table, _, key = dotted.partition(".")
        sub = out.get(table)
        if not isinstance(sub, dict):
            sub = {}
            out[table] = sub
        sub[key] = value
    return out


def load_config(path: str | None, overrides: Mapping[str, Any] | None = None) -> SilConfig:
    """Read ``path`` (None: all defaults), apply ``overrides`` (dotted keys), validate."""
    data: Mapping[str, Any] = read_toml(path) if path else {}
    return config_from_mapping(merge_overrides(data, overrides or {}))
