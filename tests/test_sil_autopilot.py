"""The SIL vessel's pure core: autopilot state machine, station keeping, and the simulation core.

No sockets: messages are built with pymavlink, packed by a "ground station" MAVLink object and
decoded again (so headers, NaNs and integer ranges are exactly what arrives on the wire).
"""

from __future__ import annotations

import math

import pytest

from guidance_service.mavlink.dialect import mavlink
from guidance_service.models.cse1 import CSE1_MODEL, VesselState
from sil_vessel import autopilot as ap
from sil_vessel.autopilot import AutopilotParams, Mode
from sil_vessel.config import StationKeepingConfig, config_from_mapping
from sil_vessel.core import SilCore
from sil_vessel.station_keeping import Reference, StationKeeper

GCS = mavlink.MAVLink(None, 255, 190)
P = AutopilotParams()
POSE = VesselState(1.0, 2.0, 0.5, 0.0, 0.0, 0.0)
# type_mask: position only (ignore z, velocity, acceleration, yaw, yaw rate)
POS_ONLY = 0b1101_1111_1100
POS_YAW = POS_ONLY & ~ap.TM_YAW
VEL_ONLY = 0b1101_1100_0111
YAW_ONLY = 0b1001_1111_1111
RATE_ONLY = 0b0101_1111_1111
ALL_IGNORED = 0b1101_1111_1111


def wire(msg):
    """Pack with the GCS's MAVLink object and decode it again, as the vessel would."""
    parser = mavlink.MAVLink(None, 1, 1)
    out = parser.parse_buffer(msg.pack(GCS))
    assert out is not None and len(out) == 1
    return out[0]


def cmd(command, p1=0.0, p2=0.0, target=(1, 1)):
    return wire(mavlink.MAVLink_command_long_message(*target, command, 0, p1, p2, 0, 0, 0, 0, 0))


def arm(value=1.0):
    return cmd(ap.MAV_CMD_COMPONENT_ARM_DISARM, value)


def set_mode(mode, base=1.0):
    return cmd(ap.MAV_CMD_DO_SET_MODE, base, float(mode))


def target(x=3.0, y=-2.0, mask=POS_ONLY, vx=0.0, vy=0.0, yaw=0.0, yaw_rate=0.0, frame=1, sysid=1):
    return wire(
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, sysid, 1, frame, mask, x, y, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0, yaw, yaw_rate
        )
    )


def manual(x=0, y=0, r=0, target_sys=1):
    return wire(mavlink.MAVLink_manual_control_message(target_sys, x, y, 0, r, 0))


def run(state, msg, t=0.0, pose=POSE):
    return ap.handle(P, state, msg, t, pose)


def armed_in(mode, t=0.0):
    s = ap.initial_state(Mode.MANUAL, POSE)
    s = run(s, arm(), t).state
    return run(s, set_mode(mode), t).state


# ---------------------------------------------------------------- heartbeat fields


def test_base_mode_carries_custom_armed_and_guided_bits():
    s = ap.initial_state(Mode.MANUAL, POSE)
    assert s.base_mode == ap.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ap.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert s.system_status == ap.MAV_STATE_STANDBY
    g = armed_in(Mode.GUIDED)
    assert g.base_mode & ap.MAV_MODE_FLAG_SAFETY_ARMED
    assert g.base_mode & ap.MAV_MODE_FLAG_GUIDED_ENABLED
    assert g.base_mode & ap.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert g.system_status == ap.MAV_STATE_ACTIVE
    assert int(g.mode) == 15
    h = armed_in(Mode.HOLD)
    assert not h.base_mode & ap.MAV_MODE_FLAG_GUIDED_ENABLED and int(h.mode) == 4


# ---------------------------------------------------------------- commands


def test_arm_and_disarm_are_acknowledged_and_applied():
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, arm(1.0))
    assert tr.state.armed and tr.acks[0].result == ap.MAV_RESULT_ACCEPTED
    assert tr.acks[0].command == ap.MAV_CMD_COMPONENT_ARM_DISARM
    assert (tr.acks[0].target_system, tr.acks[0].target_component) == (255, 190)
    assert "armed" in tr.texts[0].text
    tr = run(tr.state, arm(0.0))
    assert not tr.state.armed and tr.acks[0].result == ap.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("value", [0.5, 2.0, math.nan, math.inf])
