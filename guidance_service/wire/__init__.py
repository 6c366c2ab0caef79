"""Wire messages (``proto/seaguide/v1``) and their mapping to domain types: the generated protobuf
classes, the codec (:mod:`.codec`), ``Track`` -> ``TrackReport`` (:mod:`.reports`) and the
telemetry message builders (:mod:`.telemetry`). No Zenoh, no track table.

``track_pb2`` / ``telemetry_pb2`` are generated and committed; regenerate them with
``python -m guidance_service.wire.generate`` after editing a ``.proto`` file.
"""

from guidance_service.wire.codec import (
    WireDecodeError,
    decode_message,
    decode_track,
    encode_message,
    encode_message_json,
    encode_track,
    encode_track_json,
    obstacle_from_track,
    track_from_obstacle,
    track_identity,
)
from guidance_service.wire.telemetry_pb2 import (
    AutopilotMode,
    DurationStats,
    Encounter,
    Encounters,
    GuidanceMode,
    Health,
    LinkHealth,
    NedPoint,
    Plan,
    Role,
    Setpoint,
    SetpointMode,
    Side,
    Situation,
    Status,
    VesselState,
)
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track

__all__ = [
    "AutopilotMode",
    "DurationStats",
    "Encounter",
    "Encounters",
    "GuidanceMode",
    "Health",
    "LinkHealth",
    "NavigationalStatus",
    "NedPoint",
    "Plan",
    "Role",
    "Setpoint",
    "SetpointMode",
    "Side",
    "Situation",
    "Status",
    "TimeBase",
    "Track",
    "VesselState",
    "WireDecodeError",
    "decode_message",
    "decode_track",
    "encode_message",
    "encode_message_json",
    "encode_track",
    "encode_track_json",
    "obstacle_from_track",
    "track_from_obstacle",
    "track_identity",
]
