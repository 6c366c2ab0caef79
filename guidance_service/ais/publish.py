"""AIS reports out: :class:`TrackReport` -> protobuf ``Track`` (pure) and the Zenoh publisher.

Key ``<prefix>/<source>/<mmsi as 9 digits>`` (the track identity of
:mod:`guidance_service.tracks.table`); ``Track.id`` is left empty, ``Track.mmsi`` set.
"""

from __future__ import annotations

import logging
from typing import Any

from guidance_service.bus.keys import track_key
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX
from guidance_service.tracks.report import TrackReport
from guidance_service.wire.codec import encode_track, navigational_status_from_ais
from guidance_service.wire.track_pb2 import TimeBase, Track

log = logging.getLogger(__name__)

_TIME_BASES = {"unix_utc": TimeBase.TIME_BASE_UNIX_UTC, "simulation": TimeBase.TIME_BASE_SIMULATION}


def track_message(r: TrackReport) -> Track:
    """The ``Track`` of a report; absent optional fields stay absent (never a sentinel number)."""
    t = Track(
        id=r.id,
        source=r.source,
        timestamp_s=r.timestamp_s,
        time_base=_TIME_BASES.get(r.time_base, TimeBase.TIME_BASE_UNSPECIFIED),  # type: ignore[arg-type]
        north_m=r.north_m,
        east_m=r.east_m,
        course_over_ground_deg=r.course_over_ground_deg,
        speed_over_ground_mps=r.speed_over_ground_mps,
        length_m=r.length_m,
        beam_m=r.beam_m,
        radius_m=r.radius_m,
        navigational_status=navigational_status_from_ais(r.navigational_status),  # type: ignore[arg-type]
        report_interval_s=r.report_interval_s,
    )
    if r.mmsi is not None:
        t.mmsi = r.mmsi
    if r.latitude_deg is not None and r.longitude_deg is not None:
        t.latitude_deg = r.latitude_deg
        t.longitude_deg = r.longitude_deg
    if r.heading_deg is not None:
        t.heading_deg = r.heading_deg
    if r.rate_of_turn_dps is not None:
        t.rate_of_turn_dps = r.rate_of_turn_dps
    return t


class TrackPublisher:
    """Puts reports on Zenoh (protobuf, congestion control DROP). Never raises on a put failure.

    At most ``max_publishers`` declared publishers are kept (the oldest is undeclared beyond).
    Counters: ``published``, ``put_failures``, ``last_error``.
    """

    def __init__(
        self,
        session: Any,
        prefix: str = DEFAULT_TRACKS_PREFIX,
        *,
        max_publishers: int = 4096,
    ) -> None:
        import zenoh

        self.session = session
        self.prefix = prefix
        self.max_publishers = max_publishers
        self._encoding = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(Track.DESCRIPTOR.full_name)
        self._drop = zenoh.CongestionControl.DROP
        self._publishers: dict[str, Any] = {}
        self.published = 0
        self.put_failures = 0
        self.last_error = ""

    def publish(self, r: TrackReport) -> bool:
        """Put one report; False (counted) on failure."""
        try:
            key = track_key(r.source, r.identity, self.prefix)
            payload = encode_track(track_message(r))
            pub = self._publishers.get(key)
            if pub is None:
                if len(self._publishers) >= self.max_publishers:
                    old = next(iter(self._publishers))
                    self._publishers.pop(old).undeclare()
                pub = self.session.declare_publisher(
                    key, encoding=self._encoding, congestion_control=self._drop
                )
                self._publishers[key] = pub
            pub.put(payload)
        except Exception as exc:
            self.put_failures += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            if self.put_failures == 1 or self.put_failures % 100 == 0:
                log.warning("AIS track put failed (%d so far): %s", self.put_failures, self.last_error)
            return False
        self.published += 1
        return True

    def close(self) -> None:
        """Undeclare the publishers (the session stays open). Idempotent."""
        pubs = list(self._publishers.values())
        self._publishers.clear()
        for p in pubs:
            try:
                p.undeclare()
            except Exception as exc:
                log.debug("undeclare failed: %s", exc)
