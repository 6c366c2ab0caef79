"""Vessel profiles (guidance_service/vessels/*.toml, params/profile.py), the Otter's derived model,
the fixed-propeller allocation, the Rover-style steering and the [vessel] keys of the configs.

The Otter's reference values are computed here from Fossen's formulas (docs/vessels.md), not
copied from the profile file: the test recomputes each coefficient from the otter.py inputs.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.allocation import QpAllocator, RectangularAllocator, build_configuration
from guidance_service.allocation.qp import max_generalised_forces
from guidance_service.control.steering import SteeringParams, steer
from guidance_service.daemon.config import load_config, resolve
from guidance_service.models.cse1 import CSE1_MODEL, Cse1Model, VesselState
from guidance_service.models.integrators import rk4_step
from guidance_service.params import CSE1, CSE1_THRUSTERS, ParamError, VesselParams
from guidance_service.params.profile import VesselProfile, bundled_profiles, load_profile
from guidance_service.sim.scenario import scenario_from_mapping
from sil_vessel.config import config_from_mapping as sil_config
from sil_vessel.core import SilCore

ROOT = Path(__file__).resolve().parents[1]
OTTER_TOML = ROOT / "guidance_service" / "vessels" / "otter.toml"
OTTER = load_profile("otter")

# ----------------------------------------------------------------- Fossen's inputs (otter.py)
G, RHO, RHO_CF = 9.81, 1025.0, 1026.0
M_HULL, M_PAYLOAD, L, B_PONT, Y_PONT = 55.0, 25.0, 2.0, 0.25, 0.395
R_G_HULL_X, R66, T_YAW, U_MAX = 0.2, 0.25 * 2.0, 1.0, 6 * 0.5144
CB_PONT, V_REF = 0.4, 0.25
K_POS, K_NEG = 0.02216 / 2, 0.01289 / 2


def _otter_reference() -> dict[str, float]:
    m = M_HULL + M_PAYLOAD
    x_g = (M_HULL * R_G_HULL_X + M_PAYLOAD * 0.0) / m
    ig_zz = M_HULL * R66**2 + M_HULL * x_g**2  # Ig = Ig_CG - m S(rg)^2 - mp S(rp)^2, rp on the z axis
    i_z = ig_zz + m * x_g**2  # MRB = H(rg)^T MRB_CG H(rg), yaw-yaw entry
    n_rdot = -1.7 * ig_zz
    draft = (m / RHO) / (2 * CB_PONT * B_PONT * L)
    ratio = B_PONT / (2 * draft)
    # Hoerner's curve between its two data points around B/2T = 0.64 (0.5585, 1.0836), (0.6464, 0.9986)
    cd = 1.0836 + (ratio - 0.5585) / (0.6464 - 0.5585) * (0.9986 - 1.0836)
    return {
        "mass_kg": m,
        "x_g_m": x_g,
        "inertia_z_kgm2": i_z,
        "X_udot": -0.1 * M_HULL,
        "Y_vdot": -1.5 * M_HULL,
        "N_rdot": n_rdot,
        "X_u": -24.4 * G / U_MAX,
        "N_r": -(i_z - n_rdot) / T_YAW,
        "Y_v": -0.5 * RHO_CF * draft * cd * L * V_REF,
        "forward_n": K_POS * (0.5 * 24.4 * G / K_POS),  # k_pos n_max^2
        "reverse_n": K_NEG * (0.5 * 13.6 * G / K_NEG),  # k_neg n_min^2
    }


def test_otter_coefficients_are_fossens_formulas():
    ref = _otter_reference()
    m = OTTER.model
    for key in ("mass_kg", "x_g_m", "inertia_z_kgm2", "X_udot", "Y_vdot", "N_rdot", "X_u", "N_r", "Y_v"):
        assert getattr(m, key) == pytest.approx(ref[key], rel=1e-6, abs=1e-9), key
    assert (m.Y_rdot, m.N_vdot, m.Y_r, m.N_v) == (0.0, 0.0, 0.0, 0.0)  # MA and D diagonal
    # the yaw inertia with added mass is the 41.4 kg m^2 otter.py's heading autopilot uses
    assert Cse1Model(m).m33 == pytest.approx(41.4, abs=0.05)
    for t in OTTER.thrusters.thrusters:
        assert t.kind == "fixed" and abs(t.y_m) == Y_PONT
        assert t.max_force_n == pytest.approx(ref["forward_n"], rel=1e-6)
        assert t.reverse_force_n == pytest.approx(ref["reverse_n"], rel=1e-6)
    # full forward thrust holds the maximum speed: 2 F_max = -X_u U_max (how otter.py sets X_u)
    assert 2 * OTTER.thrusters.thrusters[0].max_force_n / -m.X_u == pytest.approx(U_MAX, rel=1e-6)
    assert OTTER.max_speed_mps == pytest.approx(U_MAX, rel=1e-6)
    assert OTTER.max_yaw_rate_rps == pytest.approx(math.radians(10.0), rel=1e-5)
    assert (OTTER.length_m, OTTER.beam_m, OTTER.actuation) == (2.0, 1.08, "underactuated")
    assert OTTER.min_turning_radius_m == pytest.approx(1.0 / math.radians(10.0), rel=1e-5)


def test_cse1_profile_is_todays_vessel():
    p = load_profile("cse1")
    assert p == VesselProfile()  # the defaults are the file's values
    assert p.model == CSE1 == VesselParams() == CSE1_MODEL.params
    assert p.thrusters == CSE1_THRUSTERS and p.fully_actuated
    # Table 7.1 / 6.1 as before
    assert (CSE1.mass_kg, CSE1.inertia_z_kgm2, CSE1.X_u, CSE1.Y_r, CSE1.N_r) == (
        14.11,
        1.76,
        -0.6555,
        -7.25,
        -1.9,
    )
    assert [t.max_force_n for t in CSE1_THRUSTERS.thrusters] == [1.03, 1.03, 2.629]
    assert max_generalised_forces(p.thrusters) == pytest.approx((2.06, 4.4915974, 1.740494), abs=1e-6)
    assert set(bundled_profiles()) >= {"cse1", "otter"}


# ----------------------------------------------------------------- a new profile is data only


def _copy_of_otter(tmp_path: Path, **changes: str) -> Path:
    text = OTTER_TOML.read_text(encoding="utf-8")
    for old, new in changes.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "my_boat.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_new_profile_file_is_picked_up_with_no_code_change(tmp_path):
    path = _copy_of_otter(
        tmp_path,
        **{
            'name = "otter"': 'name = "my_boat"',
            "mass_kg = 80.0": "mass_kg = 120.0",
            "service_speed_mps = 1.0": "service_speed_mps = 1.5",
            "max_force_n = 119.682": "max_force_n = 200.0",
        },
    )
    p = load_profile(str(path))
    assert (p.name, p.model.mass_kg, p.service_speed_mps) == ("my_boat", 120.0, 1.5)
    # guidance-service: path speed from the profile, force maxima from its propellers
    cfg = resolve(load_config(None, {"vessel.profile": str(path), "mission.waypoints_m": [[5.0, 0.0]]}))
    assert cfg.guidance.speed_mps == 1.5
    assert cfg.control.max_forces_n[0] == pytest.approx(2 * 66.708)  # symmetric: the astern limit
    # sil-vessel: the plant, the thrusters and the steering
    core = SilCore(sil_config({"vessel": {"profile": str(path)}}))
    assert core.model.params.mass_kg == 120.0 and core.profile.name == "my_boat"
    assert core.thrusters.max_force_n == (200.0, 200.0)
    assert core.keeper.underactuated is not None
    # a scenario file: [vessel] with a path relative to the scenario
    sc = scenario_from_mapping(
        {"vessel": {"profile": "my_boat.toml"}, "workspace": {"size_m": [250.0, 250.0]},
         "own": {"start_m": [100.0, 0.0], "target_m": [-100.0, 0.0]}},
        str(tmp_path / "s.toml"),
    )  # fmt: skip
    assert sc.vessel is not None and sc.vessel.load().name == "my_boat"
    assert sc.own.speed_mps == 1.5  # the profile's service speed when own.speed_mps is unset


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"X_u = -77.554432": "X_u = 1.0"}, "model.X_u"),
        ({"mass_kg = 80.0": "# mass_kg = 80.0"}, "model.mass_kg"),
        ({"beam_m = 1.08": "breadth_m = 1.08"}, "beam_m: missing"),
        ({'name = "otter"': 'name = "otter"\nbogus = 1'}, "bogus: unknown key"),
        ({'actuation = "underactuated"': 'actuation = "some"'}, "actuation"),
        ({'actuation = "underactuated"': 'actuation = "full"'}, "actuation"),
        ({"service_speed_mps = 1.0": "service_speed_mps = 5.0"}, "service_speed_mps"),
        ({'kind = "fixed"': 'kind = "vsp"'}, "thrusters.thrusters[0]"),
        ({"max_reverse_force_n = 66.708": "max_reverse_force_n = -1.0"}, "max_reverse_force_n"),
    ],
)
def test_profile_errors_name_the_file_and_the_key(tmp_path, changes, key):
    path = _copy_of_otter(tmp_path, **changes)
    with pytest.raises(ParamError) as err:
        load_profile(str(path))
    assert str(path) in str(err.value) and key in str(err.value), str(err.value)


def test_unknown_profile_names_the_key_and_the_bundled_ones():
    with pytest.raises(
        ParamError, match=r"vessel\.profile: unknown vessel profile 'boat' \(bundled: cse1, otter"
    ):
        load_config(None, {"vessel.profile": "boat"})
    with pytest.raises(ParamError, match=r"vessel\.profile: .*nope\.toml: file not found"):
        sil_config({"vessel": {"profile": "/nonexistent/nope.toml"}})


# ----------------------------------------------------------------- guidance-service


def test_thrust_mode_is_refused_for_an_underactuated_profile():
    with pytest.raises(
        ParamError, match=r"control\.setpoint_mode: thrust mode needs a fully actuated vessel"
    ):
        load_config(None, {"vessel.profile": "otter", "control.setpoint_mode": "thrust"})
    assert load_config(None, {"control.setpoint_mode": "thrust"}).control.setpoint_mode == "thrust"  # CSE1


def test_daemon_path_speed_and_turn_rate_default_to_the_profile():
    cse1 = load_config(None)
    assert (cse1.guidance.speed_mps, cse1.guidance.max_yaw_rate_rps, cse1.controller.max_yaw_rate_rps) == (
        0.2, 0.25, 0.25,
    )  # fmt: skip
    otter = resolve(load_config(None, {"vessel.profile": "otter", "mission.waypoints_m": [[5.0, 0.0]]}))
    assert otter.guidance.speed_mps == 1.0
    assert otter.guidance.max_yaw_rate_rps == otter.controller.max_yaw_rate_rps == OTTER.max_yaw_rate_rps
    assert otter.control.max_forces_n == pytest.approx((133.416, 0.0, 52.69932))  # Y: not actuated
    explicit = load_config(None, {"vessel.profile": "otter", "guidance.speed_mps": 0.7})
    assert explicit.guidance.speed_mps == 0.7


# ----------------------------------------------------------------- allocation of X, N to the propellers

CONFIG = build_configuration(OTTER.thrusters)
F_FWD = OTTER.thrusters.thrusters[0].max_force_n
F_REV = OTTER.thrusters.thrusters[0].reverse_force_n
QP = QpAllocator(OTTER.thrusters)


def test_otter_configuration_is_two_longitudinal_columns():
    assert CONFIG.B == ((1.0, 1.0), (0.0, 0.0), (0.395, -0.395)) and CONFIG.rank == 2
    assert CONFIG.reverse_force_n == (F_REV, F_REV)
    # differential thrust: port ahead, starboard astern turns the bow to starboard (N > 0)
    assert CONFIG.tau_from_forces((10.0, -10.0)) == pytest.approx((0.0, 0.0, 7.9))


forces = st.floats(-F_REV, F_FWD, allow_nan=False)


@given(forces, forces, st.floats(-100.0, 100.0))
def test_feasible_surge_and_yaw_are_reproduced_and_sway_is_dropped(f1, f2, y):
    X, _, N = CONFIG.tau_from_forces((f1, f2))
    res = QP.allocate((X, y, N))
    assert not res.saturated
    assert res.tau_achieved[0] == pytest.approx(X, abs=1e-6) and res.tau_achieved[2] == pytest.approx(
        N, abs=1e-6
    )
    assert res.tau_achieved[1] == 0.0 and res.tau_error[1] == pytest.approx(y)  # Y is not actuated
    assert res.forces_n == pytest.approx((f1, f2), abs=1e-6)  # B is square in (X, N): unique


@given(st.floats(-1000.0, 1000.0), st.floats(-1000.0, 1000.0), st.floats(-500.0, 500.0))
def test_any_command_stays_within_the_propeller_limits(X, Y, N):
    for alloc in (QP, RectangularAllocator(OTTER.thrusters)):
        res = alloc.allocate((X, Y, N))
        for f in res.forces_n:
            assert -F_REV - 1e-9 <= f <= F_FWD + 1e-9
        assert res.tau_achieved[1] == 0.0


def test_saturated_command_keeps_the_yaw_moment_first():
    res = QP.allocate((400.0, 0.0, 20.0))  # beyond full ahead (239 N) with a turn
    e_x, _, e_n = res.tau_error
    assert res.saturated and e_x > 150.0  # surge given up first (stage 2, w_N = 1000 w_X) ...
    assert abs(e_n) < 5e-3 * e_x  # ... the yaw moment nearly kept
    assert max(res.forces_n) == pytest.approx(F_FWD)


# ----------------------------------------------------------------- steering


AT_REST = VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _sail(target, vel=(0.0, 0.0), start=AT_REST, t_end=90.0, dt=0.02):
    model = Cse1Model(OTTER.model)
    s = start
    p = SteeringParams()
    cmd = None
    for k in range(round(t_end / dt)):
        t = k * dt
        n, e = target[0] + vel[0] * t, target[1] + vel[1] * t
        cmd = steer(p, model, s, n, e, vel[0], vel[1], None, OTTER.max_speed_mps, OTTER.max_yaw_rate_rps)
        assert cmd.tau[1] == 0.0
        assert abs(cmd.yaw_rate_rps) <= OTTER.max_yaw_rate_rps + 1e-12
        s = rk4_step(model, s, QP.allocate(cmd.tau).tau_achieved, dt)
    return s, cmd


def test_steering_reaches_a_point_abeam_and_loiters_on_it():
    s, cmd = _sail((0.0, 50.0))
    assert cmd.loiter and math.hypot(s.north_m, s.east_m - 50.0) < SteeringParams().loiter_deadband_m + 0.05
    assert math.hypot(s.surge_mps, s.sway_mps) < 0.02


def test_steering_follows_a_moving_reference_at_its_speed():
    v = (math.cos(0.8), math.sin(0.8))
    s, _ = _sail((10.0, 5.0), vel=v, t_end=80.0)
    n, e = 10.0 + v[0] * 80.0, 5.0 + v[1] * 80.0
    assert math.hypot(s.north_m - n, s.east_m - e) < 0.2
    assert s.surge_mps == pytest.approx(1.0, abs=0.02) and abs(s.heading_rad - 0.8) < 0.02


def test_loitering_points_the_bow_at_the_target():
    model = Cse1Model(OTTER.model)
    state = VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cmd = steer(SteeringParams(), model, state, 0.0, 0.6, 0.0, 0.0, None, 3.0, 0.17)  # 0.6 m to starboard
    assert cmd.loiter and cmd.heading_rad == pytest.approx(math.pi / 2) and cmd.tau[2] > 0.0


def test_sil_core_steers_the_otter_to_a_guided_target():
    from tests.test_sil_autopilot import POS_ONLY, arm, feed, set_mode, target

    c = SilCore(sil_config({"vessel": {"profile": "otter"}}))
    assert c.tau_max[1] == 0.0 and c.keeper.underactuated is not None
    seq = [(0.0, arm()), (0.0, set_mode(15))] + [(0.5 * k, target(30.0, -20.0, POS_ONLY)) for k in range(160)]
    feed(c, seq, tail_s=0.5)
    s = c.state
    assert math.hypot(s.north_m - 30.0, s.east_m + 20.0) < 0.3
    assert all(-F_REV - 1e-9 <= f <= F_FWD + 1e-9 for f in c.allocation.forces_n)


def test_sil_core_holds_the_otter_on_its_hold_point():
    from tests.test_sil_autopilot import arm, feed, set_mode

    c = SilCore(sil_config({"vessel": {"profile": "otter"}, "sim": {"start_heading_deg": 90.0}}))
    c.state = VesselState(0.0, 0.0, 0.5 * math.pi, 0.8, 0.0, 0.0)  # moving east at 0.8 m/s
    feed(c, [(0.0, arm()), (0.0, set_mode(4))], tail_s=60.0)  # HOLD where it is now
    hold = c.ap.hold
    assert hold is not None and c.ap.mode == 4
    s = c.state
    assert math.hypot(s.north_m - hold.north_m, s.east_m - hold.east_m) < 0.3
    assert math.hypot(s.surge_mps, s.sway_mps) < 0.05


def test_position_leash_reference_values():
    from guidance_service.sim.position_loop import leash

    assert [leash(e, 1.0) for e in (0.0, 1.0, 1.5, 2.0, 5.0)] == [1.0, 1.0, 0.5, 0.0, 0.0]


@pytest.mark.parametrize(
    ("vessel", "key"),
    [({"profile": "boat"}, "vessel.profile"), ({"profile": "otter", "bogus": 1}, "vessel.bogus")],
)
def test_scenario_vessel_table_errors_name_the_key(vessel, key):
    with pytest.raises(ParamError) as err:
        scenario_from_mapping({"vessel": vessel})
    assert str(err.value).startswith(key), str(err.value)


def test_thrust_mode_with_an_unactuated_axis_is_refused():
    with pytest.raises(ParamError, match=r"control\.max_forces_n: thrust mode needs every axis actuated"):
        load_config(None, {"control.setpoint_mode": "thrust", "control.max_forces_n": [2.0, 0.0, 1.7]})