def test_arm_with_a_bad_param1_is_denied_and_counted(value):
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, arm(value))
    assert not tr.state.armed
    assert tr.acks[0].result == ap.MAV_RESULT_DENIED
    assert tr.state.counters.malformed == 1


@pytest.mark.parametrize("mode", list(Mode))
def test_do_set_mode_enters_each_custom_mode(mode):
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, set_mode(mode))
    assert tr.state.mode is mode and tr.acks[0].result == ap.MAV_RESULT_ACCEPTED


def test_do_set_mode_without_custom_flag_or_with_unknown_mode_is_refused():
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, set_mode(Mode.GUIDED, base=0.0))
    assert tr.state.mode is Mode.MANUAL and tr.acks[0].result == ap.MAV_RESULT_UNSUPPORTED
    tr = run(tr.state, set_mode(3))  # AUTO exists in ArduPilot but not here
    assert tr.state.mode is Mode.MANUAL and tr.acks[0].result == ap.MAV_RESULT_FAILED
    assert tr.state.counters.malformed == 2


def test_command_int_sets_the_mode_too():
    s = ap.initial_state(Mode.MANUAL, POSE)
    msg = wire(
        mavlink.MAVLink_command_int_message(1, 1, 0, ap.MAV_CMD_DO_SET_MODE, 0, 0, 1.0, 4.0, 0, 0, 0, 0, 0)
    )
    tr = run(s, msg)
    assert tr.state.mode is Mode.HOLD and tr.acks[0].result == ap.MAV_RESULT_ACCEPTED


def test_set_mode_message_is_acked_with_command_11():
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, wire(mavlink.MAVLink_set_mode_message(1, 1, 15)))
    assert tr.state.mode is Mode.GUIDED
    assert tr.acks[0].command == 11 and tr.acks[0].result == ap.MAV_RESULT_ACCEPTED


def test_commands_for_another_system_are_ignored():
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, cmd(ap.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(7, 1)))
    assert not tr.state.armed and not tr.acks
    assert tr.state.counters.not_for_us == 1


def test_unowned_commands_are_passed_on():
    s = ap.initial_state(Mode.MANUAL, POSE)
    tr = run(s, cmd(511, 30.0, 1e5))
    assert not tr.handled and tr.state is s


# ---------------------------------------------------------------- GUIDED setpoints


def test_position_setpoint_in_guided_is_applied_and_refreshes_the_timer():
    s = armed_in(Mode.GUIDED)
    tr = run(s, target(3.0, -2.0, POS_YAW, yaw=4.0), t=0.7)
    t = tr.state.target
    assert (t.north_m, t.east_m) == (3.0, -2.0)
    assert t.heading_rad == pytest.approx(4.0 - 2 * math.pi)
    assert tr.state.input_deadline_s == pytest.approx(0.7 + P.setpoint_timeout_s)


def test_type_mask_is_read_as_ardupilot_does():
    s = armed_in(Mode.GUIDED)
    # position without yaw keeps the held heading
    t = run(s, target(mask=POS_ONLY)).state.target
    assert (t.north_m, t.east_m, t.heading_rad) == (3.0, -2.0, POSE.heading_rad)
    # velocity only: no position loop, feed-forward velocity
    t = run(s, target(x=math.nan, y=math.nan, mask=VEL_ONLY, vx=0.3, vy=-0.1)).state.target
    assert t.north_m is None and (t.vel_north_mps, t.vel_east_mps) == pytest.approx((0.3, -0.1))
    # yaw only: hold station where the vessel is told to be / is
    t = run(s, target(x=math.nan, mask=YAW_ONLY, yaw=1.0)).state.target
    assert (t.north_m, t.east_m) == (POSE.north_m, POSE.east_m) and t.heading_rad == pytest.approx(1.0)
    # yaw rate only: heading not controlled, rate command
    t = run(s, target(mask=RATE_ONLY, yaw_rate=0.2)).state.target
    assert t.heading_rad is None and t.yaw_rate_rps == pytest.approx(0.2)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"x": math.nan},
        {"y": math.inf},
        {"mask": POS_ONLY & ~ap.TM_VX & ~ap.TM_VY, "vx": math.nan},
        {"mask": POS_YAW, "yaw": math.nan},
        {"frame": 8},  # MAV_FRAME_BODY_NED
        {"frame": 7},  # MAV_FRAME_LOCAL_OFFSET_NED
        {"mask": POS_ONLY | 0x1000},  # bit 12 (PX4 takeoff): not a valid mask here
        {"mask": POS_ONLY | ap.TM_X},  # x ignored but y used
        {"mask": ALL_IGNORED},  # nothing to do
        {"x": 1e6},  # beyond max_setpoint_distance_m
        {"mask": VEL_ONLY, "vx": 10.0},  # beyond max_setpoint_speed_mps
        {"mask": RATE_ONLY, "yaw_rate": 5.0},  # beyond max_setpoint_yaw_rate_rps
    ],
)
def test_malformed_setpoints_are_counted_never_applied_and_do_not_refresh_the_timer(kwargs):
    s = armed_in(Mode.GUIDED)
    tr = run(s, target(**kwargs), t=0.5)
    assert tr.state.target is None
    assert tr.state.input_deadline_s == s.input_deadline_s
    assert tr.state.counters.malformed == 1
    assert not tr.acks


