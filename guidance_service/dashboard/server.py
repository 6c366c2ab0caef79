"""``guidance-dashboard``: Zenoh telemetry in, one live web page out (the edge of the dashboard).

::

    guidance-dashboard [--zenoh-connect ENDPOINT]... [--zenoh-listen ENDPOINT]...
                       [--zenoh-mode peer|client] [--zenoh-config FILE] [--http HOST:PORT] [--rate-hz HZ]
                       [--stale-after S] [--lost-after S] [--allow-non-loopback]
                       [--snapshot FILE.png] [--snapshot-after S]

``--zenoh-config FILE`` reads the ``[zenoh]`` table of a TOML file (TLS, authentication:
``docs/bus-security.md``); the ``--zenoh-*`` flags override its mode and endpoints.
One Zenoh session (:mod:`guidance_service.bus.session`) subscribed to ``<vessels_prefix>/**``
and ``<tracks_prefix>/**``; its callbacks decode each sample into the
:class:`~guidance_service.dashboard.view_model.DashboardModel` under a lock. A ticker thread
builds the view ``--rate-hz`` times a second and hands one serialised event to every client
(:mod:`.sse`); the HTTP side is :mod:`.http_server`, the picture :mod:`.figure`.
``--snapshot FILE.png`` listens for ``--snapshot-after`` seconds, writes the picture and exits.

Prints ``guidance-dashboard: serving http://HOST:PORT/ ...`` on stdout when ready. Exit status:
0 on SIGINT/SIGTERM, 1 when Zenoh or the HTTP port cannot be opened, 2 for bad arguments (one
line on stderr).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from http.server import ThreadingHTTPServer
from typing import Any

from guidance_service.cli.common import OneLineArgumentParser
from guidance_service.dashboard.figure import render_png
from guidance_service.dashboard.http_server import (
    DEFAULT_HTTP,
    HttpGuard,
    handler_class,
    http_server,
    load_static,
    parse_http,
)
from guidance_service.dashboard.sse import Client, dumps, sse_event
from guidance_service.dashboard.view_model import DashboardModel, DashboardParams
from guidance_service.params.schema import ParamError

PROG = "guidance-dashboard"

log = logging.getLogger(__name__)


class DashboardServer:
    """The model, its lock, the ticker and the HTTP server (see the module docstring).

    ``clock`` is the receive clock of the model (seconds, monotonic). Counters:
    ``ticks``, ``tick_failures``, ``samples``, ``sample_failures``, ``clients_served``.
    """

    def __init__(
        self,
        params: DashboardParams | None = None,
        *,
        http_host: str | None = "127.0.0.1",
        http_port: int = 8080,
        rate_hz: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
        guard: HttpGuard | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and 0.1 <= rate_hz <= 100.0):
            raise ValueError(f"rate_hz must be in [0.1, 100], got {rate_hz}")
        self.model = DashboardModel(params)
        self.params = self.model.params
        self.lock = threading.Lock()
        self.clock = clock
        self.rate_hz = float(rate_hz)
        self.static = load_static()
        self._clients: set[Client] = set()
        self._halt = threading.Event()
        self._subscribers: list[Any] = []
        self._session: Any = None
        self._ticker: threading.Thread | None = None
        self._http_thread: threading.Thread | None = None
        self.ticks = 0
        self.tick_failures = 0
        self.samples = 0
        self.sample_failures = 0
        self.clients_served = 0
        self.last_tick_bytes = 0
        self.httpd: ThreadingHTTPServer | None = None
        self.guard = guard if guard is not None else HttpGuard.for_bind(http_host or "127.0.0.1")
        if http_host is not None:  # None: no HTTP (the --snapshot mode)
            self.httpd = http_server(http_host, http_port, handler_class(self, self.guard), self.guard)

    # ------------------------------------------------------------------ Zenoh

    def attach(self, session: Any) -> None:
        """Subscribe ``session`` to every vessel's telemetry and every track."""
        import zenoh

        self._session = session
        self._put = zenoh.SampleKind.PUT
        for prefix in (self.params.vessels_prefix, self.params.tracks_prefix):
            self._subscribers.append(session.declare_subscriber(f"{prefix}/**", self.on_sample))

    def on_sample(self, sample: Any) -> None:
        """Zenoh callback: decode one sample into the model. Never raises."""
        try:
            if sample.kind != self._put:
                return
            payload = sample.payload.to_bytes()
            key = str(sample.key_expr)
            encoding = str(sample.encoding)
            with self.lock:
                self.model.ingest(key, payload, encoding, self.clock())
            self.samples += 1
        except Exception as exc:
            self.sample_failures += 1
            if self.sample_failures == 1 or self.sample_failures % 100 == 0:
                log.warning(
                    "sample failed (%d so far): %s: %s", self.sample_failures, type(exc).__name__, exc
                )

    # ------------------------------------------------------------------ views

    def view(self) -> dict[str, Any]:
        """The whole view model now (under the lock)."""
        with self.lock:
            return self.model.view(self.clock())

    def register(self) -> tuple[Client, bytes]:
        """A new event-stream client and the full view it starts with."""
        client = Client()
        with self.lock:
            data = dumps(self.model.view(self.clock()))
            self._clients.add(client)
        self.clients_served += 1
        return client, data

    def unregister(self, client: Client) -> None:
        with self.lock:
            self._clients.discard(client)

    def full_for(self, client: Client) -> bytes:
        """A fresh full view for a client that fell behind (its queued ticks dropped)."""
        with self.lock:
            client.drop_queued()
            client.resync = False
            return dumps(self.model.view(self.clock()))

    def halted(self) -> bool:
        """True once :meth:`stop` was called."""
        return self._halt.is_set()

    @property
    def clients(self) -> int:
        """Connected event-stream clients."""
        return len(self._clients)

    def tick_once(self) -> bytes:
        """Build, serialise (once) and queue one ``tick`` event for every client; returns it."""
        with self.lock:
            view = self.model.tick(self.clock())
            clients = tuple(self._clients)
        event = sse_event("tick", dumps(view))
        for client in clients:
            client.offer(event)
        self.ticks += 1
        self.last_tick_bytes = len(event)
        return event

    def _tick_loop(self) -> None:
        period = 1.0 / self.rate_hz
        deadline = time.monotonic()
        while not self._halt.is_set():
            try:
                self.tick_once()
            except Exception as exc:  # never kill the ticker
                self.tick_failures += 1
                if self.tick_failures == 1 or self.tick_failures % 100 == 0:
                    log.warning(
                        "tick failed (%d so far): %s: %s", self.tick_failures, type(exc).__name__, exc
                    )
            deadline += period
            now = time.monotonic()
            if deadline < now - period:  # fell behind (suspended): do not burst
                deadline = now
            self._halt.wait(max(0.0, deadline - now))

    # ------------------------------------------------------------------ HTTP

    @property
    def address(self) -> tuple[str, int]:
        if self.httpd is None:
            raise RuntimeError("this dashboard serves no HTTP")
        host, port = self.httpd.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        host, port = self.address
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/"

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Start the HTTP server and the ticker threads."""
        if self.httpd is None:
            raise RuntimeError("this dashboard serves no HTTP")
        self._http_thread = threading.Thread(
            target=self.httpd.serve_forever,
            kwargs={"poll_interval": 0.25},
            name="dashboard-http",
            daemon=True,
        )
        self._http_thread.start()
        self._ticker = threading.Thread(target=self._tick_loop, name="dashboard-tick", daemon=True)
        self._ticker.start()

    def stop(self) -> None:
        """Stop ticking and serving, undeclare the subscribers (the session stays open)."""
        self._halt.set()
        if self.httpd is not None:
            if self._http_thread is not None:
                self.httpd.shutdown()
            self.httpd.server_close()
        for t in (self._ticker, self._http_thread):
            if t is not None:
                t.join(2.0)
        for sub in self._subscribers:
            with contextlib.suppress(Exception):
                sub.undeclare()
        self._subscribers.clear()


# --------------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (errors are one line, exit status 2)."""
    p = OneLineArgumentParser(
        prog=PROG,
        description="Live web dashboard of seaguide's Zenoh telemetry and tracks",
        epilog="Topology: a Zenoh peer receives what its direct neighbours publish. To watch a daemon "
        "that listens (e.g. tcp/127.0.0.1:7447) together with the traffic sil-vessel publishes through "
        "it, use --zenoh-mode client --zenoh-connect tcp/127.0.0.1:7447; or --zenoh-listen an endpoint "
        "here and let guidance-service and sil-vessel --zenoh-connect to it.",
    )
    p.add_argument(
        "--zenoh-connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    p.add_argument(
        "--zenoh-listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on (repeatable; loopback only unless --allow-non-loopback)",
    )
    p.add_argument("--zenoh-mode", choices=("peer", "client"), default=None, help="zenoh mode (default peer)")
    p.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="TOML file whose [zenoh] table (endpoints, tls, auth) configures the session",
    )
    p.add_argument(
        "--http",
        default=DEFAULT_HTTP,
        metavar="HOST:PORT",
        help=f"HTTP address (default {DEFAULT_HTTP}; port 0 picks a free one)",
    )
    p.add_argument(
        "--allow-non-loopback",
        action="store_true",
        help="allow serving HTTP / listening for zenoh on a non-loopback interface",
    )
    p.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="a host name the page may be reached by besides IP literals and localhost (repeatable)",
    )
    p.add_argument(
        "--serve-snapshot",
        choices=("auto", "on", "off"),
        default="auto",
        help="serve /snapshot.png (auto: only on a loopback bind)",
    )
    p.add_argument(
        "--max-connections", type=int, default=32, metavar="N", help="HTTP connections at once (default 32)"
    )
    p.add_argument(
        "--rate-hz", type=float, default=10.0, metavar="HZ", help="page updates per second (default 10)"
    )
    p.add_argument(
        "--stale-after",
        type=float,
        default=None,
        metavar="S",
        help="a vessel without state this long is stale (default 2 s)",
    )
    p.add_argument(
        "--lost-after",
        type=float,
        default=None,
        metavar="S",
        help="a vessel without state this long is lost (default 10 s)",
    )
    p.add_argument("--vessels-prefix", default=None, metavar="PREFIX", help="telemetry key prefix")
    p.add_argument("--tracks-prefix", default=None, metavar="PREFIX", help="track key prefix")
    p.add_argument(
        "--snapshot",
        default=None,
        metavar="FILE.png",
        help="listen for --snapshot-after seconds, write the picture to FILE.png and exit",
    )
    p.add_argument(
        "--snapshot-after",
        type=float,
        default=3.0,
        metavar="S",
        help="seconds to listen before --snapshot (default 3)",
    )
    return p


