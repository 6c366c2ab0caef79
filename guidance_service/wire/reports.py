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
import operator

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
_PLAIN_VALUES = operator.attrgetter(*PLAIN_NUMBERS)


def report_from_track(track: Track) -> TrackReport:
    """The report of a decoded ``Track`` (the message is not modified). Raises :class:`WireDecodeError`."""
    if not isinstance(track, Track):
        raise WireDecodeError("payload", f"not a Track: {type(track).__name__}")
    has = track.HasField
    mmsi = track.mmsi if has("mmsi") else None
    check_track_ids(track)
    if mmsi is not None and mmsi > MAX_MMSI:
        raise WireDecodeError("out_of_range", f"mmsi {mmsi} has more than 9 digits")
    plain = _PLAIN_VALUES(track)
    optional = [getattr(track, name) if has(name) else None for name in OPTIONAL_NUMBERS]
    total = sum(plain) + sum(v for v in optional if v is not None)
    if total - total != 0.0:  # a NaN or an infinity somewhere (or an overflow of the sum: no fault)
        for name, v in (
            *zip(PLAIN_NUMBERS, plain, strict=True),
            *zip(OPTIONAL_NUMBERS, optional, strict=True),
        ):
            if v is not None and not math.isfinite(v):
                raise WireDecodeError("non_finite", f"{name} = {v}")
    lat, lon, heading, rot = optional
    if (lat is None) != (lon is None):
        raise WireDecodeError("out_of_range", "latitude_deg and longitude_deg must be given together")
    status = track.navigational_status
    t, north, east, cog, sog, length, beam, radius, interval = plain
    return TrackReport(
        track.id,
        track.source,
        t,
        _TIME_BASE_NAMES.get(track.time_base, "unspecified"),
        north,
        east,
        cog,
        sog,
        lat,
        lon,
        heading,
        rot,
        mmsi,
        length,
        beam,
        radius,
        navigational_status_to_ais(status) if status in _NAV_STATUS_NUMBERS else AIS_STATUS_NOT_DEFINED,
        interval,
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
