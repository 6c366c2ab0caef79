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

from dataclasses import dataclass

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


@dataclass(frozen=True, slots=True)
class TrackReport:
    """One report of a vessel. ``id`` may be empty when ``mmsi`` (at most 9 digits) is given; 0 in
    ``length_m``/``beam_m``/``radius_m``/``report_interval_s`` means "not given"."""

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


@dataclass(frozen=True, slots=True)
class UnreadableReport:
    """A payload that did not make a report; ``reason`` is one of the table's ``REASONS``."""

    reason: str
    detail: str = ""


def out_of_range(report: TrackReport) -> tuple[str, str] | None:
    """``(name, detail)`` of the first number outside :data:`REPORT_LIMITS` (always-present
    numbers first, then the given optional ones), or None."""
    for name in PLAIN_NUMBERS:
        found = number_outside(name, getattr(report, name))
        if found is not None:
            return name, found
    for name in OPTIONAL_NUMBERS:
        v = getattr(report, name)
        if v is not None:
            found = number_outside(name, v)
            if found is not None:
                return name, found
    return None


def number_outside(name: str, v: float) -> str | None:
    """The detail ``"name = v not in [lo, hi]"`` when ``v`` is outside ``REPORT_LIMITS[name]``, else None."""
    lo, hi, hi_inclusive = REPORT_LIMITS[name]
    if v < lo or v > hi or (v == hi and not hi_inclusive):
        right = "]" if hi_inclusive else ")"
        return f"{name} = {v} not in [{lo:g}, {hi:g}{right}"
    return None