def test_nan_in_ignored_fields_is_allowed():
    s = armed_in(Mode.GUIDED)
    tr = run(s, target(3.0, -2.0, POS_ONLY, vx=math.nan, yaw=math.nan, yaw_rate=math.inf))
    assert tr.state.target is not None and tr.state.counters.malformed == 0


def test_setpoints_outside_guided_count_as_wrong_mode():
    s = armed_in(Mode.MANUAL)
    tr = run(s, target())
    assert tr.state.target is None and tr.state.counters.wrong_mode == 1
    assert tr.state.input_deadline_s == s.input_deadline_s


def test_setpoint_for_another_system_is_ignored():
    s = armed_in(Mode.GUIDED)
    tr = run(s, target(sysid=42))
    assert tr.state.target is None and tr.state.counters.not_for_us == 1


# ---------------------------------------------------------------- MANUAL


def test_manual_control_is_normalised_and_refreshes_the_timer():
    s = armed_in(Mode.MANUAL)
    tr = run(s, manual(1000, -500, 250), t=0.3)
    assert tr.state.manual == ap.ManualCommand(1.0, -0.5, 0.25)
    assert tr.state.input_deadline_s == pytest.approx(1.3)


@pytest.mark.parametrize("xyr", [(1001, 0, 0), (0, -1001, 0), (0, 0, 32767), (-32768, 0, 0)])
def test_out_of_range_manual_control_is_rejected(xyr):
    s = armed_in(Mode.MANUAL)
    tr = run(s, manual(*xyr))
    assert tr.state.manual is None and tr.state.counters.malformed == 1


# ---------------------------------------------------------------- failsafe


def test_failsafe_switches_to_hold_after_the_timeout_and_latches():
    s = armed_in(Mode.GUIDED, t=0.0)
    s = run(s, target(), t=0.2).state
    assert ap.tick(P, s, 1.19, POSE).state is s  # not yet
    pose = VesselState(5.0, 6.0, 1.0, 0.4, 0.0, 0.0)
    tr = ap.tick(P, s, 1.2, pose)
    assert tr.state.mode is Mode.HOLD and tr.state.failsafe
    assert tr.state.hold == ap.HoldPoint(5.0, 6.0, 1.0)
    assert tr.state.system_status == ap.MAV_STATE_CRITICAL
    assert tr.texts and "Failsafe" in tr.texts[0].text
    # setpoints do not leave HOLD ...
    s2 = run(tr.state, target(), t=1.3).state
    assert s2.mode is Mode.HOLD and s2.failsafe and s2.counters.wrong_mode == 1
    # ... a mode command does
    s3 = run(s2, set_mode(Mode.GUIDED), t=1.4).state
    assert s3.mode is Mode.GUIDED and not s3.failsafe
    assert s3.input_deadline_s == pytest.approx(2.4)


def test_failsafe_applies_to_manual_and_not_when_disarmed():
    s = armed_in(Mode.MANUAL)
    assert ap.tick(P, s, 1.0, POSE).state.mode is Mode.HOLD
    d = run(s, arm(0.0)).state
    assert ap.tick(P, d, 100.0, POSE).state is d


def test_malformed_setpoints_do_not_prevent_the_failsafe():
    s = armed_in(Mode.GUIDED)
    for k in range(10):
        s = run(s, target(x=math.nan), t=0.1 * k).state
    assert ap.tick(P, s, 1.0, POSE).state.mode is Mode.HOLD


