"""sil-vessel parameter protocol: the table, the pure handlers, the core wiring, one UDP end-to-end run."""

from __future__ import annotations

import math
import os
import select
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from guidance_service.mavlink.dialect import mavlink
from sil_vessel import autopilot as ap
from sil_vessel import parameters as pm
from sil_vessel.config import config_from_mapping
from sil_vessel.core import SilCore

GCS = mavlink.MAVLink(None, 255, 190)
IDS = (1, 1)
REAL32, INT32, INT16, INT8 = (
    pm.MAV_PARAM_TYPE_REAL32,
    pm.MAV_PARAM_TYPE_INT32,
    pm.MAV_PARAM_TYPE_INT16,
    pm.MAV_PARAM_TYPE_INT8,
)
REPO = Path(__file__).resolve().parents[1]
VEL_ONLY = 0b1101_1100_0111  # SET_POSITION_TARGET_LOCAL_NED: use vx, vy


def wire(msg):
    """Pack with the GCS's MAVLink object and decode it again, as the vessel would."""
    out = mavlink.MAVLink(None, 1, 1).parse_buffer(msg.pack(GCS))
    assert out is not None and len(out) == 1
    return out[0]


def req_list(target=(1, 1)):
    return wire(mavlink.MAVLink_param_request_list_message(*target))


def req_read(name="", index=-1, target=(1, 1)):
    return wire(mavlink.MAVLink_param_request_read_message(*target, name.encode(), index))


def pset(name, value, ptype=REAL32, target=(1, 1)):
    return wire(mavlink.MAVLink_param_set_message(*target, name.encode(), value, ptype))


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def core(**tables) -> SilCore:
    return SilCore(config_from_mapping(tables))


@pytest.fixture(scope="module")
def table() -> pm.ParamTable:
    return core().params


# ------------------------------------------------------------------------------- the table


def test_sil_table_names_fit_mavlink_are_unique_and_mirror_the_config(table):
    names = [s.name for s in table.specs]
    assert all(1 <= len(n) <= 16 and n.isascii() for n in names)
    assert len(set(names)) == len(names)
    c = SilCore(config_from_mapping({})).cfg
    assert table.value("SYSID_THISMAV") == c.mavlink.system_id
    assert table.value("FS_TIMEOUT") == c.autopilot.setpoint_timeout_s
    assert table.value("PSC_POS_P") == c.station_keeping.position_gain_1ps
    assert table.value("SIL_SK_YRATE_MAX") == c.station_keeping.max_yaw_rate_rps
    assert table.value("SIM_SPEEDUP") == 1.0
    # the ranges are the config fields' ranges
    fs = table.specs[table.index_of("FS_TIMEOUT")]
    assert (fs.lo, fs.hi, fs.writable, fs.param_type) == (0.01, pm.FS_TIMEOUT_MAX_S, True, REAL32)
    kp = table.specs[table.index_of("PSC_POS_P")]
    assert kp.lo == 0.0 and kp.lo_open and kp.hi == 100.0


def test_manual_force_scale_sysid_and_rates_are_read_only(table):
    c = core()
    for name, expected in zip(("SIL_MAN_X_MAX", "SIL_MAN_Y_MAX", "SIL_MAN_N_MAX"), c.tau_max, strict=True):
        assert table.value(name) == expected
    for name in ("SYSID_THISMAV", "SIM_SPEEDUP", "SIM_RATE_HZ", "SIL_MAN_X_MAX"):
        assert not table.specs[table.index_of(name)].writable
    assert table.specs[table.index_of("SYSID_THISMAV")].param_type == INT16


def test_speedup_max_is_reported_as_zero():
    assert core(sim={"speedup": "max"}).params.value("SIM_SPEEDUP") == 0.0
    assert core(sim={"speedup": "7.5"}).params.value("SIM_SPEEDUP") == 7.5


def test_spec_refuses_long_names_bad_types_and_writable_without_key():
    with pytest.raises(ValueError, match=r"1\.\.16"):
        pm.ParamSpec("A_NAME_LONGER_THAN16", REAL32, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"1\.\.16"):
        pm.ParamSpec("", REAL32, 0.0, 1.0)
    with pytest.raises(ValueError, match="MAV_PARAM_TYPE"):
        pm.ParamSpec("X", 10, 0.0, 1.0)  # REAL64 unsupported
    with pytest.raises(ValueError, match="config key"):
        pm.ParamSpec("X", REAL32, 0.0, 1.0, writable=True)
    with pytest.raises(ValueError, match="unique"):
        s = pm.ParamSpec("X", REAL32, 0.0, 1.0)
        pm.ParamTable((s, s), (0.0, 0.0))
    with pytest.raises(ValueError, match="integer"):
        pm.ParamTable((pm.ParamSpec("I", INT32, 0, 9),), (1.5,))


