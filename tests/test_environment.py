"""Current and wind (relative-velocity model, wind load), the seeded plant mismatch, their keys."""

from __future__ import annotations

import dataclasses
import math
import statistics

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guidance_service.control.backstepping import assign_speed, control_law
from guidance_service.control.params import ControllerParams
from guidance_service.models.cse1 import CSE1_MODEL, Cse1Model, VesselState
from guidance_service.models.environment import (
    CALM,
    EnvironmentParams,
    EnvironmentProcess,
    Flow,
    gauss_markov_step,
    wind_load,
    wind_velocity_ned,
)
from guidance_service.models.integrators import rk4_step, rk4_step_env
from guidance_service.models.mismatch import PERTURBED, perturb
from guidance_service.params import CSE1, ParamError
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path
from guidance_service.sim.scenario import scenario_from_mapping
from sil_vessel.config import config_from_mapping

finite = st.floats(-1.0, 1.0, allow_nan=False)


def _wind(speed: float, from_deg: float) -> Flow:
    wn, we = wind_velocity_ned(speed, math.radians(from_deg))
    return Flow(0.0, 0.0, wn, we)


# ---- wind load against hand-computed values (CSE1 defaults: A_Fw 0.04, A_Lw 0.15, L 1.255 m,
# c_x 0.7, c_y 0.8, c_n 0.1, rho_a 1.225) --------------------------------------------------------
def test_head_wind_on_a_hull_at_rest():
    # gamma = 0: X = 1/2 rho V^2 (-c_x) A_F = -0.6125 * 4 * 0.7 * 0.04
    fx, fy, mz = wind_load(CSE1, 0.0, 0.0, 0.0, _wind(2.0, 0.0))
    assert fx == pytest.approx(-0.0686, rel=1e-12)
    assert fy == 0.0 and mz == 0.0


def test_beam_wind_from_starboard_pushes_to_port_with_no_moment():
    # gamma = -pi/2: Y = 1/2 rho 9 (c_y sin(-pi/2)) A_L = -0.6125 * 9 * 0.8 * 0.15; sin(2 gamma) = 0
    fx, fy, mz = wind_load(CSE1, 0.0, 0.0, 0.0, _wind(3.0, 90.0))
    assert fy == pytest.approx(-0.6615, rel=1e-12)
    assert fx == pytest.approx(0.0, abs=1e-15) and mz == pytest.approx(0.0, abs=1e-15)


def test_bow_quartering_wind_all_three_components():
    # gamma = -pi/4, q = 1/2 rho 4 = 2.45 Pa: X = q (-0.7 cos 45) 0.04, Y = q (0.8 sin -45) 0.15,
    # N = q (0.1 sin -90) 0.15 1.255
    fx, fy, mz = wind_load(CSE1, 0.0, 0.0, 0.0, _wind(2.0, 45.0))
    assert fx == pytest.approx(-2.45 * 0.7 * math.sqrt(0.5) * 0.04, rel=1e-12)
    assert fy == pytest.approx(-2.45 * 0.8 * math.sqrt(0.5) * 0.15, rel=1e-12)
    assert mz == pytest.approx(-2.45 * 0.1 * 0.15 * 1.255, rel=1e-12)
    assert (fx, fy, mz) == pytest.approx((-0.0485075, -0.2078894, -0.0461213), abs=1e-7)


def test_wind_load_subtracts_the_still_air_drag_of_the_moving_hull():
    # u = 0.2 into a 2 m/s head wind: u_rw = 2.2; minus the hull's own drag at 0.2 m/s
    fx, _, _ = wind_load(CSE1, 0.2, 0.0, 0.0, _wind(2.0, 0.0))
    assert fx == pytest.approx(-0.6125 * 0.7 * 0.04 * (2.2**2 - 0.2**2), rel=1e-12)
    assert wind_load(CSE1, 0.3, -0.1, 1.0, Flow()) == (0.0, 0.0, 0.0)


@given(st.floats(0.0, 20.0), st.floats(-360.0, 360.0), st.floats(-math.pi, math.pi))
def test_wind_load_does_not_depend_on_heading_in_the_wind_frame(speed, from_deg, psi):
    """Turning hull and wind together leaves the BODY load unchanged."""
    a = wind_load(CSE1, 0.0, 0.0, 0.0, _wind(speed, from_deg))
    b = wind_load(CSE1, 0.0, 0.0, psi, _wind(speed, from_deg + math.degrees(psi)))
    assert b == pytest.approx(a, abs=1e-9)


# ---- the relative-velocity model ---------------------------------------------------------------
@settings(max_examples=200)
@given(
    st.tuples(finite, finite, st.floats(-math.pi, math.pi), finite, finite, finite),
    st.tuples(st.floats(-3.0, 3.0), st.floats(-5.0, 5.0), st.floats(-2.0, 2.0)),
    st.floats(1e-3, 0.2),
)
def test_still_water_step_is_bit_identical_to_the_plain_model(x, tau, dt):
    state = VesselState(*x)
    assert rk4_step_env(CSE1_MODEL, state, tau, dt, Flow()) == rk4_step(CSE1_MODEL, state, tau, dt)


