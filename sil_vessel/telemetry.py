"""Telemetry: per-link stream scheduling in simulated time and the message builders. No I/O.

Default rates (``[telemetry]``, per link; 0 = off)::

    HEARTBEAT 1 Hz            SYS_STATUS 1 Hz          ATTITUDE 10 Hz
    LOCAL_POSITION_NED 10 Hz  GLOBAL_POSITION_INT 5 Hz VFR_HUD 2 Hz
    HOME_POSITION 0.2 Hz      GPS_GLOBAL_ORIGIN 0.2 Hz SERVO_OUTPUT_RAW 5 Hz
    ACTUATOR_OUTPUT_STATUS 5 Hz  MISSION_CURRENT 1 Hz  NAMED_VALUE_INT counters 0.2 Hz

Intervals are whole plant steps (``max(1, round(plant_rate_hz / rate_hz))``), so a stream is
at most ``plant_rate_hz`` (100 Hz) and the schedule is deterministic in simulated time.
``MAV_CMD_SET_MESSAGE_INTERVAL`` (param2: interval in us, 0 = default, -1 = off) changes one
stream of the link it arrives on; ``REQUEST_DATA_STREAM`` sets the rate of a group of streams
as ArduPilot groups them: EXTENDED_STATUS (2) = SYS_STATUS, MISSION_CURRENT; RC_CHANNELS (3) =
SERVO_OUTPUT_RAW, ACTUATOR_OUTPUT_STATUS; POSITION (6) = GLOBAL_POSITION_INT,
LOCAL_POSITION_NED; EXTRA1 (10) = ATTITUDE; EXTRA2 (11) = VFR_HUD; ALL (0) = all of them
(``start_stop = 0`` or rate 0 turns them off). HEARTBEAT, HOME_POSITION, GPS_GLOBAL_ORIGIN
and the counters belong to no group.

Thruster outputs: SERVO_OUTPUT_RAW channel ``j`` (1-based, in the order of the rectangular
forces of section 6.2.1, CSE1: port VSP f_x, f_y, starboard VSP f_x, f_y, bow tunnel f) is
``1500 + 500 f_j / F_max`` us (1000..2000; 1500 when disarmed); ACTUATOR_OUTPUT_STATUS carries
``u_i`` of each thruster followed by its angle ``alpha_i`` [rad] (``active`` marks those
entries).

Counters: SYS_STATUS ``errors_comm`` = all rejected frames, ``errors_count1`` = malformed or
out-of-range messages, ``errors_count2`` = signature rejections, ``errors_count3`` = bad frames
(junk, CRC), ``errors_count4`` = unknown or unsupported messages; the same as NAMED_VALUE_INT
``REJ_MALF``, ``REJ_SIGN``, ``REJ_JUNK``, ``REJ_UNSUP``, plus ``REJ_MODE`` (setpoints in the
wrong mode) and ``IGN_TARGET`` (addressed to another system/component).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import pymap3d

from guidance_service.frames import body_to_ned, wrap_2pi, wrap_pi
from guidance_service.mavlink.dialect import mavlink
from guidance_service.models.cse1 import VesselState
from sil_vessel.config import TelemetryConfig

STREAMS: dict[str, int] = {
    "HEARTBEAT": 0,
    "SYS_STATUS": 1,
    "ATTITUDE": 30,
    "LOCAL_POSITION_NED": 32,
    "GLOBAL_POSITION_INT": 33,
    "VFR_HUD": 74,
    "HOME_POSITION": 242,
    "GPS_GLOBAL_ORIGIN": 49,
    "SERVO_OUTPUT_RAW": 36,
    "ACTUATOR_OUTPUT_STATUS": 375,
    "MISSION_CURRENT": 42,
    "NAMED_VALUE_INT": 252,
}
STREAM_BY_ID = {v: k for k, v in STREAMS.items()}
_CONFIG_FIELD = {
    "HEARTBEAT": "heartbeat_hz",
    "SYS_STATUS": "sys_status_hz",
    "ATTITUDE": "attitude_hz",
    "LOCAL_POSITION_NED": "local_position_ned_hz",
    "GLOBAL_POSITION_INT": "global_position_int_hz",
    "VFR_HUD": "vfr_hud_hz",
    "HOME_POSITION": "home_position_hz",
    "GPS_GLOBAL_ORIGIN": "gps_global_origin_hz",
    "SERVO_OUTPUT_RAW": "servo_output_raw_hz",
    "ACTUATOR_OUTPUT_STATUS": "actuator_output_status_hz",
    "MISSION_CURRENT": "mission_current_hz",
    "NAMED_VALUE_INT": "counters_hz",
}
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    2: ("SYS_STATUS", "MISSION_CURRENT"),
    3: ("SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS"),
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    10: ("ATTITUDE",),
    11: ("VFR_HUD",),
    1: (),
    4: (),
    12: (),
}
DATA_STREAM_GROUPS[0] = tuple(n for g in list(DATA_STREAM_GROUPS.values()) for n in g)


def interval_steps(rate_hz: float, plant_rate_hz: int) -> int:
    """Whole plant steps between two messages at ``rate_hz`` (0 -> 0 = off)."""
    if rate_hz <= 0.0:
        return 0
    return max(1, round(plant_rate_hz / rate_hz))


def default_intervals(cfg: TelemetryConfig, plant_rate_hz: int) -> dict[str, int]:
    """Default per-stream intervals in plant steps."""
    return {name: interval_steps(getattr(cfg, f), plant_rate_hz) for name, f in _CONFIG_FIELD.items()}


class StreamSchedule:
    """When each stream of one link is due, in plant steps."""

    __slots__ = ("_min_next", "defaults", "intervals", "next_due", "plant_rate_hz")

    def __init__(self, defaults: Mapping[str, int], plant_rate_hz: int) -> None:
        self.defaults = dict(defaults)
        self.intervals = dict(defaults)
        self.next_due = dict.fromkeys(defaults, 0)
        self.plant_rate_hz = plant_rate_hz
        self._min_next = 0

    def due(self, step: int) -> list[str]:
        """Streams due at ``step`` (and advance their next due step)."""
        if step < self._min_next:
            return []
        out = []
        nxt = math.inf
        for name, n in self.intervals.items():
            if n <= 0:
                continue
            d = self.next_due[name]
            if step >= d:
                out.append(name)
                d = step + n
                self.next_due[name] = d
            if d < nxt:
                nxt = d
        self._min_next = nxt  # type: ignore[assignment]
        return out

    def set_interval_steps(self, name: str, steps: int, now_step: int) -> None:
        """Set one stream's interval (0 = off); it is next due at ``now_step``."""
        self.intervals[name] = max(0, int(steps))
        self.next_due[name] = now_step
        self._min_next = min(self._min_next, now_step)

    def set_interval_us(self, name: str, interval_us: float, now_step: int) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 interval in microseconds."""
        if interval_us < 0:
            steps = 0
        elif interval_us == 0:
            steps = self.defaults[name]
        else:
            steps = max(1, round(interval_us * 1e-6 * self.plant_rate_hz))
        self.set_interval_steps(name, steps, now_step)

    def interval_us(self, name: str) -> int:
        """GET_MESSAGE_INTERVAL answer: -1 when off, else the interval in microseconds."""
        n = self.intervals[name]
        return -1 if n <= 0 else round(n * 1e6 / self.plant_rate_hz)

    def set_group_rate(self, group: int, rate_hz: float, start: bool, now_step: int) -> bool:
        """REQUEST_DATA_STREAM: set every stream of ``group``; False for an unknown group."""
        names = DATA_STREAM_GROUPS.get(group)
        if names is None:
            return False
        steps = interval_steps(rate_hz, self.plant_rate_hz) if start else 0
        for name in names:
            self.set_interval_steps(name, steps, now_step)
        return True


# ---- message builders --------------------------------------------------------------------
MAV_TYPE_SURFACE_BOAT = 11
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_SENSORS = 1 | 4 | 32 | 0x8000 | 0x200000  # gyro, magnetometer, GPS, motor outputs, AHRS
# MISSION_FLOAT, PARAM_FLOAT, MISSION_INT, COMMAND_INT, SET_POS_TARGET_LOCAL_NED, MAVLINK2,
# PARAM_ENCODE_C_CAST (integer parameters are sent as their value converted to float, as ArduPilot)
_CAPABILITIES = 1 | 2 | 4 | 8 | 128 | 8192 | 131072
COUNTER_NAMES = ("REJ_MALF", "REJ_SIGN", "REJ_JUNK", "REJ_UNSUP", "REJ_MODE", "IGN_TARGET")


@dataclass(frozen=True, slots=True)
class Geodetic:
    """WGS-84 position: latitude, longitude [deg], ellipsoidal height [m]."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float


