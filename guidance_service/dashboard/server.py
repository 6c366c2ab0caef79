"""``guidance-dashboard``: Zenoh telemetry in, one live web page out (the edge of the dashboard).

::

    guidance-dashboard [--zenoh-connect ENDPOINT]... [--zenoh-listen ENDPOINT]...
                       [--zenoh-mode peer|client] [--http HOST:PORT] [--rate-hz HZ]
                       [--stale-after S] [--lost-after S] [--allow-non-loopback]
                       [--snapshot FILE.png] [--snapshot-after S]

* **Zenoh**: one session (peer by default, multicast and gossip scouting off, see
  :mod:`guidance_service.links.zenoh_session`) subscribed to ``seaguide/vessels/**`` and
  ``seaguide/tracks/**``. The Zenoh callbacks decode each sample into the
  :class:`~guidance_service.dashboard.view_model.DashboardModel` under a lock (a few tens of
  microseconds each). Topology: a peer receives what its direct neighbours publish; to see
  the tracks a ``sil-vessel`` publishes through a listening daemon, either connect to both,
  let both connect to the dashboard's ``--zenoh-listen`` endpoint, or be a ``--zenoh-mode
  client`` of the daemon (a listening peer routes for its clients).
* **HTTP** (standard library ``ThreadingHTTPServer``, default ``127.0.0.1:8080``, loopback
  only unless ``--allow-non-loopback``): ``/`` the page, ``/app.js``, ``/style.css`` (all
  served from the package: the page needs no internet), ``/events`` the Server-Sent Events
  stream, ``/view.json`` the current view model once, ``/snapshot.png`` the current picture.
* **Updates**: a ticker thread builds the view model ``--rate-hz`` times a second (default
  10), serialises it **once** and hands the same bytes to every connected client's bounded
  queue. A client first receives ``event: full`` (the whole view model, with the full track
  histories), then ``event: tick`` (the same with only the new history points). A client that
  falls behind (its queue full) gets a fresh ``full`` instead of the backlog.
* ``--snapshot FILE.png``: listen for ``--snapshot-after`` seconds (default 3), render the
  picture with matplotlib (no browser) and exit.

Prints ``guidance-dashboard: serving http://HOST:PORT/ ...`` on stdout when ready. Exit status:
0 on SIGINT/SIGTERM, 1 when Zenoh or the HTTP port cannot be opened, 2 for bad arguments (one
line on stderr).
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import json
import logging
import math
import queue
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

from guidance_service.dashboard.view_model import RISK_COLORS, DashboardModel, DashboardParams
from guidance_service.frames import body_to_ned, rad
from guidance_service.links.cli_common import OneLineArgumentParser
from guidance_service.params.schema import ParamError

PROG = "guidance-dashboard"
DEFAULT_HTTP = "127.0.0.1:8080"
STATIC_FILES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
}
#: ticks a slow client may have queued before it is resynchronised with a full view
CLIENT_QUEUE_TICKS = 50
#: a vessel colour per ``vessel["color"] % len`` (the same palette as app.js)
VESSEL_COLORS = ("#1c7ed6", "#9c36b5", "#0ca678", "#f08c00", "#c2255c", "#495057")

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- the server


def parse_http(text: str, allow_non_loopback: bool = False) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` (``[v6]:PORT`` for IPv6; port 0 picks a free one).
    ``ValueError`` for bad syntax, or a non-loopback host without ``allow_non_loopback``."""
    if text.startswith("["):
        host, bracket, rest = text[1:].partition("]")
        if not bracket or not rest.startswith(":"):
            raise ValueError(f"--http {text!r}: IPv6 address must be [addr]:port")
        port_text = rest[1:]
    else:
        host, colon, port_text = text.rpartition(":")
        if not colon or ":" in host:
            raise ValueError(f"--http {text!r} is not HOST:PORT, e.g. {DEFAULT_HTTP}")
    if not host:
        raise ValueError(f"--http {text!r}: empty host")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"--http {text!r}: port must be 0..65535")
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
    return host, int(port_text)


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


