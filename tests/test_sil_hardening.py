"""sil-vessel under hostile but well-formed input: every reply packs, send errors never reach the loop,
command parameters and PARAM_SET values are bounded. In process, real pymavlink packing and parsing."""

from __future__ import annotations

import functools
import math
import struct
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.mavlink.dialect import mavlink
from sil_vessel import autopilot as ap
from sil_vessel import parameters as pm
from sil_vessel import telemetry as tm
from sil_vessel.config import config_from_mapping
from sil_vessel.core import MAV_CMD_GET_MESSAGE_INTERVAL, MAV_CMD_SET_MESSAGE_INTERVAL, SilCore
from sil_vessel.main import run_loop

GCS = mavlink.MAVLink(None, 255, 190)


def wire(msg):
    """Pack as a GCS would, parse as the vessel does."""
    out = mavlink.MAVLink(None, 1, 1).parse_buffer(msg.pack(GCS))
    assert out is not None and len(out) == 1
    return out[0]


def core(**tables) -> SilCore:
    return SilCore(config_from_mapping(tables))


def command_long(cmd, *p):
    p = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    return wire(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p))


def pack_all(out):
    """Pack every message the core returned with the vessel's own MAVLink object (as send() does)."""
    mav = mavlink.MAVLink(None, 1, 1)
    for _, m in out:
        m.pack(mav)


# ------------------------------------------------------------- SET/GET_MESSAGE_INTERVAL


@pytest.mark.parametrize("interval_us", [2.0**31, 2.0**31 - 1 + 64, 1e12, 3.0e38])
def test_a_huge_message_interval_then_get_message_interval_packs(interval_us):
    c = core()
    out = c.handle(0, command_long(MAV_CMD_SET_MESSAGE_INTERVAL, tm.STREAMS["ATTITUDE"], interval_us))
    pack_all(out)
    out = c.handle(0, command_long(MAV_CMD_GET_MESSAGE_INTERVAL, tm.STREAMS["ATTITUDE"]))
    pack_all(out)  # struct.error before the fix: the reply's int32 interval_us overflowed
    (reply,) = [m for _, m in out if m.get_type() == "MESSAGE_INTERVAL"]
    assert -1 <= reply.interval_us <= 2**31 - 1


def test_an_interval_beyond_int32_is_denied_and_the_stream_unchanged():
    c = core()
    before = c.schedules[0].interval_us("ATTITUDE")
    out = c.handle(0, command_long(MAV_CMD_SET_MESSAGE_INTERVAL, tm.STREAMS["ATTITUDE"], 2.0**31))
    (ack,) = [m for _, m in out if m.get_type() == "COMMAND_ACK"]
    assert ack.result == ap.MAV_RESULT_DENIED
    assert c.schedules[0].interval_us("ATTITUDE") == before
    assert c.counts()["REJ_MALF"] == 1


def test_the_longest_int32_interval_is_kept_and_read_back():
    c = core()
    c.handle(0, command_long(MAV_CMD_SET_MESSAGE_INTERVAL, tm.STREAMS["ATTITUDE"], 2.0**31 - 128))
    out = c.handle(0, command_long(MAV_CMD_GET_MESSAGE_INTERVAL, tm.STREAMS["ATTITUDE"]))
    (reply,) = [m for _, m in out if m.get_type() == "MESSAGE_INTERVAL"]
    # whole plant steps of 10 ms: the interval read back is the requested one rounded to 10 ms, in int32
    assert reply.interval_us == pytest.approx(2.0**31 - 128, abs=5000) and reply.interval_us <= 2**31 - 1


@pytest.mark.parametrize("p1", [2.0**40, -(2.0**40), 65536.0 * 3 + 30])
def test_get_message_interval_of_an_out_of_range_id_packs(p1):
    c = core()
    out = c.handle(0, command_long(MAV_CMD_GET_MESSAGE_INTERVAL, p1))
    pack_all(out)