# ---------------------------------------------------------------- station keeping


def test_station_keeper_force_is_clipped_and_points_at_the_target():
    tau_max = (2.0, 4.0, 1.5)
    keeper = StationKeeper(StationKeepingConfig(), CSE1_MODEL, tau_max)
    state = VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    X, Y, N = keeper.tau(Reference(100.0, 0.0, 0.0, 0.0, 0.0, 0.0), state)
    assert abs(X - 2.0) < 1e-12 and abs(Y) < 1e-12 and abs(N) < 1e-12
    X, Y, N = keeper.tau(Reference(0.0, -100.0, 0.0, 0.0, 0.0, 0.0), state)
    assert Y < 0 and abs(Y) <= 4.0
    # at the reference, at rest: no force
    assert keeper.tau(Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), state) == pytest.approx((0.0, 0.0, 0.0))


def test_station_keeper_feed_forward_balances_damping_at_the_reference_velocity():
    keeper = StationKeeper(StationKeepingConfig(), CSE1_MODEL, (10.0, 10.0, 10.0))
    state = VesselState(0.0, 0.0, 0.0, 0.2, 0.0, 0.0)
    X, _, _ = keeper.tau(Reference(None, None, 0.2, 0.0, 0.0, 0.0), state)
    assert abs(X - CSE1_MODEL.d11 * 0.2) < 1e-12


# ---------------------------------------------------------------- the core


def core(**sim):
    return SilCore(config_from_mapping({"sim": sim} if sim else {}))


def feed(c, seq, tail_s=5.0):
    """Run ``seq`` = [(t_s, msg)] through the core, then ``tail_s`` more; returns every step's state."""
    seq = sorted(seq, key=lambda x: x[0])
    i = 0
    states = []
    end = seq[-1][0] + tail_s
    while c.sim_time_s < end:
        while i < len(seq) and seq[i][0] <= c.sim_time_s + 1e-9:
            c.handle(0, seq[i][1])
            i += 1
        c.step()
        states.append(c.state)
    return states


def guided_sequence():
    seq = [(0.0, arm()), (0.0, set_mode(Mode.GUIDED))]
    seq += [(0.1 * k, target(2.0 + 0.01 * k, -1.0, POS_YAW, yaw=0.8)) for k in range(150)]
    seq += [(15.0, target(math.nan))]
    return seq


def test_same_inputs_give_the_same_trajectory():
    a = feed(core(), guided_sequence())
    b = feed(core(), guided_sequence())
    assert a == b
    assert a[-1] != a[0]


def test_guided_setpoints_drive_the_vessel_to_the_target():
    c = core()
    seq = [(0.0, arm()), (0.0, set_mode(Mode.GUIDED))]
    seq += [(0.5 * k, target(3.0, -2.0, POS_YAW, yaw=1.0)) for k in range(100)]
    feed(c, seq, tail_s=0.5)
    s = c.state
    assert c.ap.mode is Mode.GUIDED
    assert math.hypot(s.north_m - 3.0, s.east_m + 2.0) < 0.05
    assert abs(s.heading_rad - 1.0) < 0.02


def test_disarmed_vessel_has_zero_thrust():
    c = core()
    c.handle(0, set_mode(Mode.GUIDED))
    for _ in range(100):
        c.handle(0, target(3.0, 0.0))
        c.step()
    assert c.tau == (0.0, 0.0, 0.0) and all(u == 0.0 for u in c.allocation.u)
    assert c.state.north_m == 0.0


def test_manual_control_full_surge_gives_the_maximum_surge_force():
    c = core()
    c.handle(0, arm())
    for _ in range(50):
        c.handle(0, manual(1000, 0, 0))
        c.step()
    assert c.tau[0] == pytest.approx(c.tau_max[0], rel=1e-6)
    assert c.state.surge_mps > 0.0 and c.state.north_m > 0.0


