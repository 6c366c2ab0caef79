"""HTTP of the dashboard (standard library ``ThreadingHTTPServer``): the address, the page's
files, and the request handler.

Routes: ``/`` (and ``/index.html``) the page, ``/app.js``, ``/style.css`` (served from the
package: the page needs no internet), ``/events`` the Server-Sent Events stream, ``/view.json``
the current view model once, ``/snapshot.png`` the current picture. Every answer is
``Cache-Control: no-store`` with a same-origin Content-Security-Policy. Loopback addresses only
unless explicitly allowed.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import sys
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


class QuietHTTPServer(ThreadingHTTPServer):
    """``ThreadingHTTPServer`` whose closed or reset client connections are not tracebacks."""

    daemon_threads = True

    def handle_error(self, request: Any, client_address: Any) -> None:
        exc = sys.exc_info()[1]
        if isinstance(exc, ConnectionError | TimeoutError):
            return
        log.warning("HTTP request from %s failed: %s: %s", client_address, type(exc).__name__, exc)


class QuietHTTPServer6(QuietHTTPServer):
    address_family = socket.AF_INET6


def http_server(host: str, port: int, handler: type[BaseHTTPRequestHandler]) -> ThreadingHTTPServer:
    """A bound server on ``host`` (IPv6 when it holds a ``:``) and ``port``; ``OSError`` when busy."""
    cls = QuietHTTPServer6 if ":" in host else QuietHTTPServer
    return cls((host, port), handler)


class Pages(Protocol):
    """What the handler serves from (the dashboard server)."""

    static: dict[str, tuple[bytes, str]]

    def view(self) -> dict[str, Any]: ...
    def register(self) -> tuple[Client, bytes]: ...
    def unregister(self, client: Client) -> None: ...
    def full_for(self, client: Client) -> bytes: ...
    def halted(self) -> bool: ...


def handler_class(pages: Pages) -> type[BaseHTTPRequestHandler]:
    """The request handler class serving ``pages`` (module docstring)."""

    class Handler(BaseHTTPRequestHandler):
        server_version = "guidance-dashboard"
        protocol_version = "HTTP/1.1"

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
                if path in pages.static:
                    body, ctype = pages.static[path]
                    self._send(200, ctype, body)
                elif path == "/events":
                    self._events()
                elif path == "/view.json":
                    self._send(200, "application/json", dumps(pages.view()))
                elif path == "/snapshot.png":
                    self._send(200, "image/png", render_png_bytes(pages.view()))
                elif path == "/favicon.ico":
                    self._send(204, "image/x-icon", b"")
                else:
                    self._send(404, "text/plain; charset=utf-8", b"not found\n")
            except (BrokenPipeError, ConnectionResetError):
                return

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