def params_from_args(args: argparse.Namespace) -> DashboardParams:
    """The view-model parameters the flags set (``ParamError`` naming the flag's key)."""
    from guidance_service.params.schema import from_mapping

    data: dict[str, Any] = {}
    for key, flag in (
        ("stale_after_s", "stale_after"),
        ("lost_after_s", "lost_after"),
        ("vessels_prefix", "vessels_prefix"),
        ("tracks_prefix", "tracks_prefix"),
    ):
        value = getattr(args, flag)
        if value is not None:
            data[key] = value
    if args.stale_after is not None and args.lost_after is None:
        data["lost_after_s"] = max(10.0, 5.0 * args.stale_after)
    params = from_mapping(DashboardParams, data)
    params.validate()
    return params


def _error(message: str, status: int) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the dashboard (module docstring)."""
    args = build_parser().parse_args(argv)
    from guidance_service.bus.session import ZenohOpenError, zenoh_params_from_flags

    try:
        params = params_from_args(args)
        host, port = parse_http(args.http, args.allow_non_loopback)
        if not (math.isfinite(args.rate_hz) and 0.1 <= args.rate_hz <= 100.0):
            raise ValueError(f"--rate-hz must be in [0.1, 100], got {args.rate_hz:g}")
        if not 1 <= args.max_connections <= 10_000:
            raise ValueError(f"--max-connections must be in [1, 10000], got {args.max_connections}")
        snap = {"auto": None, "on": True, "off": False}[args.serve_snapshot]
        guard = HttpGuard.for_bind(
            host, allowed_hosts=tuple(args.allow_host), snapshot=snap, max_connections=args.max_connections
        )
        if not (math.isfinite(args.snapshot_after) and 0.0 <= args.snapshot_after <= 3600.0):
            raise ValueError(f"--snapshot-after must be in [0, 3600] s, got {args.snapshot_after:g}")
        if args.snapshot is not None and not args.snapshot.lower().endswith(".png"):
            raise ValueError(f"--snapshot {args.snapshot!r}: the file name must end in .png")
        zparams = zenoh_params_from_flags(
            args.zenoh_config,
            args.zenoh_mode,
            args.zenoh_listen,
            args.zenoh_connect,
            allow_non_loopback=args.allow_non_loopback,
        )
    except ParamError as exc:
        flag = {"stale_after_s": "--stale-after", "lost_after_s": "--lost-after"}.get(exc.key, exc.key)
        return _error(f"{flag}: {str(exc).split(': ', 1)[-1]}", 2)
    except ValueError as exc:
        return _error(str(exc), 2)
    logging.basicConfig(level=logging.WARNING, format=f"{PROG}: %(levelname)s: %(message)s")

    try:
        server = DashboardServer(
            params, http_host=None if args.snapshot else host, http_port=port, rate_hz=args.rate_hz,
            guard=guard,
        )  # fmt: skip
    except OSError as exc:
        return _error(f"cannot serve HTTP on {args.http}: {exc.strerror or exc}", 1)
    try:
        session = zparams.open()
    except (ZenohOpenError, ValueError) as exc:
        server.stop()
        return _error(str(exc), 1)
    zenoh_text = f"zenoh {zparams.mode}, listen {list(zparams.listen)}, connect {list(zparams.connect)}"
    try:
        from guidance_service.bound_ports import resolve_listen_endpoints

        http_ports = [] if server.httpd is None else [server.address[1]]
        for loc in resolve_listen_endpoints(zparams.listen, http_ports):
            print(f"{PROG}: listening zenoh={loc}", flush=True)  # the port it bound
        server.attach(session)
        if args.snapshot:
            print(f"{PROG}: listening for {args.snapshot_after:g} s ({zenoh_text})", flush=True)
            time.sleep(args.snapshot_after)
            view = server.view()
            path = render_png(view, args.snapshot)
            print(
                f"{PROG}: wrote {path} ({len(view['vessels'])} vessels, {len(view['tracks'])} tracks)",
                flush=True,
            )
            return 0
        stop = threading.Event()

        def _on_signal(signum: int, frame: Any) -> None:
            stop.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _on_signal)
        server.start()
        print(f"{PROG}: serving {server.url} ({zenoh_text})", flush=True)
        while not stop.wait(0.5):
            pass
        return 0
    finally:
        server.stop()
        with contextlib.suppress(Exception):
            session.close()


if __name__ == "__main__":
    raise SystemExit(main())
