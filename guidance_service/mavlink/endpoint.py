"""MAVLink endpoints shared by every MAVLink process (``guidance-service``, ``sil-vessel``):
open, raw receive and parse, send; the raw-frame signing policy of :mod:`.signing` on both ends.

Each connection string is one :class:`MavlinkEndpoint` wrapping
``mavutil.mavlink_connection(url, source_system, source_component)``. Incoming bytes are read raw
from the connection's socket and parsed by a separate parser without a signing key; signatures
are checked by :class:`~guidance_service.mavlink.signing.SignatureVerifier` on the raw frame
before the frame is accepted. Outgoing frames are packed and signed by the connection's ``mav``.
Rejections are counted (:attr:`LinkCounters.signature`).

Connection strings (:func:`check_connection_string`): ``udpin:HOST:PORT`` (listen),
``udpout:HOST:PORT`` (send to HOST:PORT), ``udp:HOST:PORT`` (= udpin), ``udpbcast:HOST:PORT``,
``tcpin:HOST:PORT`` (accept one client at a time), ``tcp:HOST:PORT`` (connect) and serial devices
(``/dev/ttyUSB0``, ``/dev/ttyACM0,115200``, ``COM3``).

UDP: SO_RCVBUF is enlarged (the granted size in :attr:`MavlinkEndpoint.rcvbuf_bytes`); the parser
is reset per datagram. A ``udpout`` socket is connected to its peer (so the kernel binds it to the
address that reaches the peer, never 0.0.0.0) and a datagram from any other address is dropped
(``foreign_peer``). A ``udpin`` endpoint sends to every peer from which it has accepted a frame
within ``peer_timeout_s``, at most ``max_peers`` of them: a new peer beyond that is refused
(``peer_cap``) unless its frame was signed and an unsigned-only peer can be dropped for it.
``pymavlink.mavutil`` is imported when
the first endpoint is opened. With signing, the endpoints of one process share one
:class:`~guidance_service.mavlink.signing.SignatureVerifier` (one replay state, as ArduPilot).
"""

from __future__ import annotations

import contextlib
import errno
import math
import re
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from guidance_service.mavlink.dialect import mavlink, message_id
from guidance_service.mavlink.signing import SignatureVerifier, signing_timestamp_now

_MAX_READS_PER_POLL = 64

#: schemes of network connection strings (``SCHEME:HOST:PORT``)
NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcpin", "tcp")
_HOST_PORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>[0-9]{1,5})$")
_SERIAL_WINDOWS = re.compile(r"COM[0-9]+")


def check_connection_string(url: str) -> str:
    """Validate one pymavlink connection string (module docstring); returns it or raises ``ValueError``."""
    if not isinstance(url, str) or not url:
        raise ValueError("expected a non-empty connection string")
    scheme, sep, rest = url.partition(":")
    if sep and scheme in NET_SCHEMES:
        m = _HOST_PORT.match(rest)
        if m is None:
            raise ValueError(f"{url!r}: expected {scheme}:HOST:PORT")
        if not 1 <= int(m.group("port")) <= 65535:
            raise ValueError(f"{url!r}: port must be in [1, 65535]")
        return url
    device, _, baud = url.partition(",")
    if device.startswith("/dev/") or _SERIAL_WINDOWS.fullmatch(device):
        if baud and not (baud.isdigit() and 50 <= int(baud) <= 20_000_000):
            raise ValueError(f"{url!r}: bad baud rate {baud!r}")
        return url
    raise ValueError(
        f"{url!r}: unknown connection string (use {', '.join(s + ':' for s in NET_SCHEMES)} HOST:PORT "
        "or a serial device such as /dev/ttyACM0,115200)"
    )


@dataclass(slots=True)
class LinkCounters:
    """Per-endpoint receive and send counters (``sil-vessel`` reports them as NAMED_VALUE_INT)."""

    frames: int = 0
    bad_data: int = 0
    signature: int = 0
    unknown: int = 0
    bytes_in: int = 0
    frames_out: int = 0
    recv_errors: int = 0
    send_errors: int = 0
    foreign_peer: int = 0
    peer_cap: int = 0
    peers_expired: int = 0
    last_error: str = ""


@dataclass(slots=True)
class Received:
    """A decoded, accepted message and the endpoint index it arrived on. ``trusted`` is False
    for a frame accepted unsigned while signing is on (the allow-list): it must not change state."""

    link: int
    msg: Any
    trusted: bool = True


