"""NMEA sources (the I/O edge of ``ais-bridge``): UDP, TCP client, serial port, file.

Each source is parsed from a spec (:func:`parse_source`) and run on its own thread, putting
``(line, unix_time_s, monotonic_s)`` on a bounded queue (:class:`LineQueue`: when full the line
is dropped and counted, the reader never blocks):

* ``udp:HOST:PORT`` binds HOST:PORT (port 0: a free port; :attr:`Source.address` is the bound
  one); each datagram may carry several lines.
* ``tcp:HOST:PORT`` connects (a receiver or AIS-catcher serving NMEA over TCP) and reconnects with
  exponential backoff 0.5 s .. 10 s.
* ``serial:DEVICE,BAUD`` reads a serial port with pyserial (``ValueError`` if it is not installed).
* ``file:PATH`` replays a file, ``pace="max"`` (as fast as the queue takes it) or ``"recorded"``
  (a line carrying a tag block ``c:`` UNIX time waits until that time, relative to the first,
  has passed; lines without one go at once). The source ends at the end of the file.
"""

from __future__ import annotations

import collections
import contextlib
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from guidance_service.hostport import split_host_port

KINDS = ("udp", "tcp", "serial", "file")
PACES = ("recorded", "max")
MAX_LINE = 4096


@dataclass(frozen=True, slots=True)
class SourceSpec:
    """A parsed ``--nmea`` value."""

    text: str
    kind: str
    host: str = ""
    port: int = 0
    path: str = ""
    baud: int = 38400


def parse_source(text: str) -> SourceSpec:
    """Parse ``udp:HOST:PORT``, ``tcp:HOST:PORT``, ``serial:DEVICE[,BAUD]`` or ``file:PATH``;
    ``ValueError`` with the reason."""
    kind, sep, rest = str(text).partition(":")
    if not sep or kind not in KINDS or not rest:
        raise ValueError(
            f"NMEA source {text!r} is not udp:HOST:PORT, tcp:HOST:PORT, serial:DEV,BAUD or file:PATH"
        )
    if kind in ("udp", "tcp"):
        host, port = split_host_port(rest, f"NMEA source {text!r}")
        if kind == "tcp" and port == 0:
            raise ValueError(f"NMEA source {text!r}: port 0 cannot be connected to")
        return SourceSpec(text, kind, host=host, port=port)
    if kind == "serial":
        dev, _, baud = rest.partition(",")
        if not baud:
            baud = "38400"
        if not dev or not baud.isdigit() or not 300 <= int(baud) <= 4_000_000:
            raise ValueError(f"NMEA source {text!r}: expected serial:DEVICE,BAUD (baud 300..4000000)")
        return SourceSpec(text, kind, path=dev, baud=int(baud))
    return SourceSpec(text, kind, path=rest)


class LineQueue:
    """Bounded FIFO of ``(line, unix_s, mono_s)``; full: the new line is dropped and counted."""

    def __init__(self, maxlen: int = 100_000) -> None:
        self._q: collections.deque[tuple[bytes, float, float]] = collections.deque()
        self.maxlen = maxlen
        self.dropped = 0
        self._cv = threading.Condition()

    def put(self, line: bytes, unix_s: float, mono_s: float) -> None:
        with self._cv:
            if len(self._q) >= self.maxlen:
                self.dropped += 1
                return
            self._q.append((line, unix_s, mono_s))
            self._cv.notify()

    def get_all(self, timeout_s: float) -> list[tuple[bytes, float, float]]:
        """Everything queued (waiting up to ``timeout_s`` for the first item)."""
        with self._cv:
            if not self._q:
                self._cv.wait(timeout_s)
            out = list(self._q)
            self._q.clear()
            return out

    def __len__(self) -> int:
        return len(self._q)


def _split_lines(buf: bytes, put: Callable[[bytes], None]) -> bytes:
    """Put the complete lines of ``buf``; returns the incomplete tail (bounded)."""
    *lines, tail = buf.split(b"\n")
    for ln in lines:
        ln = ln.strip()
        if ln:
            put(ln)
    if len(tail) > MAX_LINE:
        put(tail)  # a line without end: counted by the core as too_long
        tail = b""
    return tail


