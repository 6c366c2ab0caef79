"""sil-vessel as ground stations expect an ArduPilot Rover, in process: sensor bits, GPS, battery,
landed state, message intervals, AUTOPILOT_VERSION, DO_REPOSITION, SET_POSITION_TARGET_GLOBAL_INT,
RTL, AUTO and MISSION_START. Messages are packed by a "ground station" and parsed again."""

from __future__ import annotations

import math

import pytest

from guidance_service.geodesy import geodetic_to_ned, ned_to_geodetic
from guidance_service.mavlink.dialect import mavlink
from sil_vessel import autopilot as ap
from sil_vessel import telemetry as tm
from sil_vessel.autopilot import Mode
from sil_vessel.config import config_from_mapping
from sil_vessel.core import (
    MAV_CMD_GET_MESSAGE_INTERVAL,
    MAV_CMD_MISSION_START,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    SilCore,
)

GCS = mavlink.MAVLink(None, 255, 190)
ORIGIN = config_from_mapping({}).origin


def wire(msg):
    out = mavlink.MAVLink(None, 1, 1).parse_buffer(msg.pack(GCS))
    assert out is not None and len(out) == 1
    return out[0]


def core(**tables) -> SilCore:
    return SilCore(config_from_mapping(tables))


def long(cmd, *p, target=1):
    p = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    return wire(mavlink.MAVLink_command_long_message(target, 1, cmd, 0, *p))


def command_int(cmd, frame, p1, p2, x, y, p3=0.0, p4=math.nan):
    return wire(mavlink.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, p1, p2, p3, p4, x, y, 0.0))


def ack_of(out, cmd):
    acks = [m for _, m in out if m.get_type() == "COMMAND_ACK" and m.command == cmd]
    assert len(acks) == 1, out
    return acks[0].result


def arm(c):
    assert ack_of(c.handle(0, long(400, 1)), 400) == ap.MAV_RESULT_ACCEPTED


def set_mode(c, mode):
    return ack_of(c.handle(0, long(176, 1, float(mode))), 176)


def built(c, name):
    (m,) = c.build(name)
    m.pack(mavlink.MAVLink(None, 1, 1))  # every builder's output is a valid frame
    return m


def latlon_int(north, east):
    lat, lon = ned_to_geodetic(ORIGIN, north, east)
    return round(lat * 1e7), round(lon * 1e7)


def distance_to(c, north, east):
    return math.hypot(c.state.north_m - north, c.state.east_m - east)


# ------------------------------------------------------------------------- telemetry


def test_sys_status_claims_what_the_sil_simulates_and_no_fence_breach():
    s = built(core(), "SYS_STATUS")
    needed = (
        tm.SENSOR_3D_GYRO | tm.SENSOR_3D_ACCEL | tm.SENSOR_3D_MAG | tm.SENSOR_GPS | tm.SENSOR_AHRS
        | tm.SENSOR_MOTOR_OUTPUTS | tm.SENSOR_BATTERY | tm.SENSOR_PREARM_CHECK
    )  # fmt: skip
    for field in ("present", "enabled", "health"):
        assert getattr(s, f"onboard_control_sensors_{field}") & needed == needed, field
    # a geofence is not simulated: not present, not enabled, and its health bit set (no breach)
    assert not s.onboard_control_sensors_present & tm.SENSOR_GEOFENCE
    assert not s.onboard_control_sensors_enabled & tm.SENSOR_GEOFENCE
    assert s.onboard_control_sensors_health & tm.SENSOR_GEOFENCE
    # healthy is a subset of present, except the geofence's "no breach" bit
    assert s.onboard_control_sensors_health & ~s.onboard_control_sensors_present == tm.SENSOR_GEOFENCE
    assert s.voltage_battery == 12600 and s.battery_remaining == 100


def test_gps_raw_int_is_a_3d_fix_at_the_vessel_position():
    c = core(sim={"start_north_m": 30.0, "start_east_m": -40.0})
    g = built(c, "GPS_RAW_INT")
    assert g.fix_type == 3 and g.satellites_visible >= 6
    assert 0 < g.eph < 200 and 0 < g.epv < 300
    n, e = geodetic_to_ned(ORIGIN, g.lat / 1e7, g.lon / 1e7)
    assert (n, e) == pytest.approx((30.0, -40.0), abs=0.02)
    assert g.vel == 0 and g.cog == 0xFFFF  # at rest: course unknown