class _HTTPServer(ThreadingHTTPServer):
    """``ThreadingHTTPServer`` whose closed or reset client connections are not tracebacks."""

    daemon_threads = True

    def handle_error(self, request: Any, client_address: Any) -> None:
        exc = sys.exc_info()[1]
        if isinstance(exc, ConnectionError | TimeoutError):
            return
        log.warning("HTTP request from %s failed: %s: %s", client_address, type(exc).__name__, exc)


class _HTTPServer6(_HTTPServer):
    address_family = socket.AF_INET6


class _Client:
    __slots__ = ("queue", "resync")

    def __init__(self) -> None:
        self.queue: queue.Queue[bytes] = queue.Queue(maxsize=CLIENT_QUEUE_TICKS)
        self.resync = False


def sse_event(event: str, data: bytes) -> bytes:
    """One Server-Sent Event (``data`` is one line of compact JSON)."""
    return b"event: " + event.encode() + b"\ndata: " + data + b"\n\n"


def dumps(view: dict[str, Any]) -> bytes:
    """Compact JSON of a view model (no NaN: the model holds only validated numbers)."""
    return json.dumps(view, separators=(",", ":"), allow_nan=False).encode()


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
    ) -> None:
        if not (math.isfinite(rate_hz) and 0.1 <= rate_hz <= 100.0):
            raise ValueError(f"rate_hz must be in [0.1, 100], got {rate_hz}")
        self.model = DashboardModel(params)
        self.params = self.model.params
        self.lock = threading.Lock()
        self.clock = clock
        self.rate_hz = float(rate_hz)
        self.static = load_static()
        self._clients: set[_Client] = set()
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
        if http_host is not None:  # None: no HTTP (the --snapshot mode)
            cls = _HTTPServer6 if ":" in http_host else _HTTPServer
            self.httpd = cls((http_host, http_port), self._handler_class())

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

    def _register(self) -> tuple[_Client, bytes]:
        client = _Client()
        with self.lock:
            data = dumps(self.model.view(self.clock()))
            self._clients.add(client)
        self.clients_served += 1
        return client, data

    def _unregister(self, client: _Client) -> None:
        with self.lock:
            self._clients.discard(client)

    def _full_for(self, client: _Client) -> bytes:
        with self.lock:
            while True:
                try:
                    client.queue.get_nowait()
                except queue.Empty:
                    break
            client.resync = False
            return dumps(self.model.view(self.clock()))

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
            try:
                client.queue.put_nowait(event)
            except queue.Full:
                client.resync = True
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

    def _handler_class(self) -> type[BaseHTTPRequestHandler]:
        server = self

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
                self.send_header(
                    "Content-Security-Policy",
                    "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'",
                )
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
                    if path in server.static:
                        body, ctype = server.static[path]
                        self._send(200, ctype, body)
                    elif path == "/events":
                        self._events()
                    elif path == "/view.json":
                        self._send(200, "application/json", dumps(server.view()))
                    elif path == "/snapshot.png":
                        self._send(200, "image/png", render_png_bytes(server.view()))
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
                client, full = server._register()
                try:
                    self.wfile.write(b"retry: 1000\n\n" + sse_event("full", full))
                    self.wfile.flush()
                    while not server._halt.is_set():
                        if client.resync:
                            self.wfile.write(sse_event("full", server._full_for(client)))
                            self.wfile.flush()
                            continue
                        try:
                            event = client.queue.get(timeout=0.5)
                        except queue.Empty:
                            self.wfile.write(b": keep-alive\n\n")
                            self.wfile.flush()
                            continue
                        self.wfile.write(event)
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError, OSError):
                    pass
                finally:
                    server._unregister(client)

        return Handler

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


# --------------------------------------------------------------------------- PNG snapshot


def _vessel_color(vessel: dict[str, Any]) -> str:
    if vessel["status"] in ("stale", "lost"):
        return "#9aa0a6"
    return VESSEL_COLORS[int(vessel["color"]) % len(VESSEL_COLORS)]


