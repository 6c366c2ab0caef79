"""Encode and decode the wire messages of ``proto/seaguide/v1`` (protobuf binary and JSON mapping).

Decoding is the trust boundary: a payload from the bus either becomes a validated message or
raises :class:`WireDecodeError` - never another exception type. ``WireDecodeError.reason`` is
a short code, suitable as a key of ``Health.rejected_tracks_by_reason``:

=============  ============================================================================
reason         meaning
=============  ============================================================================
payload        the payload is not bytes-like
encoding       the Zenoh encoding is neither protobuf/bytes nor JSON
too_large      more than :data:`MAX_PAYLOAD_BYTES`
protobuf       not a parseable protobuf message
json           not valid JSON for the message (syntax, unknown field, wrong type)
missing_id     a Track with neither ``id`` nor ``mmsi``
bad_id         ``id`` or ``source`` is not usable as a Zenoh key chunk
non_finite     NaN or +-Infinity in a double field (JSON "NaN"/"Infinity" included)
out_of_range   a number outside its documented range (:data:`~guidance_service.tracks.report.REPORT_LIMITS`)
=============  ============================================================================

Encodings: ``application/protobuf`` (what the publishers send), ``zenoh/bytes`` (Zenoh's
default), ``application/octet-stream`` and the empty string are read as protobuf binary;
``application/json`` and ``text/json`` as the proto3 JSON mapping (``google.protobuf.json_format``:
field names as in the .proto or lowerCamelCase, enums by name or number, absent = default).
A ``;schema`` suffix on the encoding is ignored.

NaN policy: no message field may hold a non-finite number. Encoders raise ``ValueError``,
decoders raise ``WireDecodeError("non_finite")``. Producers map "unknown" to an absent
``optional`` field (or to the documented 0), never to NaN.

Unknown enum numbers in a Track (a newer schema) decode as ``*_UNSPECIFIED`` rather than being
rejected: a vessel is never dropped because of its navigational status.
"""

from __future__ import annotations

import json
import math
from typing import Any, TypeVar

from google.protobuf import json_format
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message

from guidance_service.frames import deg, rad, wrap_2pi
from guidance_service.geodesy import GeodeticOriginLike, geodetic_to_ned, ned_to_geodetic
from guidance_service.identifiers import MAX_CHUNK_CHARS, check_chunk
from guidance_service.tracks.report import OPTIONAL_NUMBERS, PLAIN_NUMBERS, number_outside
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track
from guidance_service.world import Obstacle

M = TypeVar("M", bound=Message)

#: payloads larger than this are rejected before parsing (a Track is ~100 bytes)
MAX_PAYLOAD_BYTES = 65536
#: longest accepted ``Track.id`` / ``Track.source`` (a key chunk, :mod:`guidance_service.identifiers`)
MAX_ID_CHARS = MAX_CHUNK_CHARS
PROTOBUF_ENCODINGS = frozenset(
    {"application/protobuf", "application/x-protobuf", "zenoh/bytes", "application/octet-stream", ""}
)
JSON_ENCODINGS = frozenset({"application/json", "text/json"})

MAX_MMSI = 999_999_999
_NAV_STATUS_NUMBERS = frozenset(NavigationalStatus.values())
_TIME_BASE_NUMBERS = frozenset(TimeBase.values())
_FLOAT_TYPES = (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT)


