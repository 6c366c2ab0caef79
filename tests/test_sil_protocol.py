"""The SIL vessel's protocol pieces without sockets: mission server, signing policy, config, pacing."""

from __future__ import annotations

import hashlib
import math

import pytest

from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.endpoint import check_connection_string
from guidance_service.mavlink.signing import (
    SignatureVerifier,
    frame_signature,
    is_signed_frame,
    read_signing_key,
    signing_timestamp_now,
)
from guidance_service.params.schema import ParamError
from sil_vessel import mission as ms
from sil_vessel.clock import Pacer, wall_deadline_s
from sil_vessel.config import config_from_mapping, load_config, parse_speedup
from sil_vessel.mission import MissionServer

HOME = (63.44, 10.40, 0.0)
GCS = mavlink.MAVLink(None, 255, 190)


def wire(msg, sender=GCS):
    parser = mavlink.MAVLink(None, 1, 1)
    out = parser.parse_buffer(msg.pack(sender))
    assert out is not None and len(out) == 1
    return out[0]


def types(out):
    return [m.get_type() for _, m in out]


def item_int(seq, lat=63.441, lon=10.401, frame=ms.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=16, z=0.0):
    return wire(
        mavlink.MAVLink_mission_item_int_message(
            1, 1, seq, frame, command, 0, 1, 0.0, 0.0, 0.0, math.nan, round(lat * 1e7), round(lon * 1e7), z, 0
        )
    )


def upload(server, items, link=0, now=0.0):
    out = server.handle(link, wire(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0)), now)
    for it in items:
        assert types(out) == ["MISSION_REQUEST_INT"] and out[0][1].seq == it.seq
        out = server.handle(link, it, now)
    return out


# ---------------------------------------------------------------- mission protocol


def test_mission_upload_then_download_round_trips_as_ardupilot_serves_it():
    s = MissionServer(HOME)
    items = [item_int(0, 0.0, 0.0), item_int(1), item_int(2, 63.442, 10.402)]
    out = upload(s, items)
    assert types(out) == ["MISSION_ACK", "STATUSTEXT"] and out[0][1].type == ms.MAV_MISSION_ACCEPTED
    assert s.count == 3 and s.current == 1
    out = s.handle(0, wire(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert types(out) == ["MISSION_COUNT"] and out[0][1].count == 3
    home = s.handle(0, wire(mavlink.MAVLink_mission_request_int_message(1, 1, 0, 0)), 0.0)[0][1]
    assert (home.x, home.y) == (634400000, 104000000)  # item 0 is home, not what was uploaded
    got = s.handle(0, wire(mavlink.MAVLink_mission_request_int_message(1, 1, 2, 0)), 0.0)[0][1]
    assert got.get_type() == "MISSION_ITEM_INT" and (got.x, got.y) == (634420000, 104020000)
    assert got.frame == ms.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and math.isnan(got.param4)
    # the deprecated MISSION_REQUEST gets a MISSION_ITEM (float degrees)
    got = s.handle(0, wire(mavlink.MAVLink_mission_request_message(1, 1, 1, 0)), 0.0)[0][1]
    assert got.get_type() == "MISSION_ITEM" and got.x == pytest.approx(63.441, abs=1e-6)


def test_local_ned_items_are_accepted_in_both_item_messages():
    s = MissionServer(HOME)
    local_int = wire(
        mavlink.MAVLink_mission_item_int_message(
            1, 1, 1, ms.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 35000, -20000, 0, 0
        )
    )
    local_float = wire(
        mavlink.MAVLink_mission_item_message(
            1, 1, 2, ms.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, -1.25, 4.0, 0, 0
        )
    )
    out = upload(s, [item_int(0), local_int, local_float])
    assert out[0][1].type == ms.MAV_MISSION_ACCEPTED
    wp = s.waypoints
    assert (wp[0].north_m, wp[0].east_m) == (3.5, -2.0)
    assert (wp[1].north_m, wp[1].east_m) == (-1.25, 4.0)


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"frame": 8}, ms.MAV_MISSION_UNSUPPORTED_FRAME),
        ({"command": 21}, ms.MAV_MISSION_UNSUPPORTED),  # NAV_LAND
        ({"lat": 95.0}, ms.MAV_MISSION_INVALID_PARAM5_X),
        ({"lon": -190.0}, ms.MAV_MISSION_INVALID_PARAM6_Y),
        ({"z": math.inf}, ms.MAV_MISSION_INVALID_PARAM7),
    ],
)
def test_invalid_items_abort_the_upload_and_keep_the_old_mission(kwargs, error):
    s = MissionServer(HOME)
    upload(s, [item_int(0), item_int(1)])
    before = s.items
    out = upload(s, [item_int(0), item_int(1, **kwargs)])
    assert types(out) == ["MISSION_ACK"] and out[0][1].type == error
    assert s.items == before and s.upload is None