@settings(max_examples=15, deadline=None)
@given(
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    st.floats(-math.pi, math.pi),
    st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)),
)
def test_constant_current_with_zero_thrust_drifts_the_hull_at_the_current(cn, ce, psi, nu0):
    """Property: nu_r = 0 is the attracting equilibrium, so the hull's NED velocity -> V_c."""
    state = VesselState(1.0, -2.0, psi, *nu0)
    flow = Flow(cn, ce)
    for _ in range(3000):  # 300 s, about 12 surge time constants m11/d11 = 24.6 s
        state = rk4_step_env(CSE1_MODEL, state, (0.0, 0.0, 0.0), 0.1, flow)
    c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
    vn = c * state.surge_mps - s * state.sway_mps
    ve = s * state.surge_mps + c * state.sway_mps
    assert (vn, ve) == pytest.approx((cn, ce), abs=1e-5)
    assert abs(state.yaw_rate_rps) < 1e-5


def test_uniform_current_moves_a_hull_at_rest_in_the_water_exactly_with_it():
    """Starting at nu_r = 0 the hull stays there: it is carried at V_c, heading unchanged."""
    psi = 0.7
    c, s = math.cos(psi), math.sin(psi)
    cn, ce = 0.05, -0.02
    state = VesselState(0.0, 0.0, psi, c * cn + s * ce, -s * cn + c * ce, 0.0)
    for _ in range(1000):
        state = rk4_step_env(CSE1_MODEL, state, (0.0, 0.0, 0.0), 0.01, Flow(cn, ce))
    assert (state.north_m, state.east_m) == pytest.approx((0.5, -0.2), abs=1e-12)
    assert state.heading_rad == pytest.approx(psi, abs=1e-12)


# ---- the seeded processes ----------------------------------------------------------------------
def test_gauss_markov_has_the_stationary_std_and_is_seeded():
    p = EnvironmentParams(wind_speed_mps=5.0, gust_std_mps=0.5, gust_time_constant_s=1.0, seed=7)
    flows = _flows(p, 40000)  # 4000 s, 4000 time constants
    speeds = [math.hypot(f.wind_north_mps, f.wind_east_mps) for f in flows]
    assert statistics.fmean(speeds) == pytest.approx(5.0, abs=0.05)
    assert statistics.pstdev(speeds) == pytest.approx(0.5, rel=0.1)
    assert _flows(p, 50) == flows[:50]  # same seed, same sequence
    assert _flows(dataclasses.replace(p, seed=8), 50) != flows[:50]
    q = EnvironmentParams(
        current_mps=(0.1, 0.0), current_variation_mps=0.02, current_time_constant_s=10.0, seed=1
    )
    cur = [f.current_north_mps for f in _flows(q, 40000)]
    assert statistics.fmean(cur) == pytest.approx(0.1, abs=0.003)
    assert statistics.pstdev(cur) == pytest.approx(0.02, rel=0.15)


def _flows(p: EnvironmentParams, n: int) -> list[Flow]:
    proc = EnvironmentProcess(p, 0.1)
    return [proc.advance() for _ in range(n)]


def test_gauss_markov_step_is_the_exact_discretisation():
    a = math.exp(-0.5)
    assert gauss_markov_step(2.0, 1.0, 2.0, 0.3, 0.0) == pytest.approx(2.0 * a, rel=1e-15)
    assert gauss_markov_step(0.0, 1.0, 2.0, 0.3, 1.0) == pytest.approx(0.3 * math.sqrt(1 - a * a), rel=1e-15)


def test_constant_environment_draws_nothing_and_keeps_its_flow():
    p = EnvironmentParams(current_mps=(0.05, 0.0), wind_speed_mps=2.0, wind_from_deg=270.0)
    proc = EnvironmentProcess(p, 0.01)
    first = proc.flow
    assert all(proc.advance() is first for _ in range(10))
    assert first.current_north_mps == 0.05 and first.wind_east_mps == pytest.approx(2.0)  # from the west
    assert CALM.calm and not p.calm


# ---- plant mismatch ----------------------------------------------------------------------------
def test_mismatch_is_seeded_reproducible_and_within_the_fraction():
    a, b, c = perturb(CSE1, 0.2, 3), perturb(CSE1, 0.2, 3), perturb(CSE1, 0.2, 4)
    assert a == b and a.factors != c.factors
    assert [k for k, _ in a.factors] == list(PERTURBED)
    assert all(0.8 <= f <= 1.2 for _, f in a.factors)
    assert len({f for _, f in a.factors}) == len(PERTURBED)
    for name, f in a.factors:
        assert getattr(a.params, name) == getattr(CSE1, name) * f
    assert a.params.x_g_m == CSE1.x_g_m and a.params.wind_cx == CSE1.wind_cx
    Cse1Model(a.params)  # still a valid model
    assert perturb(CSE1, 0.0, 9).params == CSE1
    assert a.summary()["fraction"] == 0.2 and set(a.summary()["factors"]) == set(PERTURBED)