class WireDecodeError(ValueError):
    """A payload could not be decoded into a valid message. ``reason`` is a short code."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


# --------------------------------------------------------------------------- encodings


def encoding_kind(encoding: object) -> str:
    """``"protobuf"`` or ``"json"`` for a Zenoh encoding (``zenoh.Encoding`` or its string).

    Raises :class:`WireDecodeError` (``encoding``) for anything else.
    """
    try:
        text = "" if encoding is None else str(encoding)
    except Exception as exc:
        raise WireDecodeError("encoding", f"unprintable encoding ({type(exc).__name__})") from None
    mime = text.split(";", 1)[0].strip().lower()
    if mime in PROTOBUF_ENCODINGS:
        return "protobuf"
    if mime in JSON_ENCODINGS:
        return "json"
    raise WireDecodeError("encoding", f"unsupported encoding {text[:80]!r} (want protobuf or JSON)")


def _payload_bytes(payload: object) -> bytes:
    if isinstance(payload, bytes):
        data = payload
    elif isinstance(payload, bytearray | memoryview):
        data = bytes(payload)
    elif isinstance(payload, str):
        data = payload.encode("utf-8", errors="surrogatepass")
    elif not isinstance(payload, int) and hasattr(type(payload), "__bytes__"):  # zenoh.ZBytes
        try:
            data = bytes(payload)  # type: ignore[call-overload]
        except Exception as exc:
            raise WireDecodeError("payload", f"cannot read payload: {type(exc).__name__}") from None
    else:
        raise WireDecodeError("payload", f"payload of type {type(payload).__name__} is not bytes-like")
    if len(data) > MAX_PAYLOAD_BYTES:
        raise WireDecodeError("too_large", f"{len(data)} bytes > {MAX_PAYLOAD_BYTES}")
    return data


def _parse(message_type: type[M], payload: object, encoding: object) -> M:
    kind = encoding_kind(encoding)
    data = _payload_bytes(payload)
    msg = message_type()
    if kind == "protobuf":
        try:
            msg.ParseFromString(data)
        except Exception as exc:
            raise WireDecodeError("protobuf", f"{type(exc).__name__}: {str(exc)[:200]}") from None
        return msg
    try:
        text = data.decode("utf-8")
        _no_json_booleans(json.loads(text), msg.DESCRIPTOR, "")  # before protobuf warns about them
        json_format.Parse(text, msg, ignore_unknown_fields=False)
    except WireDecodeError:
        raise
    except Exception as exc:
        raise WireDecodeError("json", f"{type(exc).__name__}: {str(exc)[:200]}") from None
    return msg


def _no_json_booleans(obj: object, descriptor: Any, path: str) -> None:
    """Raise ``json`` for ``true``/``false`` in a field that is not a bool (protobuf reads them as
    1/0 in number and enum fields, with only a warning); other shapes are left to the parser."""
    if not isinstance(obj, dict):
        return
    fields = {**descriptor.fields_by_name, **{f.json_name: f for f in descriptor.fields}}
    for key, value in obj.items():
        fd = fields.get(key)
        if fd is None:
            continue
        entry = fd.message_type
        if entry is not None and entry.GetOptions().map_entry:
            fd, items = entry.fields_by_name["value"], list(value.values()) if isinstance(value, dict) else []
        else:
            items = value if isinstance(value, list) else [value]
        for item in items:
            if isinstance(item, bool) and fd.type != FieldDescriptor.TYPE_BOOL:
                raise WireDecodeError("json", f"{path}{key}: a boolean is not a {fd.type} field's value")
            if fd.message_type is not None:
                _no_json_booleans(item, fd.message_type, f"{path}{key}.")


# --------------------------------------------------------------------------- generic messages


def check_finite(msg: Message, path: str = "") -> None:
    """Raise :class:`WireDecodeError` (``non_finite``) if any double/float field, at any depth
    (repeated fields and maps included), is NaN or infinite."""
    for fd, value in msg.ListFields():
        name = f"{path}{fd.name}"
        if fd.type in _FLOAT_TYPES:
            values = value if fd.is_repeated else (value,)
            for v in values:
                if not math.isfinite(v):
                    raise WireDecodeError("non_finite", f"{name} = {v}")
        elif fd.type == FieldDescriptor.TYPE_MESSAGE:
            if fd.message_type.GetOptions().map_entry:
                value_fd = fd.message_type.fields_by_name["value"]
                for k, v in value.items():
                    if value_fd.type == FieldDescriptor.TYPE_MESSAGE:
                        check_finite(v, f"{name}[{k!r}].")
                    elif value_fd.type in _FLOAT_TYPES and not math.isfinite(v):
                        raise WireDecodeError("non_finite", f"{name}[{k!r}] = {v}")
            elif fd.is_repeated:
                for i, m in enumerate(value):
                    check_finite(m, f"{name}[{i}].")
            else:
                check_finite(value, f"{name}.")


def encode_message(msg: Message) -> bytes:
    """Protobuf binary of any wire message (deterministic map order). ``ValueError`` on NaN/inf."""
    if isinstance(msg, Track):
        return encode_track(msg)
    try:
        check_finite(msg)
    except WireDecodeError as exc:
        raise ValueError(f"cannot encode {msg.DESCRIPTOR.full_name}: {exc}") from None
    return msg.SerializeToString(deterministic=True)


def encode_message_json(msg: Message) -> bytes:
    """Proto3 JSON mapping (UTF-8, compact, .proto field names) of any wire message."""
    if isinstance(msg, Track):
        return encode_track_json(msg)
    try:
        check_finite(msg)
    except WireDecodeError as exc:
        raise ValueError(f"cannot encode {msg.DESCRIPTOR.full_name}: {exc}") from None
    return _to_json(msg)


def decode_message(message_type: type[M], payload: object, encoding: object = "application/protobuf") -> M:
    """Decode a wire message of ``message_type``; a Track is also validated (:func:`decode_track`).

    Raises only :class:`WireDecodeError`.
    """
    if message_type is Track:
        return decode_track(payload, encoding)  # type: ignore[return-value]
    msg = _parse(message_type, payload, encoding)
    check_finite(msg)
    return msg


def _to_json(msg: Message) -> bytes:
    return json_format.MessageToJson(msg, preserving_proto_field_name=True, indent=None).encode("utf-8")


# --------------------------------------------------------------------------- Track


def _check_chunk(value: str, what: str) -> None:
    try:
        check_chunk(value, what)
    except ValueError as exc:
        raise WireDecodeError("bad_id", str(exc)) from None


def check_track_ids(track: Track) -> None:
    """A Track has an id or an MMSI (``missing_id``); id and source are key chunks (``bad_id``)."""
    if track.id:
        _check_chunk(track.id, "id")
    elif not track.HasField("mmsi"):
        raise WireDecodeError("missing_id", "a track needs an id or an mmsi")
    if track.source:
        _check_chunk(track.source, "source")


def validate_track(track: Track) -> Track:
    """Check a Track against the schema's rules; returns it (enums outside the schema are reset
    to UNSPECIFIED in place). Raises :class:`WireDecodeError`."""
    check_track_ids(track)
    if track.HasField("mmsi") and track.mmsi > MAX_MMSI:
        raise WireDecodeError("out_of_range", f"mmsi {track.mmsi} has more than 9 digits")
    for name in PLAIN_NUMBERS:
        _check_number(name, getattr(track, name))
    for name in OPTIONAL_NUMBERS:
        if track.HasField(name):
            _check_number(name, getattr(track, name))
    if track.HasField("latitude_deg") != track.HasField("longitude_deg"):
        raise WireDecodeError("out_of_range", "latitude_deg and longitude_deg must be given together")
    if track.navigational_status not in _NAV_STATUS_NUMBERS:
        track.navigational_status = NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED
    if track.time_base not in _TIME_BASE_NUMBERS:
        track.time_base = TimeBase.TIME_BASE_UNSPECIFIED
    return track


def _check_number(name: str, v: float) -> None:
    if not math.isfinite(v):
        raise WireDecodeError("non_finite", f"{name} = {v}")
    detail = number_outside(name, v)
    if detail is not None:
        raise WireDecodeError("out_of_range", detail)


def encode_track(track: Track) -> bytes:
    """Protobuf binary of a validated Track. Raises ``ValueError`` naming the bad field."""
    try:
        validate_track(track)
    except WireDecodeError as exc:
        raise ValueError(f"cannot encode Track: {exc}") from None
    return track.SerializeToString(deterministic=True)


def encode_track_json(track: Track) -> bytes:
    """Proto3 JSON mapping of a validated Track (what a user may publish from a shell)."""
    try:
        validate_track(track)
    except WireDecodeError as exc:
        raise ValueError(f"cannot encode Track: {exc}") from None
    return _to_json(track)


def parse_track(payload: object, encoding: object = "application/protobuf") -> Track:
    """Parse a Track from a Zenoh payload and encoding without checking its fields (the track
    table's path: :mod:`guidance_service.wire.reports`). Raises :class:`WireDecodeError`."""
    return _parse(Track, payload, encoding)


def decode_track(payload: object, encoding: object = "application/protobuf") -> Track:
    """Decode and validate a Track from a Zenoh payload (bytes, ``zenoh.ZBytes``, str) and its
    encoding (``zenoh.Encoding`` or string). Raises only :class:`WireDecodeError`."""
    try:
        return validate_track(_parse(Track, payload, encoding))
    except WireDecodeError:
        raise
    except Exception as exc:  # defensive: the contract is one exception type
        raise WireDecodeError("protobuf", f"{type(exc).__name__}: {str(exc)[:200]}") from None


def track_identity(track: Track) -> str:
    """The track's id, or its MMSI as a 9-digit string when the id is empty."""
    return track.id if track.id else f"{track.mmsi:09d}"


# --------------------------------------------------------------------------- AIS helpers


def navigational_status_from_ais(code: int) -> int:
    """``NavigationalStatus`` value of an AIS navigational status code 0-15 (15 -> UNSPECIFIED)."""
    if not 0 <= code <= 15:
        raise ValueError(f"AIS navigational status must be in 0..15, got {code}")
    return 0 if code == 15 else code + 1


def navigational_status_to_ais(status: int) -> int:
    """AIS code 0-15 of a ``NavigationalStatus`` value (UNSPECIFIED -> 15, "not defined")."""
    if status not in _NAV_STATUS_NUMBERS:
        raise ValueError(f"unknown NavigationalStatus {status}")
    return 15 if status == 0 else status - 1


# --------------------------------------------------------------------------- world model


def _deg_0_360(angle_rad: float) -> float:
    d = deg(wrap_2pi(angle_rad))
    return 0.0 if d >= 360.0 else d


def track_from_obstacle(
    obstacle: Obstacle,
    *,
    timestamp_s: float,
    source: str = "sil",
    time_base: int = TimeBase.TIME_BASE_SIMULATION,
    origin: GeodeticOriginLike | None = None,
    heading_rad: float | None = None,
    yaw_rate_rps: float | None = None,
    navigational_status: int = NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED,
    report_interval_s: float = 0.0,
    length_m: float = 0.0,
    beam_m: float = 0.0,
    mmsi: int | None = None,
) -> Track:
    """A Track reporting ``obstacle`` (NED position, course/speed from its velocity, radius r_i).

    Latitude/longitude are filled via pymap3d when ``origin`` is given; heading and rate of turn
    only when given (absent otherwise). The result is validated (``ValueError`` if not valid).
    """
    track = Track(
        id=obstacle.id,
        source=source,
        timestamp_s=timestamp_s,
        time_base=time_base,  # type: ignore[arg-type]
        north_m=obstacle.north_m,
        east_m=obstacle.east_m,
        course_over_ground_deg=_deg_0_360(obstacle.course_rad),
        speed_over_ground_mps=obstacle.speed_mps,
        length_m=length_m,
        beam_m=beam_m,
        radius_m=obstacle.radius_m,
        navigational_status=navigational_status,  # type: ignore[arg-type]
        report_interval_s=report_interval_s,
    )
    if mmsi is not None:
        track.mmsi = mmsi
    if origin is not None:
        track.latitude_deg, track.longitude_deg = ned_to_geodetic(origin, obstacle.north_m, obstacle.east_m)
    if heading_rad is not None:
        track.heading_deg = _deg_0_360(heading_rad)
    if yaw_rate_rps is not None:
        track.rate_of_turn_dps = deg(yaw_rate_rps)
    try:
        return validate_track(track)
    except WireDecodeError as exc:
        raise ValueError(f"obstacle {obstacle.id!r} does not make a valid Track: {exc}") from None


def obstacle_from_track(
    track: Track,
    *,
    origin: GeodeticOriginLike | None = None,
    default_radius_m: float = 1.5,
) -> Obstacle:
    """The world-model obstacle of a (validated) Track.

    Position: from latitude/longitude when both ``origin`` is given and the track has them
    (geodetic is authoritative across producers with different origins), else ``north_m``,
    ``east_m``. Velocity: ``SOG (cos COG, sin COG)``. Radius: ``radius_m``, or
    ``default_radius_m`` when the track leaves it 0. The id is :func:`track_identity`.
    """
    if origin is not None and track.HasField("latitude_deg") and track.HasField("longitude_deg"):
        north, east = geodetic_to_ned(origin, track.latitude_deg, track.longitude_deg)
    else:
        north, east = track.north_m, track.east_m
    cog = rad(track.course_over_ground_deg)
    sog = track.speed_over_ground_mps
    radius = track.radius_m if track.radius_m > 0.0 else default_radius_m
    return Obstacle(track_identity(track), north, east, sog * math.cos(cog), sog * math.sin(cog), radius)


def message_to_dict(msg: Message) -> dict[str, Any]:
    """Plain-dict view (JSON mapping, .proto field names), e.g. for logs."""
    return json_format.MessageToDict(msg, preserving_proto_field_name=True)
