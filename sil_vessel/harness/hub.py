"""A stand-alone Zenoh hub process: a router (or a listening peer) on explicit endpoints.

``zenohd`` is not installed here (it is not a Python package), but the eclipse-zenoh Python
binding embeds the whole Zenoh runtime, and ``zenoh.open`` accepts ``mode: "router"``. This
module opens such a session and keeps it up until SIGTERM or SIGINT::

    python -m sil_vessel.harness.hub --listen tcp/127.0.0.1:7447 [--mode router|peer]

It prints one line ``READY <endpoint> ...`` on stdout (flushed) once the session is open (an
endpoint given with port 0 as the port it bound, :mod:`guidance_service.bound_ports`), and
exits 0 after a signal; 1 when the session cannot be opened (e.g. the port is in use); 2 for bad
arguments. The configuration follows :func:`guidance_service.bus.session.zenoh_config`:
multicast and gossip scouting off, admin space off, loopback listen endpoints unless
``--allow-non-loopback``.

Topology (measured with eclipse-zenoh 1.10, gossip off): *clients* connected to a router (or to
a listening peer) receive each other's publications; two *peers* connected only through a
router receive nothing from each other. Clients reconnect to a restarted router on the same
endpoint by themselves, and their subscriptions and queryables are re-declared.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from guidance_service.bus.router import serve
from guidance_service.bus.session import zenoh_config

if TYPE_CHECKING:  # pragma: no cover
    import zenoh

HUB_MODES = ("router", "peer")


def hub_config(
    listen: Sequence[str], mode: str = "router", *, allow_non_loopback: bool = False
) -> zenoh.Config:
    """A ``zenoh.Config`` for a hub listening on ``listen`` (no connect endpoints, no scouting):
    :func:`guidance_service.bus.session.zenoh_config`.

    Raises ``ValueError`` for a bad mode, no listen endpoint, or a bad/non-loopback endpoint.
    """
    if mode not in HUB_MODES:
        raise ValueError(f"hub mode must be one of {', '.join(HUB_MODES)}, got {mode!r}")
    if not listen:
        raise ValueError("a hub needs at least one listen endpoint")
    return zenoh_config(mode, tuple(listen), (), allow_non_loopback=allow_non_loopback, allow_router=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the hub until SIGTERM/SIGINT (see the module docstring); returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m sil_vessel.harness.hub", description=__doc__)
    parser.add_argument("--listen", action="append", required=True, help="endpoint, repeatable")
    parser.add_argument("--mode", choices=HUB_MODES, default="router")
    parser.add_argument("--allow-non-loopback", action="store_true")
    args = parser.parse_args(argv)
    try:
        config = hub_config(args.listen, args.mode, allow_non_loopback=args.allow_non_loopback)
    except ValueError as exc:
        print(f"hub: {exc}", file=sys.stderr)
        return 2
    return serve(config, args.listen, "hub", f"zenoh {args.mode} on {args.listen}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
