"""Securing the Zenoh bus: the typed ``[zenoh.tls]``, ``[zenoh.auth]`` and
``[zenoh.access_control]`` tables, their mapping to Zenoh's configuration, and the redaction of
paths and secrets in what is shown to others (pure; no ``zenoh`` import, no file access).

:func:`security_settings` is the one mapping of these tables to ``zenoh.Config`` keys
(``transport/link/tls``, ``transport/auth/usrpwd``, ``access_control``); the password is an
argument (read from ``auth.credentials_file`` by the session adapter), never a parameter.
Keys, threat model and the fleet example: ``docs/bus-security.md``.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from typing import Any

from guidance_service.params.schema import ParamError, field_spec

#: endpoint protocols carried over TLS (certificates of ``[zenoh.tls]``)
TLS_PROTOCOLS = ("tls", "quic")
PERMISSIONS = ("allow", "deny")
FLOWS = ("ingress", "egress")
#: the message kinds of Zenoh 1.x's access control
ACL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
LINK_PROTOCOLS = ("tcp", "udp", "tls", "quic", "serial", "unixpipe", "unixsock-stream", "vsock", "ws")
REDACTED = "<redacted>"


def _protocol(endpoint: str) -> str:
    return endpoint.partition("/")[0]


@dataclasses.dataclass(frozen=True, slots=True)
class TlsParams:
    """``[zenoh.tls]``: certificates of the ``tls/`` and ``quic/`` endpoints (PEM file paths)."""

    root_ca_certificate: str = field_spec(
        "", doc="CA certificate (PEM) that signed the other side's certificate; needed to connect over TLS"
    )
    certificate: str = field_spec(
        "", doc="this node's certificate chain (PEM); needed to listen, and to connect with mtls"
    )
    private_key: str = field_spec("", doc="private key (PEM) of the certificate; keep it mode 0600")
    mtls: bool = field_spec(
        False,
        doc="mutual TLS: a listener refuses clients without a certificate signed by root_ca_certificate, "
        "a connector presents its certificate (its common name is the access-control identity)",
    )
    verify_name_on_connect: bool = field_spec(
        True, doc="check that the listener's certificate names the host connected to"
    )

    def check(self, listen: Sequence[str], connect: Sequence[str]) -> None:
        """``ParamError`` (key relative to ``[zenoh]``) when a TLS endpoint lacks a file it needs,
        or when ``mtls`` is on and an endpoint is not TLS (it would bypass the client check)."""
        tls_listen = [e for e in listen if _protocol(e) in TLS_PROTOCOLS]
        tls_connect = [e for e in connect if _protocol(e) in TLS_PROTOCOLS]
        need: list[tuple[str, str]] = []
        if tls_listen:
            need += [("certificate", f"listening on {tls_listen[0]}"), ("private_key", "the certificate")]
            if self.mtls:
                need.append(("root_ca_certificate", "mtls (to verify the clients)"))
        if tls_connect:
            need.append(("root_ca_certificate", f"connecting to {tls_connect[0]}"))
            if self.mtls:
                need.append(("certificate", "mtls (presented to the listener)"))
                need.append(("private_key", "the certificate"))
        for key, why in need:
            if not getattr(self, key):
                raise ParamError(f"tls.{key}", f"a PEM file path is needed for {why}")
        if self.mtls:
            for name, endpoints in (("listen", listen), ("connect", connect)):
                for i, e in enumerate(endpoints):
                    if _protocol(e) not in TLS_PROTOCOLS:
                        raise ParamError(
                            f"{name}[{i}]",
                            f"{e!r} is not tls/ or quic/: with tls.mtls every endpoint must be TLS "
                            "(a plain one would admit clients without a certificate)",
                        )

    @property
    def files(self) -> dict[str, str]:
        """Key -> path of every file set (for the existence check of the adapter)."""
        keys = ("root_ca_certificate", "certificate", "private_key")
        return {f"tls.{k}": getattr(self, k) for k in keys if getattr(self, k)}


@dataclasses.dataclass(frozen=True, slots=True)
class AuthParams:
    """``[zenoh.auth]``: Zenoh's user/password authentication (usrpwd). No password here: files."""

    credentials_file: str = field_spec(
        "",
        doc="file with one line USER:PASSWORD, this node's own credentials (sent when it opens a link); "
        "keep it mode 0600",
    )
    dictionary_file: str = field_spec(
        "",
        doc="file of USER:PASSWORD lines: the only users a listener admits (peer or router that listens)",
    )

    @property
    def files(self) -> dict[str, str]:
        """Key -> path of every file set."""
        keys = ("credentials_file", "dictionary_file")
        return {f"auth.{k}": getattr(self, k) for k in keys if getattr(self, k)}


