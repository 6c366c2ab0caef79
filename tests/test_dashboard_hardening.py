"""The dashboard against hostile clients: timeouts, a connection cap, Host/Origin checks (DNS
rebinding), a rate-limited snapshot off by default on a non-loopback bind, and bounded vessels.
Real loopback HTTP."""

from __future__ import annotations

import http.client
import socket
import time

import pytest

from guidance_service.dashboard.http_server import HttpGuard
from guidance_service.dashboard.server import DashboardServer
from guidance_service.dashboard.view_model import DashboardModel, DashboardParams
from guidance_service.wire import telemetry_pb2 as pb


@pytest.fixture
def served():
    made = []

    def make(**guard) -> DashboardServer:
        g = HttpGuard.for_bind("127.0.0.1", **guard)
        srv = DashboardServer(http_host="127.0.0.1", http_port=0, rate_hz=10.0, guard=g)
        srv.start()
        made.append(srv)
        return srv

    yield make
    for srv in made:
        srv.stop()


def _get(srv: DashboardServer, path: str, headers: dict | None = None) -> tuple[int, bytes]:
    host, port = srv.address
    conn = http.client.HTTPConnection(host, port, timeout=10.0)
    try:
        conn.request("GET", path, headers=headers or {})
        r = conn.getresponse()
        return r.status, r.read()
    finally:
        conn.close()


def _closed_within(sock: socket.socket, timeout_s: float) -> bool:
    sock.settimeout(timeout_s)
    try:
        return sock.recv(1024) == b""
    except TimeoutError:
        return False
    except ConnectionResetError:
        return True


def test_half_sent_requests_time_out_and_connections_beyond_the_cap_are_closed(served):
    srv = served(timeout_s=0.5, max_connections=3)
    host, port = srv.address
    socks = [socket.create_connection((host, port)) for _ in range(3)]
    try:
        for s in socks:
            s.sendall(b"GET /view.json HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # never finished
        time.sleep(0.1)
        extra = socket.create_connection((host, port))
        assert _closed_within(extra, 2.0)  # the fourth is refused while three are held
        extra.close()
        assert srv.guard.refused_connections >= 1
        assert all(_closed_within(s, 3.0) for s in socks)  # the held ones are dropped by the timeout
    finally:
        for s in socks:
            s.close()
    deadline = time.monotonic() + 3.0
    while srv.guard._active and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _get(srv, "/view.json")[0] == 200


def test_a_foreign_host_or_origin_is_refused_dns_rebinding(served):
    srv = served()
    port = srv.address[1]
    assert _get(srv, "/view.json", {"Host": "attacker.example:8080"})[0] == 403
    assert (
        _get(srv, "/view.json", {"Host": f"127.0.0.1:{port}", "Origin": "http://attacker.example"})[0] == 403
    )
    assert (
        _get(srv, "/view.json", {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"})[0] == 200
    )
    assert _get(srv, "/", {"Host": f"127.0.0.1:{port}"})[0] == 200
    assert srv.guard.refused_hosts == 2


def test_allowed_host_names_are_accepted():
    g = HttpGuard.for_bind("0.0.0.0", allowed_hosts=("boat.local",))
    assert g.host_allowed("boat.local:8080") and g.host_allowed("[::1]:80") and g.host_allowed("10.0.0.2")
    assert not g.host_allowed("evil.example") and not g.host_allowed(None) and not g.host_allowed("")
    assert not g.origin_allowed("https://boat.local") and g.origin_allowed(None)


def test_the_snapshot_is_rate_limited(served):
    srv = served(snapshot_interval_s=30.0)
    status, body = _get(srv, "/snapshot.png")
    assert status == 200 and body.startswith(b"\x89PNG")
    assert _get(srv, "/snapshot.png")[0] == 429
    assert srv.guard.refused_snapshots == 1


def test_the_snapshot_is_off_by_default_on_a_non_loopback_bind(served):
    assert not HttpGuard.for_bind("0.0.0.0").snapshot_enabled
    assert not HttpGuard.for_bind("192.168.1.20").snapshot_enabled
    assert HttpGuard.for_bind("0.0.0.0", snapshot=True).snapshot_enabled
    assert HttpGuard.for_bind("::1").snapshot_enabled
    srv = served(snapshot=False)
    assert _get(srv, "/snapshot.png")[0] == 404


def _state(vid: str) -> pb.VesselState:
    m = pb.VesselState()
    m.vessel_id = vid
    m.timestamp_s = 1.0
    return m


def test_vessels_are_dropped_after_a_default_age_and_capped_in_number():
    p = DashboardParams(max_vessels=3)
    assert p.vessel_drop_after_s > p.lost_after_s  # a default age, not "never"
    m = DashboardModel(p)
    for i in range(5):
        m.ingest_message(_state(f"v{i}"), 0.0)
    assert sorted(m.vessels) == ["v0", "v1", "v2"]
    assert m.rejected["too_many_vessels"] == 2
    m.tick(p.vessel_drop_after_s + 1.0)
    assert m.vessels == {}
    assert m.ingest_message(_state("v4"), p.vessel_drop_after_s + 2.0)
