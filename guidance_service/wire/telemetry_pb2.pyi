# Generated from proto/seaguide/v1/telemetry.proto by python -m guidance_service.wire.generate. DO NOT EDIT.
# ruff: noqa
from guidance_service.wire import track_pb2 as _track_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Situation(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SITUATION_UNSPECIFIED: _ClassVar[Situation]
    SITUATION_NONE: _ClassVar[Situation]
    SITUATION_HEAD_ON: _ClassVar[Situation]
    SITUATION_CROSSING: _ClassVar[Situation]
    SITUATION_OVERTAKING: _ClassVar[Situation]
    SITUATION_OVERTAKEN: _ClassVar[Situation]

class Role(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ROLE_UNSPECIFIED: _ClassVar[Role]
    ROLE_NONE: _ClassVar[Role]
    ROLE_GIVE_WAY: _ClassVar[Role]
    ROLE_STAND_ON: _ClassVar[Role]

class Side(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SIDE_UNSPECIFIED: _ClassVar[Side]
    SIDE_AHEAD: _ClassVar[Side]
    SIDE_PORT: _ClassVar[Side]
    SIDE_STARBOARD: _ClassVar[Side]
    SIDE_ASTERN: _ClassVar[Side]

class GuidanceMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GUIDANCE_MODE_UNSPECIFIED: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_IDLE: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_FOLLOWING: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_ARRIVED: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_HOLD: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_MANUAL: _ClassVar[GuidanceMode]
    GUIDANCE_MODE_FAILSAFE: _ClassVar[GuidanceMode]

class AutopilotMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    AUTOPILOT_MODE_UNSPECIFIED: _ClassVar[AutopilotMode]
    AUTOPILOT_MODE_MANUAL: _ClassVar[AutopilotMode]
    AUTOPILOT_MODE_HOLD: _ClassVar[AutopilotMode]
    AUTOPILOT_MODE_GUIDED: _ClassVar[AutopilotMode]
    AUTOPILOT_MODE_AUTO: _ClassVar[AutopilotMode]
    AUTOPILOT_MODE_OTHER: _ClassVar[AutopilotMode]

class SetpointMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SETPOINT_MODE_UNSPECIFIED: _ClassVar[SetpointMode]
    SETPOINT_MODE_NONE: _ClassVar[SetpointMode]
    SETPOINT_MODE_POSITION: _ClassVar[SetpointMode]
    SETPOINT_MODE_VELOCITY: _ClassVar[SetpointMode]
    SETPOINT_MODE_POSITION_VELOCITY: _ClassVar[SetpointMode]
    SETPOINT_MODE_THRUST: _ClassVar[SetpointMode]
SITUATION_UNSPECIFIED: Situation
SITUATION_NONE: Situation
SITUATION_HEAD_ON: Situation
SITUATION_CROSSING: Situation
SITUATION_OVERTAKING: Situation
SITUATION_OVERTAKEN: Situation
ROLE_UNSPECIFIED: Role
ROLE_NONE: Role
ROLE_GIVE_WAY: Role
ROLE_STAND_ON: Role
SIDE_UNSPECIFIED: Side
SIDE_AHEAD: Side
SIDE_PORT: Side
SIDE_STARBOARD: Side
SIDE_ASTERN: Side
GUIDANCE_MODE_UNSPECIFIED: GuidanceMode
GUIDANCE_MODE_IDLE: GuidanceMode
GUIDANCE_MODE_FOLLOWING: GuidanceMode
GUIDANCE_MODE_ARRIVED: GuidanceMode
GUIDANCE_MODE_HOLD: GuidanceMode
GUIDANCE_MODE_MANUAL: GuidanceMode
GUIDANCE_MODE_FAILSAFE: GuidanceMode
AUTOPILOT_MODE_UNSPECIFIED: AutopilotMode
AUTOPILOT_MODE_MANUAL: AutopilotMode
AUTOPILOT_MODE_HOLD: AutopilotMode
AUTOPILOT_MODE_GUIDED: AutopilotMode
AUTOPILOT_MODE_AUTO: AutopilotMode
AUTOPILOT_MODE_OTHER: AutopilotMode
SETPOINT_MODE_UNSPECIFIED: SetpointMode
SETPOINT_MODE_NONE: SetpointMode
SETPOINT_MODE_POSITION: SetpointMode
SETPOINT_MODE_VELOCITY: SetpointMode
SETPOINT_MODE_POSITION_VELOCITY: SetpointMode
SETPOINT_MODE_THRUST: SetpointMode

class NedPoint(_message.Message):
    __slots__ = ("north_m", "east_m")
    NORTH_M_FIELD_NUMBER: _ClassVar[int]
    EAST_M_FIELD_NUMBER: _ClassVar[int]
    north_m: float
    east_m: float
    def __init__(self, north_m: _Optional[float] = ..., east_m: _Optional[float] = ...) -> None: ...

class Setpoint(_message.Message):
    __slots__ = ("north_m", "east_m", "heading_deg", "velocity_north_mps", "velocity_east_mps", "yaw_rate_dps", "surge_force_n", "sway_force_n", "yaw_moment_nm")
    NORTH_M_FIELD_NUMBER: _ClassVar[int]
    EAST_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_DEG_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_NORTH_MPS_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_EAST_MPS_FIELD_NUMBER: _ClassVar[int]
    YAW_RATE_DPS_FIELD_NUMBER: _ClassVar[int]
    SURGE_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    SWAY_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    YAW_MOMENT_NM_FIELD_NUMBER: _ClassVar[int]
    north_m: float
    east_m: float
    heading_deg: float
    velocity_north_mps: float
    velocity_east_mps: float
    yaw_rate_dps: float
    surge_force_n: float
    sway_force_n: float
    yaw_moment_nm: float
    def __init__(self, north_m: _Optional[float] = ..., east_m: _Optional[float] = ..., heading_deg: _Optional[float] = ..., velocity_north_mps: _Optional[float] = ..., velocity_east_mps: _Optional[float] = ..., yaw_rate_dps: _Optional[float] = ..., surge_force_n: _Optional[float] = ..., sway_force_n: _Optional[float] = ..., yaw_moment_nm: _Optional[float] = ...) -> None: ...

class VesselState(_message.Message):
    __slots__ = ("vessel_id", "timestamp_s", "time_base", "north_m", "east_m", "heading_deg", "latitude_deg", "longitude_deg", "surge_mps", "sway_mps", "yaw_rate_dps", "course_over_ground_deg", "speed_over_ground_mps", "path_parameter", "path_parameter_rate_per_s", "segment_index", "guidance_mode", "autopilot_mode", "autopilot_custom_mode", "armed", "setpoint_mode", "setpoint")
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_S_FIELD_NUMBER: _ClassVar[int]
    TIME_BASE_FIELD_NUMBER: _ClassVar[int]
    NORTH_M_FIELD_NUMBER: _ClassVar[int]
    EAST_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_DEG_FIELD_NUMBER: _ClassVar[int]
    LATITUDE_DEG_FIELD_NUMBER: _ClassVar[int]
    LONGITUDE_DEG_FIELD_NUMBER: _ClassVar[int]
    SURGE_MPS_FIELD_NUMBER: _ClassVar[int]
    SWAY_MPS_FIELD_NUMBER: _ClassVar[int]
    YAW_RATE_DPS_FIELD_NUMBER: _ClassVar[int]
    COURSE_OVER_GROUND_DEG_FIELD_NUMBER: _ClassVar[int]
    SPEED_OVER_GROUND_MPS_FIELD_NUMBER: _ClassVar[int]
    PATH_PARAMETER_FIELD_NUMBER: _ClassVar[int]
    PATH_PARAMETER_RATE_PER_S_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_INDEX_FIELD_NUMBER: _ClassVar[int]
    GUIDANCE_MODE_FIELD_NUMBER: _ClassVar[int]
    AUTOPILOT_MODE_FIELD_NUMBER: _ClassVar[int]
    AUTOPILOT_CUSTOM_MODE_FIELD_NUMBER: _ClassVar[int]
    ARMED_FIELD_NUMBER: _ClassVar[int]
    SETPOINT_MODE_FIELD_NUMBER: _ClassVar[int]
    SETPOINT_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    timestamp_s: float
    time_base: _track_pb2.TimeBase
    north_m: float
    east_m: float
    heading_deg: float
    latitude_deg: float
    longitude_deg: float
    surge_mps: float
    sway_mps: float
    yaw_rate_dps: float
    course_over_ground_deg: float
    speed_over_ground_mps: float
    path_parameter: float
    path_parameter_rate_per_s: float
    segment_index: int
    guidance_mode: GuidanceMode
    autopilot_mode: AutopilotMode
    autopilot_custom_mode: int
    armed: bool
    setpoint_mode: SetpointMode
    setpoint: Setpoint
    def __init__(self, vessel_id: _Optional[str] = ..., timestamp_s: _Optional[float] = ..., time_base: _Optional[_Union[_track_pb2.TimeBase, str]] = ..., north_m: _Optional[float] = ..., east_m: _Optional[float] = ..., heading_deg: _Optional[float] = ..., latitude_deg: _Optional[float] = ..., longitude_deg: _Optional[float] = ..., surge_mps: _Optional[float] = ..., sway_mps: _Optional[float] = ..., yaw_rate_dps: _Optional[float] = ..., course_over_ground_deg: _Optional[float] = ..., speed_over_ground_mps: _Optional[float] = ..., path_parameter: _Optional[float] = ..., path_parameter_rate_per_s: _Optional[float] = ..., segment_index: _Optional[int] = ..., guidance_mode: _Optional[_Union[GuidanceMode, str]] = ..., autopilot_mode: _Optional[_Union[AutopilotMode, str]] = ..., autopilot_custom_mode: _Optional[int] = ..., armed: _Optional[bool] = ..., setpoint_mode: _Optional[_Union[SetpointMode, str]] = ..., setpoint: _Optional[_Union[Setpoint, _Mapping]] = ...) -> None: ...

class Plan(_message.Message):
    __slots__ = ("vessel_id", "timestamp_s", "time_base", "planner", "waypoints", "next_waypoint", "target", "target_reached", "segment_index", "control_points")
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_S_FIELD_NUMBER: _ClassVar[int]
    TIME_BASE_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    WAYPOINTS_FIELD_NUMBER: _ClassVar[int]
    NEXT_WAYPOINT_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    TARGET_REACHED_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_INDEX_FIELD_NUMBER: _ClassVar[int]
    CONTROL_POINTS_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    timestamp_s: float
    time_base: _track_pb2.TimeBase
    planner: str
    waypoints: _containers.RepeatedCompositeFieldContainer[NedPoint]
    next_waypoint: NedPoint
    target: NedPoint
    target_reached: bool
    segment_index: int
    control_points: _containers.RepeatedCompositeFieldContainer[NedPoint]
    def __init__(self, vessel_id: _Optional[str] = ..., timestamp_s: _Optional[float] = ..., time_base: _Optional[_Union[_track_pb2.TimeBase, str]] = ..., planner: _Optional[str] = ..., waypoints: _Optional[_Iterable[_Union[NedPoint, _Mapping]]] = ..., next_waypoint: _Optional[_Union[NedPoint, _Mapping]] = ..., target: _Optional[_Union[NedPoint, _Mapping]] = ..., target_reached: _Optional[bool] = ..., segment_index: _Optional[int] = ..., control_points: _Optional[_Iterable[_Union[NedPoint, _Mapping]]] = ...) -> None: ...

class Encounter(_message.Message):
    __slots__ = ("obstacle_id", "situation", "role", "rule", "side", "distance_m", "relative_bearing_deg", "aspect_deg", "course_difference_deg", "cpa_m", "tcpa_s", "risk")
    OBSTACLE_ID_FIELD_NUMBER: _ClassVar[int]
    SITUATION_FIELD_NUMBER: _ClassVar[int]
    ROLE_FIELD_NUMBER: _ClassVar[int]
    RULE_FIELD_NUMBER: _ClassVar[int]
    SIDE_FIELD_NUMBER: _ClassVar[int]
    DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    RELATIVE_BEARING_DEG_FIELD_NUMBER: _ClassVar[int]
    ASPECT_DEG_FIELD_NUMBER: _ClassVar[int]
    COURSE_DIFFERENCE_DEG_FIELD_NUMBER: _ClassVar[int]
    CPA_M_FIELD_NUMBER: _ClassVar[int]
    TCPA_S_FIELD_NUMBER: _ClassVar[int]
    RISK_FIELD_NUMBER: _ClassVar[int]
    obstacle_id: str
    situation: Situation
    role: Role
    rule: str
    side: Side
    distance_m: float
    relative_bearing_deg: float
    aspect_deg: float
    course_difference_deg: float
    cpa_m: float
    tcpa_s: float
    risk: bool
    def __init__(self, obstacle_id: _Optional[str] = ..., situation: _Optional[_Union[Situation, str]] = ..., role: _Optional[_Union[Role, str]] = ..., rule: _Optional[str] = ..., side: _Optional[_Union[Side, str]] = ..., distance_m: _Optional[float] = ..., relative_bearing_deg: _Optional[float] = ..., aspect_deg: _Optional[float] = ..., course_difference_deg: _Optional[float] = ..., cpa_m: _Optional[float] = ..., tcpa_s: _Optional[float] = ..., risk: _Optional[bool] = ...) -> None: ...

class Encounters(_message.Message):
    __slots__ = ("vessel_id", "timestamp_s", "time_base", "encounters")
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_S_FIELD_NUMBER: _ClassVar[int]
    TIME_BASE_FIELD_NUMBER: _ClassVar[int]
    ENCOUNTERS_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    timestamp_s: float
    time_base: _track_pb2.TimeBase
    encounters: _containers.RepeatedCompositeFieldContainer[Encounter]
    def __init__(self, vessel_id: _Optional[str] = ..., timestamp_s: _Optional[float] = ..., time_base: _Optional[_Union[_track_pb2.TimeBase, str]] = ..., encounters: _Optional[_Iterable[_Union[Encounter, _Mapping]]] = ...) -> None: ...

class LinkHealth(_message.Message):
    __slots__ = ("up", "last_message_age_s", "messages_received", "messages_rejected")
    UP_FIELD_NUMBER: _ClassVar[int]
    LAST_MESSAGE_AGE_S_FIELD_NUMBER: _ClassVar[int]
    MESSAGES_RECEIVED_FIELD_NUMBER: _ClassVar[int]
    MESSAGES_REJECTED_FIELD_NUMBER: _ClassVar[int]
    up: bool
    last_message_age_s: float
    messages_received: int
    messages_rejected: int
    def __init__(self, up: _Optional[bool] = ..., last_message_age_s: _Optional[float] = ..., messages_received: _Optional[int] = ..., messages_rejected: _Optional[int] = ...) -> None: ...

class DurationStats(_message.Message):
    __slots__ = ("count", "last_ms", "mean_ms", "p95_ms", "max_ms")
    COUNT_FIELD_NUMBER: _ClassVar[int]
    LAST_MS_FIELD_NUMBER: _ClassVar[int]
    MEAN_MS_FIELD_NUMBER: _ClassVar[int]
    P95_MS_FIELD_NUMBER: _ClassVar[int]
    MAX_MS_FIELD_NUMBER: _ClassVar[int]
    count: int
    last_ms: float
    mean_ms: float
    p95_ms: float
    max_ms: float
    def __init__(self, count: _Optional[int] = ..., last_ms: _Optional[float] = ..., mean_ms: _Optional[float] = ..., p95_ms: _Optional[float] = ..., max_ms: _Optional[float] = ...) -> None: ...

class Health(_message.Message):
    __slots__ = ("vessel_id", "timestamp_s", "time_base", "links", "rejected_tracks_by_reason", "rejected_mavlink_frames", "rejected_mavlink_frames_by_reason", "planner_step_time", "qp_fallbacks", "bus_up", "bus_publish_failures", "stuck_fallbacks", "planner_steps")
    class LinksEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: LinkHealth
        def __init__(self, key: _Optional[str] = ..., value: _Optional[_Union[LinkHealth, _Mapping]] = ...) -> None: ...
    class RejectedTracksByReasonEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    class RejectedMavlinkFramesByReasonEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_S_FIELD_NUMBER: _ClassVar[int]
    TIME_BASE_FIELD_NUMBER: _ClassVar[int]
    LINKS_FIELD_NUMBER: _ClassVar[int]
    REJECTED_TRACKS_BY_REASON_FIELD_NUMBER: _ClassVar[int]
    REJECTED_MAVLINK_FRAMES_FIELD_NUMBER: _ClassVar[int]
    REJECTED_MAVLINK_FRAMES_BY_REASON_FIELD_NUMBER: _ClassVar[int]
    PLANNER_STEP_TIME_FIELD_NUMBER: _ClassVar[int]
    QP_FALLBACKS_FIELD_NUMBER: _ClassVar[int]
    BUS_UP_FIELD_NUMBER: _ClassVar[int]
    BUS_PUBLISH_FAILURES_FIELD_NUMBER: _ClassVar[int]
    STUCK_FALLBACKS_FIELD_NUMBER: _ClassVar[int]
    PLANNER_STEPS_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    timestamp_s: float
    time_base: _track_pb2.TimeBase
    links: _containers.MessageMap[str, LinkHealth]
    rejected_tracks_by_reason: _containers.ScalarMap[str, int]
    rejected_mavlink_frames: int
    rejected_mavlink_frames_by_reason: _containers.ScalarMap[str, int]
    planner_step_time: DurationStats
    qp_fallbacks: int
    bus_up: bool
    bus_publish_failures: int
    stuck_fallbacks: int
    planner_steps: int
    def __init__(self, vessel_id: _Optional[str] = ..., timestamp_s: _Optional[float] = ..., time_base: _Optional[_Union[_track_pb2.TimeBase, str]] = ..., links: _Optional[_Mapping[str, LinkHealth]] = ..., rejected_tracks_by_reason: _Optional[_Mapping[str, int]] = ..., rejected_mavlink_frames: _Optional[int] = ..., rejected_mavlink_frames_by_reason: _Optional[_Mapping[str, int]] = ..., planner_step_time: _Optional[_Union[DurationStats, _Mapping]] = ..., qp_fallbacks: _Optional[int] = ..., bus_up: _Optional[bool] = ..., bus_publish_failures: _Optional[int] = ..., stuck_fallbacks: _Optional[int] = ..., planner_steps: _Optional[int] = ...) -> None: ...

class Status(_message.Message):
    __slots__ = ("vessel_id", "timestamp_s", "time_base", "software_version", "config_json", "guidance_mode", "health")
    VESSEL_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_S_FIELD_NUMBER: _ClassVar[int]
    TIME_BASE_FIELD_NUMBER: _ClassVar[int]
    SOFTWARE_VERSION_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    GUIDANCE_MODE_FIELD_NUMBER: _ClassVar[int]
    HEALTH_FIELD_NUMBER: _ClassVar[int]
    vessel_id: str
    timestamp_s: float
    time_base: _track_pb2.TimeBase
    software_version: str
    config_json: str
    guidance_mode: GuidanceMode
    health: Health
    def __init__(self, vessel_id: _Optional[str] = ..., timestamp_s: _Optional[float] = ..., time_base: _Optional[_Union[_track_pb2.TimeBase, str]] = ..., software_version: _Optional[str] = ..., config_json: _Optional[str] = ..., guidance_mode: _Optional[_Union[GuidanceMode, str]] = ..., health: _Optional[_Union[Health, _Mapping]] = ...) -> None: ...
