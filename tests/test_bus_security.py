"""The security tables of ``[zenoh]`` (TLS, usrpwd, ACL), their mapping to Zenoh's configuration,
the credentials file, and the redaction of the configuration a ``status`` query returns (pure;
the loopback behaviour is tests/test_bus_tls.py)."""

from __future__ import annotations

import io
import json
import logging
import os
import string
import tomllib
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.bus import router
from guidance_service.bus.security import (
    REDACTED,
    AccessControlParams,
    AclPolicy,
    AclRule,
    AclSubject,
    AuthParams,
    TlsParams,
    is_sensitive_key,
    parse_credentials,
    redact,
    redact_value,
    security_settings,
)
from guidance_service.bus.session import ZenohParams, read_credentials, zenoh_settings
from guidance_service.daemon.config import DaemonConfig, config_from_mapping, load_config, to_toml
from guidance_service.params.load import load_toml
from guidance_service.params.schema import ParamError, from_mapping, to_mapping

ROOT = Path(__file__).resolve().parents[1]
FLEET = ROOT / "deploy" / "fleet-tls"


def zparams(text: str) -> ZenohParams:
    return from_mapping(ZenohParams, tomllib.loads(text)["zenoh"], "zenoh")


# ---------------------------------------------------------------- defaults and mapping


def test_the_default_zenoh_table_is_loopback_without_scouting_tls_auth_or_acl():
    z = ZenohParams()
    settings = zenoh_settings(z.mode, ["tcp/127.0.0.1:0"], (), tls=z.tls, auth=z.auth)
    assert settings["scouting/multicast/enabled"] is False
    assert settings["scouting/gossip/enabled"] is False
    assert not [k for k in settings if k.startswith(("transport", "access_control"))]
    assert security_settings(TlsParams(), AuthParams(), AccessControlParams()) == {}


def test_tls_keys_map_to_zenohs_listen_and_connect_pairs():
    tls = TlsParams("/ca.pem", "/me.pem", "/me.key", mtls=True, verify_name_on_connect=False)
    got = security_settings(tls, AuthParams(), AccessControlParams())
    assert got == {
        "transport/link/tls": {
            "root_ca_certificate": "/ca.pem",
            "listen_certificate": "/me.pem",
            "connect_certificate": "/me.pem",
            "listen_private_key": "/me.key",
            "connect_private_key": "/me.key",
            "enable_mtls": True,
            "verify_name_on_connect": False,
        }
    }


def test_auth_maps_the_credentials_argument_and_the_dictionary_path():
    auth = AuthParams(credentials_file="/own", dictionary_file="/users")
    got = security_settings(TlsParams(), auth, AccessControlParams(), credentials=("ais", "pw:x"))
    assert got == {"transport/auth/usrpwd": {"user": "ais", "password": "pw:x", "dictionary_file": "/users"}}
    # the credentials file path itself is never given to Zenoh, nor the password without the file
    assert security_settings(TlsParams(), AuthParams(credentials_file="/own"), AccessControlParams()) == {}


def test_the_acl_tables_map_one_to_one_with_empty_lists_left_out():
    acl = AccessControlParams(
        enabled=True,
        rules=(AclRule("r1", "deny", ("put",), ("ingress",), ("a/**",)),),
        subjects=(AclSubject("s1", cert_common_names=("cn",), usernames=("u",)),),
        policies=(AclPolicy(rules=("r1",), subjects=("s1",)),),
    )
    got = security_settings(TlsParams(), AuthParams(), acl)["access_control"]
    assert got == {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "r1",
                "permission": "deny",
                "messages": ["put"],
                "flows": ["ingress"],
                "key_exprs": ["a/**"],
            }
        ],
        "subjects": [{"id": "s1", "cert_common_names": ["cn"], "usernames": ["u"]}],
        "policies": [{"rules": ["r1"], "subjects": ["s1"]}],
    }
    disabled = AccessControlParams(enabled=False, rules=acl.rules, subjects=acl.subjects)
    assert security_settings(TlsParams(), AuthParams(), disabled) == {}


