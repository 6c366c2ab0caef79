"""``HOST:PORT`` and ``[IPv6]:PORT`` addresses: the one parser the bus and the dashboard share."""

from __future__ import annotations


def split_host_port(text: str, what: str) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` or ``[ADDR]:PORT`` (port in 0..65535, 0 = any free one).

    ``ValueError`` naming ``what`` (e.g. ``"--http 'x'"``) for an empty host, a bad port, or an
    unbracketed IPv6 address.
    """
    if text.startswith("["):
        host, bracket, rest = text[1:].partition("]")
        if not bracket or not rest.startswith(":"):
            raise ValueError(f"{what}: IPv6 address must be [addr]:port")
        port_text = rest[1:]
    else:
        host, colon, port_text = text.rpartition(":")
        if not colon or ":" in host:
            raise ValueError(f"{what} is not HOST:PORT ([ADDR]:PORT for IPv6)")
    if not host:
        raise ValueError(f"{what}: empty host")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"{what}: port must be 0..65535, got {port_text!r}")
    return host, int(port_text)
