"""guidance-dashboard end to end: the server over real loopback Zenoh and HTTP, its CLI, the PNG
snapshot, and the page in headless Chromium watching ``sil-vessel`` + ``guidance-service``.

The browser test needs Debian's ``chromium`` (``/usr/bin/chromium``) and the ``playwright``
Python package (its driver only: the system browser is used, never a downloaded one); without
either it is skipped with a message naming the missing package. Its screenshot is saved under
the test's tmp dir and copied to ``out/dashboard-e2e.png`` when ``out/`` is writable.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import math
import re
import shutil
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from guidance_service.bus.publishers import TelemetryPublisher
from guidance_service.bus.session import open_session
from guidance_service.dashboard.figure import render_png
from guidance_service.dashboard.http_server import parse_http
from guidance_service.dashboard.server import DashboardServer, main
from guidance_service.dashboard.view_model import DashboardModel
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path as BezierPath
from guidance_service.sim.scenario import ObstacleSpec
from guidance_service.wire import telemetry as tm
from sil_vessel.harness.procs import ZENOH_LISTENING, Proc
from sil_vessel.harness.run import run_sil_scenario
from sil_vessel.traffic import TrafficModel, TrafficPublisher

zenoh = pytest.importorskip("zenoh")

REPO = Path(__file__).resolve().parents[1]
STATIC = REPO / "guidance_service" / "dashboard" / "static"
HEAD_ON = REPO / "scenarios" / "thesis" / "02_head_on.toml"
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WAIT_S = 15.0


def _endpoint() -> str:
    """A loopback endpoint for a session opened in this process (a child process is given port 0
    and reports the port it bound instead)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class _Feeder(threading.Thread):
    """Publishes one vessel's telemetry (state at 10 Hz, the rest at 2 Hz) and its traffic."""

    def __init__(self, connect: str, vessel_id: str = "cse1") -> None:
        super().__init__(daemon=True)
        self.session = open_session("peer", [], [connect])
        self.pub = TelemetryPublisher(self.session, vessel_id)
        specs = [
            ObstacleSpec("ts1", (-6.0, 0.0), (0.1, 0.0), 1.5),
            ObstacleSpec("buoy", (0.0, 5.0), (0.0, 0.0), 0.5),
        ]
        self.traffic = TrafficPublisher(self.session, TrafficModel(specs, report_interval_s=0.5))
        self.vessel_id = vessel_id
        self.halt = threading.Event()

    def run(self) -> None:
        wps = ((8.0, 0.0), (4.0, -1.0), (0.0, -1.0))
        path, _ = BezierPath.from_waypoints(wps, PathParams(method="pragmatic"))
        guidance = GuidanceState(target=(-8.0, 0.0), waypoints=wps, path=path)
        k = 0
        while not self.halt.is_set():
            t = 0.1 * k
            state = VesselState(8.0 - 0.2 * t, 0.0, math.pi, 0.2, 0.0, 0.0)
            self.pub.publish_state(tm.state_message(self.vessel_id, t, state, guidance_mode="following"))
            if k % 5 == 0:
                self.pub.publish_plan(tm.plan_message(self.vessel_id, t, guidance, planner="sf", sigma=1.5))
                enc = Encounter("sil/ts1", Situation.HEAD_ON, Role.GIVE_WAY, "Rule 14", Side.AHEAD,
                                14.0 - 0.3 * t, 0.0, 0.0, math.pi, 0.5, 40.0 - t, True)  # fmt: skip
                self.pub.publish_encounters(tm.encounters_message(self.vessel_id, t, [enc]))
                self.pub.publish_health(
                    tm.health_message(self.vessel_id, t, links={"mavlink": tm.LinkStatus(True, 0.05, k)})
                )
            self.traffic.publish_due(t)
            k += 1
            self.halt.wait(0.1)

    def stop(self) -> None:
        self.halt.set()
        self.join(5.0)
        self.session.close()