def _bounds(view: dict[str, Any]) -> tuple[float, float, float, float]:
    ns: list[float] = []
    es: list[float] = []

    def add(n: float, e: float, r: float = 0.0) -> None:
        ns.extend((n - r, n + r))
        es.extend((e - r, e + r))

    for v in view["vessels"]:
        if v["pose"]:
            add(v["pose"]["north_m"], v["pose"]["east_m"], 1.0)
        for p in v["history"]:
            add(p[0], p[1])
        plan = v["plan"]
        if plan:
            for p in plan["waypoints"] + plan["segment"]:
                add(p[0], p[1])
            if plan["target"]:
                add(plan["target"][0], plan["target"][1], 1.0)
    for t in view["tracks"]:
        add(t["north_m"], t["east_m"], t["radius_m"])
    if not ns:
        return -10.0, 10.0, -10.0, 10.0
    n0, n1, e0, e1 = min(ns), max(ns), min(es), max(es)
    span = max(n1 - n0, e1 - e0, 4.0) * 0.55 + 1.0
    nc, ec = (n0 + n1) / 2, (e0 + e1) / 2
    return nc - span, nc + span, ec - span, ec + span


def _arrow(ax: Any, e: float, n: float, de: float, dn: float, color: str, lw: float = 1.3) -> None:
    ax.annotate(
        "",
        xy=(e + de, n + dn),
        xytext=(e, n),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": lw, "shrinkA": 0, "shrinkB": 0},
    )