def test_zenoh_accepts_the_generated_settings():
    zenoh = pytest.importorskip("zenoh")
    z = load_toml(router.RouterConfig, FLEET / "router.toml").zenoh
    settings = zenoh_settings(
        z.mode, z.listen, z.connect, tls=z.tls, auth=z.auth, access_control=z.access_control
    )
    cfg = zenoh.Config()
    for key, value in settings.items():
        cfg.insert_json5(key, json.dumps(value))
    assert json.loads(cfg.get_json("access_control/enabled")) is True
    assert json.loads(cfg.get_json("transport/link/tls/enable_mtls")) is True


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[zenoh]\nlisten = ['tls/127.0.0.1:7447']\n", "zenoh.tls.certificate"),
        (
            "[zenoh]\nlisten = ['tls/127.0.0.1:7447']\n[zenoh.tls]\ncertificate = '/c'\n",
            "zenoh.tls.private_key",
        ),
        (
            "[zenoh]\nlisten = ['tls/127.0.0.1:7447']\n[zenoh.tls]\ncertificate = '/c'\nprivate_key = '/k'\n"
            "mtls = true\n",
            "zenoh.tls.root_ca_certificate",
        ),
        ("[zenoh]\nmode = 'client'\nconnect = ['tls/127.0.0.1:7447']\n", "zenoh.tls.root_ca_certificate"),
        (
            "[zenoh]\nmode = 'client'\nconnect = ['quic/127.0.0.1:7447']\n[zenoh.tls]\n"
            "root_ca_certificate = '/ca'\nmtls = true\n",
            "zenoh.tls.certificate",
        ),
        (
            "[zenoh]\nlisten = ['tls/127.0.0.1:1', 'tcp/127.0.0.1:2']\n[zenoh.tls]\n"
            "root_ca_certificate = '/a'\ncertificate = '/c'\nprivate_key = '/k'\nmtls = true\n",
            "zenoh.listen[1]",
        ),
        ("[zenoh.tls]\nmtls = 'yes'\n", "zenoh.tls.mtls"),
        ("[zenoh.auth]\npassword = 'x'\n", "zenoh.auth.password"),
        ("[zenoh.access_control]\ndefault_permission = 'maybe'\n", "zenoh.access_control.default_permission"),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['push']\nkey_exprs = ['a']\n",
            "zenoh.access_control.rules[0].messages[0]",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nflows = ['sideways']\n"
            "key_exprs = ['a']\n",
            "zenoh.access_control.rules[0].flows[0]",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\n",
            "zenoh.access_control.rules[0].key_exprs",
        ),
        (
            "[[zenoh.access_control.rules]]\nmessages = ['put']\nkey_exprs = ['a']\n",
            "zenoh.access_control.rules[0].id",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nkey_exprs = ['a//b']\n",
            "zenoh.access_control.rules[0].key_exprs[0]",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nkey_exprs = ['a/x**']\n",
            "zenoh.access_control.rules[0].key_exprs[0]",
        ),
        ("[[zenoh.access_control.subjects]]\nid = 's'\n", "zenoh.access_control.subjects[0].id"),
        (
            "[[zenoh.access_control.subjects]]\nid = 's'\nzids = ['XYZ']\n",
            "zenoh.access_control.subjects[0].zids",
        ),
        (
            "[[zenoh.access_control.subjects]]\nid = 's'\nlink_protocols = ['carrier-pigeon']\n",
            "zenoh.access_control.subjects[0].link_protocols[0]",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nkey_exprs = ['a']\n"
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nkey_exprs = ['b']\n",
            "zenoh.access_control.rules[1].id",
        ),
        (
            "[[zenoh.access_control.rules]]\nid = 'r'\nmessages = ['put']\nkey_exprs = ['a']\n"
            "[[zenoh.access_control.subjects]]\nid = 's'\nusernames = ['u']\n"
            "[[zenoh.access_control.policies]]\nrules = ['r']\nsubjects = ['nobody']\n",
            "zenoh.access_control.policies[0].subjects[0]",
        ),
        (
            "[[zenoh.access_control.policies]]\nrules = []\nsubjects = ['s']\n",
            "zenoh.access_control.policies[0].rules",
        ),
    ],
)
def test_bad_security_keys_raise_one_line_naming_the_key(tmp_path, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ParamError) as info:
        load_config(p)
    assert info.value.key == key
    assert str(info.value).startswith(key) and "\n" not in str(info.value)


def test_the_security_tables_round_trip_through_check_config_toml():
    cfg = load_config(FLEET / "guidance-service.toml")
    z = load_toml(router.RouterConfig, FLEET / "router.toml").zenoh
    both = config_from_mapping({**tomllib.loads(to_toml(cfg)), "zenoh": {**to_mapping(z), "mode": "peer"}})
    again = config_from_mapping(tomllib.loads(to_toml(both)))
    assert again == both
    assert len(again.zenoh.access_control.rules) == len(z.access_control.rules) == 13


# ---------------------------------------------------------------- credentials


def test_credentials_parse_the_first_user_password_line():
    assert parse_credentials("# comment\n\nais:pa:ss word\n") == ("ais", "pa:ss word")


