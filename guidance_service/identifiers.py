"""Identifier grammar shared by the bus keys, the wire format and the track table (pure).

A *chunk* (track source, track id, vessel id) is one non-empty key segment of at most
:data:`MAX_CHUNK_CHARS` characters without ``/``, the key-expression wildcards ``*``/``$``, the
selector characters ``?``/``#``, whitespace or control characters, and not starting with ``@``
(reserved by Zenoh). A *prefix* is one or more chunks joined by ``/``.
"""

from __future__ import annotations

MAX_CHUNK_CHARS = 128
FORBIDDEN_CHUNK_CHARS = frozenset("/*$?#")


def check_chunk(value: str, what: str = "key chunk") -> str:
    """Return ``value`` if it is a valid single key chunk, else raise ``ValueError``."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{what} must be a non-empty string, got {value!r}")
    if len(value) > MAX_CHUNK_CHARS:
        raise ValueError(f"{what} longer than {MAX_CHUNK_CHARS} characters: {value[:40]!r}...")
    if value.startswith("@"):
        raise ValueError(f"{what} {value!r} must not start with '@' (reserved by Zenoh)")
    for c in value:
        if c in FORBIDDEN_CHUNK_CHARS or c.isspace() or not c.isprintable():
            raise ValueError(f"{what} {value!r} contains {c!r}, not allowed in a Zenoh key chunk")
    return value


def check_prefix(prefix: str, what: str = "key prefix") -> str:
    """Return ``prefix`` (chunks joined by ``/``, no leading/trailing ``/``) or raise ``ValueError``."""
    if not isinstance(prefix, str) or not prefix:
        raise ValueError(f"{what} must be a non-empty string, got {prefix!r}")
    for chunk in prefix.split("/"):
        if not chunk:
            raise ValueError(f"{what} {prefix!r} has an empty chunk (leading, trailing or double '/')")
        check_chunk(chunk, f"{what} {prefix!r}: chunk")
    return prefix