#: udpin peers kept at most, and the silence after which one is forgotten
DEFAULT_MAX_PEERS = 8
#: most bytes of whole frames :meth:`MavlinkEndpoint.send_batch` puts in one write (one UDP
#: datagram; a MAVLink 2 frame is at most 280 bytes)
BATCH_MAX_BYTES = 1400
DEFAULT_PEER_TIMEOUT_S = 10.0


def _new_parser(system_id: int, component_id: int) -> Any:
    p = mavlink.MAVLink(None, system_id, component_id)
    p.robust_parsing = True
    return p


def _reset_parser(p: Any) -> None:
    p.buf = bytearray()
    p.buf_index = 0
    p.expected_length = mavlink.HEADER_LEN_V1 + 2


def enlarge_receive_buffer(sock: socket.socket, size_bytes: int) -> int:
    """Ask for ``size_bytes`` of SO_RCVBUF (FORCE first: needs CAP_NET_ADMIN); returns the size granted."""
    for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, size_bytes)
            break
        except OSError:
            continue
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def probe_udp_port(host_port: str) -> None:
    """``OSError`` if ``HOST:PORT`` is already bound by anyone.

    pymavlink binds ``udpin`` sockets with SO_REUSEADDR, with which Linux lets a second process
    bind the same UDP port silently (and steal its datagrams); a probe bind without it fails.
    """
    host, _, port = host_port.rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            raise OSError(exc.errno, f"udp {host_port}: {exc.strerror}") from None