@pytest.fixture
def server() -> Iterator[tuple[DashboardServer, str]]:
    """An in-process dashboard: HTTP on a free loopback port, a Zenoh peer listening on another."""
    listen = _endpoint()
    srv = DashboardServer(http_host="127.0.0.1", http_port=0, rate_hz=10.0)
    session = open_session("peer", [listen], [])
    srv.attach(session)
    srv.start()
    try:
        yield srv, listen
    finally:
        srv.stop()
        session.close()


def _events(host: str, port: int, want: int, timeout_s: float = WAIT_S) -> list[tuple[str, dict]]:
    """Read Server-Sent Events from /events until ``want`` have arrived (or the time is up)."""
    conn = http.client.HTTPConnection(host, port, timeout=timeout_s)
    conn.request("GET", "/events")
    resp = conn.getresponse()
    assert resp.status == 200
    assert resp.getheader("Content-Type") == "text/event-stream"
    out: list[tuple[str, dict]] = []
    event = ""
    t_end = time.monotonic() + timeout_s
    while len(out) < want and time.monotonic() < t_end:
        line = resp.fp.readline().decode().rstrip("\n")
        if line.startswith("event: "):
            event = line[7:]
        elif line.startswith("data: "):
            out.append((event, json.loads(line[6:])))
    conn.close()
    return out


# --------------------------------------------------------------------------- server, no browser


def test_page_and_its_files_are_served_with_no_external_resources(server):
    srv, _ = server
    host, port = srv.address
    for path, ctype in (("/", "text/html"), ("/app.js", "text/javascript"), ("/style.css", "text/css")):
        conn = http.client.HTTPConnection(host, port, timeout=5)
        conn.request("GET", path)
        resp = conn.getresponse()
        body = resp.read()
        assert resp.status == 200 and resp.getheader("Content-Type").startswith(ctype), path
        assert "default-src 'self'" in resp.getheader("Content-Security-Policy")
        assert body
        conn.close()
    conn = http.client.HTTPConnection(host, port, timeout=5)
    conn.request("GET", "/../../etc/passwd")
    assert conn.getresponse().status == 404
    for f in STATIC.iterdir():  # works offline: no CDN, no web fonts, no remote URL at all
        text = f.read_text(encoding="utf-8")
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", text, re.I), f.name
        assert "@import" not in text and "@font-face" not in text, f.name


def test_event_stream_sends_a_full_view_then_ticks_with_the_published_telemetry(server):
    srv, listen = server
    feeder = _Feeder(listen)
    feeder.start()
    try:
        host, port = srv.address
        t_end = time.monotonic() + WAIT_S
        while time.monotonic() < t_end:  # wait until the feeder's tracks and telemetry arrived
            view = srv.view()
            if view["vessels"] and view["vessels"][0]["encounters"] and len(view["tracks"]) == 2:
                break
            time.sleep(0.05)
        events = _events(host, port, want=6)
    finally:
        feeder.stop()
    kinds = [k for k, _ in events]
    assert kinds[0] == "full" and set(kinds[1:]) == {"tick"}, kinds
    full = events[0][1]
    (vessel,) = full["vessels"]
    assert vessel["id"] == "cse1" and vessel["status"] == "live" and len(vessel["history"]) >= 1
    assert vessel["plan"]["planner"] == "sf" and len(vessel["plan"]["segment"]) > 2
    (enc,) = vessel["encounters"]
    assert (enc["obstacle_id"], enc["situation"], enc["role"], enc["tracked"]) == (
        "sil/ts1", "head_on", "give_way", True,
    )  # fmt: skip
    assert {t["key"] for t in full["tracks"]} == {"sil/ts1", "sil/buoy"}
    seqs = [e["seq"] for k, e in events[1:]]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    last = events[-1][1]["vessels"][0]
    assert last["history_end"] >= vessel["history_end"]
    assert srv.sample_failures == 0 and srv.tick_failures == 0