def test_battery_discharges_with_thrust_and_reports_a_plausible_percent():
    c = core(battery={"capacity_wh": 0.05, "idle_power_w": 0.0, "power_per_newton_w": 100.0})
    b0 = built(c, "BATTERY_STATUS")
    assert b0.battery_remaining == 100 and b0.voltages[0] == 12600
    c.run_until(5.0)  # disarmed, no idle draw: nothing used
    assert built(c, "BATTERY_STATUS").battery_remaining == 100
    arm(c)
    c.handle(0, wire(mavlink.MAVLink_manual_control_message(1, 1000, 0, 0, 0, 0)))
    c.run_until(6.0)
    b = built(c, "BATTERY_STATUS")
    # E = integral of P dt, P = 100 W/N * sum|f_i|: the remaining percent follows the energy used
    expected = math.floor(100 * (1 - c.battery_used_wh / 0.05))
    assert 0 <= b.battery_remaining == expected < 100
    assert b.current_battery > 0 and b.voltages[0] < 12600
    assert built(c, "SYS_STATUS").battery_remaining == b.battery_remaining


def test_extended_sys_state_reports_a_vessel_afloat():
    e = built(core(), "EXTENDED_SYS_STATE")
    assert e.landed_state == tm.MAV_LANDED_STATE_ON_GROUND and e.vtol_state == 0


def test_every_stream_accepts_set_message_interval_and_reads_it_back():
    c = core()
    for name, msg_id in tm.STREAMS.items():
        out = c.handle(0, long(MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 250_000))
        assert ack_of(out, MAV_CMD_SET_MESSAGE_INTERVAL) == ap.MAV_RESULT_ACCEPTED, name
        out = c.handle(0, long(MAV_CMD_GET_MESSAGE_INTERVAL, msg_id))
        (reply,) = [m for _, m in out if m.get_type() == "MESSAGE_INTERVAL"]
        assert (reply.message_id, reply.interval_us) == (msg_id, 250_000), name
    out = c.run_until(1.0)
    got = {m.get_type() for _, m in out}
    assert set(tm.STREAMS) <= got | {"NAMED_VALUE_INT"}


def test_request_message_autopilot_version_has_real_contents():
    c = core(mavlink={"system_id": 7})
    out = c.handle(0, long(MAV_CMD_REQUEST_MESSAGE, 148, target=7))
    assert ack_of(out, MAV_CMD_REQUEST_MESSAGE) == ap.MAV_RESULT_ACCEPTED
    (v,) = [m for _, m in out if m.get_type() == "AUTOPILOT_VERSION"]
    for bit in (4, 8, 128, 256, 8192):  # MISSION_INT, COMMAND_INT, SET_POSITION_TARGET_*, MAVLINK2
        assert v.capabilities & bit, bit
    assert v.flight_sw_version >> 16 == (0 << 8) | 1  # seaguide 0.1.x
    assert v.uid == int.from_bytes(b"SEAGSIL\x07", "big") and v.uid != 0
    assert bytes(v.uid2[:8]) == b"SEAGSIL\x07"
    assert bytes(v.flight_custom_version) == b"seaguide"
    other = core(mavlink={"system_id": 8}).build("AUTOPILOT_VERSION")[0]
    assert other.uid != v.uid


# ----------------------------------------------------------------------- DO_REPOSITION


def test_do_reposition_switches_to_guided_and_goes_there_without_a_setpoint_stream():
    c = core()
    arm(c)
    lat, lon = latlon_int(8.0, 6.0)
    out = c.handle(0, command_int(ap.MAV_CMD_DO_REPOSITION, 6, -1.0, 1.0, lat, lon))
    assert ack_of(out, ap.MAV_CMD_DO_REPOSITION) == ap.MAV_RESULT_ACCEPTED
    assert c.ap.mode is Mode.GUIDED and c.ap.target is not None and c.ap.target.goto
    c.run_until(60.0)
    assert not c.ap.failsafe and c.ap.mode is Mode.GUIDED  # a latched goto has no setpoint failsafe
    assert distance_to(c, 8.0, 6.0) < 0.5


def test_do_reposition_points_the_bow_at_the_target_while_far():
    c = core()
    arm(c)
    lat, lon = latlon_int(0.0, 30.0)  # due east
    c.handle(0, command_int(ap.MAV_CMD_DO_REPOSITION, 5, -1.0, 1.0, lat, lon))
    c.run_until(15.0)
    assert abs(math.remainder(c.state.heading_rad - math.pi / 2, 2 * math.pi)) < 0.1