def ned_to_geodetic(north_m: float, east_m: float, origin: Geodetic) -> Geodetic:
    """Local NED (down = 0) to geodetic about ``origin`` with pymap3d (WGS-84)."""
    lat, lon, h = pymap3d.ned2geodetic(
        north_m, east_m, 0.0, origin.latitude_deg, origin.longitude_deg, origin.altitude_m
    )
    return Geodetic(float(lat), float(lon), float(h))


def heartbeat(base_mode: int, custom_mode: int, system_status: int) -> Any:
    """HEARTBEAT of a surface boat running ArduPilot."""
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, custom_mode, system_status, 3
    )


def sys_status(counts: Mapping[str, int]) -> Any:
    """SYS_STATUS with the rejection counters in errors_comm / errors_count1..4."""
    c = {k: min(int(v), 0xFFFF) for k, v in counts.items()}
    total = min(sum(int(counts[k]) for k in ("REJ_MALF", "REJ_SIGN", "REJ_JUNK", "REJ_UNSUP")), 0xFFFF)
    return mavlink.MAVLink_sys_status_message(
        _SENSORS, _SENSORS, _SENSORS, 0, 12600, -1, -1, 0, total,
        c["REJ_MALF"], c["REJ_SIGN"], c["REJ_JUNK"], c["REJ_UNSUP"],
    )  # fmt: skip


