"""The messages the daemon sends to its autopilot (pure builders; the link sends them).

Mode by ``MAV_CMD_DO_SET_MODE`` (param1 = CUSTOM_MODE_ENABLED, param2 = the custom mode), arming
by ``MAV_CMD_COMPONENT_ARM_DISARM``; ``position`` setpoints as SET_POSITION_TARGET_LOCAL_NED in
MAV_FRAME_LOCAL_NED with position, velocity, yaw and yaw rate (type_mask ignores z, vz and the
accelerations); ``thrust`` setpoints as MANUAL_CONTROL with ``x`` surge, ``y`` sway, ``r`` yaw
(+-1000 = the configured force maxima) and ``z`` = INT16_MAX ("axis not used"). Streams by
``MAV_CMD_SET_MESSAGE_INTERVAL`` (interval in microseconds), origins by
``MAV_CMD_REQUEST_MESSAGE``; mission progress by MISSION_ITEM_REACHED and
``MAV_CMD_DO_SET_MISSION_CURRENT``.
"""

from __future__ import annotations

from typing import Any

from guidance_service.autopilot.records import PositionSetpoint, ThrustSetpoint
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.mission import MAV_FRAME_LOCAL_NED

MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MSG_HEARTBEAT = 0
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_MISSION_CURRENT = 42
MSG_GPS_GLOBAL_ORIGIN = 49
MSG_HOME_POSITION = 242
#: ignore z, vz, afx, afy, afz (bits 2, 5, 6, 7, 8): position, velocity, yaw and yaw rate are used
POSITION_TYPE_MASK = (1 << 2) | (1 << 5) | (1 << 6) | (1 << 7) | (1 << 8)
INT16_MAX = 32767
#: HEARTBEAT rate asked for (ArduPilot keeps 1 Hz and refuses; mode changes are then confirmed later)
HEARTBEAT_REQUEST_HZ = 4.0

Target2 = tuple[int, int]


def heartbeat() -> Any:
    """Our HEARTBEAT: an onboard controller, no autopilot, active."""
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE, 3
    )


def command_long(target: Target2, command: int, *params: float) -> Any:
    """COMMAND_LONG to ``target`` (system, component); missing params are 0."""
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(*target, command, 0, *p)


def set_mode(target: Target2, custom_mode: int) -> Any:
    return command_long(target, MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)


def arm(target: Target2, armed: bool) -> Any:
    return command_long(target, MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if armed else 0.0)


def stream_requests(
    target: Target2, rate_hz: float, pose_source: str, global_used: bool, vessel_mission: bool
) -> list[Any]:
    """Message-interval requests for the streams the link needs at ``rate_hz`` (module docstring)."""
    interval_us = 1e6 / rate_hz
    out = [
        command_long(target, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_HEARTBEAT, 1e6 / HEARTBEAT_REQUEST_HZ),
        command_long(target, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_ATTITUDE, interval_us),
    ]
    if pose_source != "global":
        out.append(command_long(target, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_LOCAL_POSITION_NED, interval_us))
    if pose_source == "global" or (pose_source == "auto" and global_used):
        out.append(command_long(target, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, interval_us))
    if vessel_mission:
        out.append(command_long(target, MAV_CMD_SET_MESSAGE_INTERVAL, MSG_MISSION_CURRENT, 1e6))
    return out


def origin_requests(target: Target2) -> list[Any]:
    """Requests of GPS_GLOBAL_ORIGIN and HOME_POSITION."""
    return [
        command_long(target, MAV_CMD_REQUEST_MESSAGE, MSG_GPS_GLOBAL_ORIGIN),
        command_long(target, MAV_CMD_REQUEST_MESSAGE, MSG_HOME_POSITION),
    ]


def position_target(target: Target2, sp: PositionSetpoint, now_s: float) -> Any:
    """SET_POSITION_TARGET_LOCAL_NED of a position setpoint, stamped ``now_s`` (ms, wrapped to 32 bits)."""
    return mavlink.MAVLink_set_position_target_local_ned_message(
        round(now_s * 1000.0) & 0xFFFFFFFF, *target, MAV_FRAME_LOCAL_NED, POSITION_TYPE_MASK,
        sp.north_m, sp.east_m, 0.0, sp.velocity_north_mps, sp.velocity_east_mps, 0.0,
        0.0, 0.0, 0.0, sp.heading_rad, sp.yaw_rate_rps,
    )  # fmt: skip


def manual_control(target: Target2, th: ThrustSetpoint) -> Any:
    """MANUAL_CONTROL of a thrust setpoint (z unused)."""
    return mavlink.MAVLink_manual_control_message(target[0], th.x, th.y, INT16_MAX, th.r, 0)


def item_reached(target: Target2, seq: int, next_seq: int | None) -> list[Any]:
    """MISSION_ITEM_REACHED(seq), then DO_SET_MISSION_CURRENT(next_seq) when there is one."""
    out = [mavlink.MAVLink_mission_item_reached_message(seq)]
    if next_seq is not None:
        out.append(command_long(target, MAV_CMD_DO_SET_MISSION_CURRENT, next_seq))
    return out
