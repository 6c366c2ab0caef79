"""guidance_service.bound_ports: the locator a port-0 listen endpoint resolved to, found among
the process's own listening sockets, and the readiness line of a child that bound one."""

from __future__ import annotations

import re
import socket
import subprocess
import sys

from guidance_service.bound_ports import listening_tcp_ports, resolve_listen_endpoints
from guidance_service.bus.session import open_session


def test_a_listening_socket_of_this_process_is_found_and_a_closed_one_is_not():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert ("127.0.0.1", port) not in listening_tcp_ports()  # bound, not listening
        s.listen()
        assert ("127.0.0.1", port) in listening_tcp_ports()
    assert ("127.0.0.1", port) not in listening_tcp_ports()


def test_endpoints_with_a_port_or_another_protocol_are_returned_unchanged():
    eps = ["tcp/127.0.0.1:7447", "udp/127.0.0.1:0", "tcp/[::1]:0", "serial//dev/ttyUSB0"]
    assert resolve_listen_endpoints(eps) == eps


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
