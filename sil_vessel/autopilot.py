"""The autopilot's mode/arming/failsafe state machine (ArduPilot Rover conventions). Pure.

No sockets and no clocks: every function takes the current state, a decoded MAVLink message
(any object with pymavlink's attribute names and ``get_type()``), the simulated time and the
vessel pose, and returns a :class:`Transition` (the new state plus COMMAND_ACKs and STATUSTEXTs
to emit). The same inputs always give the same outputs.

Modes (custom_mode as ArduPilot Rover numbers them): ``MANUAL = 0``, ``HOLD = 4``,
``AUTO = 10``, ``RTL = 11``, ``GUIDED = 15``.

* ``COMMAND_LONG``/``COMMAND_INT`` ``MAV_CMD_COMPONENT_ARM_DISARM`` (param1 1 arm, 0 disarm)
  and ``MAV_CMD_DO_SET_MODE`` (param1 must have ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``, param2 the
  custom mode); ``SET_MODE`` (acked with ``command = 11`` as ArduPilot does). AUTO needs a
  mission (``auto_available``; else ``MAV_RESULT_FAILED``).
* ``MAV_CMD_NAV_RETURN_TO_LAUNCH``: RTL (drive to home, then keep station there).
* ``MAV_CMD_DO_REPOSITION`` (COMMAND_INT: x/y latitude/longitude 1e-7 deg in a global frame;
  COMMAND_LONG: param5/param6 in degrees): GUIDED to that point, switching to GUIDED when
  param2 has ``MAV_DO_REPOSITION_FLAGS_CHANGE_MODE`` (else DENIED unless already GUIDED). The
  point is latched (a ``goto`` target: no setpoint failsafe, as ArduPilot keeps a GUIDED
  position target); the bow points at it until within ``waypoint_radius_m``. param1 (speed)
  and param4 (yaw) are ignored, as ArduPilot Rover ignores them.
* GUIDED: ``SET_POSITION_TARGET_GLOBAL_INT`` (frames GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT,
  GLOBAL_TERRAIN_ALT_INT; lat_int/lon_int mapped to NED about ``origin``) is read like
  ``SET_POSITION_TARGET_LOCAL_NED`` in ``MAV_FRAME_LOCAL_NED``, fields selected by
  ``type_mask`` as ArduPilot reads it: bits 0-2 ignore x, y, z; 3-5 vx, vy, vz; 6-8
  accelerations; 9 force; 10 yaw; 11 yaw rate. z/vz are ignored (a surface vessel) and so are
  accelerations; x and y (and vx, vy) must be both used or both ignored; bits 12-15 must be
  clear; at least one of position, velocity, yaw, yaw rate must be used. Used fields must be
  finite and within the ``[autopilot]`` limits. A position with a velocity is a moving
  reference: the position is extrapolated with that velocity from the arrival time.
* MANUAL: ``MANUAL_CONTROL`` x (surge), y (sway), r (yaw) in [-1000, 1000] (z is ignored;
  ``INT16_MAX``, which MAVLink uses for "axis invalid", is out of range).
* HOLD: station keeping at the pose where HOLD began (recaptured on arming).
* Arming: records the pose as the hold point and forgets earlier setpoints (GUIDED holds
  station until a fresh setpoint arrives, MANUAL gives zero thrust until MANUAL_CONTROL).
* Failsafe: armed in GUIDED or MANUAL and no valid setpoint for ``setpoint_timeout_s`` of
  simulated time (counted from the last valid setpoint, mode change or arming) -> HOLD,
  a STATUSTEXT, ``failsafe = True`` (system_status CRITICAL) until a new mode command.
  A latched DO_REPOSITION point, AUTO and RTL have no setpoint failsafe.

Invalid messages (non-finite fields, unknown frame, bad type_mask, values out of range) are
counted in :class:`RejectCounters` and never applied; they do not refresh the failsafe timer.
Setpoints arriving in the wrong mode are counted separately (``wrong_mode``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from guidance_service.frames import wrap_pi
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from guidance_service.models.cse1 import VesselState

# MAVLink constants (common.xml), spelled out so this module does not import pymavlink.
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_DO_REPOSITION = 192
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
GLOBAL_INT_FRAMES = frozenset({5, 6, 11})
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_FRAME_LOCAL_NED = 1
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6
MSG_ID_SET_MODE = 11
ARM_FORCE_MAGIC = 21196

# type_mask bits as ArduPilot reads them
TM_X, TM_Y, TM_Z = 1 << 0, 1 << 1, 1 << 2
TM_VX, TM_VY, TM_VZ = 1 << 3, 1 << 4, 1 << 5
TM_YAW = 1 << 10
TM_YAW_RATE = 1 << 11
TM_VALID_BITS = 0x0FFF


class Mode(IntEnum):
    """ArduPilot Rover custom modes the SIL implements."""

    MANUAL = 0
    HOLD = 4
    AUTO = 10
    RTL = 11
    GUIDED = 15


MODE_BY_NAME = {m.name: m for m in Mode}


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    """Limits used to validate setpoints and the failsafe timeout (``[autopilot]``)."""

    system_id: int = 1
    component_id: int = 1
    setpoint_timeout_s: float = 1.0
    max_setpoint_distance_m: float = 10000.0
    max_setpoint_speed_mps: float = 5.0
    max_setpoint_yaw_rate_rps: float = 3.0
    waypoint_radius_m: float = 2.0
    origin: GeodeticOrigin = GeodeticOrigin()


@dataclass(frozen=True, slots=True)
class GuidedTarget:
    """A validated GUIDED setpoint in NED.

    ``north_m``/``east_m`` None: velocity-only. ``heading_rad`` None: yaw-rate control with
    ``yaw_rate_rps``; otherwise ``yaw_rate_rps`` is a feed-forward. ``time_s`` is the
    simulated arrival time (the reference time of the position extrapolation). ``goto``: a
    latched DO_REPOSITION point (bow toward it, no setpoint failsafe).
    """

    north_m: float | None
    east_m: float | None
    vel_north_mps: float
    vel_east_mps: float
    heading_rad: float | None
    yaw_rate_rps: float
    time_s: float
    goto: bool = False


@dataclass(frozen=True, slots=True)
class ManualCommand:
    """A validated MANUAL_CONTROL, normalised to [-1, 1] (surge, sway, yaw)."""

    surge: float
    sway: float
    yaw: float


@dataclass(frozen=True, slots=True)
class HoldPoint:
    """The pose held in HOLD (and in GUIDED before the first setpoint)."""

    north_m: float
    east_m: float
    heading_rad: float

    @classmethod
    def of(cls, pose: VesselState) -> HoldPoint:
        return cls(pose.north_m, pose.east_m, pose.heading_rad)


@dataclass(frozen=True, slots=True)
class RejectCounters:
    """Messages ignored by the autopilot, by reason."""

    malformed: int = 0
    wrong_mode: int = 0
    not_for_us: int = 0


@dataclass(frozen=True, slots=True)
class AutopilotState:
    """Everything the autopilot remembers."""

    mode: Mode = Mode.MANUAL
    armed: bool = False
    failsafe: bool = False
    input_deadline_s: float = math.inf
    target: GuidedTarget | None = None
    manual: ManualCommand | None = None
    hold: HoldPoint | None = None
    counters: RejectCounters = RejectCounters()

    @property
    def base_mode(self) -> int:
        """HEARTBEAT base_mode: CUSTOM_MODE_ENABLED, SAFETY_ARMED when armed, GUIDED_ENABLED in GUIDED,
        AUTO and RTL, MANUAL_INPUT_ENABLED in MANUAL, STABILIZE_ENABLED in HOLD, GUIDED, AUTO, RTL."""
        b = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            b |= MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in (Mode.GUIDED, Mode.AUTO, Mode.RTL):  # as ArduPilot Rover reports them
            b |= MAV_MODE_FLAG_GUIDED_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
        elif self.mode is Mode.HOLD:
            b |= MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            b |= MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        return b

    @property
    def system_status(self) -> int:
        """HEARTBEAT system_status: STANDBY disarmed, ACTIVE armed, CRITICAL armed in failsafe."""
        if not self.armed:
            return MAV_STATE_STANDBY
        return MAV_STATE_CRITICAL if self.failsafe else MAV_STATE_ACTIVE


@dataclass(frozen=True, slots=True)
class Ack:
    """A COMMAND_ACK to send back on the originating link."""

    command: int
    result: int
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True)
class Text:
    """A STATUSTEXT to broadcast."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class Transition:
    """Result of one autopilot call. ``handled`` is False for messages the autopilot does not own."""

    state: AutopilotState
    acks: tuple[Ack, ...] = ()
    texts: tuple[Text, ...] = ()
    handled: bool = True


