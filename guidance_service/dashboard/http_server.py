"""HTTP of the dashboard (standard library ``ThreadingHTTPServer``): the address, the page's
files, and the request handler.

Routes: ``/`` (and ``/index.html``) the page, ``/app.js``, ``/style.css`` (served from the
package: the page needs no internet), ``/events`` the Server-Sent Events stream, ``/view.json``
the current view model once, ``/snapshot.png`` the current picture. Every answer is
``Cache-Control: no-store`` with a same-origin Content-Security-Policy. Loopback addresses only
unless explicitly allowed.

Hostile clients (:class:`HttpGuard`, docs/security.md): every connection has a socket timeout
(``timeout_s``: a half-sent request or an unread stream is dropped); at most ``max_connections``
are served at once (more are closed at once, counted); a request whose ``Host`` is not an IP
literal, ``localhost`` or an allowed name, or whose ``Origin`` is not ``http://`` + an allowed
host, gets 403 (DNS rebinding); ``/snapshot.png`` is rendered at most once per
``snapshot_interval_s`` (429 otherwise) and is off (404) unless enabled, which it is by default
on a loopback bind only.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any, Protocol

from guidance_service.dashboard.figure import render_png_bytes
from guidance_service.dashboard.sse import Client, dumps, stream
from guidance_service.hostport import split_host_port

DEFAULT_HTTP = "127.0.0.1:8080"
STATIC_FILES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
}
CONTENT_SECURITY_POLICY = "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'"

log = logging.getLogger(__name__)


def parse_http(text: str, allow_non_loopback: bool = False) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` (``[v6]:PORT`` for IPv6; port 0 picks a free one).
    ``ValueError`` for bad syntax, or a non-loopback host without ``allow_non_loopback``."""
    host, port = split_host_port(text, f"--http {text!r}")
    if not allow_non_loopback:
        try:
            loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            raise ValueError(
                f"--http {text!r} is not a loopback address; serving on a network interface "
                "needs --allow-non-loopback"
            )
    return host, port


def load_static() -> dict[str, tuple[bytes, str]]:
    """The page's files (path -> (bytes, content type)), read once from the package."""
    base = resources.files("guidance_service.dashboard") / "static"
    cache: dict[str, bytes] = {}
    out = {}
    for path, (name, ctype) in STATIC_FILES.items():
        if name not in cache:
            cache[name] = (base / name).read_bytes()
        out[path] = (cache[name], ctype)
    return out


