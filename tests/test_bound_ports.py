"""guidance_service.bound_ports: the locator a port-0 listen endpoint resolved to, found among
the process's own listening sockets, and the readiness line of a child that bound one."""

from __future__ import annotations

import re
import socket
import subprocess
import sys

import pytest

from guidance_service.bound_ports import bound_ports, listening_tcp_ports, resolve_listen_endpoints
from guidance_service.bus.session import open_session


def test_a_listening_socket_of_this_process_is_found_and_a_closed_one_is_not():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert ("127.0.0.1", port) not in listening_tcp_ports()  # bound, not listening
        s.listen()
        assert ("127.0.0.1", port) in listening_tcp_ports()
    assert ("127.0.0.1", port) not in listening_tcp_ports()


def test_endpoints_with_a_port_or_without_one_are_returned_unchanged():
    eps = ["tcp/127.0.0.1:7447", "unixsock-stream//tmp/z.sock", "serial//dev/ttyUSB0", "tcp/example.org:0"]
    assert resolve_listen_endpoints(eps) == eps


def test_a_bound_unconnected_udp_socket_resolves_a_udp_endpoint_a_connected_one_does_not():
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as c,
    ):
        u.bind(("127.0.0.1", 0))
        c.bind(("127.0.0.1", 0))
        c.connect(u.getsockname())  # a client socket: never taken for a listener
        pu, pc = u.getsockname()[1], c.getsockname()[1]
        found = bound_ports("udp")
        assert ("127.0.0.1", pu) in found and ("127.0.0.1", pc) not in found
        others = {p for a, p in found if a in ("127.0.0.1", "0.0.0.0")} - {pu}
        assert resolve_listen_endpoints(["udp/127.0.0.1:0"], others) == [f"udp/127.0.0.1:{pu}"]
        assert resolve_listen_endpoints(["quic/127.0.0.1:0?x=1"], others) == [f"quic/127.0.0.1:{pu}?x=1"]
        assert resolve_listen_endpoints(["tcp/127.0.0.1:0"], others) == ["tcp/127.0.0.1:0"]  # not TCP


def test_ipv6_and_localhost_endpoints_resolve_and_a_wildcard_serves_its_family():
    if not socket.has_ipv6:
        pytest.skip("no IPv6 on this host")
    with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s6:
        try:
            s6.bind(("::1", 0))
        except OSError:
            pytest.skip("no IPv6 loopback on this host")
        s6.listen()
        p6 = s6.getsockname()[1]
        assert ("::1", p6) in bound_ports("tcp") and ("::1", p6) not in listening_tcp_ports()
        others = {p for _a, p in bound_ports("tcp")} - {p6}
        assert resolve_listen_endpoints(["tcp/[::1]:0"], others) == [f"tcp/[::1]:{p6}"]
        assert resolve_listen_endpoints(["tls/[::1]:0#x"], others) == [f"tls/[::1]:{p6}#x"]
        assert resolve_listen_endpoints(["tcp/localhost:0"], others) == [f"tcp/localhost:{p6}"]
        assert resolve_listen_endpoints(["tcp/127.0.0.1:0"], others) == ["tcp/127.0.0.1:0"]  # other family
    with socket.socket() as w:
        w.bind(("0.0.0.0", 0))
        w.listen()
        pw = w.getsockname()[1]
        others = {p for _a, p in bound_ports("tcp")} - {pw}
        assert resolve_listen_endpoints(["ws/127.0.0.1:0"], others) == [f"ws/127.0.0.1:{pw}"]


def test_two_protocols_on_one_transport_and_host_are_left_as_given():
    with socket.socket() as a, socket.socket() as b:
        for s in (a, b):
            s.bind(("127.0.0.1", 0))
            s.listen()
        ours = {p for h, p in listening_tcp_ports() if h in ("127.0.0.1", "0.0.0.0")}
        others = ours - {a.getsockname()[1], b.getsockname()[1]}
        eps = ["tcp/127.0.0.1:0", "ws/127.0.0.1:0"]  # two candidates, no telling which is which
        assert resolve_listen_endpoints(eps, others) == eps


def test_a_zenoh_session_on_udp_tcp6_and_tcp_port_0_reports_locators_clients_connect_to():
    import zenoh

    eps = ["tcp/127.0.0.1:0", "udp/127.0.0.1:0", "tcp/[::1]:0"]
    s = open_session("peer", eps, [])
    try:
        resolved = resolve_listen_endpoints(eps)
        assert all(re.fullmatch(r"(tcp|udp)/(127\.0\.0\.1|\[::1\]):[1-9]\d*", r) for r in resolved), resolved
        for locator in resolved[1:]:  # a client fails to open with no listener there
            client = open_session("client", [], [locator])
            try:
                assert isinstance(client, zenoh.Session)
            finally:
                client.close()
    finally:
        s.close()


def test_a_port_0_endpoint_resolves_only_when_the_port_is_unambiguous():
    with socket.socket() as a, socket.socket() as b:
        for s in (a, b):
            s.bind(("127.0.0.1", 0))
            s.listen()
        pa, pb = a.getsockname()[1], b.getsockname()[1]
        ours = {p for h, p in listening_tcp_ports() if h in ("127.0.0.1", "0.0.0.0")}
        others = ours - {pa}
        assert resolve_listen_endpoints(["tcp/127.0.0.1:0"], others) == [f"tcp/127.0.0.1:{pa}"]
        with_meta = resolve_listen_endpoints(["tcp/127.0.0.1:0#iface=lo"], others)
        assert with_meta == [f"tcp/127.0.0.1:{pa}#iface=lo"]
        # two candidates for one endpoint: left as given, never a guess
        assert resolve_listen_endpoints(["tcp/127.0.0.1:0"], ours - {pa, pb}) == ["tcp/127.0.0.1:0"]


CHILD = """
from guidance_service.bound_ports import resolve_listen_endpoints
from guidance_service.bus.session import open_session
s = open_session("peer", ["tcp/127.0.0.1:0"], [])
print("listening zenoh=" + resolve_listen_endpoints(["tcp/127.0.0.1:0"])[0], flush=True)
input()
s.close()
"""


def test_a_child_listening_on_port_0_reports_a_locator_a_client_connects_to():
    import zenoh

    pipes = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE}
    p = subprocess.Popen([sys.executable, "-c", CHILD], text=True, **pipes)
    try:
        assert p.stdout is not None and p.stdin is not None
        m = re.fullmatch(r"listening zenoh=(tcp/127\.0\.0\.1:([1-9]\d*))", p.stdout.readline().strip())
        assert m, "no readiness line with a bound port"
        client = open_session("client", [], [m.group(1)])  # a client fails to open with no listener there
        try:
            assert isinstance(client, zenoh.Session)
        finally:
            client.close()
    finally:
        if p.stdin is not None:
            p.stdin.close()
        p.wait(30)