def test_config_from_table_writes_back_only_writable_values(table):
    c = core().cfg
    t = table.with_value(table.index_of("FS_TIMEOUT"), 2.5).with_value(table.index_of("SYSID_THISMAV"), 9)
    new = pm.config_from_table(c, t)
    assert new.autopilot.setpoint_timeout_s == 2.5
    assert new.mavlink.system_id == c.mavlink.system_id
    assert new.station_keeping == c.station_keeping


@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
def test_shortest_decimal_rounds_back_to_the_same_float32(x):
    y = pm.shortest_decimal(x)
    assert pm.to_float32(y) == x
    assert _significant_digits(y) <= _significant_digits(x) or y == x


def _significant_digits(v: float) -> int:
    """Significant decimal digits of repr(v) (1e11 has 1, 99999997952.0 has 11)."""
    mantissa = repr(abs(v)).split("e")[0].replace(".", "")
    return len(mantissa.strip("0")) or 1


def test_to_float32_overflow_is_infinite_not_an_error():
    assert pm.to_float32(1e39) == math.inf and pm.to_float32(-1e39) == -math.inf
    assert pm.to_float32(0.2) == f32(0.2)


# ------------------------------------------------------------------------------- handlers


def test_request_list_sends_every_parameter_with_index_and_count(table):
    tr = pm.handle(IDS, table, req_list())
    n = table.count
    assert [v.index for v in tr.values] == list(range(n))
    assert {v.count for v in tr.values} == {n}
    assert [v.name for v in tr.values] == [s.name for s in table.specs]
    assert [v.value for v in tr.values] == [f32(float(x)) for x in table.values]
    assert not tr.broadcast and not tr.changed and tr.state == table


def test_request_read_by_name_and_by_index(table):
    i = table.index_of("PSC_VEL_P")
    by_name = pm.handle(IDS, table, req_read("PSC_VEL_P", -1)).values
    by_index = pm.handle(IDS, table, req_read("", i)).values
    assert by_name == by_index
    assert by_name[0].index == i and by_name[0].value == f32(0.8) and by_name[0].count == table.count
    # by index, the name is ignored (as ArduPilot)
    assert pm.handle(IDS, table, req_read("FS_TIMEOUT", i)).values == by_index


@pytest.mark.parametrize(("name", "index"), [("NO_SUCH_PARAM", -1), ("", 999), ("", -2), ("fs_timeout", -1)])
def test_unknown_read_gets_no_reply_but_is_counted(table, name, index):
    tr = pm.handle(IDS, table, req_read(name, index))
    assert tr.values == () and tr.texts == ()
    assert tr.state.counters == pm.ParamCounters(unknown=1)


def test_set_in_range_applies_and_replies_the_value_in_effect_to_every_link(table):
    tr = pm.handle(IDS, table, pset("FS_TIMEOUT", 2.5))
    assert tr.changed and tr.broadcast and tr.texts == ()
    assert tr.state.value("FS_TIMEOUT") == 2.5
    (v,) = tr.values
    assert (v.name, v.value, v.param_type, v.index) == (
        "FS_TIMEOUT",
        2.5,
        REAL32,
        table.index_of("FS_TIMEOUT"),
    )


def test_set_stores_the_decimal_the_operator_typed_and_bounds_are_reachable(table):
    tr = pm.handle(IDS, table, pset("PSC_POS_P", 0.3))
    assert tr.state.value("PSC_POS_P") == 0.3  # not 0.30000001192...
    assert tr.values[0].value == f32(0.3)  # exactly the float32 that was sent
    lo = pm.handle(IDS, table, pset("FS_TIMEOUT", 0.01))  # float32(0.01) < 0.01 but means 0.01
    assert lo.changed and lo.state.value("FS_TIMEOUT") == 0.01


def _assert_refused(table, tr, name, text):
    assert not tr.changed
    assert tr.state.values == table.values
    assert tr.state.counters == pm.ParamCounters(rejected=1)
    (v,) = tr.values
    assert v.name == name and v.value == f32(float(table.value(name)))
    (t,) = tr.texts
    assert t.text == f"{text} ({name})" and t.severity == ap.MAV_SEVERITY_WARNING


@pytest.mark.parametrize(
    ("name", "value"),
    [("FS_TIMEOUT", 0.0), ("FS_TIMEOUT", 601.0), ("PSC_POS_P", 0.0), ("SIL_SK_SPD_MAX", -1.0)],
)
def test_set_out_of_range_is_refused_and_the_value_unchanged(table, name, value):
    _assert_refused(table, pm.handle(IDS, table, pset(name, value)), name, "Param out of range")


def test_set_with_the_wrong_type_is_refused(table):
    _assert_refused(
        table, pm.handle(IDS, table, pset("FS_TIMEOUT", 2.0, INT32)), "FS_TIMEOUT", "Param type mismatch"
    )