def render_figure(view: dict[str, Any], title: str = "seaguide dashboard") -> Any:
    """A matplotlib figure of a view model: the map (east right, north up, metres) with every
    vessel (heading, history, waypoints, current segment, target), every track with its 10 s
    velocity vector and safety circle, encounter labels coloured by risk; a text panel per vessel."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    fig = Figure(figsize=(14.0, 8.0), dpi=100, layout="constrained")
    gs = fig.add_gridspec(1, 2, width_ratios=(1.7, 1.0))
    ax = fig.add_subplot(gs[0, 0])
    side = fig.add_subplot(gs[0, 1])
    side.axis("off")
    ax.set_facecolor("#f4f8fb")
    ax.set_aspect("equal")
    n0, n1, e0, e1 = _bounds(view)
    ax.set_xlim(e0, e1)
    ax.set_ylim(n0, n1)
    ax.grid(True, color="#d5dde5", lw=0.7)
    ax.set_axisbelow(True)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    times = [v["t_s"] for v in view["vessels"] if v["t_s"] is not None]
    sub = f"{len(view['vessels'])} vessels, {len(view['tracks'])} tracks"
    if times:
        sub += f", t = {max(times):.1f} s"
    ax.set_title(f"{title}  ({sub})", loc="left", fontsize=11)
    span = e1 - e0
    tracks = {t["key"]: t for t in view["tracks"]}
    for t in view["tracks"]:
        own = t["vessel"] is not None
        color = "#adb5bd" if t["status"] == "stale" else "#495057"
        ax.add_patch(
            Circle(
                (t["east_m"], t["north_m"]),
                t["radius_m"],
                facecolor=to_rgba(color, 0.0 if own else 0.08),
                edgecolor=to_rgba(color, 0.5 if own else 0.9),
                ls="--",
                lw=0.9,
            )
        )
        if own:
            continue
        ax.plot(t["east_m"], t["north_m"], "s", color=color, ms=4)
        ve, vn = t["velocity_east_mps"] * 10.0, t["velocity_north_mps"] * 10.0
        if math.hypot(ve, vn) > span * 0.005:
            _arrow(ax, t["east_m"], t["north_m"], ve, vn, color)
        ax.annotate(
            t["id"],
            (t["east_m"], t["north_m"]),
            xytext=(5, -11),
            textcoords="offset points",
            fontsize=7,
            color=color,
        )
    lines = []
    order = sorted(view["vessels"], key=lambda v: v["status"] == "live")  # live ones on top
    for v in order:
        color = _vessel_color(v)
        plan = v["plan"]
        if plan:
            wps = plan["waypoints"]
            if wps:
                ax.plot(
                    [p[1] for p in wps], [p[0] for p in wps], "o:", color=color, ms=3.5, lw=0.8, alpha=0.8
                )
            seg = plan["segment"]
            if seg:
                ax.plot([p[1] for p in seg], [p[0] for p in seg], "-", color=color, lw=3.0, alpha=0.45)
            if plan["target"]:
                ax.plot(plan["target"][1], plan["target"][0], "P", color=color, ms=11, mec="white")
        hist = v["history"]
        if len(hist) > 1:
            ax.plot([p[1] for p in hist], [p[0] for p in hist], "-", color=color, lw=1.6)
        pose = v["pose"]
        if pose:
            n, e, h = pose["north_m"], pose["east_m"], rad(pose["heading_deg"])
            size = span * 0.014
            poly = []
            for fwd, stbd in ((1.6, 0.0), (-0.9, 0.7), (-0.5, 0.0), (-0.9, -0.7)):  # BODY (surge, sway)
                dn, de = body_to_ned(fwd * size, stbd * size, h)
                poly.append((e + de, n + dn))
            ax.add_patch(Polygon(poly, closed=True, facecolor=color, edgecolor="black", lw=0.6, zorder=5))
            hn, he = body_to_ned(span * 0.06, 0.0, h)
            _arrow(ax, e, n, he, hn, color, lw=1.6)
            status = "" if v["status"] == "live" else f"  {v['status'].upper()} {v['age_s'] or 0.0:.1f} s"
            ax.annotate(
                v["id"] + status,
                (e, n),
                xytext=(9, -14),
                textcoords="offset points",
                fontsize=9,
                color=color,
                weight="bold",
            )
            for enc in v["encounters"]:
                t = tracks.get(enc["obstacle_id"])
                if t is None or enc["level"] == "clear":
                    continue
                ecol = RISK_COLORS[enc["level"]]
                if enc["level"] in ("risk", "danger"):
                    ax.plot([e, t["east_m"]], [n, t["north_m"]], "--", color=ecol, lw=1.0)
                ax.annotate(
                    enc["label"].replace(" | ", "\n"),
                    (t["east_m"], t["north_m"]),
                    xytext=(12, 12),
                    textcoords="offset points",
                    fontsize=7.5,
                    color="white",
                    bbox={"boxstyle": "round,pad=0.3", "fc": ecol, "ec": "none"},
                    zorder=6,
                )
    for v in view["vessels"]:
        lines.append(_panel_text(v))
    scale = _nice(span / 5.0)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            scale,
            f"{scale:g} m",
            "lower left",
            pad=0.6,
            frameon=False,
            size_vertical=span * 0.003,
        )
    )
    ax.annotate(
        "N",
        xy=(0.96, 0.97),
        xytext=(0.96, 0.88),
        xycoords="axes fraction",
        ha="center",
        arrowprops={"arrowstyle": "-|>", "color": "#333"},
        fontsize=10,
    )
    if not view["vessels"] and not view["tracks"]:
        ax.text(0.5, 0.5, "no telemetry received", transform=ax.transAxes, ha="center", color="#888")
    side.text(
        0.0,
        1.0,
        "\n\n".join(lines) or "no vessels",
        va="top",
        ha="left",
        family="monospace",
        fontsize=8,
        transform=side.transAxes,
    )
    return fig


def _nice(x: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``x`` (> 0)."""
    k = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**k <= x:
            return m * 10.0**k
    return 10.0**k