@dataclass(slots=True)
class MavlinkEndpoint:
    """One MAVLink endpoint (a pymavlink connection) with our own parser and signing policy."""

    index: int
    url: str
    conn: Any
    parser: Any
    verifier: SignatureVerifier | None
    counters: LinkCounters = field(default_factory=LinkCounters)
    rcvbuf_bytes: int = 0
    kind: str = "other"
    max_peers: int = DEFAULT_MAX_PEERS
    peer_timeout_s: float = DEFAULT_PEER_TIMEOUT_S
    peer: tuple[str, int] | None = None
    """The one address a ``udpout`` endpoint accepts datagrams from."""
    _trusted_peers: set[Any] = field(default_factory=set)

    @classmethod
    def open(
        cls,
        index: int,
        url: str,
        system_id: int,
        component_id: int,
        signing_key: bytes | None = None,
        allow_unsigned_ids: frozenset[int] = frozenset(),
        udp_rcvbuf_bytes: int = 4 * 1024 * 1024,
        *,
        verifier: SignatureVerifier | None = None,
        max_peers: int = DEFAULT_MAX_PEERS,
        peer_timeout_s: float = DEFAULT_PEER_TIMEOUT_S,
    ) -> MavlinkEndpoint:
        """Open ``url`` with pymavlink (MAVLink 2, ardupilotmega); ``OSError``/``ValueError`` on failure.

        ``verifier``: the process's shared signature verifier (a new one from ``signing_key``
        when None)."""
        from pymavlink import mavutil

        kwargs: dict[str, Any] = {"source_system": system_id, "source_component": component_id}
        if url.startswith(("udpin:", "udp:")):
            probe_udp_port(url.split(":", 1)[1])
        conn = mavutil.mavlink_connection(url, dialect="ardupilotmega", **kwargs)
        kind = "other"
        rcvbuf = 0
        peer = None
        if isinstance(conn, mavutil.mavudp):
            kind = "udp"
            rcvbuf = enlarge_receive_buffer(conn.port, udp_rcvbuf_bytes)
            if not conn.udp_server and not conn.broadcast:
                peer = _connect_udpout(conn)
        elif isinstance(conn, mavutil.mavtcpin):
            kind = "tcpin"
        if signing_key is not None:
            now_ts = signing_timestamp_now(time.time())
            if verifier is None:
                verifier = SignatureVerifier(signing_key, allow_unsigned_ids, now_ts)
            conn.setup_signing(
                signing_key, sign_outgoing=True, initial_timestamp=now_ts, link_id=index & 0xFF
            )
        else:
            verifier = None
        return cls(
            index, url, conn, _new_parser(system_id, component_id), verifier, rcvbuf_bytes=rcvbuf,
            kind=kind, max_peers=max_peers, peer_timeout_s=peer_timeout_s, peer=peer,
        )  # fmt: skip

    # ---- receive ------------------------------------------------------------------------
    def _accept(self, m: Any, out: list[Received]) -> bool:
        """Append ``m`` when it passes; True when it was accepted *trusted*."""
        c = self.counters
        if isinstance(m, mavlink.MAVLink_bad_data):
            c.bad_data += 1
            return False
        trusted = True
        if self.verifier is not None:
            verdict = self.verifier.check(
                m.get_msgbuf(),
                m.get_msgId(),
                m.get_srcSystem(),
                m.get_srcComponent(),
                signing_timestamp_now(time.time()),
            )
            if verdict not in (SignatureVerifier.ACCEPT, SignatureVerifier.ACCEPT_UNSIGNED):
                c.signature += 1
                return False
            trusted = verdict == SignatureVerifier.ACCEPT
        if isinstance(m, mavlink.MAVLink_unknown):
            c.unknown += 1
            return False
        c.frames += 1
        out.append(Received(self.index, m, trusted))
        return trusted

    def _parse(self, data: bytes, out: list[Received]) -> bool:
        """Parse and accept the frames of ``data``; True when one was accepted trusted."""
        self.counters.bytes_in += len(data)
        try:
            msgs = self.parser.parse_buffer(data)
        except Exception as exc:  # a pymavlink decode error: the datagram is bad data
            self.counters.bad_data += 1
            self.counters.last_error = f"parse: {type(exc).__name__}: {exc}"
            _reset_parser(self.parser)
            return False
        accepted = False
        if msgs:
            for m in msgs:
                accepted |= self._accept(m, out)
        return accepted

    def parse_datagram(self, data: bytes, out: list[Received]) -> bool:
        """Parse one datagram as the UDP path does (parser reset after it); for tests and fuzzing."""
        accepted = self._parse(data, out)
        _reset_parser(self.parser)
        return accepted

    def poll(self, out: list[Received]) -> None:
        """Read everything available without blocking; append accepted messages to ``out``.

        A read error (connection reset, device gone) is counted in ``recv_errors``, not raised.
        """
        try:
            self._poll(out)
        except OSError as exc:
            self.counters.recv_errors += 1
            self.counters.last_error = f"recv: {exc}"
            _reset_parser(self.parser)

    def _poll(self, out: list[Received]) -> None:
        if self.kind == "udp":
            self._poll_udp(out)
        elif self.kind == "tcpin":
            self._poll_tcpin(out)
        else:
            for _ in range(_MAX_READS_PER_POLL):
                data = self.conn.recv(65536)
                if not data:
                    return
                if isinstance(data, str):
                    data = data.encode("latin-1")
                self._parse(data, out)

    def _poll_udp(self, out: list[Received]) -> None:
        conn = self.conn
        sock = conn.port
        for _ in range(_MAX_READS_PER_POLL):
            try:
                data, addr = sock.recvfrom(65535)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                    return
                raise
            if self.peer is not None and addr[:2] != self.peer:
                self.counters.foreign_peer += 1
                continue
            if conn.udp_server:
                self._udpin_datagram(conn, data, addr, out)
                continue
            self._parse(data, out)
            _reset_parser(self.parser)

    def _udpin_datagram(self, conn: Any, data: bytes, addr: Any, out: list[Received]) -> None:
        """A udpin datagram; its sender becomes (or stays) a peer when a frame of it is accepted.

        At ``max_peers``, a new sender is not added (``peer_cap``; its frames are still handled)
        unless its frame is trusted and an untrusted peer can be forgotten to make room."""
        now = time.monotonic()
        self.expire_peers(now)
        n_before = len(out)
        trusted = self._parse(data, out)
        _reset_parser(self.parser)
        if len(out) == n_before:
            return
        if addr not in conn.clients and len(conn.clients) >= self.max_peers:
            untrusted = [a for a in conn.clients if a not in self._trusted_peers]
            if not (trusted and untrusted):
                self.counters.peer_cap += 1
                return
            oldest = min(untrusted, key=lambda a: conn.clients_last_alive.get(a, -math.inf))
            conn.clients.discard(oldest)
            conn.clients_last_alive.pop(oldest, None)
        conn.clients.add(addr)
        conn.clients_last_alive[addr] = now
        if trusted:
            self._trusted_peers.add(addr)

    def expire_peers(self, now_s: float) -> int:
        """Forget udpin peers silent (no trusted frame) for over ``peer_timeout_s``; how many."""
        conn = self.conn
        alive = conn.clients_last_alive
        gone = [a for a in conn.clients if now_s - alive.get(a, -math.inf) > self.peer_timeout_s]
        for a in gone:
            conn.clients.discard(a)
            alive.pop(a, None)
            self._trusted_peers.discard(a)
        self.counters.peers_expired += len(gone)
        return len(gone)

    def _poll_tcpin(self, out: list[Received]) -> None:
        conn = self.conn
        if conn.port is None:
            try:
                port, _addr = conn.listen.accept()
            except OSError:
                return
            port.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            port.setblocking(False)
            conn.port = port
            conn.fd = port.fileno()
            _reset_parser(self.parser)
        for _ in range(_MAX_READS_PER_POLL):
            try:
                data = conn.port.recv(65536)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:  # EOF or error: drop the client, listen again
                conn.port.close()
                conn.port = None
                conn.fd = conn.listen.fileno()
                _reset_parser(self.parser)
                return
            self._parse(data, out)

    # ---- send ---------------------------------------------------------------------------
    @property
    def has_peer(self) -> bool:
        """Whether a send can reach anyone (not so for a udpin without peers or a tcpin without client)."""
        conn = self.conn
        if self.kind == "udp":
            return (not conn.udp_server) or bool(conn.clients)
        if self.kind == "tcpin":
            return conn.port is not None
        return True

    def send(self, msg: Any) -> None:
        """Pack (and sign, when signing is on) ``msg`` with this link's sequence and write it.

        A write error (peer gone, serial unplugged) is counted in ``send_errors``, not raised.
        """
        buf = msg.pack(self.conn.mav)
        try:
            self.conn.write(buf)
        except OSError as exc:
            self.counters.send_errors += 1
            self.counters.last_error = f"send: {exc}"
            return
        self.counters.frames_out += 1

    def send_batch(self, msgs: Sequence[Any]) -> list[tuple[Any, Exception]]:
        """Pack ``msgs`` in order as :meth:`send` does (same sequence numbers, same bytes) and
        write them in as few writes of whole frames as fit :data:`BATCH_MAX_BYTES` (one datagram
        each on UDP: one wake-up of the peer instead of one per frame). A message that does not
        pack is left out and returned with its error; a write error is counted as in :meth:`send`."""
        mav = self.conn.mav
        failed: list[tuple[Any, Exception]] = []
        chunk: list[bytes] = []
        size = 0
        for m in msgs:
            try:
                buf = m.pack(mav)
            except Exception as exc:
                failed.append((m, exc))
                continue
            if chunk and size + len(buf) > BATCH_MAX_BYTES:
                self._write_frames(chunk)
                chunk = []
                size = 0
            chunk.append(buf)
            size += len(buf)
        if chunk:
            self._write_frames(chunk)
        return failed

    def _write_frames(self, frames: list[bytes]) -> None:
        try:
            self.conn.write(frames[0] if len(frames) == 1 else b"".join(frames))
        except OSError as exc:
            self.counters.send_errors += 1
            self.counters.last_error = f"send: {exc}"
            return
        self.counters.frames_out += len(frames)

    def close(self) -> None:
        """Close the connection (idempotent)."""
        with contextlib.suppress(OSError):
            self.conn.close()


