"""The TCP ports this process listens on, to report the locator a port-0 listen endpoint resolved to.

Zenoh binds ``tcp/HOST:0`` to a port the kernel picks but does not tell the session's user which.
:func:`resolve_listen_endpoints` finds it among this process's listening sockets (Linux
``/proc/self/fd`` + ``/proc/net/tcp``, IPv4), so a program can print
``listening zenoh=tcp/127.0.0.1:PORT`` and the process that started it connects there: no
port is chosen by binding and closing a probe socket.
"""

from __future__ import annotations

import os
import re
import socket
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path

_TCP_LISTEN = "0A"
_ENDPOINT = re.compile(r"^(?P<proto>tcp)/(?P<host>\d+\.\d+\.\d+\.\d+):(?P<port>\d+)(?P<rest>[#?].*)?$")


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


def listening_tcp_ports() -> set[tuple[str, int]]:
    """``(IPv4 address, port)`` of every TCP socket of this process in LISTEN state; empty where
    ``/proc`` is not available."""
    mine = _socket_inodes()
    try:
        lines = Path("/proc/net/tcp").read_text(encoding="ascii").splitlines()[1:]
    except OSError:
        return set()
    out: set[tuple[str, int]] = set()
    for line in lines:
        f = line.split()
        if len(f) < 10 or f[3] != _TCP_LISTEN or f[9] not in mine:
            continue
        addr_hex, port_hex = f[1].split(":")
        addr = socket.inet_ntoa(struct.pack("<I", int(addr_hex, 16)))
        out.add((addr, int(port_hex, 16)))
    return out


def resolve_listen_endpoints(endpoints: Sequence[str], other_ports: Iterable[int] = ()) -> list[str]:
    """``endpoints`` with each ``tcp/A.B.C.D:0`` replaced by ``tcp/A.B.C.D:PORT``, the port this
    process listens on at that address (or 0.0.0.0) that is neither another endpoint's port nor in
    ``other_ports`` (e.g. an HTTP server's). An endpoint whose port is not 0, or whose port cannot
    be found unambiguously, is returned unchanged."""
    parsed = [_ENDPOINT.match(e) for e in endpoints]
    taken = {int(m["port"]) for m in parsed if m is not None} | set(other_ports)
    zero = [m for m in parsed if m is not None and m["port"] == "0"]
    if not zero:
        return list(endpoints)
    listening = listening_tcp_ports()
    out = []
    for text, m in zip(endpoints, parsed, strict=True):
        if m is None or m["port"] != "0":
            out.append(text)
            continue
        same_host = [z for z in zero if z["host"] == m["host"]]
        ports = sorted({p for a, p in listening if a in (m["host"], "0.0.0.0") and p not in taken})
        if len(ports) != len(same_host):
            out.append(text)
            continue
        port = ports[same_host.index(m)]
        out.append(f"{m['proto']}/{m['host']}:{port}{m['rest'] or ''}")
    return out
