"""Geodetic origin of the local NED frame and the conversions to and from it (pymap3d, WGS-84).

The planners work in a local NED frame (thesis section 4.2); tracks and telemetry optionally
carry latitude/longitude as well. The local frame is the tangent plane at the origin, so a
point of the plane has ``down = 0`` and lies at the origin's height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import pymap3d

from guidance_service.params.schema import field_spec


class GeodeticOriginLike(Protocol):
    """Anything with the three attributes of :class:`GeodeticOrigin` (e.g. a config object)."""

    @property
    def latitude_deg(self) -> float: ...
    @property
    def longitude_deg(self) -> float: ...
    @property
    def altitude_m(self) -> float: ...


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """WGS-84 position of the local NED origin. The default is an arbitrary point off Trondheim."""

    latitude_deg: float = field_spec(63.44, lo=-90.0, hi=90.0, unit="deg", doc="WGS-84 latitude")
    longitude_deg: float = field_spec(10.40, lo=-180.0, hi=180.0, unit="deg", doc="WGS-84 longitude")
    altitude_m: float = field_spec(0.0, lo=-1000.0, hi=10000.0, unit="m", doc="height above the ellipsoid")

    def __post_init__(self) -> None:
        check_origin(self)


def check_origin(origin: GeodeticOriginLike) -> None:
    """Raise ``ValueError`` unless the origin is finite and within latitude/longitude limits."""
    lat, lon, alt = origin.latitude_deg, origin.longitude_deg, origin.altitude_m
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in (lat, lon, alt)):
        raise ValueError(f"geodetic origin must be finite numbers, got ({lat!r}, {lon!r}, {alt!r})")
    if not -90.0 <= lat <= 90.0:
        raise ValueError(f"origin latitude_deg must be in [-90, 90], got {lat}")
    if not -180.0 <= lon <= 180.0:
        raise ValueError(f"origin longitude_deg must be in [-180, 180], got {lon}")


def ned_to_geodetic(origin: GeodeticOriginLike, north_m: float, east_m: float) -> tuple[float, float]:
    """Latitude and longitude (deg) of a point of the local tangent plane (``down = 0``)."""
    lat, lon, _ = pymap3d.ned2geodetic(
        north_m, east_m, 0.0, origin.latitude_deg, origin.longitude_deg, origin.altitude_m
    )
    return float(lat), float(lon)


def geodetic_to_ned(
    origin: GeodeticOriginLike, latitude_deg: float, longitude_deg: float
) -> tuple[float, float]:
    """North and east (m) of a geodetic point at the origin's height, in the local NED frame."""
    n, e, _ = pymap3d.geodetic2ned(
        latitude_deg,
        longitude_deg,
        origin.altitude_m,
        origin.latitude_deg,
        origin.longitude_deg,
        origin.altitude_m,
    )
    return float(n), float(e)


def geodetic_to_ned_many(
    origin: GeodeticOriginLike, latitude_deg: list[float], longitude_deg: list[float]
) -> tuple[list[float], list[float]]:
    """:func:`geodetic_to_ned` of many points in one vectorised pymap3d call (a few us per point
    instead of tens for a call each)."""
    import numpy as np

    if not latitude_deg:
        return [], []
    n, e, _ = pymap3d.geodetic2ned(
        np.asarray(latitude_deg, dtype=float),
        np.asarray(longitude_deg, dtype=float),
        origin.altitude_m,
        origin.latitude_deg,
        origin.longitude_deg,
        origin.altitude_m,
    )
    return np.atleast_1d(n).tolist(), np.atleast_1d(e).tolist()
