"""Telemetry: per-link stream scheduling in simulated time and the message builders. No I/O.

Default rates (``[telemetry]``, per link; 0 = off)::

    HEARTBEAT 1 Hz            SYS_STATUS 1 Hz          ATTITUDE 10 Hz
    LOCAL_POSITION_NED 10 Hz  GLOBAL_POSITION_INT 5 Hz VFR_HUD 2 Hz
    HOME_POSITION 0.2 Hz      GPS_GLOBAL_ORIGIN 0.2 Hz SERVO_OUTPUT_RAW 5 Hz
    ACTUATOR_OUTPUT_STATUS 5 Hz  MISSION_CURRENT 1 Hz  NAMED_VALUE_INT counters 0.2 Hz
    GPS_RAW_INT 5 Hz          BATTERY_STATUS 1 Hz      EXTENDED_SYS_STATE 1 Hz
    AUTOPILOT_VERSION off (sent on request)

Intervals are whole plant steps (``max(1, round(plant_rate_hz / rate_hz))``), so a stream is
at most ``plant_rate_hz`` (100 Hz) and the schedule is deterministic in simulated time.
``MAV_CMD_SET_MESSAGE_INTERVAL`` (param2: interval in us, 0 = default, -1 = off, at most
``MAX_INTERVAL_US`` = 2^31 - 1, the int32 of MESSAGE_INTERVAL) changes one stream of the link
it arrives on; it is accepted for every message of :data:`STREAMS`. ``REQUEST_DATA_STREAM`` sets
the rate of a group of streams as ArduPilot groups them: EXTENDED_STATUS (2) = SYS_STATUS,
MISSION_CURRENT, GPS_RAW_INT; RC_CHANNELS (3) = SERVO_OUTPUT_RAW, ACTUATOR_OUTPUT_STATUS;
POSITION (6) = GLOBAL_POSITION_INT, LOCAL_POSITION_NED; EXTRA1 (10) = ATTITUDE; EXTRA2 (11) =
VFR_HUD; EXTRA3 (12) = BATTERY_STATUS, EXTENDED_SYS_STATE; ALL (0) = all of them
(``start_stop = 0`` or rate 0 turns them off). HEARTBEAT, HOME_POSITION, GPS_GLOBAL_ORIGIN,
AUTOPILOT_VERSION and the counters belong to no group.

SYS_STATUS sensor bits (present = enabled = healthy): 3D gyro, 3D accelerometer, 3D magnetometer,
GPS, motor outputs, AHRS, battery; PREARM_CHECK present and enabled, healthy when arming would be
accepted (always, the SIL has no pre-arm failures). GEOFENCE is neither present nor enabled but
*healthy* (no breach): ground stations read a cleared health bit as a breach.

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
    "GPS_RAW_INT": 24,
    "BATTERY_STATUS": 147,
    "EXTENDED_SYS_STATE": 245,
    "AUTOPILOT_VERSION": 148,
}
#: the largest SET_MESSAGE_INTERVAL interval [us] (MESSAGE_INTERVAL.interval_us is an int32)
MAX_INTERVAL_US = 2**31 - 1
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
    "GPS_RAW_INT": "gps_raw_int_hz",
    "BATTERY_STATUS": "battery_status_hz",
    "EXTENDED_SYS_STATE": "extended_sys_state_hz",
    "AUTOPILOT_VERSION": "autopilot_version_hz",
}
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    2: ("SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT"),
    3: ("SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS"),
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    10: ("ATTITUDE",),
    11: ("VFR_HUD",),
    1: (),
    4: (),
    12: ("BATTERY_STATUS", "EXTENDED_SYS_STATE"),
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
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 interval in microseconds.

        ``interval_us`` must be -1, 0 or in (0, MAX_INTERVAL_US] (ValueError otherwise)."""
        if not (interval_us == -1 or 0 <= interval_us <= MAX_INTERVAL_US):
            raise ValueError(f"interval_us must be -1, 0 or in (0, {MAX_INTERVAL_US}], got {interval_us!r}")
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
        return -1 if n <= 0 else min(MAX_INTERVAL_US, round(n * 1e6 / self.plant_rate_hz))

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
# MAV_SYS_STATUS_SENSOR bits (common.xml)
SENSOR_3D_GYRO = 0x01
SENSOR_3D_ACCEL = 0x02
SENSOR_3D_MAG = 0x04
SENSOR_GPS = 0x20
SENSOR_MOTOR_OUTPUTS = 0x8000
SENSOR_GEOFENCE = 0x100000
SENSOR_AHRS = 0x200000
SENSOR_BATTERY = 0x2000000
SENSOR_PREARM_CHECK = 0x10000000
_SENSORS = (
    SENSOR_3D_GYRO | SENSOR_3D_ACCEL | SENSOR_3D_MAG | SENSOR_GPS | SENSOR_MOTOR_OUTPUTS | SENSOR_AHRS
    | SENSOR_BATTERY
)  # fmt: skip
SENSORS_PRESENT = _SENSORS | SENSOR_PREARM_CHECK
SENSORS_ENABLED = _SENSORS | SENSOR_PREARM_CHECK
SENSORS_HEALTHY = _SENSORS | SENSOR_PREARM_CHECK | SENSOR_GEOFENCE
# MAV_PROTOCOL_CAPABILITY: MISSION_FLOAT, PARAM_FLOAT, MISSION_INT, COMMAND_INT,
# SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT, MAVLINK2, PARAM_ENCODE_C_CAST
# (integer parameters are sent as their value converted to float, as ArduPilot)
CAPABILITIES = 1 | 2 | 4 | 8 | 128 | 256 | 8192 | 131072
FIRMWARE_VERSION_TYPE_DEV = 0
FIRMWARE_VERSION_TYPE_OFFICIAL = 255
GPS_FIX_TYPE_3D_FIX = 3
MAV_LANDED_STATE_ON_GROUND = 1
MAV_VTOL_STATE_UNDEFINED = 0
MAV_BATTERY_FUNCTION_ALL = 1
MAV_BATTERY_TYPE_LIPO = 1
#: the simulated GNSS receiver: satellites, HDOP/VDOP x 100, accuracies [mm, mm/s, degE5]
GPS_SATELLITES = 14
GPS_EPH = 80
GPS_EPV = 120
GPS_H_ACC_MM = 500
GPS_V_ACC_MM = 800
GPS_VEL_ACC_MMPS = 100
GPS_HDG_ACC_DEGE5 = 0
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