@pytest.mark.parametrize("cmd", [510, 511, 512, 520, 410, 224, 400, 176, 192, 300, 20, 179])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 2.0**31, -(2.0**31) - 1])
def test_every_handled_command_with_extreme_parameters_replies_frames_that_pack(cmd, value):
    c = core()
    for i in range(7):
        p = [0.0] * 7
        p[i] = value
        out = c.handle(0, command_long(cmd, *p))
        pack_all(out)
        out = c.handle(
            0,
            wire(mavlink.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, *p[:4], 0, 0, 0.0)),
        )
        pack_all(out)
    assert c.internal_errors == 0


# ---------------------------------------------------------------- send() and the loop


class _RaisingEndpoint:
    """An endpoint whose send() raises (a frame that does not pack)."""

    index = 0
    has_peer = True

    def __init__(self) -> None:
        self.sent = 0
        self.counters = type("C", (), {"signature": 0, "bad_data": 0, "unknown": 0})()

    def poll(self, out) -> None:
        return None

    def send(self, msg) -> None:
        self.sent += 1
        raise struct.error("'i' format requires -2147483648 <= number <= 2147483647")


class _NoWait:
    max_lag_steps = max_lag_s = late_steps = 0

    def start(self) -> None:
        pass

    def wait_for(self, step: int) -> None:
        pass


def test_an_exception_from_send_never_stops_the_loop():
    c = core()
    ep = _RaisingEndpoint()
    stats = run_loop(c, [ep], _NoWait(), None, 300, threading.Event())
    assert stats.steps == 300  # kept stepping through every failing send
    assert ep.sent > 0 and stats.send_errors == ep.sent


# ----------------------------------------------------------------------- PARAM_SET bounds


def pset(name, value, ptype=pm.MAV_PARAM_TYPE_REAL32):
    return wire(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))


def test_fs_timeout_cannot_be_raised_beyond_its_sane_maximum():
    c = core()
    out = c.handle(0, pset("FS_TIMEOUT", 600.0))
    assert c.ap_params.setpoint_timeout_s == 1.0
    assert any(m.get_type() == "STATUSTEXT" and "out of range" in m.text for _, m in out)
    c.handle(0, pset("FS_TIMEOUT", pm.FS_TIMEOUT_MAX_S))
    assert c.ap_params.setpoint_timeout_s == pm.FS_TIMEOUT_MAX_S


def test_every_writable_parameter_has_a_finite_range_and_refuses_what_is_outside():
    c = core()
    for spec in c.params.specs:
        assert math.isfinite(spec.lo) and math.isfinite(spec.hi), spec.name
        assert spec.hi < pm.FLT_MAX, spec.name
        if not spec.writable:
            continue
        for bad in (spec.hi * 2 + 1, -pm.FLT_MAX, math.nan, math.inf):
            before = c.params.value(spec.name)
            c.handle(0, pset(spec.name, bad, spec.param_type))
            assert c.params.value(spec.name) == before, (spec.name, bad)


def test_the_config_refuses_an_fs_timeout_above_the_maximum():
    from guidance_service.params.schema import ParamError

    with pytest.raises(ParamError, match="setpoint_timeout_s"):
        config_from_mapping({"autopilot": {"setpoint_timeout_s": pm.FS_TIMEOUT_MAX_S + 1}})


# --------------------------------------------------------------- property: any command packs

_F32 = st.floats(width=32)
_SERVED = st.sampled_from([510, 511, 512, 520, 410, 224, 300, 400, 176, 20, 192])


@settings(max_examples=300, deadline=None)
@given(cmd=_SERVED, params=st.lists(_F32, min_size=7, max_size=7), as_int=st.booleans(),
       xy=st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1)),
       frame=st.integers(0, 255))  # fmt: skip
def test_any_served_command_leaves_the_core_consistent_and_its_replies_pack(cmd, params, as_int, xy, frame):
    c = _shared_core()  # one core for every example: the state the commands leave behind accumulates
    if as_int:
        msg = mavlink.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, *params[:4], *xy, params[6])
    else:
        msg = mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params)
    out = c.handle(0, wire(msg))
    pack_all(out)
    assert c.internal_errors == 0
    pack_all(c.step())  # and the next step's telemetry too
    assert all(s.interval_us(n) <= tm.MAX_INTERVAL_US for s in c.schedules for n in tm.STREAMS)


@functools.cache
def _shared_core() -> SilCore:
    return core()