def _fmt(x: Any, fmt: str, unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def _panel_text(v: dict[str, Any]) -> str:
    p = v["panel"]
    status = v["status"].upper() + ("" if v["age_s"] is None else f" ({v['age_s']:.1f} s)")
    steps = p["planner_step_ms"] or {}
    links = ", ".join(f"{k['name']} {_fmt(k['age_s'], '.1f', ' s')}" for k in p["links"]) or "-"
    rt = p["rejected_tracks"]["total"] if p["rejected_tracks"] else None
    rf = p["rejected_frames"]["total"] if p["rejected_frames"] else None
    rows = [
        f"{v['id']}  {status}",
        f"  mode {p['mode'] or '-'}   autopilot {p['autopilot'] or '-'}",
        f"  setpoint {p['setpoint_mode'] or '-'}   planner {p['planner'] or '-'}",
        f"  speed {_fmt(p['speed_mps'], '.2f', ' m/s')}"
        f"   to target {_fmt(p['distance_to_target_m'], '.2f', ' m')}",
        f"  links {links}",
        f"  rejected tracks {_fmt(rt, 'd')}   frames {_fmt(rf, 'd')}",
        f"  planner step {_fmt(steps.get('last'), '.1f', ' ms')}"
        f" (p95 {_fmt(steps.get('p95'), '.1f', ' ms')})",
        f"  stuck planner {_fmt(p.get('stuck_fallbacks'), 'd')} of {_fmt(p.get('planner_steps'), 'd')} steps",
    ]
    for enc in v["encounters"]:
        what, cpa = enc["label"].split(" | ")
        rows.append(f"  [{enc['level']}] {enc['obstacle_id']}: {what}")
        rows.append(f"      {cpa}")
    return "\n".join(rows)


def render_png_bytes(view: dict[str, Any]) -> bytes:
    """:func:`render_figure` as PNG bytes."""
    import io

    buf = io.BytesIO()
    render_figure(view).savefig(buf, format="png")
    return buf.getvalue()


def render_png(view: dict[str, Any], path: str | Path) -> Path:
    """Write :func:`render_figure` of ``view`` to ``path`` (PNG); returns the path."""
    out = Path(path)
    out.write_bytes(render_png_bytes(view))
    return out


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
    p.add_argument(
        "--zenoh-mode", choices=("peer", "client"), default="peer", help="zenoh mode (default peer)"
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
    from guidance_service.links.zenoh_session import ZenohOpenError, open_session, zenoh_config

    try:
        params = params_from_args(args)
        host, port = parse_http(args.http, args.allow_non_loopback)
        if not (math.isfinite(args.rate_hz) and 0.1 <= args.rate_hz <= 100.0):
            raise ValueError(f"--rate-hz must be in [0.1, 100], got {args.rate_hz:g}")
        if not (math.isfinite(args.snapshot_after) and 0.0 <= args.snapshot_after <= 3600.0):
            raise ValueError(f"--snapshot-after must be in [0, 3600] s, got {args.snapshot_after:g}")
        if args.snapshot is not None and not args.snapshot.lower().endswith(".png"):
            raise ValueError(f"--snapshot {args.snapshot!r}: the file name must end in .png")
        zenoh_config(
            args.zenoh_mode, args.zenoh_listen, args.zenoh_connect, allow_non_loopback=args.allow_non_loopback
        )
    except ParamError as exc:
        flag = {"stale_after_s": "--stale-after", "lost_after_s": "--lost-after"}.get(exc.key, exc.key)
        return _error(f"{flag}: {str(exc).split(': ', 1)[-1]}", 2)
    except ValueError as exc:
        return _error(str(exc), 2)
    logging.basicConfig(level=logging.WARNING, format=f"{PROG}: %(levelname)s: %(message)s")

    try:
        server = DashboardServer(
            params, http_host=None if args.snapshot else host, http_port=port, rate_hz=args.rate_hz
        )
    except OSError as exc:
        return _error(f"cannot serve HTTP on {args.http}: {exc.strerror or exc}", 1)
    try:
        session = open_session(
            args.zenoh_mode, args.zenoh_listen, args.zenoh_connect, allow_non_loopback=args.allow_non_loopback
        )
    except (ZenohOpenError, ValueError) as exc:
        server.stop()
        return _error(str(exc), 1)
    zenoh_text = (
        f"zenoh {args.zenoh_mode}, listen {args.zenoh_listen or '[]'}, connect {args.zenoh_connect or '[]'}"
    )
    try:
        from guidance_service.bound_ports import resolve_listen_endpoints

        http_ports = [] if server.httpd is None else [server.address[1]]
        for loc in resolve_listen_endpoints(args.zenoh_listen or (), http_ports):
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