def attitude(time_boot_ms: int, s: VesselState) -> Any:
    """ATTITUDE: yaw = heading in [-pi, pi), yawspeed = r."""
    return mavlink.MAVLink_attitude_message(
        time_boot_ms, 0.0, 0.0, wrap_pi(s.heading_rad), 0.0, 0.0, s.yaw_rate_rps
    )


def local_position_ned(time_boot_ms: int, s: VesselState) -> Any:
    """LOCAL_POSITION_NED: position and NED velocity (eq. (4.5)), z = vz = 0."""
    vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
    return mavlink.MAVLink_local_position_ned_message(time_boot_ms, s.north_m, s.east_m, 0.0, vn, ve, 0.0)


def global_position_int(time_boot_ms: int, s: VesselState, geo: Geodetic, home_alt_m: float) -> Any:
    """GLOBAL_POSITION_INT (lat/lon 1e-7 deg, alt mm, velocity cm/s, hdg cdeg in [0, 35999])."""
    vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
    hdg = round(math.degrees(wrap_2pi(s.heading_rad)) * 100) % 36000
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms,
        round(geo.latitude_deg * 1e7),
        round(geo.longitude_deg * 1e7),
        round(geo.altitude_m * 1000),
        round((geo.altitude_m - home_alt_m) * 1000),
        round(vn * 100),
        round(ve * 100),
        0,
        hdg,
    )


def vfr_hud(s: VesselState, throttle_pct: int) -> Any:
    """VFR_HUD: ground speed (= airspeed), heading [deg], throttle [%]."""
    vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
    sog = math.hypot(vn, ve)
    hdg = round(math.degrees(wrap_2pi(s.heading_rad))) % 360
    return mavlink.MAVLink_vfr_hud_message(sog, sog, hdg, max(0, min(100, throttle_pct)), 0.0, 0.0)


def home_position(time_usec: int, home: Geodetic, home_ned: tuple[float, float]) -> Any:
    """HOME_POSITION (geodetic and local NED)."""
    return mavlink.MAVLink_home_position_message(
        round(home.latitude_deg * 1e7), round(home.longitude_deg * 1e7), round(home.altitude_m * 1000),
        home_ned[0], home_ned[1], 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec,
    )  # fmt: skip


def gps_global_origin(time_usec: int, origin: Geodetic) -> Any:
    """GPS_GLOBAL_ORIGIN: the origin of LOCAL_POSITION_NED."""
    return mavlink.MAVLink_gps_global_origin_message(
        round(origin.latitude_deg * 1e7),
        round(origin.longitude_deg * 1e7),
        round(origin.altitude_m * 1000),
        time_usec,
    )


def servo_output_raw(time_usec: int, forces_n: tuple[float, ...], k: tuple[float, ...], armed: bool) -> Any:
    """SERVO_OUTPUT_RAW: ``1500 + 500 f_j / F_max`` per rectangular force (up to 16 channels)."""
    pwm = [0] * 16
    for j, (f, fmax) in enumerate(zip(forces_n[:16], k[:16], strict=False)):
        pwm[j] = 1500 if not armed else max(1000, min(2000, round(1500 + 500 * f / fmax)))
    return mavlink.MAVLink_servo_output_raw_message(time_usec & 0xFFFFFFFF, 0, *pwm)


def actuator_output_status(time_usec: int, u: tuple[float, ...], angles_rad: tuple[float, ...]) -> Any:
    """ACTUATOR_OUTPUT_STATUS: ``u_1..u_n`` then ``alpha_1..alpha_n``."""
    vals = [*u, *angles_rad][:32]
    active = (1 << len(vals)) - 1
    return mavlink.MAVLink_actuator_output_status_message(time_usec, active, vals + [0.0] * (32 - len(vals)))


def named_value_ints(time_boot_ms: int, counts: Mapping[str, int]) -> list[Any]:
    """One NAMED_VALUE_INT per counter of :data:`COUNTER_NAMES`."""
    return [
        mavlink.MAVLink_named_value_int_message(
            time_boot_ms, name.encode(), min(int(counts[name]), 2**31 - 1)
        )
        for name in COUNTER_NAMES
    ]


def statustext(severity: int, text: str) -> Any:
    """STATUSTEXT (truncated to the 50 bytes of the field)."""
    return mavlink.MAVLink_statustext_message(severity, text.encode("utf-8")[:50])


def autopilot_version(system_id: int) -> Any:
    """AUTOPILOT_VERSION (version 0.1.0 dev, MAVLink 2, mission int, SET_POSITION_TARGET_LOCAL_NED)."""
    version = (0 << 24) | (1 << 16) | (0 << 8) | 0
    return mavlink.MAVLink_autopilot_version_message(
        _CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, system_id
    )