def initial_state(mode: Mode, pose: VesselState) -> AutopilotState:
    """Boot state: disarmed in ``mode``, holding the initial pose."""
    return AutopilotState(mode=mode, hold=HoldPoint.of(pose))


def _count(state: AutopilotState, reason: str) -> AutopilotState:
    c = state.counters
    return dataclasses.replace(state, counters=dataclasses.replace(c, **{reason: getattr(c, reason) + 1}))


def _finite(*xs: float) -> bool:
    return all(isinstance(x, int | float) and math.isfinite(x) for x in xs)


def _for_us(p: AutopilotParams, target_system: int, target_component: int | None = None) -> bool:
    if target_system not in (0, p.system_id):
        return False
    return target_component is None or target_component in (0, p.component_id)


def set_mode(
    p: AutopilotParams, state: AutopilotState, mode: Mode, now_s: float, pose: VesselState
) -> AutopilotState:
    """Enter ``mode`` (a mode command always clears the failsafe latch). AUTO and RTL navigate
    by themselves: no setpoint failsafe."""
    if mode in (Mode.AUTO, Mode.RTL):
        return dataclasses.replace(
            state, mode=mode, failsafe=False, hold=HoldPoint.of(pose), target=None, manual=None,
            input_deadline_s=math.inf,
        )  # fmt: skip
    if mode is Mode.HOLD:
        hold = state.hold if (state.mode is Mode.HOLD and state.hold is not None) else HoldPoint.of(pose)
        return dataclasses.replace(
            state, mode=mode, failsafe=False, hold=hold, target=None, manual=None, input_deadline_s=math.inf
        )
    return dataclasses.replace(
        state,
        mode=mode,
        failsafe=False,
        hold=HoldPoint.of(pose),
        target=None,
        manual=None,
        input_deadline_s=now_s + p.setpoint_timeout_s,
    )


