"""Zenoh key layout of seaguide, in one place.

::

    seaguide/tracks/<source>/<track_id>          Track        (prefix configurable)
    seaguide/vessels/<vessel_id>/state           VesselState
    seaguide/vessels/<vessel_id>/plan            Plan
    seaguide/vessels/<vessel_id>/encounters      Encounters
    seaguide/vessels/<vessel_id>/health          Health
    seaguide/vessels/<vessel_id>/status          Status       (queryable)

Chunks and prefixes follow :mod:`guidance_service.identifiers`; the tracks prefix default is the
track table's (:data:`guidance_service.tracks.params.DEFAULT_TRACKS_PREFIX`).
"""

from __future__ import annotations

from guidance_service.identifiers import check_chunk, check_prefix
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX

DEFAULT_VESSELS_PREFIX = "seaguide/vessels"
TELEMETRY_TOPICS = ("state", "plan", "encounters", "health", "status")
#: telemetry topic -> protobuf message name in ``guidance_service.wire.telemetry_pb2``
TELEMETRY_MESSAGES = {
    "state": "VesselState",
    "plan": "Plan",
    "encounters": "Encounters",
    "health": "Health",
    "status": "Status",
}


def track_key(source: str, track_id: str, prefix: str = DEFAULT_TRACKS_PREFIX) -> str:
    """``<prefix>/<source>/<track_id>``, e.g. ``seaguide/tracks/sil/ts1``."""
    return f"{check_prefix(prefix)}/{check_chunk(source, 'track source')}/{check_chunk(track_id, 'track id')}"


def tracks_selector(prefix: str = DEFAULT_TRACKS_PREFIX, source: str | None = None) -> str:
    """Key expression matching every track (``<prefix>/*/*``) or every track of one source."""
    src = "*" if source is None else check_chunk(source, "track source")
    return f"{check_prefix(prefix)}/{src}/*"


def parse_track_key(key: str, prefix: str = DEFAULT_TRACKS_PREFIX) -> tuple[str, str]:
    """``(source, track_id)`` of a track key; ``ValueError`` if ``key`` is not under ``prefix``."""
    head = check_prefix(prefix) + "/"
    key = str(key)
    if not key.startswith(head):
        raise ValueError(f"key {key!r} is not under {prefix!r}")
    parts = key[len(head) :].split("/")
    if len(parts) != 2:
        raise ValueError(f"key {key!r} is not {prefix}/<source>/<track_id>")
    return check_chunk(parts[0], "track source"), check_chunk(parts[1], "track id")


def vessel_key(vessel_id: str, topic: str, prefix: str = DEFAULT_VESSELS_PREFIX) -> str:
    """``<prefix>/<vessel_id>/<topic>``, topic one of :data:`TELEMETRY_TOPICS`."""
    if topic not in TELEMETRY_TOPICS:
        raise ValueError(f"unknown telemetry topic {topic!r} (allowed: {', '.join(TELEMETRY_TOPICS)})")
    return f"{check_prefix(prefix)}/{check_chunk(vessel_id, 'vessel id')}/{topic}"


def vessel_selector(vessel_id: str | None = None, prefix: str = DEFAULT_VESSELS_PREFIX) -> str:
    """Key expression matching all telemetry of one vessel (or of every vessel)."""
    vid = "*" if vessel_id is None else check_chunk(vessel_id, "vessel id")
    return f"{check_prefix(prefix)}/{vid}/*"