def test_core_failsafe_fires_within_the_timeout_and_the_vessel_stops():
    c = core()
    c.handle(0, arm())
    c.handle(0, set_mode(Mode.GUIDED))
    for _ in range(1000):  # velocity setpoints at 10 Hz sim: cruise north at 0.3 m/s
        if c.step_index % 10 == 0:
            c.handle(0, target(math.nan, math.nan, VEL_ONLY, vx=0.3))
        c.step()
    assert c.state.surge_mps == pytest.approx(0.3, abs=0.02)
    t_loss = c.sim_time_s
    texts = []
    while c.ap.mode is Mode.GUIDED:
        texts += [m for _, m in c.step() if m.get_type() == "STATUSTEXT"]
    assert c.sim_time_s - t_loss <= 1.0 + 1e-9 + c.dt_s
    assert any(
        b"Failsafe" in m.text.encode() if isinstance(m.text, str) else b"Failsafe" in m.text for m in texts
    )
    c.run_until(c.sim_time_s + 30.0)
    assert math.hypot(c.state.surge_mps, c.state.sway_mps) < 0.01
    assert math.hypot(c.state.north_m - c.ap.hold.north_m, c.state.east_m - c.ap.hold.east_m) < 0.05


def test_telemetry_carries_simulated_time_and_default_rates():
    c = core()
    out = c.run_until(10.0)
    by_type: dict[str, list] = {}
    for link, m in out:
        assert link == 0
        by_type.setdefault(m.get_type(), []).append(m)
    assert len(by_type["HEARTBEAT"]) == 10
    assert len(by_type["ATTITUDE"]) == 100
    assert len(by_type["LOCAL_POSITION_NED"]) == 100
    assert len(by_type["GLOBAL_POSITION_INT"]) == 50
    assert len(by_type["SYS_STATUS"]) == 10
    assert len(by_type["HOME_POSITION"]) == 2
    times = [m.time_boot_ms for m in by_type["ATTITUDE"]]
    assert times[0] == 10 and times[-1] == 9910 and times == sorted(times)


def test_global_position_is_geodetic_from_the_origin():
    c = SilCore(config_from_mapping({"sim": {"start_north_m": 1000.0, "start_east_m": 0.0}}))
    gpi = c.build("GLOBAL_POSITION_INT")[0]
    # 1 km north at 63.44 N: about 0.00897 deg of latitude (WGS-84 meridian radius ~ 6.37e6 m)
    assert gpi.lat / 1e7 - 63.44 == pytest.approx(0.008971, abs=2e-5)
    assert gpi.lon / 1e7 == pytest.approx(10.40, abs=1e-7)
    home = c.build("HOME_POSITION")[0]
    assert home.latitude == gpi.lat and home.x == pytest.approx(1000.0)


def test_set_message_interval_and_request_data_stream_change_the_rates():
    c = core()
    c.handle(0, cmd(511, 30.0, 50_000.0))  # ATTITUDE at 20 Hz
    out = c.handle(0, cmd(511, 33.0, -1.0))  # GLOBAL_POSITION_INT off
    assert out[0][1].result == ap.MAV_RESULT_ACCEPTED
    c.handle(0, wire(mavlink.MAVLink_request_data_stream_message(1, 1, 3, 0, 0)))  # RC_CHANNELS off
    msgs = [m.get_type() for _, m in c.run_until(2.0)]
    assert msgs.count("ATTITUDE") == 40
    assert msgs.count("GLOBAL_POSITION_INT") == 0 and msgs.count("SERVO_OUTPUT_RAW") == 0
    out = c.handle(0, cmd(510, 30.0))
    assert out[1][1].get_type() == "MESSAGE_INTERVAL" and out[1][1].interval_us == 50_000
    out = c.handle(0, cmd(511, 9999.0, 1e5))
    assert out[0][1].result == ap.MAV_RESULT_UNSUPPORTED


def test_request_message_answers_once():
    c = core()
    out = c.handle(0, cmd(512, 148.0))
    assert [m.get_type() for _, m in out] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    out = c.handle(0, cmd(512, 242.0))
    assert [m.get_type() for _, m in out] == ["COMMAND_ACK", "HOME_POSITION"]


def test_unknown_messages_and_commands_are_counted_as_unsupported():
    c = core()
    c.handle(0, wire(mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF)))  # no log protocol
    out = c.handle(0, cmd(22, 0.0))  # NAV_TAKEOFF
    assert out[0][1].result == ap.MAV_RESULT_UNSUPPORTED
    assert c.counts()["REJ_UNSUP"] == 2
    c.handle(0, wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    assert c.counts()["REJ_UNSUP"] == 2