class Source:
    """One running source (a daemon thread). ``address`` is the bound/connected ``HOST:PORT``
    (UDP: known once :meth:`start` returns); ``lines``, ``connects``, ``errors``, ``last_error``
    count what it did; ``done`` is set when it has ended (a file at its end, or :meth:`stop`)."""

    def __init__(self, spec: SourceSpec, queue: LineQueue, *, pace: str = "max") -> None:
        if pace not in PACES:
            raise ValueError(f"pace must be one of {', '.join(PACES)}, got {pace!r}")
        self.spec = spec
        self.queue = queue
        self.pace = pace
        self.address = ""
        self.lines = 0
        self.connects = 0
        self.errors = 0
        self.last_error = ""
        self.done = threading.Event()
        self._stop = threading.Event()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None

    def _put(self, line: bytes) -> None:
        self.lines += 1
        self.queue.put(line, time.time(), time.monotonic())

    def start(self) -> None:
        """Open (UDP binds here, so a bad address fails at once: ``OSError``) and start reading."""
        k = self.spec.kind
        if k == "udp":
            family = socket.AF_INET6 if ":" in self.spec.host else socket.AF_INET
            s = socket.socket(family, socket.SOCK_DGRAM)
            s.bind((self.spec.host, self.spec.port))
            s.settimeout(0.2)
            self._sock = s
            host, port = s.getsockname()[:2]
            self.address = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
            target = self._run_udp
        elif k == "tcp":
            self.address = f"{self.spec.host}:{self.spec.port}"
            target = self._run_tcp
        elif k == "serial":
            try:
                import serial  # type: ignore[import-untyped]
            except ImportError:
                raise ValueError(
                    f"NMEA source {self.spec.text!r} needs pyserial (pip install pyserial)"
                ) from None
            self._serial = serial.Serial(self.spec.path, self.spec.baud, timeout=0.2)
            self.address = self.spec.path
            target = self._run_serial
        else:
            if not Path(self.spec.path).is_file():
                raise OSError(f"NMEA source {self.spec.text!r}: no such file")
            self.address = self.spec.path
            target = self._run_file
        self._thread = threading.Thread(target=self._guard(target), name=f"nmea-{k}", daemon=True)
        self._thread.start()

    def _guard(self, target: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                target()
            except Exception as exc:  # a reader never takes the process down
                self.errors += 1
                self.last_error = f"{type(exc).__name__}: {exc}"
            finally:
                self.done.set()

        return run

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop reading and close. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
        ser = getattr(self, "_serial", None)
        if ser is not None:
            with contextlib.suppress(Exception):
                ser.close()

    def _run_udp(self) -> None:
        s = self._sock
        assert s is not None
        while not self._stop.is_set():
            try:
                data = s.recv(65535)
            except TimeoutError:
                continue
            except OSError as exc:
                if self._stop.is_set():
                    return
                self.errors += 1
                self.last_error = str(exc)
                time.sleep(0.05)
                continue
            _split_lines(data + b"\n", self._put)

    def _run_tcp(self) -> None:
        backoff = 0.5
        while not self._stop.is_set():
            try:
                conn = socket.create_connection((self.spec.host, self.spec.port), timeout=2.0)
            except OSError as exc:
                self.errors += 1
                self.last_error = f"connect: {exc}"
                self._stop.wait(backoff)
                backoff = min(10.0, backoff * 2.0)
                continue
            self.connects += 1
            backoff = 0.5
            conn.settimeout(0.2)
            tail = b""
            try:
                while not self._stop.is_set():
                    try:
                        data = conn.recv(65536)
                    except TimeoutError:
                        continue
                    if not data:
                        break
                    tail = _split_lines(tail + data, self._put)
            except OSError as exc:
                self.errors += 1
                self.last_error = f"recv: {exc}"
            finally:
                conn.close()
            self._stop.wait(backoff)

    def _run_serial(self) -> None:
        tail = b""
        while not self._stop.is_set():
            data = self._serial.read(4096)
            if data:
                tail = _split_lines(tail + data, self._put)

    def _run_file(self) -> None:
        first_t: float | None = None
        start_mono = time.monotonic()
        with open(self.spec.path, "rb") as f:
            for raw in f:
                if self._stop.is_set():
                    return
                line = raw.strip()
                if not line:
                    continue
                if self.pace == "recorded":
                    t = tag_block_time_s(line)
                    if t is not None:
                        if first_t is None:
                            first_t = t
                        wait = (t - first_t) - (time.monotonic() - start_mono)
                        if wait > 0 and self._stop.wait(wait):
                            return
                else:
                    while len(self.queue) >= self.queue.maxlen // 2 and not self._stop.is_set():
                        time.sleep(0.001)  # max pace: as fast as the consumer, nothing dropped
                self._put(line)


def tag_block_time_s(line: bytes) -> float | None:
    """The ``c:`` UNIX time (seconds; milliseconds when it has 13+ digits) of a line's NMEA 4.10
    tag block ``\\c:1671533231,s:...*hh\\!AIVDM...``, or None."""
    if not line.startswith(b"\\"):
        return None
    end = line.find(b"\\", 1)
    if end < 0:
        return None
    body = line[1:end].split(b"*", 1)[0]
    for part in body.split(b","):
        if part.startswith(b"c:") and part[2:].isdigit():
            v = int(part[2:])
            return v / 1000.0 if len(part) - 2 >= 13 else float(v)
    return None