def _arm(p: AutopilotParams, state: AutopilotState, arm: bool, now_s: float, pose: VesselState) -> Transition:
    if arm == state.armed:
        return Transition(state)
    if arm:
        new = dataclasses.replace(
            state,
            armed=True,
            hold=HoldPoint.of(pose),
            target=None,
            manual=None,
            input_deadline_s=now_s + p.setpoint_timeout_s,
        )
        return Transition(new, texts=(Text(MAV_SEVERITY_INFO, "Throttle armed"),))
    new = dataclasses.replace(state, armed=False, input_deadline_s=math.inf)
    return Transition(new, texts=(Text(MAV_SEVERITY_INFO, "Throttle disarmed"),))


def _mode_from_custom(
    base_mode: float, custom_mode: float, auto_available: bool = True
) -> tuple[Mode | None, int]:
    """Mode requested by (base_mode, custom_mode), or ``(None, MAV_RESULT_*)`` why not."""
    if not _finite(base_mode, custom_mode) or not (0 <= base_mode < 256 and 0 <= custom_mode < 2**32):
        return None, MAV_RESULT_DENIED
    if not (int(base_mode) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
        return None, MAV_RESULT_UNSUPPORTED
    if custom_mode != int(custom_mode) or int(custom_mode) not in Mode._value2member_map_:
        return None, MAV_RESULT_FAILED
    mode = Mode(int(custom_mode))
    if mode is Mode.AUTO and not auto_available:
        return None, MAV_RESULT_FAILED
    return mode, MAV_RESULT_ACCEPTED


_COMMANDS = frozenset(
    {MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_DO_REPOSITION}
)


def reposition_target(p: AutopilotParams, msg: Any, now_s: float) -> GuidedTarget | None:
    """The latched GUIDED target of a DO_REPOSITION (COMMAND_INT or COMMAND_LONG), None if invalid."""
    if msg.get_type() == "COMMAND_INT":
        if msg.frame not in GLOBAL_FRAMES:
            return None
        lat, lon = msg.x / 1e7, msg.y / 1e7
    else:
        lat, lon = msg.param5, msg.param6
        if not _finite(lat, lon):
            return None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return None
    north, east = geodetic_to_ned(p.origin, lat, lon)
    if not _finite(north, east) or max(abs(north), abs(east)) > p.max_setpoint_distance_m:
        return None
    return GuidedTarget(north, east, 0.0, 0.0, None, 0.0, now_s, goto=True)


def on_command(
    p: AutopilotParams,
    state: AutopilotState,
    msg: Any,
    now_s: float,
    pose: VesselState,
    auto_available: bool = True,
) -> Transition:
    """COMMAND_LONG / COMMAND_INT carrying ARM_DISARM, DO_SET_MODE, NAV_RETURN_TO_LAUNCH or
    DO_REPOSITION (others: ``handled=False``)."""
    cmd = msg.command
    if cmd not in _COMMANDS:
        return Transition(state, handled=False)
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    if not _for_us(p, msg.target_system, msg.target_component):
        return Transition(_count(state, "not_for_us"))
    if cmd == MAV_CMD_COMPONENT_ARM_DISARM:
        p1 = msg.param1
        if not _finite(p1, msg.param2) or p1 not in (0.0, 1.0):
            return Transition(_count(state, "malformed"), acks=(Ack(cmd, MAV_RESULT_DENIED, *src),))
        tr = _arm(p, state, p1 == 1.0, now_s, pose)
        return dataclasses.replace(tr, acks=(Ack(cmd, MAV_RESULT_ACCEPTED, *src),))
    if cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return Transition(
            set_mode(p, state, Mode.RTL, now_s, pose), acks=(Ack(cmd, MAV_RESULT_ACCEPTED, *src),)
        )
    if cmd == MAV_CMD_DO_REPOSITION:
        flags = msg.param2
        change = (
            _finite(flags) and 0 <= flags < 2**31 and bool(int(flags) & MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        )
        target = reposition_target(p, msg, now_s)
        if target is None or (state.mode is not Mode.GUIDED and not change):
            return Transition(_count(state, "malformed"), acks=(Ack(cmd, MAV_RESULT_DENIED, *src),))
        new = state if state.mode is Mode.GUIDED else set_mode(p, state, Mode.GUIDED, now_s, pose)
        new = dataclasses.replace(new, target=target, input_deadline_s=math.inf)
        return Transition(new, acks=(Ack(cmd, MAV_RESULT_ACCEPTED, *src),))
    mode, result = _mode_from_custom(msg.param1, msg.param2, auto_available)
    if mode is None:
        return Transition(_count(state, "malformed"), acks=(Ack(cmd, result, *src),))
    return Transition(set_mode(p, state, mode, now_s, pose), acks=(Ack(cmd, MAV_RESULT_ACCEPTED, *src),))


def on_set_mode(
    p: AutopilotParams,
    state: AutopilotState,
    msg: Any,
    now_s: float,
    pose: VesselState,
    auto_available: bool = True,
) -> Transition:
    """SET_MODE (acked as ArduPilot does, COMMAND_ACK with ``command = 11``)."""
    if not _for_us(p, msg.target_system):
        return Transition(_count(state, "not_for_us"))
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    mode, result = _mode_from_custom(msg.base_mode, msg.custom_mode, auto_available)
    if mode is None:
        return Transition(_count(state, "malformed"), acks=(Ack(MSG_ID_SET_MODE, result, *src),))
    return Transition(
        set_mode(p, state, mode, now_s, pose), acks=(Ack(MSG_ID_SET_MODE, MAV_RESULT_ACCEPTED, *src),)
    )


def parse_position_target(
    p: AutopilotParams, msg: Any, now_s: float, previous: GuidedTarget | None, pose: VesselState
) -> GuidedTarget | None:
    """Validate a SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT into a :class:`GuidedTarget` (None: invalid)."""
    if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
        if msg.coordinate_frame not in GLOBAL_INT_FRAMES:
            return None
        lat, lon = msg.lat_int / 1e7, msg.lon_int / 1e7
        if -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0:
            x, y = geodetic_to_ned(p.origin, lat, lon)
        else:
            x = y = math.nan
    elif msg.coordinate_frame != MAV_FRAME_LOCAL_NED:
        return None
    else:
        x, y = msg.x, msg.y
    mask = msg.type_mask
    if mask & ~TM_VALID_BITS:
        return None
    ign_x, ign_y = bool(mask & TM_X), bool(mask & TM_Y)
    ign_vx, ign_vy = bool(mask & TM_VX), bool(mask & TM_VY)
    if ign_x != ign_y or ign_vx != ign_vy:
        return None
    use_pos, use_vel = not ign_x, not ign_vx
    use_yaw, use_rate = not (mask & TM_YAW), not (mask & TM_YAW_RATE)
    if not (use_pos or use_vel or use_yaw or use_rate):
        return None
    north = east = None
    if use_pos:
        if not _finite(x, y):
            return None
        if abs(x) > p.max_setpoint_distance_m or abs(y) > p.max_setpoint_distance_m:
            return None
        north, east = float(x), float(y)
    vn = ve = 0.0
    if use_vel:
        if not _finite(msg.vx, msg.vy) or math.hypot(msg.vx, msg.vy) > p.max_setpoint_speed_mps:
            return None
        vn, ve = float(msg.vx), float(msg.vy)
    heading: float | None
    rate = 0.0
    if use_rate:
        if not _finite(msg.yaw_rate) or abs(msg.yaw_rate) > p.max_setpoint_yaw_rate_rps:
            return None
        rate = float(msg.yaw_rate)
    if use_yaw:
        if not _finite(msg.yaw):
            return None
        heading = wrap_pi(float(msg.yaw))
    elif use_rate:
        heading = None
    else:  # keep the heading we were holding
        heading = previous.heading_rad if previous is not None and previous.heading_rad is not None else None
        if heading is None:
            heading = pose.heading_rad
    if not (use_pos or use_vel):  # heading-only: keep station where we are (or were told to be)
        if (
            previous is not None
            and previous.north_m is not None
            and previous.vel_north_mps == 0.0
            and (previous.vel_east_mps == 0.0)
            and not previous.goto
        ):
            north, east = previous.north_m, previous.east_m
        else:
            north, east = pose.north_m, pose.east_m
    return GuidedTarget(north, east, vn, ve, heading, rate, now_s)


def on_position_target(
    p: AutopilotParams, state: AutopilotState, msg: Any, now_s: float, pose: VesselState, **_: Any
) -> Transition:
    """SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: applied in GUIDED only; a valid one refreshes the
    failsafe timer."""
    if not _for_us(p, msg.target_system, msg.target_component):
        return Transition(_count(state, "not_for_us"))
    prev = state.target
    if prev is None and state.hold is not None:
        prev = GuidedTarget(
            state.hold.north_m, state.hold.east_m, 0.0, 0.0, state.hold.heading_rad, 0.0, now_s
        )
    target = parse_position_target(p, msg, now_s, prev, pose)
    if target is None:
        return Transition(_count(state, "malformed"))
    if state.mode is not Mode.GUIDED:
        return Transition(_count(state, "wrong_mode"))
    return Transition(
        dataclasses.replace(state, target=target, input_deadline_s=now_s + p.setpoint_timeout_s)
    )


def parse_manual_control(p: AutopilotParams, msg: Any) -> ManualCommand | None:
    """Validate MANUAL_CONTROL x, y, r (each in [-1000, 1000]) into a :class:`ManualCommand`."""
    x, y, r = msg.x, msg.y, msg.r
    for v in (x, y, r):
        if not isinstance(v, int) or not -1000 <= v <= 1000:
            return None
    return ManualCommand(x / 1000.0, y / 1000.0, r / 1000.0)


def on_manual_control(
    p: AutopilotParams, state: AutopilotState, msg: Any, now_s: float, pose: VesselState, **_: Any
) -> Transition:
    """MANUAL_CONTROL: applied in MANUAL only; a valid one refreshes the failsafe timer."""
    if not _for_us(p, msg.target):
        return Transition(_count(state, "not_for_us"))
    cmd = parse_manual_control(p, msg)
    if cmd is None:
        return Transition(_count(state, "malformed"))
    if state.mode is not Mode.MANUAL:
        return Transition(_count(state, "wrong_mode"))
    return Transition(dataclasses.replace(state, manual=cmd, input_deadline_s=now_s + p.setpoint_timeout_s))


_HANDLERS = {
    "COMMAND_LONG": on_command,
    "COMMAND_INT": on_command,
    "SET_MODE": on_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": on_position_target,
    "SET_POSITION_TARGET_GLOBAL_INT": on_position_target,
    "MANUAL_CONTROL": on_manual_control,
}

AUTOPILOT_MESSAGES = frozenset(_HANDLERS)


def handle(
    p: AutopilotParams,
    state: AutopilotState,
    msg: Any,
    now_s: float,
    pose: VesselState,
    auto_available: bool = True,
) -> Transition:
    """Dispatch one message; ``handled=False`` if the autopilot does not own its type/command.

    ``auto_available``: whether AUTO may be entered (there is a mission)."""
    fn = _HANDLERS.get(msg.get_type())
    if fn is None:
        return Transition(state, handled=False)
    return fn(p, state, msg, now_s, pose, auto_available=auto_available)


def retime_failsafe(state: AutopilotState, old_timeout_s: float, new_timeout_s: float) -> AutopilotState:
    """The same state with the failsafe deadline of a new ``setpoint_timeout_s`` (PARAM_SET).

    The deadline is the last refresh plus the timeout, so it moves by the difference at once.
    """
    if math.isinf(state.input_deadline_s) or old_timeout_s == new_timeout_s:
        return state
    return dataclasses.replace(state, input_deadline_s=state.input_deadline_s - old_timeout_s + new_timeout_s)


def tick(p: AutopilotParams, state: AutopilotState, now_s: float, pose: VesselState) -> Transition:
    """Check the setpoint failsafe at simulated time ``now_s`` (GUIDED and MANUAL only)."""
    if state.armed and state.mode in (Mode.GUIDED, Mode.MANUAL) and now_s >= state.input_deadline_s:
        new = set_mode(p, state, Mode.HOLD, now_s, pose)
        new = dataclasses.replace(new, failsafe=True)
        text = Text(MAV_SEVERITY_CRITICAL, f"Failsafe: no setpoint for {p.setpoint_timeout_s:g} s, HOLD")
        return Transition(new, texts=(text,))
    return Transition(state)