def test_a_client_that_connects_later_gets_the_whole_history(server):
    srv, _ = server
    from guidance_service.wire.codec import encode_message

    for k in range(30):
        with srv.lock:
            msg = tm.state_message("v7", float(k), VesselState(float(k), 0.0, 0.0, 1.0, 0.0, 0.0))
            srv.model.ingest(
                "seaguide/vessels/v7/state", encode_message(msg), "application/protobuf", srv.clock()
            )
    host, port = srv.address
    kind, full = _events(host, port, want=1)[0]
    assert kind == "full"
    assert full["vessels"][0]["history_end"] == 30 and len(full["vessels"][0]["history"]) == 30


def test_snapshot_renders_a_png_of_the_view_without_a_browser(tmp_path):
    m = DashboardModel()
    m.ingest_message(tm.state_message("cse1", 1.0, VesselState(1.0, 2.0, 0.5, 0.3, 0.0, 0.0)), 1.0)
    m.ingest_message(tm.encounters_message("cse1", 1.0, []), 1.0)
    out = render_png(m.view(5.0), tmp_path / "view.png")  # 4 s old: drawn as stale
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    empty = render_png(DashboardModel().view(0.0), tmp_path / "empty.png")
    assert empty.stat().st_size > 1000


def test_snapshot_cli_listens_then_writes_the_picture(tmp_path, capsys):
    listen = _endpoint()
    result: list[int] = []
    target = tmp_path / "snap.png"
    runner = threading.Thread(
        target=lambda: result.append(
            main(["--zenoh-listen", listen, "--snapshot", str(target), "--snapshot-after", "3"])
        )
    )
    runner.start()
    feeder = _Feeder(listen)
    feeder.start()
    runner.join(30.0)
    feeder.stop()
    assert result == [0]
    assert target.read_bytes()[:4] == b"\x89PNG"
    assert re.search(r"wrote .*snap\.png \(1 vessels, 2 tracks\)", capsys.readouterr().out)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--http", "0.0.0.0:8080"], "not a loopback address"),
        (["--http", "localhost"], "not HOST:PORT"),
        (["--http", "127.0.0.1:99999"], "port must be"),
        (["--zenoh-connect", "bogus"], "zenoh endpoint 'bogus'"),
        (["--zenoh-listen", "tcp/10.1.2.3:7447"], "not loopback"),
        (["--zenoh-mode", "client"], "needs at least one connect endpoint"),
        (["--rate-hz", "0"], "--rate-hz must be in"),
        (["--stale-after", "5", "--lost-after", "3"], "--lost-after"),
        (["--snapshot", "x.jpg"], "must end in .png"),
        (["--no-such-flag"], "unrecognized arguments"),
        (["--rate-hz", "fast"], "invalid float value"),
    ],
)
def test_bad_flags_give_one_line_and_status_2(argv, message, capsys):
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("guidance-dashboard: error: ") and message in err, err


def test_http_address_parsing():
    assert parse_http("127.0.0.1:0") == ("127.0.0.1", 0)
    assert parse_http("[::1]:8080") == ("::1", 8080)
    assert parse_http("localhost:80") == ("localhost", 80)
    assert parse_http("0.0.0.0:8080", allow_non_loopback=True) == ("0.0.0.0", 8080)
    with pytest.raises(ValueError, match="loopback"):
        parse_http("example.org:80")


# --------------------------------------------------------------------------- the browser


@pytest.fixture
def playwright_api():
    sync_api = pytest.importorskip(
        "playwright.sync_api",
        reason="the browser test needs the 'playwright' Python package (pip install playwright; "
        "it drives the system chromium, no browser download)",
    )
    if not CHROMIUM.exists():
        pytest.skip(
            "the browser test needs Debian's 'chromium' package (/usr/bin/chromium): apt-get install chromium"
        )
    return sync_api