@pytest.mark.parametrize("name", ["SYSID_THISMAV", "SIM_SPEEDUP", "SIL_MAN_X_MAX"])
def test_set_of_a_read_only_parameter_is_denied(table, name):
    ptype = table.specs[table.index_of(name)].param_type
    _assert_refused(table, pm.handle(IDS, table, pset(name, 2.0, ptype)), name, "Param write denied")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_set_of_a_non_finite_value_is_refused(table, value):
    _assert_refused(
        table, pm.handle(IDS, table, pset("PSC_VEL_P", value)), "PSC_VEL_P", "Param value invalid"
    )


def test_integer_parameters_take_integral_values_in_their_type_range_only():
    spec = pm.ParamSpec("N_THINGS", INT8, 0, 200, writable=True, key="x.y")
    t = pm.ParamTable((spec,), (3,))
    ok = pm.handle(IDS, t, pset("N_THINGS", 7.0, INT8))
    assert ok.changed and ok.state.values == (7,) and isinstance(ok.state.values[0], int)
    assert pm.handle(IDS, t, pset("N_THINGS", 7.5, INT8)).texts[0].text == "Param value invalid (N_THINGS)"
    # INT8 caps the declared 200 at 127
    assert pm.handle(IDS, t, pset("N_THINGS", 128.0, INT8)).texts[0].text == "Param out of range (N_THINGS)"


def test_integers_travel_as_converted_floats_not_bytewise(table):
    (v,) = pm.handle(IDS, table, req_read("SYSID_THISMAV")).values
    msg = core()._parameter(0, req_read("SYSID_THISMAV"))[0][1]
    decoded = wire(msg)
    assert v.value == 1.0 and decoded.param_value == 1.0  # bytewise int 1 would be 1.4e-45
    assert decoded.param_type == INT16 and decoded.param_id == "SYSID_THISMAV"


def test_unknown_set_gets_no_reply_but_is_counted(table):
    tr = pm.handle(IDS, table, pset("NO_SUCH_PARAM", 1.0))
    assert tr.values == () and tr.texts == () and tr.state.counters == pm.ParamCounters(unknown=1)


@pytest.mark.parametrize("target", [(2, 1), (1, 5), (255, 0)])
@pytest.mark.parametrize(
    "make",
    [
        req_list,
        lambda target: req_read("FS_TIMEOUT", -1, target),
        lambda target: pset("FS_TIMEOUT", 3.0, REAL32, target),
    ],
)
def test_messages_for_another_system_or_component_are_ignored_and_counted(table, make, target):
    tr = pm.handle(IDS, table, make(target=target))
    assert tr.values == () and tr.texts == () and not tr.changed
    assert tr.state.values == table.values
    assert tr.state.counters == pm.ParamCounters(not_for_us=1)


def test_broadcast_component_zero_is_for_us(table):
    assert len(pm.handle(IDS, table, req_list(target=(1, 0))).values) == table.count
    assert len(pm.handle(IDS, table, req_list(target=(0, 0))).values) == table.count


