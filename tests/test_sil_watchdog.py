"""sil-vessel under systemd's watchdog (deploy/sil-vessel.service: Type=notify, WatchdogSec): the
real process with a fake ``$NOTIFY_SOCKET`` (an AF_UNIX datagram socket of the test) sends
``READY=1`` once its links are open, ``WATCHDOG=1`` from its I/O loop at half of
``$WATCHDOG_USEC`` - also while a lockstep start waits for a controller that never comes - and
``STOPPING=1`` on SIGTERM; the unit asks for it. Judged on the datagrams, not on durations.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sil_vessel.harness.procs import free_port

from .test_daemon_lifecycle import _service_keys

pytestmark = pytest.mark.timeout(90)


def _run(tmp_path: Path, *extra: str, keepalives: int = 6) -> tuple[list[bytes], int, str]:
    """sil-vessel with a fake NOTIFY_SOCKET and a 0.4 s watchdog until ``keepalives`` WATCHDOG=1
    arrived (or 60 s), then SIGTERM; (states, exit status, stderr)."""
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = tmp_path / "notify"
    notify.bind(str(path))
    notify.settimeout(0.1)
    env = dict(os.environ, NOTIFY_SOCKET=str(path), WATCHDOG_USEC="400000", MAVLINK20="1")
    env.pop("WATCHDOG_PID", None)
    cmd = [sys.executable, "-m", "sil_vessel", "--mavlink", f"udpin:127.0.0.1:{free_port()}", *extra]
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True, cwd=Path(__file__).parents[1])
    states: list[bytes] = []
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and states.count(b"WATCHDOG=1") < keepalives:
            with contextlib.suppress(TimeoutError):
                states.append(notify.recv(64))
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=20.0)
        with contextlib.suppress(TimeoutError):
            while True:
                states.append(notify.recv(64))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        notify.close()
    return states, proc.returncode, err


def test_the_free_running_vessel_is_ready_feeds_the_watchdog_and_says_it_stops(tmp_path):
    states, status, err = _run(tmp_path, "--speedup", "1")
    assert status == 0, err[-2000:]
    assert states[0] == b"READY=1" and states[-1] == b"STOPPING=1", states
    assert states.count(b"WATCHDOG=1") >= 6 and states.count(b"READY=1") == 1
    assert set(states) == {b"READY=1", b"WATCHDOG=1", b"STOPPING=1"}


def test_a_lockstep_start_waiting_for_its_controller_still_feeds_the_watchdog(tmp_path):
    states, status, err = _run(tmp_path, "--speedup", "max", "--lockstep", keepalives=4)
    assert status == 0, err[-2000:]
    assert "lockstep on" in err and states[0] == b"READY=1" and states[-1] == b"STOPPING=1"
    assert states.count(b"WATCHDOG=1") >= 4  # no step ran: no controller ever answered


def test_without_notify_socket_nothing_is_sent_and_the_unit_asks_for_the_watchdog():
    from guidance_service.daemon.systemd import Notifier

    n = Notifier({})
    assert not n.enabled and not n.ready() and not n.keepalive(0.0) and n.sent == 0
    keys = _service_keys("sil-vessel.service")
    assert keys["Type"] == "notify" and keys["NotifyAccess"] == "main"
    assert 1 <= int(keys["WatchdogSec"]) <= 30