@pytest.mark.sil
def test_browser_shows_the_vessel_moving_and_an_encounter_label(tmp_path, playwright_api):
    """sil-vessel + guidance-service (thesis scenario 2, head-on) + guidance-dashboard on loopback;
    headless Chromium opens the page; the vessel marker moves and the head-on label appears."""
    dash = Proc(
        "guidance-dashboard",
        [
            sys.executable,
            "-m",
            "guidance_service.dashboard.server",
            "--http",
            "127.0.0.1:0",
            "--zenoh-listen",
            "tcp/127.0.0.1:0",
        ],
        tmp_path / "dashboard.log",
    )
    z = dash.wait_for(ZENOH_LISTENING, 30.0)
    assert z is not None, f"dashboard did not report its Zenoh port:\n{dash.text()[-2000:]}"
    dash_ep = z.group(1)
    seen: dict[str, object] = {}

    def browse(ctx: dict) -> None:
        m = dash.wait_for(r"serving (http://127\.0\.0\.1:\d+/)", 30.0)
        assert m is not None, f"dashboard did not start:\n{dash.text()[-2000:]}"
        url = m.group(1)
        errors: list[str] = []
        with playwright_api.sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                str(tmp_path / "chromium-profile"),
                executable_path=str(CHROMIUM),
                args=CHROMIUM_ARGS,
                headless=True,
                viewport={"width": 1440, "height": 900},
            )
            try:
                page = browser.new_page()
                page.on("pageerror", lambda exc: errors.append(str(exc)))
                page.goto(url)
                page.wait_for_function(
                    "() => window.seaguide && window.seaguide.vessels.cse1"
                    " && window.seaguide.vessels.cse1.north_m !== null",
                    timeout=30_000,
                )
                first = page.evaluate("window.seaguide.vessels.cse1")
                page.wait_for_function(
                    "([n, e]) => { const v = window.seaguide.vessels.cse1;"
                    " return Math.hypot(v.north_m - n, v.east_m - e) > 0.3; }",
                    arg=[first["north_m"], first["east_m"]],
                    timeout=30_000,
                )
                page.wait_for_function(
                    "() => window.seaguide.labels.some(l => l.vessel === 'cse1' && l.obstacle === 'sil/ts1')",
                    timeout=30_000,
                )
                page.wait_for_timeout(500)  # let the camera settle for the picture
                seen["first"] = first
                seen["moved"] = page.evaluate("window.seaguide.vessels.cse1")
                seen["labels"] = page.evaluate("window.seaguide.labels")
                seen["panel_status"] = page.get_attribute('section.vessel[data-vessel="cse1"]', "data-status")
                seen["panel_levels"] = page.eval_on_selector_all(
                    'section.vessel[data-vessel="cse1"] .enc', "rows => rows.map(r => r.dataset.level)"
                )
                seen["events"] = page.evaluate("window.seaguide.events")
                page.screenshot(path=str(tmp_path / "dashboard-e2e.png"))
            finally:
                browser.close()
        seen["errors"] = errors
        ctx["daemon"].stop()  # enough seen: end the run now

    try:
        run_sil_scenario(
            HEAD_ON, "sf", "position", speedup=5.0, out_dir=tmp_path / "sil",
            daemon_overrides={
                "zenoh.connect": [dash_ep], "telemetry.state_hz": 10.0, "timeouts.telemetry_s": 3.0,
            },
            sil_config="[autopilot]\nsetpoint_timeout_s = 3.0\n",
            sil_extra_args=["--zenoh-connect", dash_ep], during=browse, time_limit_s=120.0,
        )  # fmt: skip
    finally:
        dash.stop()
    shot = tmp_path / "dashboard-e2e.png"
    with contextlib.suppress(OSError):
        (REPO / "out").mkdir(exist_ok=True)
        shutil.copyfile(shot, REPO / "out" / "dashboard-e2e.png")
    assert shot.read_bytes()[:4] == b"\x89PNG"
    assert seen.get("errors") == [], seen.get("errors")
    first, moved = seen["first"], seen["moved"]
    assert moved["status"] == "live"
    assert math.hypot(moved["north_m"] - first["north_m"], moved["east_m"] - first["east_m"]) > 0.3
    label = next(lb for lb in seen["labels"] if lb["obstacle"] == "sil/ts1")
    assert label["level"] in ("watch", "risk", "danger")
    assert "head-on" in label["text"] and "CPA" in label["text"] and "TCPA" in label["text"]
    assert seen["panel_status"] == "live" and seen["panel_levels"]
    assert seen["events"] > 3


