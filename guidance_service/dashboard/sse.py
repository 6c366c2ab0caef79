"""Server-Sent Events of the dashboard: the event format and one client's bounded queue.

Each tick is serialised once and the same bytes are put on every client's queue (at most
:data:`CLIENT_QUEUE_TICKS`). A client first receives ``event: full`` (the whole view model),
then ``event: tick``; a client whose queue is full is marked for a fresh ``full`` instead of the
backlog. A comment line keeps an idle stream alive every 0.5 s.
"""

from __future__ import annotations

import json
import queue
from collections.abc import Callable
from typing import Any, BinaryIO

#: ticks a slow client may have queued before it is resynchronised with a full view
CLIENT_QUEUE_TICKS = 50
KEEP_ALIVE_S = 0.5


def sse_event(event: str, data: bytes) -> bytes:
    """One Server-Sent Event (``data`` is one line of compact JSON)."""
    return b"event: " + event.encode() + b"\ndata: " + data + b"\n\n"


def dumps(view: dict[str, Any]) -> bytes:
    """Compact JSON of a view model (no NaN: the model holds only validated numbers)."""
    return json.dumps(view, separators=(",", ":"), allow_nan=False).encode()


class Client:
    """One event-stream client: its queue of serialised events and whether it must resync."""

    __slots__ = ("queue", "resync")

    def __init__(self) -> None:
        self.queue: queue.Queue[bytes] = queue.Queue(maxsize=CLIENT_QUEUE_TICKS)
        self.resync = False

    def offer(self, event: bytes) -> None:
        """Queue ``event``; when the queue is full, mark the client for a resync instead."""
        try:
            self.queue.put_nowait(event)
        except queue.Full:
            self.resync = True

    def drop_queued(self) -> None:
        """Forget the queued events (before a resync)."""
        while True:
            try:
                self.queue.get_nowait()
            except queue.Empty:
                return


def stream(
    out: BinaryIO,
    client: Client,
    full: bytes,
    resync: Callable[[Client], bytes],
    halted: Callable[[], bool],
) -> None:
    """Write ``full`` then the client's events to ``out`` until ``halted()``; ``resync(client)``
    gives a new full view when the client fell behind. Connection errors end the stream."""
    out.write(b"retry: 1000\n\n" + sse_event("full", full))
    out.flush()
    while not halted():
        if client.resync:
            out.write(sse_event("full", resync(client)))
            out.flush()
            continue
        try:
            event = client.queue.get(timeout=KEEP_ALIVE_S)
        except queue.Empty:
            out.write(b": keep-alive\n\n")
            out.flush()
            continue
        out.write(event)
        out.flush()