def test_other_messages_are_not_handled(table):
    tr = pm.handle(IDS, table, wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    assert not tr.handled and tr.state is table


# ------------------------------------------------------------------------------- in the core


def _arm_guided(c: SilCore) -> None:
    for cmd in (
        (ap.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
        (ap.MAV_CMD_DO_SET_MODE, 1.0, float(ap.Mode.GUIDED)),
    ):
        out = c.handle(
            0, wire(mavlink.MAVLink_command_long_message(1, 1, cmd[0], 0, cmd[1], cmd[2], 0, 0, 0, 0, 0))
        )
        assert out[0][1].result == ap.MAV_RESULT_ACCEPTED


def test_core_a_new_failsafe_timeout_is_used_by_the_next_tick():
    c = core()
    _arm_guided(c)  # t = 0: the deadline is 1.0 s
    c.run_until(0.5)
    out = c.handle(0, pset("FS_TIMEOUT", 2.5))
    assert [(dest, m.get_type(), m.param_value) for dest, m in out] == [(None, "PARAM_VALUE", 2.5)]
    assert c.ap_params.setpoint_timeout_s == 2.5 and c.cfg.autopilot.setpoint_timeout_s == 2.5
    c.run_until(2.4)
    assert not c.ap.failsafe and c.ap.mode is ap.Mode.GUIDED
    texts = [m.text for _, m in c.run_until(2.6) if m.get_type() == "STATUSTEXT"]
    assert c.ap.failsafe and c.ap.mode is ap.Mode.HOLD
    assert texts == ["Failsafe: no setpoint for 2.5 s, HOLD"]


def test_core_a_new_station_keeping_gain_reaches_the_controller():
    c = core()
    c.handle(0, pset("PSC_POS_P", 0.35))
    c.handle(0, pset("SIL_SK_YRATE_MAX", 0.25))
    assert c.keeper.params.position_gain_1ps == 0.35
    assert c.keeper.params.max_yaw_rate_rps == 0.25
    assert c.params.value("PSC_POS_P") == 0.35


def test_core_a_new_setpoint_speed_limit_rejects_faster_setpoints():
    c = core()
    _arm_guided(c)
    sp = wire(
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, VEL_ONLY, 0, 0, 0, 3.0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    c.handle(0, sp)
    assert c.ap.target is not None and c.counts()["REJ_MALF"] == 0
    c.handle(0, pset("SIL_SP_SPD_MAX", 2.0))
    c.handle(0, sp)
    assert c.counts()["REJ_MALF"] == 1


def test_core_refusals_reply_to_every_link_with_a_statustext_and_count():
    c = core()
    out = c.handle(1, pset("SYSID_THISMAV", 7.0, INT16))
    assert [(d, m.get_type()) for d, m in out] == [(None, "PARAM_VALUE"), (None, "STATUSTEXT")]
    assert out[0][1].param_value == 1.0 and c.ap_params.system_id == 1
    c.handle(0, req_read("NOPE"))
    c.handle(0, req_list(target=(3, 1)))
    counts = c.counts()
    assert (counts["REJ_MALF"], counts["REJ_UNSUP"], counts["IGN_TARGET"]) == (1, 1, 1)


def test_core_list_and_reads_go_to_the_requesting_link_only():
    c = core()
    out = c.handle(1, req_list())
    assert len(out) == c.params.count and {d for d, _ in out} == {1}
    assert {m.get_type() for _, m in out} == {"PARAM_VALUE"}
    assert c.handle(1, req_read("FS_TIMEOUT"))[0][0] == 1


# ------------------------------------------------------------------------------- over UDP


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(conn, pred, timeout_s: float, every=None, period_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    next_tick = 0.0
    while time.monotonic() < deadline:
        if every is not None and time.monotonic() >= next_tick:
            every()
            next_tick = time.monotonic() + period_s
        m = conn.recv_msg()
        if m is None:
            select.select([conn.port], [], [], 0.01)
            continue
        if pred(m):
            return m
    return None


@pytest.mark.sil
@pytest.mark.timeout(120)
def test_udp_list_set_and_read_back_against_a_running_sil_vessel(tmp_path):
    port = _free_udp_port()
    log = tmp_path / "vessel.log"
    args = [sys.executable, "-m", "sil_vessel", "--mavlink", f"udpin:127.0.0.1:{port}", "--speedup", "5"]
    with log.open("w") as fh:
        proc = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO)
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="ardupilotmega"
    )
    mav = conn.mav
    try:
        hb = _wait(
            conn, lambda m: m.get_type() == "HEARTBEAT", 20.0, lambda: mav.heartbeat_send(6, 8, 0, 0, 0)
        )
        assert hb is not None, log.read_text()

        mav.param_request_list_send(1, 1)
        values: dict[int, object] = {}
        count = None

        def collect(m) -> bool:
            nonlocal count
            if m.get_type() == "PARAM_VALUE":
                values[m.param_index] = m
                count = m.param_count
            return count is not None and len(values) >= count

        assert _wait(conn, collect, 10.0) is not None, f"got {len(values)} of {count}"
        assert sorted(values) == list(range(count))
        by_name = {m.param_id: m for m in values.values()}
        assert by_name["FS_TIMEOUT"].param_value == 1.0
        assert by_name["SYSID_THISMAV"].param_value == 1.0

        def param(name: str, value: float | None = None):
            return lambda m: (
                m.get_type() == "PARAM_VALUE"
                and m.param_id == name
                and (value is None or m.param_value == f32(value))
            )

        mav.param_set_send(1, 1, b"FS_TIMEOUT", 2.5, REAL32)
        assert _wait(conn, param("FS_TIMEOUT", 2.5), 5.0) is not None
        mav.param_request_read_send(1, 1, b"FS_TIMEOUT", -1)
        assert _wait(conn, param("FS_TIMEOUT", 2.5), 5.0) is not None
        mav.param_request_read_send(1, 1, b"", by_name["FS_TIMEOUT"].param_index)
        assert _wait(conn, param("FS_TIMEOUT", 2.5), 5.0) is not None

        # and it takes effect: armed in GUIDED without setpoints, the failsafe waits 2.5 s
        mav.command_long_send(1, 1, ap.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        mav.command_long_send(1, 1, ap.MAV_CMD_DO_SET_MODE, 0, 1, float(ap.Mode.GUIDED), 0, 0, 0, 0, 0)
        fs = _wait(conn, lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("Failsafe"), 10.0)
        assert fs is not None and fs.text == "Failsafe: no setpoint for 2.5 s, HOLD"
    finally:
        conn.close()
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