def _launch(pw, profile: Path):
    return pw.chromium.launch_persistent_context(
        str(profile),
        executable_path=str(CHROMIUM),
        args=CHROMIUM_ARGS,
        headless=True,
        viewport={"width": 1280, "height": 800},
    )


def test_browser_greys_out_a_silent_vessel_with_its_age_and_shows_several_vessels(tmp_path, playwright_api):
    """Two vessels, no configuration: both get a panel; the one that falls silent turns stale
    then lost on the page (badge with its age), the other stays live."""
    from guidance_service.dashboard.view_model import DashboardParams

    listen = _endpoint()
    srv = DashboardServer(
        DashboardParams(stale_after_s=0.5, lost_after_s=1.5), http_host="127.0.0.1", http_port=0
    )
    session = open_session("peer", [listen], [])
    srv.attach(session)
    srv.start()
    keeps, quits = _Feeder(listen, "keeps"), _Feeder(listen, "quits")
    keeps.start()
    quits.start()
    try:
        with playwright_api.sync_playwright() as pw:
            browser = _launch(pw, tmp_path / "profile")
            try:
                page = browser.new_page()
                page.goto(srv.url)
                page.wait_for_function(
                    "() => ['keeps', 'quits'].every(id => window.seaguide.vessels[id]?.status === 'live')",
                    timeout=20_000,
                )
                quits.stop()
                page.wait_for_selector(
                    'section.vessel[data-vessel="quits"][data-status="lost"]', timeout=20_000
                )
                badge = page.text_content('section.vessel[data-vessel="quits"] .badge')
                keeps_status = page.get_attribute('section.vessel[data-vessel="keeps"]', "data-status")
                page.screenshot(path=str(tmp_path / "dashboard-lost.png"))
            finally:
                browser.close()
    finally:
        keeps.stop()
        if quits.is_alive() or not quits.halt.is_set():
            quits.stop()
        srv.stop()
        session.close()
    assert re.fullmatch(r"LOST \d+\.\d s", badge or ""), badge
    assert keeps_status == "live"


def test_a_slow_sse_client_is_resynchronised_instead_of_backlogged():
    import io

    from guidance_service.dashboard.sse import CLIENT_QUEUE_TICKS, Client, sse_event, stream

    client = Client()
    for k in range(CLIENT_QUEUE_TICKS):
        client.offer(sse_event("tick", str(k).encode()))
    assert not client.resync
    client.offer(sse_event("tick", b"late"))
    assert client.resync and client.queue.qsize() == CLIENT_QUEUE_TICKS

    def resync(c: Client) -> bytes:
        c.drop_queued()
        c.resync = False
        return b'{"fresh":1}'

    calls = [0]

    def halted() -> bool:
        calls[0] += 1
        return calls[0] > 3

    out = io.BytesIO()
    client.offer(sse_event("tick", b"x"))  # dropped by the resync
    stream(out, client, b'{"first":1}', resync, halted)
    text = out.getvalue().decode()
    assert text.startswith('retry: 1000\n\nevent: full\ndata: {"first":1}\n\n')
    assert 'event: full\ndata: {"fresh":1}\n\n' in text and "data: x" not in text
    assert text.endswith(": keep-alive\n\n")  # nothing queued after the resync
