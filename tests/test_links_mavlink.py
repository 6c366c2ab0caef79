"""guidance_service.mavlink (endpoint, dialect, commands, pose decoding) and cli.common: the MAVLink and
command-line pieces shared by ``guidance-service`` and ``sil-vessel`` (the dependency direction is
tests/test_architecture.py's)."""

from __future__ import annotations

import argparse

import pytest

from guidance_service.cli.common import (
    OneLineArgumentParser,
    add_link_flags,
    describe_error,
    error_line,
    flag_overrides,
    link_flag_keys,
    load_signing_key,
)
from guidance_service.mavlink.dialect import check_message_name
from guidance_service.mavlink.endpoint import NET_SCHEMES, check_connection_string
from guidance_service.params.schema import ParamError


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


# --------------------------------------------------------------------------- vessel link parts (pure)


def _intervals(msgs: list) -> dict[int, float]:
    from guidance_service.mavlink import commands

    assert all(m.command == commands.MAV_CMD_SET_MESSAGE_INTERVAL for m in msgs)
    return {int(m.param1): m.param2 for m in msgs}


def test_stream_requests_ask_for_the_pose_streams_the_position_source_needs():
    from guidance_service.mavlink import commands as c

    target = (1, 1)
    local = _intervals(c.stream_requests(target, 20.0, "auto", False, False))
    assert local == {c.MSG_HEARTBEAT: 250000.0, c.MSG_ATTITUDE: 50000.0, c.MSG_LOCAL_POSITION_NED: 50000.0}
    both = _intervals(c.stream_requests(target, 10.0, "auto", True, True))
    assert both[c.MSG_GLOBAL_POSITION_INT] == both[c.MSG_LOCAL_POSITION_NED] == 100000.0
    assert both[c.MSG_MISSION_CURRENT] == 1e6
    glob = _intervals(c.stream_requests(target, 5.0, "global", False, False))
    assert c.MSG_LOCAL_POSITION_NED not in glob and glob[c.MSG_GLOBAL_POSITION_INT] == 200000.0
    assert {int(m.param1) for m in c.origin_requests(target)} == {
        c.MSG_GPS_GLOBAL_ORIGIN,
        c.MSG_HOME_POSITION,
    }


def test_setpoint_and_progress_messages_carry_their_fields():
    from guidance_service.autopilot.records import PositionSetpoint, ThrustSetpoint
    from guidance_service.mavlink import commands as c

    sp = PositionSetpoint(1.0, -2.0, 0.1, -0.2, 0.5, 0.05)
    msg = c.position_target((3, 4), sp, 2.0**32 / 1000.0 + 1.5)
    assert msg.time_boot_ms == 1500 and (msg.target_system, msg.target_component) == (3, 4)
    assert (msg.x, msg.y, msg.vx, msg.vy) == pytest.approx((1.0, -2.0, 0.1, -0.2))
    assert (msg.yaw, msg.yaw_rate) == pytest.approx((0.5, 0.05)) and msg.type_mask == c.POSITION_TYPE_MASK
    th = c.manual_control((3, 4), ThrustSetpoint(100, -200, 300, (1.0, -2.0, 3.0), False))
    assert (th.x, th.y, th.z, th.r, th.target) == (100, -200, c.INT16_MAX, 300, 3)
    reached, current = c.item_reached((3, 4), 2, 3)
    assert reached.seq == 2 and current.command == c.MAV_CMD_DO_SET_MISSION_CURRENT and current.param1 == 3
    assert len(c.item_reached((3, 4), 5, None)) == 1
    mode = c.set_mode((3, 4), 15)
    assert (mode.command, mode.param1, mode.param2) == (c.MAV_CMD_DO_SET_MODE, 1.0, 15.0)


def test_home_position_gives_the_origin_it_sits_away_from():
    from guidance_service.geodesy import geodetic_to_ned
    from guidance_service.mavlink.dialect import mavlink
    from guidance_service.mavlink.pose import origin_from_gps_global_origin, origin_from_home_position

    home = mavlink.MAVLink_home_position_message(
        634400000, 104000000, 12000, 30.0, -40.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
    )
    origin = origin_from_home_position(home)
    # home is 50 m from the origin: the two tangent planes differ by 50 m / R = 7.8e-6 rad, 0.4 mm here
    assert geodetic_to_ned(origin, 63.44, 10.40) == pytest.approx((30.0, -40.0), abs=1e-3)
    assert origin.altitude_m == 12.0
    gps = mavlink.MAVLink_gps_global_origin_message(634400000, 104000000, 5000)
    o = origin_from_gps_global_origin(gps)
    assert (o.latitude_deg, o.longitude_deg, o.altitude_m) == pytest.approx((63.44, 10.40, 5.0))