def test_do_reposition_without_change_mode_is_denied_outside_guided():
    c = core()
    lat, lon = latlon_int(5.0, 5.0)
    out = c.handle(0, command_int(ap.MAV_CMD_DO_REPOSITION, 6, -1.0, 0.0, lat, lon))
    assert ack_of(out, ap.MAV_CMD_DO_REPOSITION) == ap.MAV_RESULT_DENIED
    assert c.ap.mode is Mode.MANUAL


def test_do_reposition_as_command_long_takes_degrees():
    c = core()
    lat, lon = ned_to_geodetic(ORIGIN, -4.0, 3.0)
    out = c.handle(0, long(ap.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0, math.nan, lat, lon, 0))
    assert ack_of(out, ap.MAV_CMD_DO_REPOSITION) == ap.MAV_RESULT_ACCEPTED
    t = c.ap.target
    # param5/param6 are float32: about 0.4 m of latitude resolution at 63 deg (COMMAND_INT is exact)
    assert (t.north_m, t.east_m) == pytest.approx((-4.0, 3.0), abs=1.0)


@pytest.mark.parametrize(
    ("frame", "x", "y"),
    [(1, 0, 0), (6, 91 * 10**7, 0), (6, 0, 181 * 10**7), (6, *latlon_int(2e5, 0.0))],
)
def test_do_reposition_to_an_invalid_point_is_denied(frame, x, y):
    c = core()
    out = c.handle(0, command_int(ap.MAV_CMD_DO_REPOSITION, frame, -1.0, 1.0, x, y))
    assert ack_of(out, ap.MAV_CMD_DO_REPOSITION) == ap.MAV_RESULT_DENIED
    assert c.ap.mode is Mode.MANUAL and c.counts()["REJ_MALF"] == 1


# ----------------------------------------------------------- SET_POSITION_TARGET_GLOBAL_INT

POS_ONLY = 0b1101_1111_1100


