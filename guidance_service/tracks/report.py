"""What the track table ingests: one report of another vessel (domain type, no protobuf).

A :class:`TrackReport` holds the values as reported, in SI units and degrees as the field names
say (NED metres, degrees clockwise from north, metres per second, seconds on the ``time_base``
clock). The wire layer guarantees the *format* (an id or an MMSI, ids usable as key chunks,
finite numbers, latitude and longitude both or neither); the *ranges* (:data:`REPORT_LIMITS`),
the AIS "not available" sentinels, expiry and jumps are judged by the table.
A payload the wire layer could not read arrives as an :class:`UnreadableReport` with its reason,
so the table counts it like any other rejection.
"""

from __future__ import annotations

import math
import operator
from typing import NamedTuple

#: clocks a report may be stamped on (``"unspecified"``: judged by its timestamp only)
REPORT_TIME_BASES = ("unspecified", "simulation", "unix_utc")
#: AIS navigational status "not defined" (ITU-R M.1371 code 15, the default)
AIS_STATUS_NOT_DEFINED = 15

#: limits of the numbers of a report: name -> (lo, hi, hi_inclusive), lo always inclusive
REPORT_LIMITS: dict[str, tuple[float, float, bool]] = {
    "timestamp_s": (0.0, 1.0e11, True),
    "north_m": (-1.0e7, 1.0e7, True),
    "east_m": (-1.0e7, 1.0e7, True),
    "latitude_deg": (-90.0, 90.0, True),
    "longitude_deg": (-180.0, 180.0, True),
    "course_over_ground_deg": (0.0, 360.0, False),
    "speed_over_ground_mps": (0.0, 100.0, True),
    "heading_deg": (0.0, 360.0, False),
    "rate_of_turn_dps": (-720.0, 720.0, True),
    "length_m": (0.0, 1000.0, True),
    "beam_m": (0.0, 1000.0, True),
    "radius_m": (0.0, 10000.0, True),
    "report_interval_s": (0.0, 86400.0, True),
}
#: the numbers that may be absent (None)
OPTIONAL_NUMBERS = ("latitude_deg", "longitude_deg", "heading_deg", "rate_of_turn_dps")
#: the numbers always present, in the order they are checked
PLAIN_NUMBERS = tuple(k for k in REPORT_LIMITS if k not in OPTIONAL_NUMBERS)
_PLAIN_VALUES = operator.attrgetter(*PLAIN_NUMBERS)
_OPTIONAL_VALUES = operator.attrgetter(*OPTIONAL_NUMBERS)


def _inclusive_hi(name: str) -> float:
    """The upper limit as an inclusive bound (``v < hi`` is ``v <= nextafter(hi, -inf)``)."""
    _, hi, hi_inclusive = REPORT_LIMITS[name]
    return hi if hi_inclusive else math.nextafter(hi, -math.inf)


_PLAIN_LO = tuple(REPORT_LIMITS[k][0] for k in PLAIN_NUMBERS)
_PLAIN_HI = tuple(_inclusive_hi(k) for k in PLAIN_NUMBERS)
_NO_OPTIONAL = (None,) * len(OPTIONAL_NUMBERS)
_OPTIONAL_LIMITS = tuple((k, REPORT_LIMITS[k][0], _inclusive_hi(k)) for k in OPTIONAL_NUMBERS)


class TrackReport(NamedTuple):
    """One report of a vessel (immutable). ``id`` may be empty when ``mmsi`` (at most 9 digits) is
    given; 0 in ``length_m``/``beam_m``/``radius_m``/``report_interval_s`` means "not given".

    A named tuple rather than a frozen dataclass: one is built per received report, and a frozen
    dataclass's ``__init__`` (one ``object.__setattr__`` per field) costs about six times as much.
    """

    id: str
    source: str
    timestamp_s: float
    time_base: str
    north_m: float
    east_m: float
    course_over_ground_deg: float
    speed_over_ground_mps: float
    latitude_deg: float | None = None
    longitude_deg: float | None = None
    heading_deg: float | None = None
    rate_of_turn_dps: float | None = None
    mmsi: int | None = None
    length_m: float = 0.0
    beam_m: float = 0.0
    radius_m: float = 0.0
    navigational_status: int = AIS_STATUS_NOT_DEFINED
    """AIS navigational status code 0-15 (ITU-R M.1371)."""
    report_interval_s: float = 0.0

    @property
    def identity(self) -> str:
        """The id, or the MMSI as a 9-digit string when the id is empty."""
        return self.id if self.id else f"{self.mmsi:09d}"


class UnreadableReport(NamedTuple):
    """A payload that did not make a report; ``reason`` is one of the table's ``REASONS``."""

    reason: str
    detail: str = ""


def out_of_range(report: TrackReport) -> tuple[str, str] | None:
    """``(name, detail)`` of the first number outside :data:`REPORT_LIMITS` (always-present
    numbers first, then the given optional ones; NaN counts as outside), or None."""
    plain = _PLAIN_VALUES(report)
    if not (all(map(operator.le, _PLAIN_LO, plain)) and all(map(operator.le, plain, _PLAIN_HI))):
        for name, lo, hi, v in zip(PLAIN_NUMBERS, _PLAIN_LO, _PLAIN_HI, plain, strict=True):
            if not lo <= v <= hi:
                return name, _detail(name, v)
    optional = _OPTIONAL_VALUES(report)
    if optional == _NO_OPTIONAL:
        return None
    for (name, lo, hi), v in zip(_OPTIONAL_LIMITS, optional, strict=True):
        if v is not None and not lo <= v <= hi:
            return name, _detail(name, v)
    return None


def _detail(name: str, v: float) -> str:
    lo, hi, hi_inclusive = REPORT_LIMITS[name]
    return f"{name} = {v} not in [{lo:g}, {hi:g}{']' if hi_inclusive else ')'}"


def number_outside(name: str, v: float) -> str | None:
    """The detail ``"name = v not in [lo, hi]"`` when ``v`` is outside ``REPORT_LIMITS[name]``
    (NaN included), else None."""
    if REPORT_LIMITS[name][0] <= v <= _inclusive_hi(name):
        return None
    return _detail(name, v)
