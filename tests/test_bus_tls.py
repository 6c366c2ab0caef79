"""The secured bus over loopback, with a throwaway CA and certificates made at test time by
``deploy/fleet-tls/make_certs.py``: mutual TLS refuses a client without a (fleet) certificate,
usrpwd refuses a wrong password, and the fleet example of ``deploy/fleet-tls`` (router process,
daemon, dashboard and AIS source configs, ports rewritten to free ones) enforces its
access-control list: an allowed publisher is received, a dashboard cannot put tracks, a track
source cannot publish outside its key space, and only the daemon answers ``status``."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from guidance_service.bus.publishers import TelemetryPublisher
from guidance_service.bus.security import AuthParams, TlsParams
from guidance_service.bus.session import ZenohOpenError, ZenohParams
from guidance_service.daemon.config import load_config
from guidance_service.params.load import load_toml
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import WireDecodeError, decode_message
from guidance_service.wire.telemetry import status_message

zenoh = pytest.importorskip("zenoh")
pytest.importorskip("cryptography")

ROOT = Path(__file__).resolve().parents[1]
FLEET = ROOT / "deploy" / "fleet-tls"
FLEET_PORT = "7447"
FLEET_CERT_DIR = "/etc/seaguide/tls"


def _make_certs_module():
    spec = importlib.util.spec_from_file_location("fleet_make_certs", FLEET / "make_certs.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """The fleet CA and identities, plus ``rogue.pem``/``rogue.key`` from another CA."""
    mc = _make_certs_module()
    out = tmp_path_factory.mktemp("tls")
    mc.make_fleet(out, (*mc.FLEET_IDENTITIES, "test-peer"), days=1.0)
    other = out / "other"
    other.mkdir()
    key, cert = mc.make_ca(other, cn="rogue-ca", days=1.0)
    mc.make_identity(out, "rogue", key, cert, days=1.0)
    assert (os.stat(out / "seaguide-ais.key").st_mode & 0o777) == 0o600
    return out


def _free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(cond: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@contextlib.contextmanager
def _opened(params: ZenohParams) -> Iterator[object]:
    session = params.open()
    try:
        yield session
    finally:
        session.close()


def _tls(certs: Path, name: str | None, mtls: bool = True) -> TlsParams:
    if name is None:
        return TlsParams(root_ca_certificate=str(certs / "ca.pem"), mtls=False)
    return TlsParams(str(certs / "ca.pem"), str(certs / f"{name}.pem"), str(certs / f"{name}.key"), mtls=mtls)


# ---------------------------------------------------------------- mTLS and usrpwd


@pytest.mark.parametrize(("protocol", "listener_mtls"), [("tls", True), ("tls", False), ("quic", True)])
def test_mtls_refuses_a_client_without_a_certificate_or_with_one_from_another_ca(
    certs, protocol, listener_mtls
):
    kind = socket.SOCK_DGRAM if protocol == "quic" else socket.SOCK_STREAM
    ep = f"{protocol}/127.0.0.1:{_free_port(kind)}"
    listener = ZenohParams(listen=(ep,), tls=_tls(certs, "seaguide-router", mtls=listener_mtls))

    def client(name: str | None) -> ZenohParams:
        return ZenohParams(mode="client", connect=(ep,), tls=_tls(certs, name))

    with _opened(listener):
        with _opened(client("seaguide-dashboard")) as s:  # a fleet certificate: admitted
            assert s.info.zid() is not None
        if listener_mtls:
            for name in (None, "rogue"):
                with pytest.raises(ZenohOpenError):
                    client(name).open()
        else:  # the control: without mtls the same certificate-less client is admitted
            with _opened(client(None)) as s:
                assert s.info.zid() is not None
    # and a client that does not trust the listener's CA refuses it (server authentication)
    with _opened(listener):
        bad_ca = ZenohParams(mode="client", connect=(ep,), tls=TlsParams(str(certs / "other" / "ca.pem")))
        with pytest.raises(ZenohOpenError):
            bad_ca.open()


def test_usrpwd_admits_only_the_dictionary_users_with_their_password(tmp_path):
    users = tmp_path / "users"
    users.write_text("dashboard:s3cret\nais:other\n", encoding="utf-8")
    os.chmod(users, 0o600)
    ep = f"tcp/127.0.0.1:{_free_port()}"

    def creds(text: str | None) -> AuthParams:
        if text is None:
            return AuthParams()
        p = tmp_path / f"c{abs(hash(text))}"
        p.write_text(text + "\n", encoding="utf-8")
        os.chmod(p, 0o600)
        return AuthParams(credentials_file=str(p))

    with _opened(ZenohParams(listen=(ep,), auth=AuthParams(dictionary_file=str(users)))):
        with _opened(ZenohParams(mode="client", connect=(ep,), auth=creds("dashboard:s3cret"))) as s:
            assert s.info.zid() is not None
        for text in (None, "dashboard:wrong", "mallory:s3cret"):
            with pytest.raises(ZenohOpenError) as info:
                ZenohParams(mode="client", connect=(ep,), auth=creds(text)).open()
            assert "s3cret" not in str(info.value) and "wrong" not in str(info.value)


def test_a_missing_certificate_file_fails_before_zenoh_naming_the_key(tmp_path):
    tls = TlsParams(str(tmp_path / "ca.pem"))
    with pytest.raises(ValueError, match=r"^zenoh\.tls\.root_ca_certificate: cannot read"):
        ZenohParams(mode="client", connect=("tls/127.0.0.1:7447",), tls=tls).open()


def test_a_listening_daemon_peer_enforces_its_own_acl_on_usrpwd_users(tmp_path):
    """No router: the daemon listens (peer) with usrpwd and an ACL naming users; the user
    ``ais`` may put only under seaguide/tracks/ais/**, the user ``viewer`` only subscribe."""
    from guidance_service.bus.security import AccessControlParams, AclPolicy, AclRule, AclSubject

    def secret_file(name: str, text: str) -> str:
        p = tmp_path / name
        p.write_text(text, encoding="utf-8")
        os.chmod(p, 0o600)
        return str(p)

    users = secret_file("users", "ais:a-pass\nviewer:v-pass\n")
    acl = AccessControlParams(
        enabled=True,
        rules=(
            AclRule("ais_put", messages=("put",), flows=("ingress",), key_exprs=("seaguide/tracks/ais/**",)),
            AclRule(
                "sub", messages=("declare_subscriber",), flows=("ingress",), key_exprs=("seaguide/tracks/**",)
            ),
            AclRule("deliver", messages=("put",), flows=("egress",), key_exprs=("seaguide/tracks/**",)),
            AclRule(
                "learn",
                messages=("declare_subscriber",),
                flows=("egress",),
                key_exprs=("seaguide/tracks/**",),
            ),
        ),
        subjects=(AclSubject("ais", usernames=("ais",)), AclSubject("viewer", usernames=("viewer",))),
        policies=(
            AclPolicy(rules=("ais_put", "learn"), subjects=("ais",)),
            AclPolicy(rules=("sub", "deliver"), subjects=("viewer",)),
        ),
    )
    ep = f"tcp/127.0.0.1:{_free_port()}"
    daemon_z = ZenohParams(listen=(ep,), auth=AuthParams(dictionary_file=users), access_control=acl)

    def client(name: str, password: str) -> ZenohParams:
        creds = AuthParams(credentials_file=secret_file(f"{name}.cred", f"{name}:{password}\n"))
        return ZenohParams(mode="client", connect=(ep,), auth=creds)

    with (
        _opened(daemon_z) as daemon,
        _opened(client("ais", "a-pass")) as ais,
        _opened(client("viewer", "v-pass")) as viewer,
    ):
        at_daemon, at_viewer = _Keys(), _Keys()
        subs = [
            daemon.declare_subscriber("seaguide/tracks/**", at_daemon),
            viewer.declare_subscriber("seaguide/tracks/**", at_viewer),
        ]
        assert _wait(
            lambda: (ais.put("seaguide/tracks/ais/1", b"a"), at_viewer.has("seaguide/tracks/ais/1"))[1]
        )
        ais.put("seaguide/tracks/sil/ts1", b"x")  # outside its key space
        viewer.put("seaguide/tracks/ais/2", b"x")  # a viewer may not put
        ais.put("seaguide/tracks/ais/3", b"a")  # sentinel after the denied put on the same link
        assert _wait(
            lambda: at_daemon.has("seaguide/tracks/ais/3") and at_viewer.has("seaguide/tracks/ais/3")
        )
        time.sleep(0.3)
        assert "seaguide/tracks/sil/ts1" not in at_daemon.key_list() + at_viewer.key_list()
        assert "seaguide/tracks/ais/2" not in at_daemon.key_list()
        assert at_daemon.has("seaguide/tracks/ais/1")  # the daemon's own subscriber: local to the ACL node
        for sub in subs:
            sub.undeclare()


# ---------------------------------------------------------------- the fleet example


def _rewrite(path: Path, out: Path, port: int, certs: Path) -> Path:
    text = path.read_text(encoding="utf-8")
    assert FLEET_CERT_DIR in text and f"127.0.0.1:{FLEET_PORT}" in text
    text = text.replace(FLEET_CERT_DIR, str(certs)).replace(f"127.0.0.1:{FLEET_PORT}", f"127.0.0.1:{port}")
    dest = out / path.name
    dest.write_text(text, encoding="utf-8")
    return dest


@pytest.fixture
def fleet(certs, tmp_path) -> Iterator[dict[str, Path]]:
    """The deploy/fleet-tls router running as a process, and the node configs, on a free port."""
    port = _free_port()
    files = {
        f.stem: _rewrite(f, tmp_path, port, certs)
        for f in (
            FLEET / n for n in ("router.toml", "guidance-service.toml", "dashboard.toml", "ais-source.toml")
        )
    }
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "guidance_service.bus.router", "--config", str(files["router"])],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("READY "), (line, proc.stderr.read() if proc.poll() is not None else "")
        assert f"tls/127.0.0.1:{port}" in line
        yield files
    finally:
        proc.terminate()
        try:
            assert proc.wait(10) == 0
        finally:
            if proc.poll() is None:
                proc.kill()


class _Keys:
    """(key expression, payload) of the samples a subscriber received (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.samples: list[tuple[str, bytes]] = []

    def __call__(self, sample) -> None:
        with self._lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def has(self, key: str) -> bool:
        return key in self.key_list()

    def key_list(self) -> list[str]:
        with self._lock:
            return [k for k, _ in self.samples]

    def snapshot(self) -> list[tuple[str, bytes]]:
        with self._lock:
            return list(self.samples)


def _status_replies(session, key: str) -> list[str]:
    out = []
    for reply in session.get(key, timeout=5.0):
        if reply.ok is not None:
            payload = reply.ok.payload.to_bytes()
            try:
                out.append(decode_message(pb.Status, payload, str(reply.ok.encoding)).software_version)
            except WireDecodeError:
                out.append(repr(payload))
        else:
            out.append("error")
    return out


def test_the_fleet_tls_and_acl_example_runs_on_loopback(fleet, certs):
    daemon_cfg = load_config(fleet["guidance-service"])
    dash_z = load_toml(ZenohParams, fleet["dashboard"], "zenoh")
    ais_z = load_toml(ZenohParams, fleet["ais-source"], "zenoh")
    endpoint = daemon_cfg.zenoh.connect[0]

    # a client without a certificate, or with one from another CA, is refused by the router
    for name in (None, "rogue"):
        with pytest.raises(ZenohOpenError):
            ZenohParams(mode="client", connect=(endpoint,), tls=_tls(certs, name)).open()
    # a certificate of the fleet CA that no subject names is admitted but may do nothing
    stranger_z = ZenohParams(mode="client", connect=(endpoint,), tls=_tls(certs, "test-peer"))

    with (
        _opened(daemon_cfg.zenoh) as daemon,
        _opened(dash_z) as dash,
        _opened(ais_z) as ais,
        _opened(stranger_z) as stranger,
    ):
        daemon_tracks, dash_seen = _Keys(), _Keys()
        subs = [
            daemon.declare_subscriber("seaguide/tracks/**", daemon_tracks),
            # as guidance-dashboard does (a subscription to all of seaguide/** is not allowed)
            dash.declare_subscriber("seaguide/vessels/**", dash_seen),
            dash.declare_subscriber("seaguide/tracks/**", dash_seen),
        ]
        tel = TelemetryPublisher(
            daemon,
            daemon_cfg.vessel_id,
            status_provider=lambda: status_message(
                "cse1", 1.0, config={}, guidance_mode="idle", software_version="daemon"
            ),
        )
        status_key = tel.keys["status"]
        rogue_q = ais.declare_queryable(
            status_key,
            lambda q: q.reply(
                status_key,
                status_message(
                    "cse1", 1.0, config={}, guidance_mode="idle", software_version="rogue"
                ).SerializeToString(),
            ),
        )
        stranger_q = stranger.declare_queryable(status_key, lambda q: q.reply(status_key, b"stranger"))

        # the allowed publisher is received (by the daemon and the dashboard): the routes are up
        assert _wait(
            lambda: (
                ais.put("seaguide/tracks/ais/probe", b"p"),
                daemon_tracks.has("seaguide/tracks/ais/probe"),
            )[1]
        )
        assert _wait(lambda: dash_seen.has("seaguide/tracks/ais/probe"))
        # the daemon's telemetry reaches the dashboard
        assert _wait(lambda: (tel.publish_state(pb.VesselState()), dash_seen.has(tel.keys["state"]))[1])

        # the AIS source outside its key space: denied. Then an allowed put from the same session
        # (same link, same order) shows the denied one had its chance to arrive
        ais.put("seaguide/tracks/sil/ghost", b"g")
        ais.put("seaguide/vessels/cse1/state", b"g")
        ais.put("seaguide/tracks/ais/after_ghost", b"a")
        assert _wait(lambda: daemon_tracks.has("seaguide/tracks/ais/after_ghost"))
        assert _wait(lambda: dash_seen.has("seaguide/tracks/ais/after_ghost"))

        # the dashboard may not put tracks; nor may a stranger of the fleet
        dash.put("seaguide/tracks/ais/from_dashboard", b"d")
        dash.put("seaguide/tracks/seaguide/cse1", b"d")
        stranger.put("seaguide/tracks/ais/from_stranger", b"s")

        # only the daemon answers status (the AIS source's and the stranger's queryables are not
        # reached); the query also follows the dashboard's denied puts on the same link
        assert _status_replies(dash, status_key) == ["daemon"]
        # the stranger may not even ask (its own queryable gone, which would answer it locally)
        stranger_q.undeclare()
        assert [r for r in stranger.get(status_key, timeout=2.0) if r.ok is not None] == []
        # a last allowed put from the AIS source, after everything above, received
        ais.put("seaguide/tracks/ais/last", b"l")
        assert _wait(lambda: daemon_tracks.has("seaguide/tracks/ais/last"))
        time.sleep(0.3)  # margin for anything denied still in flight (none may arrive)

        got = daemon_tracks.key_list()
        for denied in (
            "seaguide/tracks/sil/ghost",
            "seaguide/tracks/ais/from_dashboard",
            "seaguide/tracks/seaguide/cse1",
            "seaguide/tracks/ais/from_stranger",
        ):
            assert denied not in got
        assert ("seaguide/tracks/sil/ghost", b"g") not in dash_seen.snapshot()
        assert ("seaguide/tracks/ais/from_stranger", b"s") not in dash_seen.snapshot()
        # the AIS source's forged daemon state never reached the dashboard; the daemon's did
        assert (tel.keys["state"], b"g") not in dash_seen.snapshot()
        assert dash_seen.has(tel.keys["state"])
        assert tel.status_queries == 1 and tel.status_failures == 0
        for obj in (*subs, rogue_q):
            obj.undeclare()
        tel.close()


def test_the_fleet_dashboard_runs_from_its_config_and_sees_only_the_allowed_traffic(fleet, tmp_path, capsys):
    """guidance-dashboard --zenoh-config deploy/fleet-tls/dashboard.toml: it connects over mTLS and
    draws the daemon's vessel and the AIS source's track; the SIL-source track put by a node
    outside its key space is not drawn."""
    from guidance_service.dashboard.server import main as dashboard_main
    from guidance_service.models.cse1 import VesselState
    from guidance_service.sim.scenario import ObstacleSpec
    from guidance_service.wire import telemetry as tm
    from sil_vessel.traffic import TrafficModel, TrafficPublisher

    daemon_cfg = load_config(fleet["guidance-service"])
    ais_z = load_toml(ZenohParams, fleet["ais-source"], "zenoh")
    target = tmp_path / "fleet.png"
    result: list[int] = []
    runner = threading.Thread(
        target=lambda: result.append(
            dashboard_main(
                [
                    "--zenoh-config",
                    str(fleet["dashboard"]),
                    "--snapshot",
                    str(target),
                    "--snapshot-after",
                    "2",
                ]
            )
        )
    )
    with _opened(daemon_cfg.zenoh) as daemon, _opened(ais_z) as ais:
        tel = TelemetryPublisher(daemon, daemon_cfg.vessel_id)
        model = TrafficModel([ObstacleSpec("ts1", (-6.0, 0.0), (0.1, 0.0), 1.5)], report_interval_s=0.2)
        ais_tracks = TrafficPublisher(ais, model, source="ais")
        ghost_tracks = TrafficPublisher(
            ais, TrafficModel([ObstacleSpec("ghost", (3.0, 3.0), (0.0, 0.0), 1.0)])
        )
        runner.start()
        t = 0.0
        while runner.is_alive() and t < 30.0:
            tel.publish_state(tm.state_message("cse1", t, VesselState(1.0, 2.0, 0.5, 0.2, 0.0, 0.0)))
            ais_tracks.publish_due(t)
            ghost_tracks.publish_due(t)
            t += 0.1
            time.sleep(0.05)
        runner.join(10.0)
        tel.close()
    assert result == [0]
    assert ais_tracks.published > 0 and ghost_tracks.published > 0  # both were put
    assert target.read_bytes()[:4] == b"\x89PNG"
    assert re.search(r"wrote .*fleet\.png \(1 vessels, 1 tracks\)", capsys.readouterr().out)


def test_the_fleet_daemon_process_answers_status_over_tls_redacted(fleet, tmp_path):
    """guidance-service --config deploy/fleet-tls/guidance-service.toml (no vessel on its MAVLink
    port: it opens the bus and serves status): the dashboard identity's query through the router
    gets the daemon's configuration with every path redacted."""
    state_file = tmp_path / "hidden-dir-xyz" / "mission.json"
    cmd = [
        sys.executable,
        "-m",
        "guidance_service.daemon.main",
        "--config",
        str(fleet["guidance-service"]),
        "--mavlink",
        f"udpout:127.0.0.1:{_free_port()}",
        "--set",
        f'mission.state_file="{state_file}"',
        "--set",
        "timeouts.shutdown_s=0.1",  # no vessel to hold on the way out
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        dash_z = load_toml(ZenohParams, fleet["dashboard"], "zenoh")
        with _opened(dash_z) as dash:
            replies: list = []

            def answered() -> bool:
                replies[:] = [
                    r.ok for r in dash.get("seaguide/vessels/cse1/status", timeout=2.0) if r.ok is not None
                ]
                return bool(replies) or proc.poll() is not None

            assert _wait(answered, 30.0) and proc.poll() is None, (
                proc.stderr.read() if proc.poll() is not None else ""
            )
            assert len(replies) == 1
            status = decode_message(pb.Status, replies[0].payload.to_bytes(), str(replies[0].encoding))
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0  # SIGTERM: a clean exit
    assert status.vessel_id == "cse1"
    config = json.loads(status.config_json)
    assert config["zenoh"]["tls"]["mtls"] is True
    for key in ("root_ca_certificate", "certificate", "private_key"):
        assert config["zenoh"]["tls"][key] == "<redacted>"
    assert config["mission"]["state_file"] == "<redacted>"
    assert str(tmp_path) not in status.config_json and "hidden-dir-xyz" not in status.config_json
