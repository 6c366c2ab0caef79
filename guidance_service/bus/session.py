"""Zenoh sessions on explicit endpoints only (eclipse-zenoh 1.x).

Every session is built by :func:`zenoh_config`: ``mode`` ``peer`` or ``client`` (no router);
``listen/endpoints`` and ``connect/endpoints`` exactly as given (an empty listen list listens
nowhere); multicast and gossip scouting off (a session talks only to the endpoints named; a
listening peer routes for its clients, a peer does not forward between two other peers); the
admin space off. A listen endpoint that is not loopback (``127.0.0.0/8``, ``::1``,
``localhost``, a unix socket) is refused unless ``allow_non_loopback=True``; connect endpoints
may name any host.

Endpoints are ``<protocol>/<host>:<port>[?metadata][#config]`` with protocol ``tcp``, ``udp``,
``tls``, ``quic`` or ``ws``, or ``unixsock-stream/<path>``; listen port 0 picks a free port.
Opening: a *client* fails (:class:`ZenohOpenError`) when no connect endpoint answers; a *peer*
opens and keeps retrying its connect endpoints; a listen endpoint in use fails the open.
Topologies: ``docs/links.md``.
"""

from __future__ import annotations

import ipaddress
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from guidance_service.hostport import split_host_port
from guidance_service.params.schema import ParamError, field_spec

if TYPE_CHECKING:  # pragma: no cover
    import zenoh

MODES = ("peer", "client")
IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
UNIX_PROTOCOLS = ("unixsock-stream",)
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class ZenohOpenError(RuntimeError):
    """``zenoh.open`` failed (no reachable connect endpoint for a client, port in use, ...)."""


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed Zenoh endpoint. ``host`` is the path for a unix socket; ``port`` is then None."""

    text: str
    protocol: str
    host: str
    port: int | None

    @property
    def is_loopback(self) -> bool:
        if self.protocol in UNIX_PROTOCOLS:
            return True
        if self.host.lower() == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False  # a host name: may resolve to anything


def parse_endpoint(endpoint: str) -> Endpoint:
    """Parse and check the syntax of a Zenoh endpoint; ``ValueError`` with the reason."""
    if not isinstance(endpoint, str) or not endpoint.strip():
        raise ValueError(f"zenoh endpoint must be a non-empty string, got {endpoint!r}")
    if endpoint != endpoint.strip() or any(c.isspace() for c in endpoint):
        raise ValueError(f"zenoh endpoint {endpoint!r} contains whitespace")
    address = endpoint.split("#", 1)[0].split("?", 1)[0]
    protocol, sep, rest = address.partition("/")
    if not sep or not rest:
        raise ValueError(f"zenoh endpoint {endpoint!r} is not <protocol>/<address>, e.g. {DEFAULT_ENDPOINT}")
    if protocol in UNIX_PROTOCOLS:
        return Endpoint(endpoint, protocol, rest, None)
    if protocol not in IP_PROTOCOLS:
        allowed = ", ".join(IP_PROTOCOLS + UNIX_PROTOCOLS)
        raise ValueError(f"zenoh endpoint {endpoint!r}: unknown protocol {protocol!r} (allowed: {allowed})")
    host, port = split_host_port(rest, f"zenoh endpoint {endpoint!r}")
    return Endpoint(endpoint, protocol, host, port)


def check_endpoints(
    listen: Sequence[str], connect: Sequence[str], *, allow_non_loopback: bool = False
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Validate listen and connect endpoint lists (see the module docstring); returns them as tuples."""
    if isinstance(listen, str) or isinstance(connect, str):
        raise ValueError("listen and connect must be lists of endpoints, not a single string")
    for text in listen:
        ep = parse_endpoint(text)
        if not ep.is_loopback and not allow_non_loopback:
            raise ValueError(
                f"zenoh listen endpoint {text!r} is not loopback; listening on a network interface "
                "needs allow_non_loopback = true"
            )
    for text in connect:
        ep = parse_endpoint(text)
        if ep.port == 0:
            raise ValueError(f"zenoh connect endpoint {text!r}: port 0 cannot be connected to")
    return tuple(listen), tuple(connect)


def zenoh_config(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
) -> zenoh.Config:
    """A ``zenoh.Config`` using only the given endpoints, multicast and gossip scouting off.

    Raises ``ValueError`` for a bad mode or endpoint, a non-loopback listen endpoint without
    ``allow_non_loopback``, a client with listen endpoints or without connect endpoints.
    """
    import zenoh

    if mode not in MODES:
        raise ValueError(f"zenoh mode must be one of {', '.join(MODES)}, got {mode!r}")
    listen_t, connect_t = check_endpoints(listen, connect, allow_non_loopback=allow_non_loopback)
    if mode == "client":
        if listen_t:
            raise ValueError("a zenoh client does not listen: give connect endpoints only (or use mode peer)")
        if not connect_t:
            raise ValueError("a zenoh client needs at least one connect endpoint")
    config = zenoh.Config()
    settings = {
        "mode": mode,
        "listen/endpoints": list(listen_t),
        "listen/exit_on_failure": True,
        "connect/endpoints": list(connect_t),
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "adminspace/enabled": False,
    }
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as exc:  # zenoh.ZError: zenoh's own endpoint parser disagrees
            raise ValueError(f"zenoh config {key} = {value!r} rejected: {exc}") from None
    return config


def open_session(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
) -> zenoh.Session:
    """Open a session with :func:`zenoh_config`. ``ValueError`` for bad arguments,
    :class:`ZenohOpenError` when Zenoh cannot open it. Close it with ``session.close()``."""
    import zenoh

    config = zenoh_config(mode, listen, connect, allow_non_loopback=allow_non_loopback)
    try:
        return zenoh.open(config)
    except Exception as exc:
        raise ZenohOpenError(
            f"cannot open zenoh {mode} (listen={list(listen)}, connect={list(connect)}): {exc}"
        ) from exc


@dataclass(frozen=True, slots=True)
class ZenohParams:
    """The ``[zenoh]`` table shared by ``guidance-service`` and ``sil-vessel``."""

    mode: str = field_spec("peer", choices=MODES, doc="peer or client")
    listen: tuple[str, ...] = field_spec((), doc="endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: tuple[str, ...] = field_spec((), doc="endpoints to connect to")
    allow_non_loopback: bool = field_spec(False, doc="allow listening on non-loopback interfaces")

    def validate(self) -> None:
        """Raise ``ParamError`` naming the key for bad endpoints or an inconsistent mode."""
        for key, endpoints in (("listen", self.listen), ("connect", self.connect)):
            for i, text in enumerate(endpoints):
                try:
                    if key == "listen":
                        check_endpoints((text,), (), allow_non_loopback=self.allow_non_loopback)
                    else:
                        check_endpoints((), (text,))
                except ValueError as exc:
                    raise ParamError(f"{key}[{i}]", str(exc)) from None
        if self.mode == "client" and self.listen:
            raise ParamError("listen", 'a zenoh client does not listen (use mode = "peer")')
        if self.mode == "client" and not self.connect:
            raise ParamError("connect", "a zenoh client needs at least one connect endpoint")

    def open(self) -> zenoh.Session:
        """:func:`open_session` with these parameters."""
        return open_session(self.mode, self.listen, self.connect, allow_non_loopback=self.allow_non_loopback)
