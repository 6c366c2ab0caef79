"""Zenoh adapter of the track table: subscribe to ``<prefix>/**`` and queue raw samples.

The Zenoh callback only hands ``(payload, encoding, key, receive time)`` to a bounded
:class:`IngestQueue`, which is fair under a flood (nothing is decoded there):

* **latest wins per key**: a sample on a key that already has one queued replaces it in place
  (its turn kept), counted ``superseded`` - the table would only have replaced the older report;
* **round robin over sources** (the key's second-to-last chunk): :meth:`IngestQueue.drain` takes
  one sample of each source with samples queued in turn, oldest key first within a source, so a
  source flooding thousands of keys delays another source's tracks by at most one sample each;
* **the flooder pays when full** (by count or by payload bytes): the oldest sample of the source
  holding the most is dropped, counted ``queue_overflow``; larger than
  :data:`~guidance_service.wire.codec.MAX_PAYLOAD_BYTES`: counted ``too_large``, not queued.

The planning thread drains at most ``max_items`` samples (and ``time_budget_s`` of CPU) per step
through :func:`~guidance_service.wire.reports.read_report` into the
:class:`~guidance_service.tracks.table.TrackTable`; the losses before the table are forwarded to
its counters at each drain. ``clock`` (receive time, default ``time.monotonic``) feeds link
health only. Design notes: ``docs/links.md``.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from typing import Any

from guidance_service.identifiers import check_prefix
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX
from guidance_service.tracks.table import TrackTable
from guidance_service.wire.codec import MAX_PAYLOAD_BYTES
from guidance_service.wire.reports import read_report

QueueItem = tuple[bytes, str, str, float]


class IngestQueue:
    """Bounded, thread-safe, fair hand-over of raw samples from Zenoh threads to the planning
    thread (module docstring).

    :meth:`push` may be called from any thread; :meth:`drain` from the one thread that owns the
    table. Counters: ``pushed``, ``superseded``, ``dropped_overflow``, ``dropped_too_large``,
    ``drained``.
    """

    def __init__(self, maxlen: int = 20000, max_bytes: int | None = None) -> None:
        if isinstance(maxlen, bool) or not isinstance(maxlen, int) or maxlen < 1:
            raise ValueError(f"maxlen must be a positive integer, got {maxlen!r}")
        if max_bytes is not None and (not isinstance(max_bytes, int) or max_bytes < MAX_PAYLOAD_BYTES):
            raise ValueError(f"max_bytes must be an integer >= {MAX_PAYLOAD_BYTES}, got {max_bytes!r}")
        self.maxlen = maxlen
        #: bound on the queued payload bytes (None: by count only)
        self.max_bytes = max_bytes
        self.queued_bytes = 0
        #: source -> key -> its latest sample, oldest key first
        self._by_source: dict[str, OrderedDict[str, QueueItem]] = {}
        #: the sources with samples queued, in drain order (round robin)
        self._turn: deque[str] = deque()
        self._n = 0
        self._lock = threading.Lock()
        self.pushed = 0
        self.superseded = 0
        self.dropped_overflow = 0
        self.dropped_too_large = 0
        self.drained = 0
        #: samples pushed per track source (the key's second-to-last chunk)
        self.pushed_by_source: dict[str, int] = {}
        #: samples superseded (latest wins) per track source
        self.superseded_by_source: dict[str, int] = {}
        #: receive time of the newest pushed sample (None before the first)
        self.last_received_s: float | None = None
        self._forwarded_overflow = 0
        self._forwarded_too_large = 0
        self._forwarded_superseded = 0

    def __len__(self) -> int:
        return self._n

    def queued_by_source(self) -> dict[str, int]:
        """Samples queued now, per source."""
        with self._lock:
            return {src: len(q) for src, q in self._by_source.items()}

    def push(self, payload: bytes, encoding: str, key: str, received_s: float) -> None:
        """Queue one sample (latest wins on its key); when full, drop the oldest sample of the source
        holding the most (counted). Never blocks long."""
        with self._lock:
            self.pushed += 1
            self.last_received_s = received_s
            parts = key.rsplit("/", 2)
            src = parts[1] if len(parts) == 3 else ""
            if src:
                self.pushed_by_source[src] = self.pushed_by_source.get(src, 0) + 1
            size = len(payload)
            if size > MAX_PAYLOAD_BYTES:
                self.dropped_too_large += 1
                return
            item = (payload, encoding, key, received_s)
            q = self._by_source.get(src)
            old = q.get(key) if q is not None else None
            if q is not None and old is not None:
                self.superseded += 1
                self.superseded_by_source[src] = self.superseded_by_source.get(src, 0) + 1
                grown = self.queued_bytes + size - len(old[0])
                if self.max_bytes is None or grown <= self.max_bytes:
                    q[key] = item  # in place: the key keeps its turn
                    self.queued_bytes = grown
                    return
                self._remove(src, key)  # larger than the room left: queued again as new
            while self._n and (
                self._n >= self.maxlen
                or (self.max_bytes is not None and self.queued_bytes + size > self.max_bytes)
            ):
                self._drop_one(src)
            q = self._by_source.get(src)
            if q is None:
                q = self._by_source[src] = OrderedDict()
                self._turn.append(src)
            q[key] = item
            self._n += 1
            self.queued_bytes += size

    def _remove(self, src: str, key: str) -> None:
        q = self._by_source[src]
        self.queued_bytes -= len(q.pop(key)[0])
        self._n -= 1
        if not q:
            del self._by_source[src]
            self._turn.remove(src)

    def _drop_one(self, pushing: str) -> None:
        """Drop the oldest sample of the source holding the most (the pushing one when it holds
        at least its fair share: a flood is then O(1) a sample)."""
        q = self._by_source.get(pushing)
        if q is not None and len(q) * len(self._by_source) >= self._n:
            victim = pushing
        else:
            victim = max(self._by_source, key=lambda s: len(self._by_source[s]))
        vq = self._by_source[victim]
        self._remove(victim, next(iter(vq)))
        self.dropped_overflow += 1

    def drain(
        self,
        table: TrackTable,
        now_s: float,
        max_items: int = 1000,
        *,
        time_budget_s: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> int:
        """Read (:func:`~guidance_service.wire.reports.read_report`) and ingest up to ``max_items``
        queued samples into ``table`` at ``now_s``, one source after the other (round robin, the
        oldest key of each first); stop early once ``time_budget_s`` of ``clock`` has passed.
        Returns how many were ingested."""
        with self._lock:
            overflow = self.dropped_overflow - self._forwarded_overflow
            too_large = self.dropped_too_large - self._forwarded_too_large
            superseded = self.superseded - self._forwarded_superseded
            self._forwarded_overflow = self.dropped_overflow
            self._forwarded_too_large = self.dropped_too_large
            self._forwarded_superseded = self.superseded
        if overflow:
            table.count_rejection("queue_overflow", now_s, n=overflow, detail=f"queue full ({self.maxlen})")
        if too_large:
            table.count_rejection("too_large", now_s, n=too_large, detail=f"> {MAX_PAYLOAD_BYTES} bytes")
        if superseded:
            table.count_rejection("superseded", now_s, n=superseded, detail="a newer sample on its key")
        turn = self._turn
        by_source = self._by_source
        lock = self._lock
        ingest = table.ingest
        deadline = None if time_budget_s is None else clock() + time_budget_s
        n = 0
        while n < max_items:
            with lock:
                if not turn:
                    break
                src = turn[0]
                q = by_source[src]
                _key, (payload, encoding, key, _received) = q.popitem(last=False)
                if q:
                    turn.rotate(-1)
                else:
                    turn.popleft()
                    del by_source[src]
                self._n -= 1
                self.queued_bytes -= len(payload)
            ingest(read_report(payload, encoding), now_s, key)
            n += 1
            if deadline is not None and (n & 15) == 0 and clock() >= deadline:
                break
        self.drained += n
        return n


class TrackSubscriber:
    """Subscribes ``session`` to ``<prefix>/**`` and feeds an :class:`IngestQueue` (module docstring).

    ``table_queue`` is the queue to fill (a new one of ``maxlen`` when None). Delete samples are
    ignored (counted in ``ignored_deletes``); a failing callback is counted in ``callback_errors``
    and never propagates into Zenoh. Call :meth:`drain` from the planning thread and
    :meth:`close` at shutdown.
    """

    def __init__(
        self,
        session: Any,
        table_queue: IngestQueue | None = None,
        prefix: str = DEFAULT_TRACKS_PREFIX,
        *,
        maxlen: int = 20000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        import zenoh

        check_prefix(prefix, "tracks prefix")
        self.prefix = prefix
        self.queue = table_queue if table_queue is not None else IngestQueue(maxlen)
        self._clock = clock
        self._put_kind = zenoh.SampleKind.PUT
        self.ignored_deletes = 0
        self.callback_errors = 0
        self.last_error = ""
        self.selector = f"{prefix}/**"
        self._subscriber = session.declare_subscriber(self.selector, self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        try:
            if sample.kind != self._put_kind:
                self.ignored_deletes += 1
                return
            self.queue.push(
                sample.payload.to_bytes(), str(sample.encoding), str(sample.key_expr), self._clock()
            )
        except Exception as exc:  # never raise into Zenoh's thread
            self.callback_errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"

    def drain(
        self,
        table: TrackTable,
        now_s: float,
        max_items: int = 1000,
        *,
        time_budget_s: float | None = None,
    ) -> int:
        """:meth:`IngestQueue.drain` of this subscriber's queue."""
        return self.queue.drain(table, now_s, max_items, time_budget_s=time_budget_s)

    def last_sample_age_s(self) -> float | None:
        """Seconds (on ``clock``) since the newest sample arrived; None before the first."""
        last = self.queue.last_received_s
        return None if last is None else max(0.0, self._clock() - last)

    def close(self) -> None:
        """Undeclare the subscription (idempotent; the session stays open)."""
        sub, self._subscriber = self._subscriber, None
        if sub is not None:
            try:
                sub.undeclare()
            except Exception as exc:  # session already closed
                self.last_error = f"undeclare: {type(exc).__name__}: {exc}"
