"""Daemon lifecycle faults: systemd notifications over a loopback unix socket, atomic files with
the directory fsync'd, and the HOLD/disarm on ``exit_when_complete``."""

from __future__ import annotations

import os
import socket
import stat
import threading

import pytest

from guidance_service.daemon import main as dmain
from guidance_service.daemon import mission_store
from guidance_service.daemon.config import load_config, resolve
from guidance_service.daemon.systemd import Notifier


@pytest.fixture
def notify_socket(tmp_path):
    path = tmp_path / "notify"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(str(path))
    s.settimeout(2.0)
    yield str(path), s
    s.close()


def test_ready_watchdog_and_stopping_datagrams_reach_notify_socket(notify_socket):
    path, sock = notify_socket
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert n.enabled and n.watchdog_s == 2.0
    assert n.ready()
    assert sock.recv(64) == b"READY=1"
    assert n.keepalive(10.0)
    assert not n.keepalive(10.5)  # within half the interval: not again
    assert n.keepalive(11.0)
    assert n.stopping()
    assert [sock.recv(64) for _ in range(3)] == [b"WATCHDOG=1", b"WATCHDOG=1", b"STOPPING=1"]


def test_abstract_namespace_socket_is_supported():
    name = f"seaguide-test-{os.getpid()}"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
        s.bind("\0" + name)
        s.settimeout(2.0)
        assert Notifier({"NOTIFY_SOCKET": "@" + name}).ready()
        assert s.recv(64) == b"READY=1"


def test_without_systemd_every_call_is_a_no_op_and_a_dead_socket_is_counted(tmp_path):
    off = Notifier({})
    assert not off.enabled and not off.ready() and not off.keepalive(0.0)
    other_pid = Notifier({"NOTIFY_SOCKET": "/nope", "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": "1"})
    assert other_pid.watchdog_s is None
    dead = Notifier({"NOTIFY_SOCKET": str(tmp_path / "gone")})
    assert not dead.ready() and dead.failures == 1


@pytest.fixture
def fsyncs(monkeypatch):
    """Records (is_directory) of every os.fsync and the os.replace calls."""
    seen: dict[str, list] = {"fsync_dirs": [], "replace": []}
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        seen["fsync_dirs"].append(stat.S_ISDIR(os.fstat(fd).st_mode))
        return real_fsync(fd)

    def replace(a, b):
        seen["replace"].append((str(a), str(b)))
        return real_replace(a, b)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return seen


def test_the_state_file_rename_is_followed_by_a_directory_fsync(tmp_path, fsyncs):
    path = tmp_path / "progress.json"
    mission_store.save_progress(path, mission_store.Progress("v", "config", "sig", 2, 5, 1.0))
    assert fsyncs["fsync_dirs"] == [False, True]  # the file, then its directory
    prog, _why = mission_store.load_progress(path)
    assert prog is not None and prog.index == 2


def _config(tmp_path, **over):
    keys = {"mavlink.url": "udpout:127.0.0.1:9", "mission.waypoints_m": [[10.0, 0.0]]}
    keys.update(over)
    return resolve(load_config(None, keys))


class FakeLink:
    """Just what Daemon.run and _shutdown touch."""

    def __init__(self, _cfg) -> None:
        self.heard = True
        self.custom_mode = 10
        self.armed = True
        self.signing = False
        self.key_file_warning = None
        self.sent: list[tuple[str, object]] = []
        self.frames_in = self.frames_out = self.epoch = 0
        self.clock = type("C", (), {"rate": 1.0})()

    def send_hold(self) -> None:
        self.sent.append(("hold", None))
        self.custom_mode = 4

    def send_arm(self, arm: bool) -> None:
        self.sent.append(("arm", arm))
        self.armed = arm

    def wait(self, _t) -> None:
        return None

    def poll(self, _w):
        return []

    def rejected_by_reason(self):
        return {}

    def close(self) -> None:
        return None


def test_exit_when_complete_holds_and_disarms_before_exiting(tmp_path, monkeypatch, fsyncs):
    from guidance_service.daemon.phases import Phase
    from guidance_service.mavlink import vessel_link

    summary = tmp_path / "summary.json"
    keys = {"mission.exit_when_complete": True, "control.disarm_on_exit": True}
    cfg = _config(tmp_path, **keys, **{"logging.summary_file": str(summary)})
    made: list[FakeLink] = []
    monkeypatch.setattr(vessel_link, "VesselLink", lambda c: made.append(FakeLink(c)) or made[-1])
    daemon = dmain.Daemon(cfg, dmain.EventLog("v", "warning"))

    def serve(_stop, _cycle) -> bool:
        from dataclasses import replace

        daemon.state = replace(daemon.state, phase=Phase.ARRIVED)
        return False  # the mission completed

    monkeypatch.setattr(daemon, "_serve", serve)
    assert daemon.run(threading.Event()) == 0
    assert made[0].sent == [("hold", None), ("arm", False)]
    tmp, dst = fsyncs["replace"][-1]  # written to a temporary file, renamed over the summary
    assert dst == str(summary) and os.path.basename(tmp).startswith(".summary.json.")
    assert fsyncs["fsync_dirs"][-2:] == [False, True]
    assert summary.read_text(encoding="utf-8").startswith("{")


HARDENING = (
    "CapabilityBoundingSet", "RestrictAddressFamilies", "ProtectKernelTunables", "ProtectKernelModules",
    "ProtectKernelLogs", "ProtectControlGroups", "ProtectClock", "ProtectHostname", "LockPersonality",
    "RestrictNamespaces", "RestrictSUIDSGID", "SystemCallFilter", "SystemCallArchitectures", "UMask",
    "MemoryMax", "TasksMax", "NoNewPrivileges", "ProtectSystem",
)  # fmt: skip


def _service_keys(name: str) -> dict[str, str]:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "deploy" / name).read_text(encoding="utf-8")
    body = text.split("[Service]", 1)[1].split("[Install]", 1)[0]
    out = {}
    for line in body.splitlines():
        if line and not line.startswith("#") and "=" in line:
            k, v = line.split("=", 1)
            out[k] = v
    return out


@pytest.mark.parametrize("unit", ["guidance-service.service", "sil-vessel.service"])
def test_the_systemd_units_carry_the_standard_sandboxing(unit):
    keys = _service_keys(unit)
    missing = [k for k in HARDENING if k not in keys]
    assert missing == []
    assert keys["CapabilityBoundingSet"] == "" and keys["SystemCallFilter"] == "@system-service"
    assert keys["UMask"] == "0077" and keys["SystemCallArchitectures"] == "native"


def test_the_daemon_unit_has_a_watchdog_fed_by_sd_notify_and_a_credential_for_the_key():
    keys = _service_keys("guidance-service.service")
    assert keys["Type"] == "notify" and keys["NotifyAccess"] == "main"
    assert 1 <= int(keys["WatchdogSec"]) <= 30
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "deploy" / "guidance-service.service").read_text()
    assert "LoadCredential=mavlink-signing.key:" in text and "%d/mavlink-signing.key" in text