def check_key_expr(text: str, what: str) -> str:
    """Syntax of a key expression of an ACL rule (chunks joined by ``/``, none empty, no
    ``?``/``#``/whitespace); Zenoh checks the rest when the session opens."""
    if not isinstance(text, str) or not text:
        raise ValueError(f"{what} must be a non-empty key expression")
    for chunk in text.split("/"):
        if not chunk:
            raise ValueError(f"{what} {text!r} has an empty chunk (leading, trailing or double '/')")
        if any(c in "?#" or c.isspace() or not c.isprintable() for c in chunk):
            raise ValueError(f"{what} {text!r} contains a character not allowed in a key expression")
        if "**" in chunk and chunk != "**":
            raise ValueError(f"{what} {text!r}: '**' must be a whole chunk")
    return text


@dataclasses.dataclass(frozen=True, slots=True)
class AclRule:
    """One ``[[zenoh.access_control.rules]]`` entry: allow or deny ``messages`` on ``key_exprs``."""

    id: str = field_spec("", doc="rule id, referenced by policies")
    permission: str = field_spec("allow", choices=PERMISSIONS, doc="allow or deny")
    messages: tuple[str, ...] = field_spec((), choices=ACL_MESSAGES, doc="message kinds the rule applies to")
    flows: tuple[str, ...] = field_spec(
        FLOWS, choices=FLOWS, doc="ingress (from the subject) and/or egress (to the subject)"
    )
    key_exprs: tuple[str, ...] = field_spec((), doc="key expressions, e.g. seaguide/tracks/ais/**")

    def validate(self) -> None:
        """``ParamError`` for an empty id, message list, flow list or key expression list."""
        if not self.id:
            raise ParamError("id", "a rule needs an id")
        for key in ("messages", "flows", "key_exprs"):
            if not getattr(self, key):
                raise ParamError(key, "must list at least one value")
        for i, k in enumerate(self.key_exprs):
            try:
                check_key_expr(k, "key expression")
            except ValueError as exc:
                raise ParamError(f"key_exprs[{i}]", str(exc)) from None


@dataclasses.dataclass(frozen=True, slots=True)
class AclSubject:
    """One ``[[zenoh.access_control.subjects]]`` entry: who a remote node is. Within a subject
    the properties given must all match (any value of each list); subjects are alternatives."""

    id: str = field_spec("", doc="subject id, referenced by policies")
    cert_common_names: tuple[str, ...] = field_spec((), doc="certificate common names (tls.mtls)")
    usernames: tuple[str, ...] = field_spec((), doc="usrpwd user names (auth)")
    interfaces: tuple[str, ...] = field_spec((), doc="network interfaces, e.g. lo")
    link_protocols: tuple[str, ...] = field_spec((), choices=LINK_PROTOCOLS, doc="link protocols")
    zids: tuple[str, ...] = field_spec((), doc="Zenoh ids (hex)")

    def validate(self) -> None:
        """``ParamError`` for an empty id or a subject that matches nothing specific."""
        if not self.id:
            raise ParamError("id", "a subject needs an id")
        props = ("cert_common_names", "usernames", "interfaces", "link_protocols", "zids")
        if not any(getattr(self, p) for p in props):
            raise ParamError("id", f"subject {self.id!r} needs at least one of {', '.join(props)}")
        for z in self.zids:
            if not re.fullmatch(r"[0-9a-f]{1,32}", z):
                raise ParamError("zids", f"{z!r} is not a Zenoh id (1 to 32 lowercase hex digits)")


@dataclasses.dataclass(frozen=True, slots=True)
class AclPolicy:
    """One ``[[zenoh.access_control.policies]]`` entry: ``rules`` apply to ``subjects``."""

    id: str = field_spec("", doc="optional policy id")
    rules: tuple[str, ...] = field_spec((), doc="rule ids")
    subjects: tuple[str, ...] = field_spec((), doc="subject ids")

    def validate(self) -> None:
        """``ParamError`` for an empty rule or subject list."""
        for key in ("rules", "subjects"):
            if not getattr(self, key):
                raise ParamError(key, "must list at least one id")


@dataclasses.dataclass(frozen=True, slots=True)
class AccessControlParams:
    """``[zenoh.access_control]``: Zenoh's ACL, enforced by this node on what it exchanges with
    the remote nodes connected to it (a router or a listening peer is the place for it)."""

    enabled: bool = field_spec(False, doc="enforce the access-control list")
    default_permission: str = field_spec("deny", choices=PERMISSIONS, doc="for messages no policy matches")
    rules: tuple[AclRule, ...] = field_spec(
        (), doc="array of tables {id, permission, messages, flows, key_exprs} (docs/bus-security.md)"
    )
    subjects: tuple[AclSubject, ...] = field_spec(
        (), doc="array of tables {id, cert_common_names, usernames, interfaces, link_protocols, zids}"
    )
    policies: tuple[AclPolicy, ...] = field_spec(
        (), doc="array of tables {id, rules, subjects}: the rules granted to the subjects"
    )

    def validate(self) -> None:
        """``ParamError`` naming the entry for a duplicate id or a policy naming an unknown id."""
        for key, items in (("rules", self.rules), ("subjects", self.subjects)):
            seen: set[str] = set()
            for i, item in enumerate(items):
                if item.id in seen:
                    raise ParamError(f"{key}[{i}].id", f"duplicate id {item.id!r}")
                seen.add(item.id)
        rule_ids = {r.id for r in self.rules}
        subject_ids = {s.id for s in self.subjects}
        for i, p in enumerate(self.policies):
            for key, known in (("rules", rule_ids), ("subjects", subject_ids)):
                for j, ref in enumerate(getattr(p, key)):
                    if ref not in known:
                        raise ParamError(f"policies[{i}].{key}[{j}]", f"no {key[:-1]} has id {ref!r}")


