"""The ports this process is bound to, to report the locator a port-0 listen endpoint resolved to.

Zenoh binds ``tcp/HOST:0`` (or ``udp/``, ``tls/``, ``ws/``, ``quic/`` ...) to a port the kernel
picks but does not tell the session's user which. :func:`resolve_listen_endpoints` finds it among
this process's own sockets (Linux ``/proc/self/fd`` + ``/proc/net/{tcp,tcp6,udp,udp6}``): TCP
sockets in LISTEN state for the TCP-based protocols (``tcp``, ``tls``, ``ws``), unconnected UDP
sockets for the UDP-based ones (``udp``, ``quic``), so a program can print
``listening zenoh=tcp/127.0.0.1:PORT`` and the process that started it connects there: no port is
chosen by binding and closing a probe socket.

Hosts: an IPv4 address, an IPv6 address in brackets (``tcp/[::1]:0``) or ``localhost`` (bound to
127.0.0.1 or ::1); a socket bound to the wildcard (0.0.0.0, ::) counts for every host of its
family. An endpoint is resolved only when it is unambiguous: the port-0 endpoints of one host and
transport must use one protocol (a ``tcp/`` and a ``ws/`` on 127.0.0.1 cannot be told apart) and
find exactly as many candidate ports as they are; anything else (a port given, a Unix socket,
serial, a hostname other than ``localhost``) is returned unchanged, never a guess.
"""

from __future__ import annotations

import ipaddress
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

#: protocol of a Zenoh locator -> the kernel transport it binds
TRANSPORTS = {"tcp": "tcp", "tls": "tcp", "ws": "tcp", "udp": "udp", "quic": "udp"}
#: the ``st`` column of /proc/net/*: TCP LISTEN, UDP unconnected ("close")
_BOUND_STATE = {"tcp": "0A", "udp": "07"}
_ENDPOINT = re.compile(
    r"^(?P<proto>tcp|tls|ws|udp|quic)/"
    r"(?P<host>\d+\.\d+\.\d+\.\d+|\[[0-9A-Fa-f:.]+\]|localhost):(?P<port>\d+)(?P<rest>[#?].*)?$"
)


def _socket_inodes() -> set[str]:
    out: set[str] = set()
    fd_dir = Path("/proc/self/fd")
    try:
        names = os.listdir(fd_dir)
    except OSError:
        return out
    for name in names:
        try:
            target = os.readlink(fd_dir / name)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(target[8:-1])
    return out


def _address(hex_addr: str) -> str:
    """A /proc/net address column (host byte order, 32-bit words) as text: IPv4 dotted or IPv6."""
    raw = bytes.fromhex(hex_addr)
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return str(ipaddress.ip_address(words))


def bound_ports(transport: str) -> set[tuple[str, int]]:
    """``(address, port)`` of every socket of this process bound for ``transport`` (``"tcp"``: in
    LISTEN state; ``"udp"``: unconnected), IPv4 and IPv6 (address text as :mod:`ipaddress` prints
    it); empty where ``/proc`` is not available."""
    if transport not in _BOUND_STATE:
        raise ValueError(f"transport must be 'tcp' or 'udp', got {transport!r}")
    state = _BOUND_STATE[transport]
    mine = _socket_inodes()
    out: set[tuple[str, int]] = set()
    for table in (transport, transport + "6"):
        try:
            lines = Path(f"/proc/net/{table}").read_text(encoding="ascii").splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) < 10 or f[3] != state or f[9] not in mine:
                continue
            if transport == "udp" and not f[2].endswith(":0000"):
                continue  # a connected UDP socket is a client, not a listener
            addr_hex, port_hex = f[1].split(":")
            out.add((_address(addr_hex), int(port_hex, 16)))
    return out


def listening_tcp_ports() -> set[tuple[str, int]]:
    """``(IPv4 address, port)`` of every TCP socket of this process in LISTEN state."""
    return {(a, p) for a, p in bound_ports("tcp") if ":" not in a}


def _host_addresses(host: str) -> set[str]:
    """The socket addresses that serve ``host``: itself and its family's wildcard."""
    if host == "localhost":
        return {"127.0.0.1", "0.0.0.0", "::1", "::"}
    ip = ipaddress.ip_address(host.strip("[]"))
    return {str(ip), "0.0.0.0"} if ip.version == 4 else {str(ip), "::"}


def resolve_listen_endpoints(endpoints: Sequence[str], other_ports: Iterable[int] = ()) -> list[str]:
    """``endpoints`` with each port-0 endpoint (``tcp/A.B.C.D:0``, ``udp/[::1]:0``, ...) replaced by
    the port this process is bound to at that host (module docstring) that is neither another
    endpoint's port nor in ``other_ports`` (e.g. an HTTP server's). An endpoint whose port is not
    0, or whose port cannot be found unambiguously, is returned unchanged."""
    parsed = [_ENDPOINT.match(e) for e in endpoints]
    taken = {int(m["port"]) for m in parsed if m is not None} | set(other_ports)
    zero = [m for m in parsed if m is not None and m["port"] == "0"]
    if not zero:
        return list(endpoints)
    bound = {t: bound_ports(t) for t in {TRANSPORTS[m["proto"]] for m in zero}}
    out = []
    for text, m in zip(endpoints, parsed, strict=True):
        if m is None or m["port"] != "0":
            out.append(text)
            continue
        transport = TRANSPORTS[m["proto"]]
        serves = _host_addresses(m["host"])
        # the port-0 endpoints competing for the same sockets: same transport, overlapping hosts
        group = [
            z for z in zero if TRANSPORTS[z["proto"]] == transport and _host_addresses(z["host"]) & serves
        ]
        ports = sorted({p for a, p in bound[transport] if a in serves and p not in taken})
        if len(ports) != len(group) or len({z["proto"] for z in group}) != 1:
            out.append(text)
            continue
        port = ports[group.index(m)]
        out.append(f"{m['proto']}/{m['host']}:{port}{m['rest'] or ''}")
    return out
