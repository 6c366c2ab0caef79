"""Record Zenoh samples to an MCAP file with their protobuf schemas embedded (Foxglove opens it).

:class:`McapRecorder` writes one channel per Zenoh key, schema = the protobuf message of the key
(:func:`message_class_for_key`: ``Track`` under the tracks prefix, the telemetry messages under
``<vessels prefix>/<id>/<topic>``), message encoding ``protobuf``, log time = receive time (UNIX
ns). Samples on other keys, or that do not parse as their message, are counted (``skipped``),
not written. :class:`ZenohRecorder` subscribes a session to key expressions and records every
sample, the session's own puts included (Zenoh delivers them to the session's subscribers,
except puts restricted to remote destinations such as the daemon's own Track), and the daemon's
planner calls on a ``json`` channel (:meth:`McapRecorder.write_json`).
Thread-safe: Zenoh calls back from its own threads.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from typing import Any

from google.protobuf.message import Message

from guidance_service.bus.keys import DEFAULT_VESSELS_PREFIX, TELEMETRY_MESSAGES
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX
from guidance_service.wire import telemetry_pb2
from guidance_service.wire.track_pb2 import Track

PROFILE = "seaguide"


def message_class_for_key(
    key: str, tracks_prefix: str = DEFAULT_TRACKS_PREFIX, vessels_prefix: str = DEFAULT_VESSELS_PREFIX
) -> type[Message] | None:
    """The protobuf message class carried on ``key``, or None for a key of no known message."""
    key = str(key)
    if key.startswith(tracks_prefix + "/") and key.count("/") == tracks_prefix.count("/") + 2:
        return Track
    if key.startswith(vessels_prefix + "/"):
        parts = key[len(vessels_prefix) + 1 :].split("/")
        if len(parts) == 2 and parts[1] in TELEMETRY_MESSAGES:
            return getattr(telemetry_pb2, TELEMETRY_MESSAGES[parts[1]])
    return None


class McapRecorder:
    """An MCAP file being written (:meth:`close` finishes it: summary, indexes)."""

    def __init__(
        self,
        path: str,
        *,
        tracks_prefix: str = DEFAULT_TRACKS_PREFIX,
        vessels_prefix: str = DEFAULT_VESSELS_PREFIX,
        metadata: dict[str, dict[str, str]] | None = None,
    ) -> None:
        from mcap.writer import Writer
        from mcap_protobuf.writer import _library_identifier

        self.path = path
        self.tracks_prefix = tracks_prefix
        self.vessels_prefix = vessels_prefix
        self._file = open(path, "wb")  # noqa: SIM115 - closed by close()
        self._writer = Writer(self._file)
        self._writer.start(profile=PROFILE, library=_library_identifier())
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, data)
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.written = 0
        self.skipped = 0
        self.closed = False

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record (e.g. the effective configuration)."""
        with self._lock:
            if not self.closed:
                self._writer.add_metadata(name, data)

    def write(self, key: str, payload: bytes, log_time_ns: int | None = None) -> bool:
        """Record one sample; False (counted in ``skipped``) for an unknown key, an unparsable payload,
        or a closed recorder."""
        cls = message_class_for_key(key, self.tracks_prefix, self.vessels_prefix)
        if cls is None:
            self.skipped += 1
            return False
        try:
            cls.FromString(payload)
        except Exception:
            self.skipped += 1
            return False
        t = time.time_ns() if log_time_ns is None else log_time_ns
        with self._lock:
            if self.closed:
                self.skipped += 1
                return False
            channel = self._channels.get(key)
            if channel is None:
                channel = self._register(key, cls)
            seq = self._seq.get(channel, 0)
            self._seq[channel] = seq + 1
            self._writer.add_message(channel, log_time=t, data=payload, publish_time=t, sequence=seq)
            self.written += 1
        return True

    def write_json(
        self,
        topic: str,
        schema_name: str,
        json_schema: dict[str, Any],
        data: bytes,
        log_time_ns: int | None = None,
    ) -> bool:
        """Record one JSON message on a ``json`` channel of ``topic`` (its JSON Schema registered once
        under ``schema_name``); False (counted in ``skipped``) when closed."""
        t = time.time_ns() if log_time_ns is None else log_time_ns
        with self._lock:
            if self.closed:
                self.skipped += 1
                return False
            channel = self._channels.get(topic)
            if channel is None:
                channel = self._register_json(topic, schema_name, json_schema)
            seq = self._seq.get(channel, 0)
            self._seq[channel] = seq + 1
            self._writer.add_message(channel, log_time=t, data=data, publish_time=t, sequence=seq)
            self.written += 1
        return True

    def _register_json(self, topic: str, schema_name: str, json_schema: dict[str, Any]) -> int:
        import json

        from mcap.well_known import MessageEncoding, SchemaEncoding

        schema = self._schemas.get(schema_name)
        if schema is None:
            data = json.dumps(json_schema).encode()
            schema = self._writer.register_schema(
                name=schema_name, encoding=SchemaEncoding.JSONSchema, data=data
            )
            self._schemas[schema_name] = schema
        channel = self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.JSON, schema_id=schema
        )
        self._channels[topic] = channel
        return channel

    def _register(self, key: str, cls: type[Message]) -> int:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap_protobuf.schema import build_file_descriptor_set

        name = cls.DESCRIPTOR.full_name
        schema = self._schemas.get(name)
        if schema is None:
            data = build_file_descriptor_set(cls).SerializeToString()
            schema = self._writer.register_schema(name=name, encoding=SchemaEncoding.Protobuf, data=data)
            self._schemas[name] = schema
        channel = self._writer.register_channel(
            topic=key, message_encoding=MessageEncoding.Protobuf, schema_id=schema
        )
        self._channels[key] = channel
        return channel

    def close(self) -> None:
        """Finish the file (idempotent)."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()


class ZenohRecorder:
    """Subscribes ``session`` to ``selectors`` and writes every sample to ``recorder``."""

    def __init__(
        self, session: Any, recorder: McapRecorder, selectors: Sequence[str], planner_calls_topic: str = ""
    ) -> None:
        self.recorder = recorder
        self.planner_calls_topic = planner_calls_topic
        self._subs = [session.declare_subscriber(sel, self._on_sample) for sel in selectors]

    def record_planner_call(self, call: Any) -> bool:
        """Record one :class:`~guidance_service.guidance.calls.PlannerCall` on
        :attr:`planner_calls_topic` (:mod:`guidance_service.recording.planner_calls`); False
        (counted in ``skipped``) when there is no such topic or the call does not encode."""
        from guidance_service.recording import planner_calls

        if not self.planner_calls_topic:
            self.recorder.skipped += 1
            return False
        try:
            data = planner_calls.to_json(call)
        except ValueError:
            self.recorder.skipped += 1
            return False
        topic = self.planner_calls_topic
        return self.recorder.write_json(topic, planner_calls.SCHEMA_NAME, planner_calls.JSON_SCHEMA, data)

    def _on_sample(self, sample: Any) -> None:
        try:
            self.recorder.write(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:  # never raise into Zenoh's thread
            self.recorder.skipped += 1

    def close(self) -> None:
        """Undeclare the subscribers, then finish the file."""
        for s in self._subs:
            with contextlib.suppress(Exception):  # already closed session
                s.undeclare()
        self._subs = []
        self.recorder.close()


def record_daemon(session: Any, cfg: Any, config_json: str, version: str) -> ZenohRecorder:
    """The daemon's recording (``logging.mcap_file``): its tracks in and its telemetry out, with the
    effective configuration as the metadata record ``config`` (``{"json": ...}``, what
    :mod:`guidance_service.recording.replay` reads back), and every planner call
    (:meth:`ZenohRecorder.record_planner_call`) on ``<vessels prefix>/<vessel_id>/planner_calls``."""
    from guidance_service.bus.keys import tracks_selector, vessel_selector

    rec = McapRecorder(
        cfg.logging.mcap_file,
        tracks_prefix=cfg.tracks.key_prefix,
        vessels_prefix=cfg.telemetry.key_prefix,
        metadata={
            "config": {"json": config_json},
            "seaguide": {"program": "guidance-service", "version": version, "vessel_id": cfg.vessel_id},
        },
    )
    selectors = [
        tracks_selector(cfg.tracks.key_prefix),
        vessel_selector(cfg.vessel_id, cfg.telemetry.key_prefix),
    ]
    from guidance_service.recording.planner_calls import TOPIC

    return ZenohRecorder(session, rec, selectors, f"{cfg.telemetry.key_prefix}/{cfg.vessel_id}/{TOPIC}")
