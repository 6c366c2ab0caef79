"""Protobuf ``Track`` -> :class:`~guidance_service.tracks.report.TrackReport` (the track table's input).

Only the wire format is checked here, first failing check wins (reasons of
:mod:`guidance_service.wire.codec`): the payload decodes (``payload``, ``encoding``, ``too_large``,
``protobuf``, ``json``); an id or an MMSI is given (``missing_id``); id and source are key chunks
(``bad_id``); the MMSI has at most 9 digits, latitude and longitude come together
(``out_of_range``); no number is NaN or infinite (``non_finite``). Ranges and AIS sentinels are
left to the table. Enum numbers outside the schema read as unspecified.
"""

from __future__ import annotations

import math

from guidance_service.tracks.report import (
    AIS_STATUS_NOT_DEFINED,
    OPTIONAL_NUMBERS,
    PLAIN_NUMBERS,
    TrackReport,
    UnreadableReport,
)
from guidance_service.wire.codec import (
    MAX_MMSI,
    WireDecodeError,
    check_track_ids,
    navigational_status_to_ais,
    parse_track,
)
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track

_TIME_BASE_NAMES = {
    TimeBase.TIME_BASE_SIMULATION: "simulation",
    TimeBase.TIME_BASE_UNIX_UTC: "unix_utc",
}
_NAV_STATUS_NUMBERS = frozenset(NavigationalStatus.values())


def report_from_track(track: Track) -> TrackReport:
    """The report of a decoded ``Track`` (the message is not modified). Raises :class:`WireDecodeError`."""
    if not isinstance(track, Track):
        raise WireDecodeError("payload", f"not a Track: {type(track).__name__}")
    check_track_ids(track)
    has_mmsi = track.HasField("mmsi")
    if has_mmsi and track.mmsi > MAX_MMSI:
        raise WireDecodeError("out_of_range", f"mmsi {track.mmsi} has more than 9 digits")
    for name in PLAIN_NUMBERS:
        v = getattr(track, name)
        if not math.isfinite(v):
            raise WireDecodeError("non_finite", f"{name} = {v}")
    optional = {}
    for name in OPTIONAL_NUMBERS:
        if track.HasField(name):
            v = getattr(track, name)
            if not math.isfinite(v):
                raise WireDecodeError("non_finite", f"{name} = {v}")
            optional[name] = v
        else:
            optional[name] = None
    if (optional["latitude_deg"] is None) != (optional["longitude_deg"] is None):
        raise WireDecodeError("out_of_range", "latitude_deg and longitude_deg must be given together")
    status = track.navigational_status
    return TrackReport(
        id=track.id,
        source=track.source,
        timestamp_s=track.timestamp_s,
        time_base=_TIME_BASE_NAMES.get(track.time_base, "unspecified"),
        north_m=track.north_m,
        east_m=track.east_m,
        course_over_ground_deg=track.course_over_ground_deg,
        speed_over_ground_mps=track.speed_over_ground_mps,
        latitude_deg=optional["latitude_deg"],
        longitude_deg=optional["longitude_deg"],
        heading_deg=optional["heading_deg"],
        rate_of_turn_dps=optional["rate_of_turn_dps"],
        mmsi=track.mmsi if has_mmsi else None,
        length_m=track.length_m,
        beam_m=track.beam_m,
        radius_m=track.radius_m,
        navigational_status=(
            navigational_status_to_ais(status) if status in _NAV_STATUS_NUMBERS else AIS_STATUS_NOT_DEFINED
        ),
        report_interval_s=track.report_interval_s,
    )


def read_track(track: Track) -> TrackReport | UnreadableReport:
    """:func:`report_from_track`, a failure returned as an :class:`UnreadableReport`. Never raises."""
    try:
        return report_from_track(track)
    except WireDecodeError as exc:
        return UnreadableReport(exc.reason, exc.detail)


def read_report(payload: object, encoding: object = "application/protobuf") -> TrackReport | UnreadableReport:
    """The report of a Zenoh sample (payload and encoding), or why there is none. Never raises."""
    try:
        return report_from_track(parse_track(payload, encoding))
    except WireDecodeError as exc:
        return UnreadableReport(exc.reason, exc.detail)
    except Exception as exc:  # defensive: the contract is never to raise
        return UnreadableReport("protobuf", f"{type(exc).__name__}: {str(exc)[:200]}")