@pytest.mark.parametrize(("fraction", "seed"), [(-0.1, 0), (0.6, 0), (math.nan, 0), (0.1, -1), (0.1, 1.5)])
def test_mismatch_rejects_bad_arguments(fraction, seed):
    with pytest.raises(ValueError, match="plant mismatch"):
        perturb(CSE1, fraction, seed)


# ---- the disturbance estimate in the control law ------------------------------------------------
def test_disturbance_estimate_cancels_the_estimated_force_and_updates_with_gamma_r_z2():
    path, _ = Path.from_waypoints([(0.0, 0.0), (4.0, 0.0)], PathParams())
    smp = path.sample(0.5)
    on = ControllerParams(disturbance_estimate=True)
    off = ControllerParams()
    eta, nu = (smp.north_m + 0.1, smp.east_m - 0.05, smp.heading_rad + 0.3), (0.1, 0.02, -0.01)
    spd = assign_speed(smp, path.end_sigma, 20.0, off)
    a = control_law(CSE1_MODEL, eta, nu, smp, spd, off, (0.4, -0.2, 0.1))
    b = control_law(CSE1_MODEL, eta, nu, smp, spd, on, (0.4, -0.2, 0.1))
    psi = eta[2]
    c, s = math.cos(psi), math.sin(psi)
    assert a.bias_dot == (0.0, 0.0, 0.0)
    assert b.tau == pytest.approx(
        (a.tau[0] - (c * 0.4 - s * 0.2), a.tau[1] - (-s * 0.4 - c * 0.2), a.tau[2] - 0.1), abs=1e-12
    )
    gn, ge, gp = on.disturbance_gain
    z2 = b.z2
    assert b.bias_dot == pytest.approx(
        (gn * (c * z2[0] - s * z2[1]), ge * (s * z2[0] + c * z2[1]), gp * z2[2])
    )


# ---- keys --------------------------------------------------------------------------------------
BASE = {"own": {"start_m": [8.0, 0.0], "target_m": [-8.0, 0.0]}}


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ({"environment": {"current": [0.1, 0.0]}}, "environment.current"),
        ({"environment": {"current_mps": [0.1]}}, "environment.current_mps"),
        ({"environment": {"current_mps": [9.0, 0.0]}}, "environment.current_mps[0]"),
        ({"environment": {"wind_speed_mps": -1.0}}, "environment.wind_speed_mps"),
        ({"environment": {"wind_from_deg": "north"}}, "environment.wind_from_deg"),
        ({"environment": {"gust_std_mps": 50.0}}, "environment.gust_std_mps"),
        ({"environment": {"seed": -3}}, "environment.seed"),
        ({"environment": [1, 2]}, "environment"),
        ({"plant": {"mismatch": 0.9}}, "plant.mismatch"),
        ({"plant": {"seed": 1.5}}, "plant.seed"),
        ({"plant": {"fraction": 0.1}}, "plant.fraction"),
    ],
)
def test_bad_scenario_environment_keys_name_the_key(extra, key):
    with pytest.raises(ParamError) as err:
        scenario_from_mapping({**BASE, **extra})
    assert err.value.key == key
    assert "\n" not in str(err.value)


def test_scenario_environment_and_plant_are_read():
    sc = scenario_from_mapping(
        {
            **BASE,
            "environment": {"current_mps": [0.05, -0.01], "seed": 4},
            "plant": {"mismatch": 0.2, "seed": 2},
        }
    )
    assert sc.environment == EnvironmentParams(current_mps=(0.05, -0.01), seed=4)
    assert sc.plant.mismatch == 0.2 and sc.plant.seed == 2
    assert scenario_from_mapping(BASE).environment is None


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"environment": {"current_mps": [0.0, 0.0, 0.0]}}, "environment.current_mps"),
        ({"environment": {"bogus": 1}}, "environment.bogus"),
        ({"sim": {"plant_mismatch": 0.7}}, "sim.plant_mismatch"),
        ({"sim": {"seed": -1}}, "sim.seed"),
        ({"station_keeping": {"integral": "yes"}}, "station_keeping.integral"),
        ({"station_keeping": {"integral_gain_1ps2": 0.2}}, "station_keeping.integral_gain_1ps2"),
    ],
)
def test_bad_sil_environment_keys_name_the_key(data, key):
    with pytest.raises(ParamError) as err:
        config_from_mapping(data)
    assert err.value.key == key
