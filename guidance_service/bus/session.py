"""Zenoh sessions on explicit endpoints only (eclipse-zenoh 1.x).

Every session is built by :func:`zenoh_config` from the settings of :func:`zenoh_settings` (the
one mapping of our keys to Zenoh's): ``mode`` ``peer`` or ``client`` (``router`` only for
:mod:`guidance_service.bus.router`);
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
Security (``[zenoh.tls]``, ``[zenoh.auth]``, ``[zenoh.access_control]``,
:mod:`guidance_service.bus.security`): their settings follow the endpoint settings; every file
named is checked to be a readable file (a ``ValueError`` naming the key, a warning for a private
key or password file readable by group or others), and the credentials file is read, when the
``zenoh.Config`` is built; the password exists only in that object. Topologies:
``docs/links.md``; the secured bus: ``docs/bus-security.md``.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from guidance_service.bus.security import (
    TLS_PROTOCOLS,
    AccessControlParams,
    AuthParams,
    TlsParams,
    parse_credentials,
    security_settings,
)
from guidance_service.hostport import split_host_port
from guidance_service.params.schema import ParamError, field_spec

if TYPE_CHECKING:  # pragma: no cover
    import zenoh

log = logging.getLogger(__name__)

MODES = ("peer", "client")
#: the modes :func:`zenoh_config` builds; ``router`` only for ``guidance_service.bus.router``
SESSION_MODES = (*MODES, "router")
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


def check_secret_file(key: str, path: str, *, private: bool = False) -> None:
    """``ValueError`` naming ``key`` when ``path`` is not a readable regular file; with
    ``private``, a warning (logged, not fatal) when it is readable by group or others."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ValueError(f"zenoh.{key}: cannot read {path!r}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"zenoh.{key}: {path!r} is not a regular file")
    if not os.access(path, os.R_OK):
        raise ValueError(f"zenoh.{key}: {path!r} is not readable")
    if private and st.st_mode & 0o077:
        log.warning(
            "zenoh.%s: %s is readable by group or others (mode %o); chmod 600 it",
            key,
            path,
            st.st_mode & 0o777,
        )


def read_credentials(path: str) -> tuple[str, str]:
    """``(user, password)`` of ``auth.credentials_file`` (:func:`parse_credentials`); ``ValueError``
    naming the key (never quoting the password)."""
    check_secret_file("auth.credentials_file", path, private=True)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read(4096)
        return parse_credentials(text, f"zenoh.auth.credentials_file {path!r}")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"zenoh.auth.credentials_file: cannot read {path!r}: {exc}") from None