@dataclass(frozen=True, slots=True)
class Battery:
    """The battery's state for SYS_STATUS and BATTERY_STATUS."""

    voltage_v: float
    current_a: float
    consumed_wh: float
    remaining_pct: int


def sys_status(counts: Mapping[str, int], battery: Battery) -> Any:
    """SYS_STATUS: the sensor bits of the module docstring, the battery, and the rejection counters
    in errors_comm / errors_count1..4."""
    c = {k: min(int(v), 0xFFFF) for k, v in counts.items()}
    total = min(sum(int(counts[k]) for k in ("REJ_MALF", "REJ_SIGN", "REJ_JUNK", "REJ_UNSUP")), 0xFFFF)
    return mavlink.MAVLink_sys_status_message(
        SENSORS_PRESENT, SENSORS_ENABLED, SENSORS_HEALTHY, 0,
        _clamp(round(battery.voltage_v * 1000), 0, 0xFFFF),
        _clamp(round(battery.current_a * 100), -1, 0x7FFF),
        _clamp(battery.remaining_pct, -1, 100), 0, total,
        c["REJ_MALF"], c["REJ_SIGN"], c["REJ_JUNK"], c["REJ_UNSUP"],
    )  # fmt: skip


def _clamp(x: int, lo: int, hi: int) -> int:
    return lo if x < lo else (hi if x > hi else x)