@pytest.mark.parametrize("text", ["", "# only a comment\n", "nopassword\n", ":pw\n", "user:\n", "us er:pw\n"])
def test_a_bad_credentials_file_is_refused_without_quoting_it(text):
    with pytest.raises(ValueError) as info:
        parse_credentials(text, "creds")
    assert str(info.value).startswith("creds")
    for secret in ("pw", "nopassword"):
        if secret in text:
            assert secret not in str(info.value).removeprefix("creds")


def test_a_missing_credentials_file_names_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"^zenoh\.auth\.credentials_file: cannot read"):
        read_credentials(str(tmp_path / "none"))


def test_a_group_readable_credentials_file_is_read_with_a_warning(tmp_path, caplog):
    p = tmp_path / "creds"
    p.write_text("dashboard:s3cret\n", encoding="utf-8")
    os.chmod(p, 0o640)
    with caplog.at_level(logging.WARNING, logger="guidance_service.bus.session"):
        assert read_credentials(str(p)) == ("dashboard", "s3cret")
    assert "readable by group or others" in caplog.text and "s3cret" not in caplog.text
    caplog.clear()
    os.chmod(p, 0o600)
    with caplog.at_level(logging.WARNING, logger="guidance_service.bus.session"):
        read_credentials(str(p))
    assert caplog.text == ""


# ---------------------------------------------------------------- redaction


def test_redaction_of_the_daemon_configuration_hides_every_path_and_keeps_the_rest():
    cfg = load_config(
        None,
        {
            "mavlink.signing_key_file": "/etc/seaguide/signing.key",
            "mavlink.tlog_file": "/var/log/seaguide/link.tlog",
            "mission.state_file": "/var/lib/seaguide/mission.json",
            "zenoh.mode": "client",
            "zenoh.connect": [
                "tls/127.0.0.1:7447#root_ca_certificate=/etc/ca.pem",
                "unixsock-stream//run/z.sock",
            ],
            "zenoh.tls.root_ca_certificate": "/etc/seaguide/tls/ca.pem",
            "zenoh.tls.certificate": "/etc/seaguide/tls/me.pem",
            "zenoh.tls.private_key": "/etc/seaguide/tls/me.key",
            "zenoh.auth.credentials_file": "relative/creds.txt",
        },
    )
    shown = redact(to_mapping(cfg))
    text = json.dumps(shown)
    for secret in ("/etc/", "/var/", "/run/", "creds.txt", "ca.pem"):
        assert secret not in text
    assert shown["mavlink"]["signing_key_file"] == REDACTED
    assert shown["zenoh"]["auth"]["credentials_file"] == REDACTED
    assert shown["zenoh"]["auth"]["dictionary_file"] == ""  # unset stays visibly unset
    assert shown["zenoh"]["connect"] == ["tls/127.0.0.1:7447#" + REDACTED, "unixsock-stream/" + REDACTED]
    assert shown["zenoh"]["tls"]["mtls"] is False
    assert shown["mavlink"]["url"] == cfg.mavlink.url
    assert shown["vessel_id"] == "cse1" and shown["telemetry"]["key_prefix"] == "seaguide/vessels"
    assert shown["guidance"] == to_mapping(cfg)["guidance"]


