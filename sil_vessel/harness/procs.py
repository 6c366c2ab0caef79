"""Processes and ports of a SIL run: the console scripts, a child process with a grepped log, the dashboard.

A child reports readiness with a line carrying what it bound (``listening zenoh=tcp/127.0.0.1:PORT``,
``serving http://127.0.0.1:PORT/``, ``listening mavlink=udpin:127.0.0.1:PORT``); :meth:`Proc.wait_for`
waits for and parses it. Zenoh listen endpoints and the dashboard's HTTP port are asked for as port 0,
so no port is chosen by binding and closing a probe socket; MAVLink endpoints cannot be port 0
(:func:`guidance_service.mavlink.endpoint.check_connection_string`), so :func:`free_port` still picks
those and the child's ``listening mavlink=`` line confirms the bind.
"""

from __future__ import annotations

import contextlib
import os
import random
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

#: seconds of wall time allowed for a process to start (imports, sockets)
START_TIMEOUT_S = 30.0
#: the dashboard's HTTP port when it is free (its own default)
DASHBOARD_PORT = 8080
#: a child's readiness line for a Zenoh listen endpoint; group 1 is the locator it bound
ZENOH_LISTENING = r"listening zenoh=(tcp/[0-9.]+:\d+)"


#: where :func:`free_port` draws from when the kernel's ephemeral range cannot be read
_FALLBACK_EPHEMERAL = (32768, 60999)
_PICK = random.SystemRandom()


def _ephemeral_range() -> tuple[int, int]:
    try:
        lo, hi = (int(x) for x in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
        return lo, hi
    except (OSError, ValueError):
        return _FALLBACK_EPHEMERAL


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A loopback port (UDP by default) free a moment ago, for a MAVLink URL (which cannot ask for
    port 0; the child's ``listening mavlink=`` line confirms its bind).

    Drawn at random BELOW the kernel's ephemeral range, so no port-0 bind of another process
    (Zenoh listeners, clients' source ports) can take it between this probe and the child's bind;
    only another explicit picker could, with the same small chance. Falls back to a kernel-chosen
    port when 200 draws find nothing free."""
    lo = max(1024, _ephemeral_range()[0] - 12000)
    hi = _ephemeral_range()[0] - 1
    for _ in range(200):
        port = _PICK.randint(lo, hi)
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def tcp_port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether a TCP server could listen on ``host:port`` now (nobody listens there).

    The probe binds with SO_REUSEADDR, as HTTP servers do, so the TIME_WAIT connections of a
    server that stopped a moment ago on that port do not count.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


#: console script -> module, for environments without the scripts installed
MODULES = {
    "sil-vessel": "sil_vessel.main",
    "guidance-service": "guidance_service.daemon.main",
    "guidance-dashboard": "guidance_service.dashboard.server",
}


def executable(name: str) -> list[str]:
    """The console script ``name`` of this environment, or ``python -m`` of its module."""
    candidate = Path(sys.executable).parent / name
    if candidate.exists():
        return [str(candidate)]
    return [sys.executable, "-m", MODULES[name]]


# --------------------------------------------------------------------------- processes


class Proc:
    """A child process whose stderr goes to a file; :meth:`wait_for` greps that file."""

    def __init__(self, name: str, argv: Sequence[str], log_path: Path, cwd: Path | None = None) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.popen = subprocess.Popen(
            self.argv, stdout=self._log, stderr=subprocess.STDOUT, cwd=cwd, start_new_session=True
        )
        self.rss_mb: float | None = None

    @property
    def pid(self) -> int:
        return self.popen.pid

    def text(self) -> str:
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match[str] | None:
        """The first match of ``pattern`` in the log, waiting up to ``timeout_s``; None if the
        process exits or the time runs out first."""
        rx = re.compile(pattern)
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            m = rx.search(self.text())
            if m is not None:
                return m
            if self.popen.poll() is not None:
                return rx.search(self.text())
            time.sleep(0.02)
        return None

    def peak_rss_mb(self) -> float | None:
        """The process's peak resident set size (``VmHWM`` of /proc), while it runs."""
        try:
            for line in Path(f"/proc/{self.popen.pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
        except (OSError, ValueError, IndexError):
            return None
        return None

    def signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.popen.pid, sig)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit status (the peak RSS seen
        last is kept in :attr:`rss_mb`)."""
        if self.popen.poll() is None:
            self.rss_mb = self.peak_rss_mb()
            self.signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(5.0)
        with contextlib.suppress(OSError):
            self._log.close()
        return self.popen.returncode


# --------------------------------------------------------------------------- dashboard


@dataclass(slots=True)
class Dashboard:
    """A running ``guidance-dashboard`` (:func:`start_dashboard`): its process, page and Zenoh endpoint."""

    proc: Proc
    url: str
    zenoh_endpoint: str

    def stop(self) -> int | None:
        """SIGTERM (SIGKILL after 5 s) to this process only; its exit status."""
        return self.proc.stop()


def start_dashboard(
    log_path: Path, http_port: int | None = None, timeout_s: float = START_TIMEOUT_S
) -> Dashboard:
    """Start ``guidance-dashboard`` on loopback, listening for Zenoh on the port it reports.

    The page is served on ``127.0.0.1:http_port``; ``None`` picks :data:`DASHBOARD_PORT` if it is
    free, else any free port (0 asks the dashboard to pick one). Pass
    ``daemon_overrides={"zenoh.connect": [d.zenoh_endpoint]}`` and ``sil_extra_args=
    ("--zenoh-connect", d.zenoh_endpoint)`` to :func:`sil_vessel.harness.run.run_sil_scenario`:
    the dashboard is then a direct neighbour of both processes and sees the daemon's telemetry
    and the vessel's tracks.
    ``RuntimeError`` (with the end of its log) when it does not report ``serving`` and its
    ``listening zenoh=`` locator in time; the process is stopped then.
    """
    ports = [http_port] if http_port is not None else [DASHBOARD_PORT, 0]
    if http_port is None and not tcp_port_is_free(DASHBOARD_PORT):
        ports = [0]
    text = ""
    for port in ports:  # 8080 may be taken between the probe and the dashboard's bind: then any port
        listen = ["--zenoh-listen", "tcp/127.0.0.1:0"]
        argv = [*executable("guidance-dashboard"), *listen, "--http", f"127.0.0.1:{port}"]
        proc = Proc("guidance-dashboard", argv, log_path)
        try:
            m = proc.wait_for(r"serving (http://\S+/)", timeout_s)
            z = proc.wait_for(ZENOH_LISTENING, 1.0) if m is not None else None
        except BaseException:  # interrupted while it starts: stop it too
            proc.stop()
            raise
        if m is not None and z is not None:
            return Dashboard(proc, m.group(1), z.group(1))
        proc.stop()
        text = " ".join(proc.text().split())
    raise RuntimeError(f"guidance-dashboard did not start: {text[-500:]}")