def _connect_udpout(conn: Any) -> tuple[str, int]:
    """Connect a udpout socket to its (resolved IPv4) peer; returns the peer address."""
    host, port = conn.destination_addr
    addr = socket.gethostbyname(host)
    conn.port.connect((addr, port))
    conn.destination_addr = (addr, port)
    conn.resolved_destination_addr = addr
    return (addr, port)


def open_endpoints(
    urls: tuple[str, ...],
    system_id: int,
    component_id: int,
    signing_key: bytes | None,
    allow_unsigned: tuple[str, ...],
    udp_rcvbuf_bytes: int,
) -> list[MavlinkEndpoint]:
    """Open every endpoint (one shared signature verifier); on failure close those open and re-raise."""
    ids = frozenset(message_id(n) for n in allow_unsigned)
    verifier = None
    if signing_key is not None:
        verifier = SignatureVerifier(signing_key, ids, signing_timestamp_now(time.time()))
    out: list[MavlinkEndpoint] = []
    try:
        for i, url in enumerate(urls):
            out.append(
                MavlinkEndpoint.open(
                    i, url, system_id, component_id, signing_key, ids, udp_rcvbuf_bytes, verifier=verifier
                )
            )
    except BaseException:
        for ep in out:
            ep.close()
        raise
    return out