def battery_status(battery: Battery) -> Any:
    """BATTERY_STATUS of one LiPo pack: total voltage in cell 1 (others UINT16_MAX), current [cA],
    consumed [mAh at the pack voltage, and hJ], remaining [%]."""
    mv = _clamp(round(battery.voltage_v * 1000), 0, 0xFFFE)
    consumed_mah = _clamp(round(1000 * battery.consumed_wh / max(battery.voltage_v, 1e-3)), 0, 2**31 - 1)
    consumed_hj = _clamp(round(battery.consumed_wh * 36.0), 0, 2**31 - 1)
    return mavlink.MAVLink_battery_status_message(
        0, MAV_BATTERY_FUNCTION_ALL, MAV_BATTERY_TYPE_LIPO, 0x7FFF, [mv] + [0xFFFF] * 9,
        _clamp(round(battery.current_a * 100), -1, 0x7FFF), consumed_mah, consumed_hj,
        _clamp(battery.remaining_pct, -1, 100),
    )  # fmt: skip


def gps_raw_int(time_usec: int, s: VesselState, geo: Geodetic) -> Any:
    """GPS_RAW_INT: a 3D fix at the true position (:data:`GPS_SATELLITES`, eph/epv, accuracies),
    ground speed [cm/s] and course over ground [cdeg, 0..35999]."""
    vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
    sog = math.hypot(vn, ve)
    cog = round(math.degrees(wrap_2pi(math.atan2(ve, vn))) * 100) % 36000 if sog > 0.05 else 0xFFFF
    return mavlink.MAVLink_gps_raw_int_message(
        time_usec, GPS_FIX_TYPE_3D_FIX,
        round(geo.latitude_deg * 1e7), round(geo.longitude_deg * 1e7), round(geo.altitude_m * 1000),
        GPS_EPH, GPS_EPV, _clamp(round(sog * 100), 0, 0xFFFE), cog, GPS_SATELLITES,
        round(geo.altitude_m * 1000), GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MMPS, GPS_HDG_ACC_DEGE5, 0,
    )  # fmt: skip


def extended_sys_state() -> Any:
    """EXTENDED_SYS_STATE: not a VTOL, landed state ON_GROUND (a vessel afloat never flies)."""
    return mavlink.MAVLink_extended_sys_state_message(MAV_VTOL_STATE_UNDEFINED, MAV_LANDED_STATE_ON_GROUND)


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


def firmware_version() -> int:
    """``flight_sw_version`` of the installed seaguide (major << 24 | minor << 16 | patch << 8 | type):
    OFFICIAL for a release version, DEV for a development or unknown one."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        text = version("seaguide")
    except PackageNotFoundError:
        text = "0.0.0.dev0"
    parts = text.split(".")
    nums = [int(p) if p.isdigit() else 0 for p in [*parts, "0", "0", "0"][:3]]
    official = all(p.isdigit() for p in parts[:3]) and len(parts) == 3
    kind = FIRMWARE_VERSION_TYPE_OFFICIAL if official else FIRMWARE_VERSION_TYPE_DEV
    return ((nums[0] & 0xFF) << 24) | ((nums[1] & 0xFF) << 16) | ((nums[2] & 0xFF) << 8) | kind


#: the uid prefix: "SEAGSIL" in ASCII, the system id is the last byte
UID_PREFIX = b"SEAGSIL"


def vehicle_uid(system_id: int) -> tuple[int, bytes]:
    """``(uid, uid2)`` of AUTOPILOT_VERSION: the 7 bytes :data:`UID_PREFIX` then the system id
    (big-endian uint64), and uid2 the same 8 bytes zero-padded to 18."""
    raw = UID_PREFIX + bytes([system_id & 0xFF])
    return int.from_bytes(raw, "big"), raw + bytes(10)


def autopilot_version(system_id: int) -> Any:
    """AUTOPILOT_VERSION: :data:`CAPABILITIES`, the seaguide version as flight and middleware
    version, ``flight_custom_version`` = the first 8 bytes of "seaguide", the uid of
    :func:`vehicle_uid`. Vendor/product ids are 0 (no USB board)."""
    version = firmware_version()
    uid, uid2 = vehicle_uid(system_id)
    custom = list(b"seaguide")
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, version, version, 0, 0, custom, custom, [0] * 8, 0, 0, uid, list(uid2)
    )