def test_out_of_sequence_item_is_re_requested_and_silence_is_retried_then_cancelled():
    s = MissionServer(HOME, retry_s=1.0, max_retries=2)
    s.handle(0, wire(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    out = s.handle(0, item_int(2), 0.1)
    assert types(out) == ["MISSION_REQUEST_INT"] and out[0][1].seq == 0
    assert s.tick(0.5) == []
    assert s.tick(1.2)[0][1].seq == 0
    assert s.tick(2.3)[0][1].seq == 0
    out = s.tick(3.4)
    assert types(out) == ["MISSION_ACK"] and out[0][1].type == ms.MAV_MISSION_OPERATION_CANCELLED
    assert s.upload is None


def test_a_second_partner_is_denied_during_an_upload():
    s = MissionServer(HOME)
    s.handle(0, wire(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    other = mavlink.MAVLink(None, 254, 1)
    out = s.handle(1, wire(mavlink.MAVLink_mission_count_message(1, 1, 2, 0), other), 0.0)
    assert out[0][1].type == ms.MAV_MISSION_DENIED and out[0][0] == 1


def test_empty_mission_clear_all_and_other_mission_types():
    s = MissionServer(HOME)
    out = s.handle(0, wire(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert out[0][1].count == 1  # only home, as ArduPilot
    assert s.mission_current().total == 0xFFFF
    upload(s, [item_int(0), item_int(1)])
    out = s.handle(0, wire(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert out[0][1].type == ms.MAV_MISSION_ACCEPTED and s.count == 1
    out = s.handle(0, wire(mavlink.MAVLink_mission_request_list_message(1, 1, 1)), 0.0)
    assert out[0][1].count == 0 and out[0][1].mission_type == 1  # fence: empty
    out = s.handle(0, wire(mavlink.MAVLink_mission_count_message(1, 1, 2, 2)), 0.0)
    assert out[0][1].type == ms.MAV_MISSION_UNSUPPORTED  # rally uploads are not stored


def test_set_current_and_item_reached_from_a_companion():
    s = MissionServer(HOME)
    upload(s, [item_int(0), item_int(1), item_int(2), item_int(3)])
    out = s.handle(0, wire(mavlink.MAVLink_mission_set_current_message(1, 1, 2)), 0.0)
    assert s.current == 2 and types(out) == ["MISSION_CURRENT"] and out[0][0] is None
    out = s.handle(1, wire(mavlink.MAVLink_mission_item_reached_message(2)), 0.0)
    assert s.current == 3 and s.reached == 2
    assert out[0][0] == -2 and out[0][1].get_type() == "MISSION_ITEM_REACHED"  # relayed to the others
    cur = s.mission_current()
    assert (cur.seq, cur.total, cur.mission_state) == (3, 3, ms.MISSION_STATE_ACTIVE)
    s.handle(1, wire(mavlink.MAVLink_mission_item_reached_message(3)), 0.0)
    assert s.mission_current().mission_state == ms.MISSION_STATE_COMPLETE
    s.handle(0, wire(mavlink.MAVLink_mission_set_current_message(1, 1, 9)), 0.0)
    assert s.current == 3 and s.rejected == 1


# ---------------------------------------------------------------- signing

KEY = hashlib.sha256(b"seaguide test key").digest()
T0 = signing_timestamp_now(1.7e9)


def signer(key=KEY, ts=T0, link_id=0, sysid=255):
    m = mavlink.MAVLink(None, sysid, 190)
    m.signing.secret_key = key
    m.signing.sign_outgoing = True
    m.signing.timestamp = ts
    m.signing.link_id = link_id
    return m


def arm_frame(sender):
    return bytes(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(sender))


def check(v, frame):
    msg = mavlink.MAVLink(None, 1, 1).parse_buffer(frame)[0]
    return v.check(frame, msg.get_msgId(), msg.get_srcSystem(), msg.get_srcComponent(), T0)


def test_signed_frames_are_accepted_and_replays_rejected():
    v = SignatureVerifier(KEY, frozenset({0}), T0)
    legit = signer()
    f1 = arm_frame(legit)
    assert is_signed_frame(f1) and frame_signature(KEY, f1) == f1[-6:]
    assert check(v, f1) == SignatureVerifier.ACCEPT
    assert check(v, f1) == SignatureVerifier.REJECT_REPLAY
    assert check(v, arm_frame(legit)) == SignatureVerifier.ACCEPT


def test_unsigned_frames_are_rejected_unless_allow_listed():
    v = SignatureVerifier(KEY, frozenset({0}), T0)
    plain = mavlink.MAVLink(None, 255, 190)
    assert check(v, arm_frame(plain)) == SignatureVerifier.REJECT_UNSIGNED
    hb = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(plain))
    assert check(v, hb) == SignatureVerifier.ACCEPT_UNSIGNED
    v1 = bytes(
        mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(
            plain, force_mavlink1=True
        )
    )
    assert check(v, v1) == SignatureVerifier.REJECT_UNSIGNED
    wrong_key = arm_frame(signer(key=b"\x01" * 32))
    assert check(v, wrong_key) == SignatureVerifier.REJECT_BAD_SIGNATURE


def test_forged_future_timestamp_does_not_lock_out_the_legitimate_sender():
    v = SignatureVerifier(KEY, frozenset(), T0)
    legit = signer(ts=T0)
    assert check(v, arm_frame(legit)) == SignatureVerifier.ACCEPT
    # the attacker does not know the key: same stream (link 0, sysid 255, compid 190), timestamp far ahead
    forged = arm_frame(signer(key=b"\x02" * 32, ts=T0 + 10**12))
    assert check(v, forged) == SignatureVerifier.REJECT_BAD_SIGNATURE
    for _ in range(3):
        assert check(v, arm_frame(legit)) == SignatureVerifier.ACCEPT


def test_pymavlink_own_check_is_locked_out_by_that_attack():
    """Why the SIL verifies signatures itself: pymavlink stores the forged timestamp first."""
    parser = mavlink.MAVLink(None, 1, 1)
    parser.signing.secret_key = KEY
    parser.signing.timestamp = T0
    parser.robust_parsing = True
    legit = signer(ts=T0)
    assert parser.parse_buffer(arm_frame(legit))[0].get_type() == "COMMAND_LONG"
    parser.parse_buffer(arm_frame(signer(key=b"\x02" * 32, ts=T0 + 10**12)))
    assert parser.parse_buffer(arm_frame(legit))[0].get_type() == "BAD_DATA"


def test_a_new_stream_far_behind_our_clock_is_rejected():
    v = SignatureVerifier(KEY, frozenset(), T0)
    old = arm_frame(signer(ts=T0 - 2 * 6_000_000))  # two minutes behind
    assert check(v, old) == SignatureVerifier.REJECT_STALE


def test_signing_key_file_is_hex_or_a_passphrase(tmp_path):
    hexfile = tmp_path / "k.hex"
    hexfile.write_text(KEY.hex() + "\n")
    assert read_signing_key(hexfile) == KEY
    phrase = tmp_path / "k.txt"
    phrase.write_text("correct horse battery staple\n")
    assert read_signing_key(phrase) == hashlib.sha256(b"correct horse battery staple").digest()
    (tmp_path / "empty").write_text("  \n")
    with pytest.raises(ValueError, match="empty"):
        read_signing_key(tmp_path / "empty")
    with pytest.raises(ValueError, match="not found"):
        read_signing_key(tmp_path / "missing")


# ---------------------------------------------------------------- config


def test_config_defaults_and_overrides(tmp_path):
    path = tmp_path / "sil.toml"
    path.write_text(
        '[sim]\nspeedup = 10\n[mavlink]\nendpoints = ["udpin:127.0.0.1:14560", "tcpin:127.0.0.1:5760"]\n'
    )
    cfg = load_config(str(path))
    assert cfg.sim.speedup_factor == 10.0 and len(cfg.mavlink.endpoints) == 2
    cfg = load_config(str(path), {"sim.speedup": "max", "mavlink.endpoints": ["udpout:127.0.0.1:9"]})
    assert math.isinf(cfg.sim.speedup_factor) and cfg.mavlink.endpoints == ("udpout:127.0.0.1:9",)
    assert load_config(None).autopilot.setpoint_timeout_s == 1.0


def test_example_config_is_valid_and_states_the_defaults():
    from pathlib import Path

    from guidance_service.params.schema import to_mapping

    example = Path(__file__).resolve().parents[1] / "deploy" / "sil-vessel.example.toml"
    assert to_mapping(load_config(str(example))) == to_mapping(load_config(None))


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"sim": {"speedup": "fast"}}, "sim.speedup"),
        ({"sim": {"speedup": -2}}, "sim.speedup"),
        ({"sim": {"control_rate_hz": 30}}, "sim.control_rate_hz"),
        ({"mavlink": {"endpoints": ["udpin:localhost"]}}, "mavlink.endpoints[0]"),
        ({"mavlink": {"signing_allow_unsigned": ["NOPE"]}}, "mavlink.signing_allow_unsigned[0]"),
        ({"autopilot": {"initial_mode": "AUTO"}}, "autopilot.initial_mode"),
        ({"telemetry": {"attitude_hz": 1000}}, "telemetry.attitude_hz"),
        ({"zenoh": {"listen": ["tcp/0.0.0.0:7447"]}}, "zenoh.listen[0]"),
        ({"origin": {"latitude_deg": 91}}, "origin.latitude_deg"),
        ({"bogus": {}}, "bogus"),
    ],
)
def test_bad_config_names_the_key(data, key):
    with pytest.raises(ParamError) as err:
        config_from_mapping(data)
    assert err.value.key == key
    assert "\n" not in str(err.value)


def test_speedup_and_endpoint_parsing():
    assert parse_speedup("max") == math.inf and parse_speedup("2.5") == 2.5 and parse_speedup(4) == 4.0
    for bad in ("0", "-1", "nan", "inf", True):
        with pytest.raises(ValueError):
            parse_speedup(bad)
    for good in ("udpin:0.0.0.0:14550", "tcp:127.0.0.1:5760", "/dev/ttyUSB0,57600", "COM3"):
        assert check_connection_string(good) == good
    for bad in ("udpin:127.0.0.1", "tcp:127.0.0.1:70000", "http://x", "/dev/ttyS0,fast", ""):
        with pytest.raises(ValueError):
            check_connection_string(bad)


# ---------------------------------------------------------------- pacing


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.slept.append(dt)
        self.t += dt


def test_pacer_sleeps_to_absolute_deadlines_and_measures_lag():
    clk = FakeClock()
    p = Pacer(0.01, 2.0, clk, clk.sleep)
    p.start()
    for k in range(1, 4):
        assert p.wait_for(k) == 0.0
    assert clk.t == pytest.approx(100.0 + 3 * 0.005)
    clk.t += 0.012  # a stall of 2.4 steps
    assert p.wait_for(4) == pytest.approx(0.012 - 0.005)
    assert p.max_lag_steps == pytest.approx(1.4) and p.late_steps == 1
    assert wall_deadline_s(5.0, 10, 0.01, 1.0) == pytest.approx(5.1)


def test_pacer_at_max_speed_never_sleeps():
    clk = FakeClock()
    p = Pacer(0.01, math.inf, clk, clk.sleep)
    p.start()
    for k in range(1000):
        p.wait_for(k)
    assert clk.slept == [] and p.max_lag_steps == 0.0
