"""Zenoh adapter of the telemetry: publishers under ``seaguide/vessels/<vessel_id>/``, the
``status`` queryable, and the own vessel published as a ``Track``.

Messages are built by the pure builders of :mod:`guidance_service.wire.telemetry`
and put as protobuf binary with encoding ``application/protobuf;seaguide.v1.<Message>``:

=========================================  ==================  ===========================
key                                        message             method
=========================================  ==================  ===========================
``<prefix>/<vessel_id>/state``             ``VesselState``     :meth:`publish_state`
``<prefix>/<vessel_id>/plan``              ``Plan``            :meth:`publish_plan`
``<prefix>/<vessel_id>/encounters``        ``Encounters``      :meth:`publish_encounters`
``<prefix>/<vessel_id>/health``            ``Health``          :meth:`publish_health`
``<prefix>/<vessel_id>/status``            ``Status``          queryable (:meth:`serve_status`)
``<tracks_prefix>/<own_source>/<vessel_id>``  ``Track``         :meth:`publish_own_track`
=========================================  ==================  ===========================

Failure policy: a publish never raises. An encoding error (NaN, wrong message type) or a Zenoh
error (closed session) is counted in ``publish_failures`` with ``last_error`` and the method
returns False. During a router outage Zenoh itself accepts the put and drops it (publishers use
congestion control DROP, so a put never blocks the planning loop): such puts are lost silently;
:attr:`TelemetryPublisher.bus_up` reports the outage from the session's own state.

The own track is put with ``allowed_destination=REMOTE``: the daemon's own track subscriber (same
session) does not receive it; other vessels' daemons do (and filter their own id).

The status provider runs **on a Zenoh thread** for each query: it must only read state that the
planning thread publishes atomically (e.g. the latest prebuilt ``Health`` held in one attribute),
never the planning thread's mutable objects.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from google.protobuf.message import Message

from guidance_service.bus.keys import DEFAULT_VESSELS_PREFIX, track_key, vessel_key
from guidance_service.identifiers import check_chunk
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import encode_message, encode_track
from guidance_service.wire.track_pb2 import Track

log = logging.getLogger(__name__)

PUBLISHED_TOPICS = ("state", "plan", "encounters", "health", "own_track")
_TYPES: dict[str, type[Message]] = {
    "state": pb.VesselState,
    "plan": pb.Plan,
    "encounters": pb.Encounters,
    "health": pb.Health,
    "status": pb.Status,
    "own_track": Track,
}


def session_bus_up(session: Any) -> bool:
    """Whether ``session`` is open and has at least one transport to another Zenoh node (a router
    or a peer it connected to, or a client connected to it). Never raises."""
    try:
        return not session.is_closed() and bool(session.info.transports())
    except Exception:
        return False


class TelemetryPublisher:
    """Puts the telemetry of vessel ``vessel_id`` (module docstring). Never raises on a publish.

    Counters: ``published`` (per topic), ``publish_failures``, ``last_error``,
    ``status_queries``, ``status_failures``.
    """

    def __init__(
        self,
        session: Any,
        vessel_id: str,
        prefix: str = DEFAULT_VESSELS_PREFIX,
        *,
        tracks_prefix: str = DEFAULT_TRACKS_PREFIX,
        own_source: str = "seaguide",
        status_provider: Callable[[], pb.Status] | None = None,
    ) -> None:
        import zenoh

        check_chunk(vessel_id, "vessel id")
        check_chunk(own_source, "own track source")
        self.session = session
        self.vessel_id = vessel_id
        self.prefix = prefix
        self.own_source = own_source
        self.keys: dict[str, str] = {
            t: vessel_key(vessel_id, t, prefix) for t in (*PUBLISHED_TOPICS[:4], "status")
        }
        self.keys["own_track"] = track_key(own_source, vessel_id, tracks_prefix)
        self._encodings = {
            topic: zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(cls.DESCRIPTOR.full_name)
            for topic, cls in _TYPES.items()
        }
        self._drop = zenoh.CongestionControl.DROP
        self._remote = zenoh.Locality.REMOTE
        self._publishers: dict[str, Any] = {}
        self._queryable: Any = None
        self._status_provider: Callable[[], pb.Status] | None = None
        self.published = dict.fromkeys(PUBLISHED_TOPICS, 0)
        self.publish_failures = 0
        self.last_error = ""
        self.status_queries = 0
        self.status_failures = 0
        if status_provider is not None:
            self.serve_status(status_provider)

    # ------------------------------------------------------------------ state of the bus

    @property
    def bus_up(self) -> bool:
        """See :func:`session_bus_up`."""
        return session_bus_up(self.session)

    # ------------------------------------------------------------------ publishing

    def publish_state(self, msg: pb.VesselState) -> bool:
        """Put a ``VesselState`` (``vessel_id`` filled in when empty). False (counted) on failure."""
        return self._publish("state", msg)

    def publish_plan(self, msg: pb.Plan) -> bool:
        """Put a ``Plan``. False (counted) on failure."""
        return self._publish("plan", msg)

    def publish_encounters(self, msg: pb.Encounters) -> bool:
        """Put an ``Encounters``. False (counted) on failure."""
        return self._publish("encounters", msg)

    def publish_health(self, msg: pb.Health) -> bool:
        """Put a ``Health``. False (counted) on failure."""
        return self._publish("health", msg)

    def publish_own_track(self, track: Track) -> bool:
        """Put the own vessel's ``Track`` on ``<tracks_prefix>/<own_source>/<vessel_id>``; its id and
        source are set to ``vessel_id`` and ``own_source``. False (counted) on failure."""
        return self._publish("own_track", track)

    def _publish(self, topic: str, msg: Message) -> bool:
        try:
            if not isinstance(msg, _TYPES[topic]):
                raise TypeError(f"{topic} needs a {_TYPES[topic].DESCRIPTOR.name}, got {type(msg).__name__}")
            if isinstance(msg, Track):
                msg.id = self.vessel_id
                msg.source = self.own_source
                payload = encode_track(msg)
            else:
                if not msg.vessel_id:  # type: ignore[attr-defined]
                    msg.vessel_id = self.vessel_id  # type: ignore[attr-defined]
                payload = encode_message(msg)
            publisher = self._publishers.get(topic)
            if publisher is None:
                publisher = self._declare(topic)
            publisher.put(payload)
        except Exception as exc:
            self._failed(f"{topic}: {type(exc).__name__}: {exc}")
            return False
        self.published[topic] += 1
        return True

    def _declare(self, topic: str) -> Any:
        kwargs: dict[str, Any] = {"encoding": self._encodings[topic], "congestion_control": self._drop}
        if topic == "own_track":
            kwargs["allowed_destination"] = self._remote
        publisher = self.session.declare_publisher(self.keys[topic], **kwargs)
        self._publishers[topic] = publisher
        return publisher

    def _failed(self, error: str) -> None:
        self.publish_failures += 1
        self.last_error = error
        if self.publish_failures == 1 or self.publish_failures % 100 == 0:
            log.warning(
                "telemetry put failed (%d so far): %s",
                self.publish_failures,
                error,
                extra={"vessel_id": self.vessel_id},
            )

    # ------------------------------------------------------------------ status queryable

    def serve_status(self, provider: Callable[[], pb.Status]) -> bool:
        """Declare the ``status`` queryable answering ``provider()`` (module docstring: it runs on
        a Zenoh thread). Returns False (counted) if the queryable cannot be declared."""
        self._status_provider = provider
        if self._queryable is not None:
            return True
        try:
            self._queryable = self.session.declare_queryable(self.keys["status"], self._on_query)
        except Exception as exc:
            self._failed(f"status queryable: {type(exc).__name__}: {exc}")
            return False
        return True

    def _on_query(self, query: Any) -> None:
        self.status_queries += 1
        try:
            provider = self._status_provider
            if provider is None:
                raise RuntimeError("no status provider")
            msg = provider()
            if not isinstance(msg, pb.Status):
                raise TypeError(f"status provider returned {type(msg).__name__}, not Status")
            if not msg.vessel_id:
                msg.vessel_id = self.vessel_id
            query.reply(self.keys["status"], encode_message(msg), encoding=self._encodings["status"])
        except Exception as exc:  # never raise into Zenoh's thread
            self.status_failures += 1
            self.last_error = f"status: {type(exc).__name__}: {exc}"
            try:
                query.reply_err(f"status unavailable: {type(exc).__name__}: {exc}")
            except Exception as reply_exc:
                log.debug("status reply_err failed: %s", reply_exc)

    # ------------------------------------------------------------------ shutdown

    def close(self) -> None:
        """Undeclare the publishers and the queryable (the session stays open). Idempotent."""
        objects = [*self._publishers.values()]
        if self._queryable is not None:
            objects.append(self._queryable)
        self._publishers.clear()
        self._queryable = None
        for obj in objects:
            try:
                obj.undeclare()
            except Exception as exc:  # already closed session
                log.debug("undeclare failed: %s", exc)