def test_set_position_target_global_int_is_a_guided_setpoint_in_ned():
    c = core()
    arm(c)
    assert set_mode(c, Mode.GUIDED) == ap.MAV_RESULT_ACCEPTED
    lat, lon = latlon_int(12.0, -7.0)
    c.handle(
        0,
        wire(
            mavlink.MAVLink_set_position_target_global_int_message(
                0, 1, 1, 6, POS_ONLY, lat, lon, 0.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        ),
    )
    t = c.ap.target
    assert t is not None and not t.goto
    assert (t.north_m, t.east_m) == pytest.approx((12.0, -7.0), abs=0.01)
    # a streamed setpoint keeps the companion-computer failsafe
    c.run_until(1.5)
    assert c.ap.failsafe and c.ap.mode is Mode.HOLD


@pytest.mark.parametrize(("frame", "lat"), [(1, 0), (0, 0), (6, 91 * 10**7)])
def test_set_position_target_global_int_in_a_bad_frame_or_place_is_rejected(frame, lat):
    c = core()
    arm(c)
    set_mode(c, Mode.GUIDED)
    c.handle(
        0,
        wire(
            mavlink.MAVLink_set_position_target_global_int_message(
                0, 1, 1, frame, POS_ONLY, lat, 0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        ),
    )
    assert c.ap.target is None and c.counts()["REJ_MALF"] == 1


# ------------------------------------------------------------------------------ RTL


def test_rtl_drives_home_and_keeps_station_there_without_setpoints():
    c = core(sim={"start_north_m": 5.0, "start_east_m": 5.0})
    arm(c)
    lat, lon = latlon_int(15.0, 5.0)
    c.handle(0, command_int(ap.MAV_CMD_DO_REPOSITION, 6, -1.0, 1.0, lat, lon))
    c.run_until(40.0)
    assert distance_to(c, 15.0, 5.0) < 1.0
    out = c.handle(0, long(ap.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert ack_of(out, ap.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ap.MAV_RESULT_ACCEPTED
    assert c.ap.mode is Mode.RTL
    assert tm.heartbeat(c.ap.base_mode, int(c.ap.mode), c.ap.system_status).custom_mode == 11
    c.run_until(100.0)
    assert c.ap.mode is Mode.RTL and not c.ap.failsafe
    assert distance_to(c, 5.0, 5.0) < 0.5


def test_rtl_by_set_mode_too():
    c = core()
    assert set_mode(c, Mode.RTL) == ap.MAV_RESULT_ACCEPTED and c.ap.mode is Mode.RTL


# ----------------------------------------------------------------------------- AUTO


def upload(c, points):
    """Upload home + points (north, east) as global MISSION_ITEM_INTs."""
    n = len(points) + 1
    c.handle(0, wire(mavlink.MAVLink_mission_count_message(1, 1, n, 0)))
    for seq in range(n):
        north, east = (0.0, 0.0) if seq == 0 else points[seq - 1]
        lat, lon = latlon_int(north, east)
        out = c.handle(
            0,
            wire(
                mavlink.MAVLink_mission_item_int_message(
                    1, 1, seq, 6, 16, 0, 1, 0, 0, 0, math.nan, lat, lon, 0.0, 0
                )
            ),
        )
    assert [m.type for _, m in out if m.get_type() == "MISSION_ACK"] == [0]


def test_auto_without_a_mission_is_refused():
    c = core()
    assert set_mode(c, Mode.AUTO) == ap.MAV_RESULT_FAILED and c.ap.mode is Mode.MANUAL
    assert ack_of(c.handle(0, long(MAV_CMD_MISSION_START)), MAV_CMD_MISSION_START) == ap.MAV_RESULT_FAILED


def test_auto_follows_the_mission_reports_each_item_and_holds_at_the_end():
    c = core()
    points = [(6.0, 0.0), (6.0, 6.0), (0.0, 6.0)]
    upload(c, points)
    arm(c)
    assert c.mission.mission_current().mission_state == 2  # NOT_STARTED
    assert set_mode(c, Mode.AUTO) == ap.MAV_RESULT_ACCEPTED
    c.run_until(0.1)
    assert c.mission.mission_current().mission_state == 3  # ACTIVE before the first item is reached
    reached = []
    texts = []
    for _ in range(120):  # 120 s of simulated time, in 1 s chunks
        for _, m in c.run_until(c.sim_time_s + 1.0):
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append((m.seq, (c.state.north_m, c.state.east_m)))
            elif m.get_type() == "STATUSTEXT":
                texts.append(m.text)
        if c.ap.mode is Mode.HOLD:
            break
    assert [s for s, _ in reached] == [1, 2, 3]
    assert "Mission Complete" in texts and "Reached waypoint #3" in texts
    assert c.ap.mode is Mode.HOLD and not c.ap.failsafe
    assert c.mission.mission_current().mission_state == 5  # COMPLETE
    assert distance_to(c, *points[-1]) < c.ap_params.waypoint_radius_m + 0.5


def test_mission_start_enters_auto_from_the_requested_item():
    c = core()
    upload(c, [(20.0, 0.0), (0.0, 4.0)])
    arm(c)
    out = c.handle(0, long(MAV_CMD_MISSION_START, 2))
    assert ack_of(out, MAV_CMD_MISSION_START) == ap.MAV_RESULT_ACCEPTED
    assert c.ap.mode is Mode.AUTO and c.mission.current == 2
    assert c.mission.mission_current().mission_state == 3  # ACTIVE while AUTO runs it
    seen = [m.seq for _, m in c.run_until(40.0) if m.get_type() == "MISSION_ITEM_REACHED"]
    assert seen == [2]  # item 1 (20 m north) skipped
    assert c.ap.mode is Mode.HOLD


@pytest.mark.parametrize("first", [3.0, -1.0, 1.5])
def test_mission_start_from_a_missing_item_is_denied(first):
    c = core()
    upload(c, [(5.0, 0.0), (0.0, 5.0)])
    out = c.handle(0, long(MAV_CMD_MISSION_START, first))
    assert ack_of(out, MAV_CMD_MISSION_START) == ap.MAV_RESULT_DENIED and c.ap.mode is Mode.MANUAL


def test_auto_and_rtl_report_the_guided_flags_as_ardupilot_rover():
    c = core()
    upload(c, [(5.0, 0.0)])
    for mode in (Mode.AUTO, Mode.RTL, Mode.GUIDED):
        set_mode(c, mode)
        b = c.ap.base_mode
        assert b & ap.MAV_MODE_FLAG_GUIDED_ENABLED and b & ap.MAV_MODE_FLAG_STABILIZE_ENABLED, mode