def _drop_empty(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items() if v not in ((), "", None)}


def security_settings(
    tls: TlsParams,
    auth: AuthParams,
    access_control: AccessControlParams,
    *,
    credentials: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """The ``zenoh.Config`` keys (``insert_json5`` paths -> JSON values) of the security tables.

    TLS: ``certificate``/``private_key`` are both the listen and the connect pair, ``mtls`` is
    ``enable_mtls``. Auth: ``credentials`` = (user, password) of ``auth.credentials_file``,
    ``dictionary_file`` as is. ACL: the tables one to one (empty lists left out). Nothing is
    emitted for a table left at its defaults.
    """
    out: dict[str, Any] = {}
    t: dict[str, Any] = {}
    if tls.root_ca_certificate:
        t["root_ca_certificate"] = tls.root_ca_certificate
    if tls.certificate:
        t["listen_certificate"] = t["connect_certificate"] = tls.certificate
    if tls.private_key:
        t["listen_private_key"] = t["connect_private_key"] = tls.private_key
    if t or tls.mtls:
        t["enable_mtls"] = tls.mtls
        t["verify_name_on_connect"] = tls.verify_name_on_connect
        out["transport/link/tls"] = t
    u: dict[str, Any] = {}
    if credentials is not None:
        u["user"], u["password"] = credentials
    if auth.dictionary_file:
        u["dictionary_file"] = auth.dictionary_file
    if u:
        out["transport/auth/usrpwd"] = u
    acl = access_control
    if acl.enabled:
        out["access_control"] = {
            "enabled": True,
            "default_permission": acl.default_permission,
            "rules": [_drop_empty(dataclasses.asdict(r)) for r in acl.rules],
            "subjects": [_drop_empty(dataclasses.asdict(s)) for s in acl.subjects],
            "policies": [_drop_empty(dataclasses.asdict(p)) for p in acl.policies],
        }
    return out


def parse_credentials(text: str, what: str = "credentials file") -> tuple[str, str]:
    """``(user, password)`` of the first non-blank, non-``#`` line ``USER:PASSWORD``; ``ValueError``
    (which never quotes the password) for anything else."""
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not user or not password:
            raise ValueError(f"{what}: expected one line USER:PASSWORD (user and password non-empty)")
        if any(c.isspace() for c in user):
            raise ValueError(f"{what}: the user name contains whitespace")
        return user, password
    raise ValueError(f"{what}: no USER:PASSWORD line")


# ------------------------------------------------------------------ redaction

# a usrpwd user name is half of a credential: the ACL's usernames are hidden too
_SECRET_WORDS = (
    "password",
    "secret",
    "token",
    "credential",
    "private_key",
    "certificate",
    "passphrase",
    "username",
)
_PATH_SUFFIXES = ("_file", "_path", "_dir", "_directory")
_ENDPOINT = re.compile(r"^[a-z][a-z0-9-]*/")
_UNIX_ENDPOINT = re.compile(r"^(unixsock-stream|unixpipe)/")


def is_sensitive_key(key: str) -> bool:
    """Whether a configuration key names a secret or a file/directory path."""
    k = str(key).lower()
    return k.endswith(_PATH_SUFFIXES) or any(w in k for w in _SECRET_WORDS) or k in ("path", "file")


def _looks_like_path(text: str) -> bool:
    return text.startswith(("/", "~", "./", "../")) or bool(re.match(r"^[A-Za-z]:[\\/]", text))


def redact_value(text: str) -> str:
    """A string with its paths hidden: a path -> ``<redacted>``; a Zenoh endpoint keeps its
    protocol and address but loses its ``#config`` (which may name key files) and a unix socket
    endpoint its path."""
    if _looks_like_path(text):
        return REDACTED
    if _ENDPOINT.match(text):
        if _UNIX_ENDPOINT.match(text):
            return text.partition("/")[0] + "/" + REDACTED
        head, sep, _config = text.partition("#")
        return head + ("#" + REDACTED if sep else "")
    return text


def redact(obj: Any, key: str = "") -> Any:
    """A deep copy of a configuration mapping (``to_mapping`` of a parameter object) for others to
    read: values under a sensitive key (:func:`is_sensitive_key`) become ``<redacted>`` when set
    (an empty string stays empty, so "unset" stays visible); other strings go through
    :func:`redact_value`. Numbers, booleans and structure are kept."""
    if isinstance(obj, Mapping):
        return {k: redact(v, str(k)) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [redact(v, key) for v in obj]
    if isinstance(obj, str):
        if key and is_sensitive_key(key):
            return REDACTED if obj else ""
        return redact_value(obj)
    return obj