def test_redact_value_examples():
    assert redact_value("/abs/path") == REDACTED
    assert redact_value("~/key") == REDACTED
    assert redact_value("C:\\keys\\a.pem") == REDACTED
    assert redact_value("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
    assert redact_value("tcp/10.0.0.1:7447?iface=eth0") == "tcp/10.0.0.1:7447?iface=eth0"
    assert redact_value("seaguide/vessels") == "seaguide/vessels"
    assert redact_value("udpout:127.0.0.1:14550") == "udpout:127.0.0.1:14550"
    assert not is_sensitive_key("key_prefix") and is_sensitive_key("root_ca_certificate")
    assert redact(
        {"subjects": [{"usernames": ["ais", "viewer"], "cert_common_names": ["seaguide-ais"]}]}
    ) == {"subjects": [{"usernames": [REDACTED, REDACTED], "cert_common_names": ["seaguide-ais"]}]}


_word = st.text(string.ascii_lowercase + "_", min_size=1, max_size=12)
_secret = st.text(string.ascii_letters + string.digits, min_size=12, max_size=24).map(lambda s: "S3" + s)
_sensitive_key = st.sampled_from(
    ["password", "signing_key_file", "private_key", "certificate", "state_file", "log_dir", "api_token"]
)


@st.composite
def _config_with_secrets(draw):
    secrets: list[str] = []

    def node(depth: int):
        kind = draw(st.integers(0, 5 if depth < 3 else 3))
        if kind == 0:
            s = draw(_secret)
            secrets.append(s)
            return {draw(_sensitive_key): s}
        if kind == 1:
            s = draw(_secret)
            secrets.append(s)
            return "/" + s  # a path under any key
        if kind == 2:
            return draw(st.one_of(st.integers(), st.floats(allow_nan=False), st.booleans(), _word))
        if kind == 3:
            s = draw(_secret)
            secrets.append(s)
            return f"tls/127.0.0.1:7447#root_ca_certificate={s}"
        if kind == 4:
            return [node(depth + 1) for _ in range(draw(st.integers(0, 3)))]
        return {draw(_word): node(depth + 1) for _ in range(draw(st.integers(0, 4)))}

    return {draw(_word): node(0) for _ in range(draw(st.integers(1, 4)))}, secrets


def _shape(x):
    if isinstance(x, dict):
        return {k: _shape(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_shape(v) for v in x]
    return type(x).__name__


@given(_config_with_secrets())
def test_no_secret_or_path_survives_redaction_and_the_structure_is_kept(case):
    config, secrets = case
    shown = redact(config)
    text = json.dumps(shown)
    for s in secrets:
        assert s not in text
    assert _shape(shown) == _shape(config)
    assert redact(shown) == shown  # idempotent


def test_the_daemon_status_config_is_the_redacted_configuration(monkeypatch):
    from guidance_service.daemon import main as dmain

    monkeypatch.setattr(dmain.planners, "warm_up", lambda: None)
    cfg = load_config(
        None, {"mavlink.signing_key_file": "/etc/seaguide/k.key", "mission.state_file": "/m.json"}
    )
    d = dmain.Daemon(cfg, dmain.EventLog(cfg.vessel_id, stream=io.StringIO()))
    d._warm_up()
    status = d._status()
    shown = json.loads(status.config_json)
    assert shown["mavlink"]["signing_key_file"] == REDACTED
    assert shown["mission"]["state_file"] == REDACTED
    assert "/etc/seaguide" not in d._config_json and "/m.json" not in d._config_json


# ---------------------------------------------------------------- the fleet example files


def test_the_fleet_zenohd_file_is_the_one_generated_from_router_toml():
    z = load_toml(router.RouterConfig, FLEET / "router.toml").zenoh
    assert (FLEET / "zenohd.json5").read_text(encoding="utf-8") == router.zenohd_json5(z)


def test_the_fleet_node_configs_parse_as_mtls_clients_of_the_router():
    daemon = load_config(FLEET / "guidance-service.toml")
    assert daemon == config_from_mapping({"zenoh": to_mapping(daemon.zenoh)})  # only the [zenoh] table is set
    nodes = [daemon.zenoh] + [
        load_toml(ZenohParams, FLEET / f, "zenoh") for f in ("dashboard.toml", "ais-source.toml")
    ]
    for z in nodes:
        assert z.mode == "client" and z.tls.mtls and z.connect == ("tls/127.0.0.1:7447",)
    assert DaemonConfig().zenoh.tls == TlsParams()  # the default configuration stays plain loopback


def test_listening_on_a_network_interface_without_tls_is_warned_about(caplog):
    pytest.importorskip("zenoh")
    from guidance_service.bus.session import zenoh_config

    with caplog.at_level(logging.WARNING, logger="guidance_service.bus.session"):
        zenoh_config("peer", ["tcp/0.0.0.0:0"], allow_non_loopback=True)
    assert "without TLS" in caplog.text and "tcp/0.0.0.0:0" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="guidance_service.bus.session"):
        zenoh_config("peer", ["tcp/127.0.0.1:0"])
    assert caplog.text == ""


def test_the_router_command_prints_the_zenohd_file_and_refuses_a_bad_one(tmp_path, capsys):
    assert router.main(["--config", str(FLEET / "router.toml"), "--print-json5"]) == 0
    assert capsys.readouterr().out == (FLEET / "zenohd.json5").read_text(encoding="utf-8")
    bad = tmp_path / "router.toml"
    for text, key in (
        ("[zenoh]\nlisten = []\n", "zenoh.listen"),
        ("[zenoh]\nmode = 'client'\n", "zenoh.mode"),
        ("[zenoh]\nlisten = ['tls/127.0.0.1:1']\n", "zenoh.tls.certificate"),
    ):
        bad.write_text(text, encoding="utf-8")
        assert router.main(["--config", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"{router.PROG}: error: {key}") and err.count("\n") == 1, err
