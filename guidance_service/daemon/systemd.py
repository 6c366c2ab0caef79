"""systemd service notifications (``sd_notify``) written by hand: one datagram per state on the
AF_UNIX socket named by ``$NOTIFY_SOCKET`` (a leading ``@`` is the abstract namespace).

:class:`Notifier` sends ``READY=1`` once the links are open, ``WATCHDOG=1`` from the main loop at
most every half of ``$WATCHDOG_USEC`` (so ``WatchdogSec=`` restarts a hung daemon) and
``STOPPING=1`` on the way out. Without ``$NOTIFY_SOCKET`` (not under systemd, or ``Type=simple``)
every call is a no-op; ``$WATCHDOG_PID``, when set, must be this process. A failed send is
counted, never raised.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


class Notifier:
    """sd_notify client (module docstring). ``keepalive(now_s)`` takes a monotonic time."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        addr = env.get("NOTIFY_SOCKET", "")
        if addr.startswith("@"):
            addr = "\0" + addr[1:]
        self.address = addr or None
        self.watchdog_s: float | None = None
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        if usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
            self.watchdog_s = int(usec) / 1e6
        self.sent = 0
        self.failures = 0
        self._next_keepalive = -float("inf")

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def notify(self, state: str) -> bool:
        """Send one state datagram (e.g. ``"READY=1"``); False when off or the send failed."""
        if self.address is None:
            return False
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
                s.connect(self.address)
                s.sendall(state.encode("utf-8"))
        except OSError:
            self.failures += 1
            return False
        self.sent += 1
        return True

    def ready(self) -> bool:
        return self.notify("READY=1")

    def stopping(self) -> bool:
        return self.notify("STOPPING=1")

    def keepalive(self, now_s: float) -> bool:
        """``WATCHDOG=1`` when the watchdog is on and half its interval has passed since the last."""
        if self.watchdog_s is None or now_s < self._next_keepalive:
            return False
        self._next_keepalive = now_s + 0.5 * self.watchdog_s
        return self.notify("WATCHDOG=1")
