"""guidance_service.links.mavlink / cli_common: the MAVLink and command-line pieces shared by
``guidance-service`` and ``sil-vessel``, and the dependency direction (product -> simulator never)."""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

import pytest

from guidance_service.links.cli_common import (
    OneLineArgumentParser,
    add_link_flags,
    describe_error,
    error_line,
    flag_overrides,
    link_flag_keys,
    load_signing_key,
)
from guidance_service.links.mavlink import NET_SCHEMES, check_connection_string, check_message_name
from guidance_service.params.schema import ParamError

ROOT = Path(__file__).resolve().parents[1]


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_the_product_never_imports_the_simulator():
    offenders = []
    for path in sorted((ROOT / "guidance_service").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        bad = sorted(m for m in _imported_modules(path) if m == "sil_vessel" or m.startswith("sil_vessel."))
        if bad:
            offenders.append(f"{rel}: {', '.join(bad)}")
    assert offenders == []


@pytest.mark.parametrize(
    "url",
    [
        *(f"{s}:127.0.0.1:14550" for s in NET_SCHEMES),
        "tcp:localhost:5760",
        "udpin:[::1]:14550",
        "/dev/ttyACM0",
        "/dev/ttyUSB0,57600",
        "COM3",
    ],
)
def test_connection_strings_of_every_scheme_and_serial_devices_are_accepted(url):
    assert check_connection_string(url) == url


@pytest.mark.parametrize(
    ("url", "words"),
    [
        ("", "non-empty"),
        ("udpin:127.0.0.1", "expected udpin:HOST:PORT"),
        ("tcp:127.0.0.1:0", "port must be in [1, 65535]"),
        ("udpout:127.0.0.1:70000", "port must be in [1, 65535]"),
        ("/dev/ttyS0,fast", "bad baud rate"),
        ("http://x", "unknown connection string"),
    ],
)
def test_bad_connection_strings_are_rejected_with_the_reason(url, words):
    with pytest.raises(ValueError) as err:
        check_connection_string(url)
    assert words in str(err.value)
    assert "\n" not in str(err.value)


def test_message_names_are_checked_against_the_dialect():
    assert check_message_name("HEARTBEAT") == "HEARTBEAT"
    with pytest.raises(ValueError, match="unknown MAVLink message 'HEARTBEET'"):
        check_message_name("HEARTBEET")


def test_both_configs_reject_a_bad_connection_string_naming_their_key():
    from guidance_service.daemon.config import load_config as daemon_config
    from sil_vessel.config import load_config as sil_config

    with pytest.raises(ParamError) as d:
        daemon_config(None, {"mavlink.url": "udpin:127.0.0.1"})
    with pytest.raises(ParamError) as s:
        sil_config(None, {"mavlink.endpoints": ["udpin:127.0.0.1"]})
    assert d.value.key == "mavlink.url" and s.value.key == "mavlink.endpoints[0]"
    assert str(d.value).split(": ", 1)[1] == str(s.value).split(": ", 1)[1]


def _parser(repeatable: bool) -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog="prog")
    add_link_flags(p, "mavlink.x", repeatable_mavlink=repeatable)
    return p


def test_link_flags_become_overrides_only_when_given():
    keys = link_flag_keys("mavlink.x")
    assert flag_overrides(_parser(False).parse_args([]), keys) == {}
    args = _parser(True).parse_args(["--mavlink", "udpin:127.0.0.1:1", "--mavlink", "tcp:127.0.0.1:2"])
    assert flag_overrides(args, keys) == {"mavlink.x": ["udpin:127.0.0.1:1", "tcp:127.0.0.1:2"]}
    args = _parser(False).parse_args(["--mavlink", "", "--zenoh-connect", "tcp/127.0.0.1:7447"])
    assert flag_overrides(args, keys) == {"mavlink.x": "", "zenoh.connect": ["tcp/127.0.0.1:7447"]}


def test_an_error_names_the_flag_its_key_came_from():
    keys = link_flag_keys("mavlink.x")
    over = {"zenoh.listen": ["a"], "other.key": 1}
    assert (
        describe_error(ParamError("zenoh.listen[0]", "bad"), over, keys)
        == "--zenoh-listen (zenoh.listen[0]: bad)"
    )
    assert describe_error(ParamError("other.key", "bad"), over, keys) == "other.key: bad"
    assert describe_error(ParamError("other.key", "bad"), over, keys, fallback_flag="--set") == (
        "--set (other.key: bad)"
    )
    assert describe_error(ParamError("zenoh.connect", "bad"), over, keys) == "zenoh.connect: bad"


def test_usage_errors_are_one_line_with_status_2(capsys):
    with pytest.raises(SystemExit) as exc:
        _parser(False).parse_args(["--nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("prog: error: ") and err.count("\n") == 1
    assert error_line("p", "two\n  lines") == "p: error: two lines"


def test_signing_key_file_errors_name_the_config_key(tmp_path):
    assert load_signing_key("") is None
    (tmp_path / "k").write_text("passphrase\n", encoding="utf-8")
    assert len(load_signing_key(str(tmp_path / "k")) or b"") == 32
    with pytest.raises(ParamError) as err:
        load_signing_key(str(tmp_path / "missing"))
    assert err.value.key == "mavlink.signing_key_file" and "not found" in str(err.value)