def zenoh_settings(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
    tls: TlsParams | None = None,
    auth: AuthParams | None = None,
    access_control: AccessControlParams | None = None,
    credentials: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """The ``zenoh.Config`` keys (``insert_json5`` path -> JSON value) of a session: the one
    mapping of our parameters to Zenoh's configuration (pure: no file is read). ``ValueError``
    as :func:`zenoh_config` for bad modes, endpoints or missing TLS keys."""
    if mode not in SESSION_MODES:
        raise ValueError(f"zenoh mode must be one of {', '.join(MODES)}, got {mode!r}")
    listen_t, connect_t = check_endpoints(listen, connect, allow_non_loopback=allow_non_loopback)
    if mode == "client":
        if listen_t:
            raise ValueError("a zenoh client does not listen: give connect endpoints only (or use mode peer)")
        if not connect_t:
            raise ValueError("a zenoh client needs at least one connect endpoint")
    tls = tls or TlsParams()
    try:
        tls.check(listen_t, connect_t)
    except ParamError as exc:
        raise ValueError(f"zenoh.{exc}") from None
    settings: dict[str, Any] = {
        "mode": mode,
        "listen/endpoints": list(listen_t),
        "listen/exit_on_failure": True,
        "connect/endpoints": list(connect_t),
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "adminspace/enabled": False,
    }
    settings.update(
        security_settings(
            tls, auth or AuthParams(), access_control or AccessControlParams(), credentials=credentials
        )
    )
    return settings


def zenoh_config(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
    tls: TlsParams | None = None,
    auth: AuthParams | None = None,
    access_control: AccessControlParams | None = None,
    allow_router: bool = False,
) -> zenoh.Config:
    """A ``zenoh.Config`` using only the given endpoints, multicast and gossip scouting off, and
    the security tables (module docstring).

    Raises ``ValueError`` for a bad mode or endpoint, a non-loopback listen endpoint without
    ``allow_non_loopback``, a client with listen endpoints or without connect endpoints, a TLS
    endpoint without the certificates it needs, a missing file or a bad credentials file. Mode
    ``router`` only with ``allow_router`` (:mod:`guidance_service.bus.router`). A non-loopback
    listen endpoint that is not ``tls/`` or ``quic/`` is logged as a warning.
    """
    import zenoh

    if mode not in MODES and not (allow_router and mode == "router"):
        raise ValueError(f"zenoh mode must be one of {', '.join(MODES)}, got {mode!r}")

    tls = tls or TlsParams()
    auth = auth or AuthParams()
    args: dict[str, Any] = {
        "allow_non_loopback": allow_non_loopback,
        "tls": tls,
        "auth": auth,
        "access_control": access_control,
    }
    settings = zenoh_settings(mode, listen, connect, **args)  # the syntax first, then the files
    for text in listen:
        ep = parse_endpoint(text)
        if not ep.is_loopback and ep.protocol not in TLS_PROTOCOLS:
            log.warning(
                "zenoh listens on %s without TLS: anyone who reaches it can join the bus "
                "(docs/bus-security.md)",
                text,
            )
    for key, path in tls.files.items():
        check_secret_file(key, path, private=key == "tls.private_key")
    if auth.dictionary_file:
        check_secret_file("auth.dictionary_file", auth.dictionary_file, private=True)
    if auth.credentials_file:
        credentials = read_credentials(auth.credentials_file)
        settings = zenoh_settings(mode, listen, connect, credentials=credentials, **args)
    config = zenoh.Config()
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as exc:  # zenoh.ZError: zenoh's own parser disagrees
            shown = "(credentials)" if key == "transport/auth/usrpwd" else repr(value)
            raise ValueError(f"zenoh config {key} = {shown} rejected: {exc}") from None
    return config


def open_session(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
    tls: TlsParams | None = None,
    auth: AuthParams | None = None,
    access_control: AccessControlParams | None = None,
) -> zenoh.Session:
    """Open a session with :func:`zenoh_config`. ``ValueError`` for bad arguments,
    :class:`ZenohOpenError` when Zenoh cannot open it (for a TLS client: also a certificate the
    listener refuses). Close it with ``session.close()``."""
    import zenoh

    config = zenoh_config(
        mode,
        listen,
        connect,
        allow_non_loopback=allow_non_loopback,
        tls=tls,
        auth=auth,
        access_control=access_control,
    )
    try:
        return zenoh.open(config)
    except Exception as exc:
        raise ZenohOpenError(
            f"cannot open zenoh {mode} (listen={list(listen)}, connect={list(connect)}): {exc}"
        ) from exc


@dataclass(frozen=True, slots=True)
class ZenohParams:
    """The ``[zenoh]`` table of every command that opens a session (``guidance-service``,
    ``sil-vessel``, ``guidance-dashboard --zenoh-config``)."""

    mode: str = field_spec("peer", choices=MODES, doc="peer or client")
    listen: tuple[str, ...] = field_spec((), doc="endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: tuple[str, ...] = field_spec((), doc="endpoints to connect to")
    allow_non_loopback: bool = field_spec(False, doc="allow listening on non-loopback interfaces")
    tls: TlsParams = field_spec(TlsParams(), doc="certificates of tls/ and quic/ endpoints")
    auth: AuthParams = field_spec(AuthParams(), doc="user/password authentication (usrpwd)")
    access_control: AccessControlParams = field_spec(
        AccessControlParams(), doc="Zenoh access-control list enforced by this node"
    )

    def validate(self) -> None:
        """Raise ``ParamError`` naming the key for bad endpoints, an inconsistent mode, or a TLS
        endpoint without the certificate keys it needs."""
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
        self.tls.check(self.listen, self.connect)

    def config(self) -> zenoh.Config:
        """:func:`zenoh_config` with these parameters."""
        return zenoh_config(
            self.mode,
            self.listen,
            self.connect,
            allow_non_loopback=self.allow_non_loopback,
            tls=self.tls,
            auth=self.auth,
            access_control=self.access_control,
        )

    def open(self) -> zenoh.Session:
        """:func:`open_session` with these parameters."""
        return open_session(
            self.mode,
            self.listen,
            self.connect,
            allow_non_loopback=self.allow_non_loopback,
            tls=self.tls,
            auth=self.auth,
            access_control=self.access_control,
        )


def zenoh_params_from_flags(
    config_file: str | None,
    mode: str | None = None,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    *,
    allow_non_loopback: bool = False,
) -> ZenohParams:
    """The ``[zenoh]`` table of ``config_file`` (TOML; None: the defaults) with command-line flags
    over it: ``mode`` when given, ``listen``/``connect`` when non-empty (they replace the lists),
    ``allow_non_loopback`` when true. ``ParamError`` naming the key (``zenoh.tls.certificate``)."""
    from guidance_service.params.load import read_toml
    from guidance_service.params.schema import from_mapping

    data: dict[str, Any] = {}
    if config_file:
        table = read_toml(config_file).get("zenoh", {})
        if not isinstance(table, dict):
            raise ParamError("zenoh", f"{config_file}: expected a [zenoh] table")
        data = dict(table)
    if mode is not None:
        data["mode"] = mode
    if listen:
        data["listen"] = list(listen)
    if connect:
        data["connect"] = list(connect)
    if allow_non_loopback:
        data["allow_non_loopback"] = True
    return from_mapping(ZenohParams, data, "zenoh")