def is_loopback_host(host: str) -> bool:
    """``localhost`` or a loopback IP literal."""
    try:
        return host == "localhost" or ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _host_of(header: str) -> str:
    """The host part of a ``Host`` header (``name``, ``name:port``, ``[v6]:port``), lower case."""
    h = header.strip().lower()
    if h.startswith("["):
        return h[1 : h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


@dataclass
class HttpGuard:
    """Limits of the HTTP side against hostile clients (module docstring). Thread-safe."""

    timeout_s: float = 10.0
    max_connections: int = 32
    allowed_hosts: frozenset[str] = frozenset()
    snapshot_enabled: bool = True
    snapshot_interval_s: float = 2.0
    refused_connections: int = 0
    refused_hosts: int = 0
    refused_snapshots: int = 0
    _active: int = 0
    _last_snapshot: float = -1e18
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @classmethod
    def for_bind(cls, host: str, *, allowed_hosts: tuple[str, ...] = (), snapshot: bool | None = None,
                 **kw: Any) -> HttpGuard:  # fmt: skip
        """The guard of a server bound to ``host``: the snapshot on by default on loopback only."""
        enabled = is_loopback_host(host) if snapshot is None else snapshot
        names = frozenset(h.lower() for h in (*allowed_hosts, host))
        return cls(allowed_hosts=names, snapshot_enabled=enabled, **kw)

    def host_allowed(self, host_header: str | None) -> bool:
        if not host_header:
            return False
        h = _host_of(host_header)
        if h == "localhost" or h in self.allowed_hosts:
            return True
        try:
            ipaddress.ip_address(h)
        except ValueError:
            return False
        return True

    def origin_allowed(self, origin: str | None) -> bool:
        if origin is None:
            return True
        if not origin.startswith("http://"):
            return False
        return self.host_allowed(origin[len("http://") :].split("/", 1)[0])

    def request_allowed(self, host_header: str | None, origin: str | None) -> bool:
        """Host and Origin both allowed; a refusal is counted in ``refused_hosts``."""
        if self.host_allowed(host_header) and self.origin_allowed(origin):
            return True
        with self._lock:
            self.refused_hosts += 1
        return False

    def enter(self) -> bool:
        with self._lock:
            if self._active >= self.max_connections:
                self.refused_connections += 1
                return False
            self._active += 1
            return True

    def leave(self) -> None:
        with self._lock:
            self._active -= 1

    def snapshot_due(self, now_s: float | None = None) -> bool:
        now = time.monotonic() if now_s is None else now_s
        with self._lock:
            if now - self._last_snapshot < self.snapshot_interval_s:
                self.refused_snapshots += 1
                return False
            self._last_snapshot = now
            return True


class QuietHTTPServer(ThreadingHTTPServer):
    """``ThreadingHTTPServer`` whose closed or reset client connections are not tracebacks,
    serving at most ``guard.max_connections`` at once."""

    daemon_threads = True
    guard: HttpGuard = HttpGuard()

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self.guard.enter():
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.guard.leave()

    def handle_error(self, request: Any, client_address: Any) -> None:
        exc = sys.exc_info()[1]
        if isinstance(exc, ConnectionError | TimeoutError):
            return
        log.warning("HTTP request from %s failed: %s: %s", client_address, type(exc).__name__, exc)


class QuietHTTPServer6(QuietHTTPServer):
    address_family = socket.AF_INET6


def http_server(
    host: str, port: int, handler: type[BaseHTTPRequestHandler], guard: HttpGuard | None = None
) -> ThreadingHTTPServer:
    """A bound server on ``host`` (IPv6 when it holds a ``:``) and ``port``; ``OSError`` when busy."""
    cls = QuietHTTPServer6 if ":" in host else QuietHTTPServer
    srv = cls((host, port), handler)
    srv.guard = guard if guard is not None else HttpGuard.for_bind(host)
    return srv


class Pages(Protocol):
    """What the handler serves from (the dashboard server)."""

    static: dict[str, tuple[bytes, str]]

    def view(self) -> dict[str, Any]: ...
    def register(self) -> tuple[Client, bytes]: ...
    def unregister(self, client: Client) -> None: ...
    def full_for(self, client: Client) -> bytes: ...
    def halted(self) -> bool: ...


def handler_class(pages: Pages, guard: HttpGuard | None = None) -> type[BaseHTTPRequestHandler]:
    """The request handler class serving ``pages`` under ``guard`` (module docstring)."""
    g = guard if guard is not None else HttpGuard()

    class Handler(BaseHTTPRequestHandler):
        server_version = "guidance-dashboard"
        protocol_version = "HTTP/1.1"
        timeout = g.timeout_s

        def log_message(self, format: str, *args: Any) -> None:
            return

        def _headers(self, status: int, ctype: str, length: int | None) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            if length is not None:
                self.send_header("Content-Length", str(length))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Content-Security-Policy", CONTENT_SECURITY_POLICY)
            self.end_headers()

        def _send(self, status: int, ctype: str, body: bytes) -> None:
            self._headers(status, ctype, len(body))
            if self.command != "HEAD":
                self.wfile.write(body)

        def do_HEAD(self) -> None:
            self.do_GET()

        def do_GET(self) -> None:
            path = self.path.split("?", 1)[0]
            try:
                if not (
                    g.host_allowed(self.headers.get("Host")) and g.origin_allowed(self.headers.get("Origin"))
                ):
                    with g._lock:
                        g.refused_hosts += 1
                    self.close_connection = True
                    self._send(403, "text/plain; charset=utf-8", b"host or origin not allowed\n")
                elif path in pages.static:
                    body, ctype = pages.static[path]
                    self._send(200, ctype, body)
                elif path == "/events":
                    self._events()
                elif path == "/view.json":
                    self._send(200, "application/json", dumps(pages.view()))
                elif path == "/snapshot.png":
                    self._snapshot()
                elif path == "/favicon.ico":
                    self._send(204, "image/x-icon", b"")
                else:
                    self._send(404, "text/plain; charset=utf-8", b"not found\n")
            except (BrokenPipeError, ConnectionResetError):
                return

        def _snapshot(self) -> None:
            if not g.snapshot_enabled:
                self._send(404, "text/plain; charset=utf-8", b"snapshot off on this bind\n")
            elif self.command == "HEAD" or g.snapshot_due():
                body = b"" if self.command == "HEAD" else render_png_bytes(pages.view())
                self._send(200, "image/png", body)
            else:
                self.send_response(429)
                self.send_header("Retry-After", str(max(1, round(g.snapshot_interval_s))))
                self.send_header("Content-Length", "0")
                self.end_headers()

        def _events(self) -> None:
            self.close_connection = True
            self.send_response(200)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Accel-Buffering", "no")
            self.end_headers()
            if self.command == "HEAD":
                return
            client, full = pages.register()
            try:
                stream(self.wfile, client, full, pages.full_for, pages.halted)
            except (BrokenPipeError, ConnectionResetError, OSError):
                pass
            finally:
                pages.unregister(client)

    return Handler
