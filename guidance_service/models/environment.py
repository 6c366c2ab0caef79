"""Current and wind acting on the plant: the relative-velocity form of (4.2) and the wind load.

Current (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed. 2021,
ch. 10.3): the water moves over ground at ``V_c = (V_cN, V_cE)`` in NED, irrotational. In BODY
``nu_c = (u_c, v_c, 0)`` with ``(u_c, v_c) = R(psi)^T V_c`` and the relative velocity is
``nu_r = nu - nu_c``. The plant is::

    eta_dot = R(psi) nu
    M nu_r_dot + C(nu_r) nu_r + D nu_r = tau + tau_wind

with M, C, D of (4.6)-(4.8). For a current constant in NED over the step,
``nu_c_dot = (r v_c, -r u_c, 0)`` (``d/dt R^T = -r S R^T``, (4.5)), so
``nu_dot = M^-1 (tau + tau_wind - C(nu_r) nu_r - D nu_r) + (r v_c, -r u_c, 0)``
(:func:`guidance_service.models.integrators.rk4_step_env`). With ``tau = tau_wind = 0``,
``nu_r = 0`` is an equilibrium: the hull drifts with the water.

Slow variation: each current component is its mean plus a first-order Gauss-Markov process
``x_dot = -x / T_c + w`` (Fossen 2021, (10.69)), stationary standard deviation
``current_variation_mps``; gusts are the same process on the wind speed (longitudinal gust,
time constant ``gust_time_constant_s``, standard deviation ``gust_std_mps``), a simple stand-in
for the gust spectra of Fossen's ch. 10.1. Both are sampled exactly
(:func:`gauss_markov_step`): ``x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_k``, ``a = exp(-dt/T)``,
``n_k ~ N(0, 1)`` from a :class:`random.Random` seeded with ``seed``.

Wind load (:func:`wind_load`, Fossen 2021 ch. 10.1, the three-coefficient model): with the
air's velocity over ground ``V_w`` (NED, the direction the wind blows *to*), in BODY
``(u_w, v_w) = R^T V_w``, relative ``u_rw = u - u_w``, ``v_rw = v - v_w``,
``V_rw = |(u_rw, v_rw)|``, angle of attack ``gamma_rw = -atan2(v_rw, u_rw)``::

    X_wind = 1/2 rho_a V_rw^2 C_X A_Fw,        C_X = -c_x cos(gamma_rw)
    Y_wind = 1/2 rho_a V_rw^2 C_Y A_Lw,        C_Y =  c_y sin(gamma_rw)
    N_wind = 1/2 rho_a V_rw^2 C_N A_Lw L_oa,   C_N =  c_n sin(2 gamma_rw)

written without trigonometry: ``X = -1/2 rho_a c_x A_Fw u_rw V_rw``,
``Y = -1/2 rho_a c_y A_Lw v_rw V_rw``, ``N = -rho_a c_n A_Lw L_oa u_rw v_rw``. The areas,
``L_oa`` and ``c_x, c_y, c_n`` are fields of :class:`~guidance_service.params.VesselParams`.
The hull's own air drag in still air, the same formula with ``(u, v)`` for ``(u_rw, v_rw)``, is
subtracted: it is inside the damping D identified in the basin, so ``tau_wind`` is the load
the *wind* adds and is exactly zero without wind.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from guidance_service.params import VesselParams
from guidance_service.params.schema import field_spec

Vec3 = tuple[float, float, float]

RHO_AIR_KGM3 = 1.225
"""Density of air at 15 deg C, sea level [kg/m^3]."""


@dataclass(frozen=True, slots=True)
class EnvironmentParams:
    """``[environment]``: current and wind (module docstring). All zero: still water, no wind."""

    current_mps: tuple[float, float] = field_spec(
        (0.0, 0.0), lo=-5.0, hi=5.0, length=2, unit="m/s", doc="mean current over ground: north, east"
    )
    current_variation_mps: float = field_spec(
        0.0,
        lo=0.0,
        hi=2.0,
        unit="m/s",
        doc="std of the slow Gauss-Markov variation per component (0: constant)",
    )
    current_time_constant_s: float = field_spec(
        300.0, lo=1.0, hi=1e6, unit="s", doc="time constant of the current's variation"
    )
    wind_speed_mps: float = field_spec(0.0, lo=0.0, hi=50.0, unit="m/s", doc="mean wind speed")
    wind_from_deg: float = field_spec(
        0.0, lo=-360.0, hi=360.0, unit="deg", doc="direction the wind comes from, clockwise from north"
    )
    gust_std_mps: float = field_spec(
        0.0, lo=0.0, hi=20.0, unit="m/s", doc="std of the gust on the wind speed"
    )
    gust_time_constant_s: float = field_spec(
        5.0, lo=0.1, hi=1e4, unit="s", doc="time constant of the Gauss-Markov gust"
    )
    seed: int = field_spec(0, lo=0, hi=2**63 - 1, doc="seed of the current variation and the gusts")

    @property
    def calm(self) -> bool:
        """No current and no wind: the plant is (4.2) exactly."""
        return (
            self.current_mps == (0.0, 0.0)
            and self.current_variation_mps == 0.0
            and self.wind_speed_mps == 0.0
            and self.gust_std_mps == 0.0
        )


CALM = EnvironmentParams()


@dataclass(frozen=True, slots=True)
class Flow:
    """Water and air velocity over ground at one instant, NED [m/s] (air: where it blows to)."""

    current_north_mps: float = 0.0
    current_east_mps: float = 0.0
    wind_north_mps: float = 0.0
    wind_east_mps: float = 0.0


def wind_velocity_ned(speed_mps: float, from_rad: float) -> tuple[float, float]:
    """Air velocity over ground (north, east) of a wind of ``speed_mps`` coming from ``from_rad``."""
    return (-speed_mps * math.cos(from_rad), -speed_mps * math.sin(from_rad))


def current_body(flow: Flow, heading_rad: float) -> tuple[float, float]:
    """``(u_c, v_c) = R(psi)^T V_c``."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    n, e = flow.current_north_mps, flow.current_east_mps
    return (c * n + s * e, -s * n + c * e)


def wind_load(params: VesselParams, u: float, v: float, heading_rad: float, flow: Flow) -> Vec3:
    """``tau_wind = (X, Y, N)`` in BODY: the relative wind's load minus the hull's still-air drag
    (module docstring)."""
    wn, we = flow.wind_north_mps, flow.wind_east_mps
    if wn == 0.0 and we == 0.0:
        return (0.0, 0.0, 0.0)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    u_rw = u - (c * wn + s * we)
    v_rw = v - (-s * wn + c * we)
    speed_rw = math.hypot(u_rw, v_rw)
    speed = math.hypot(u, v)
    h = 0.5 * RHO_AIR_KGM3
    p = params
    return (
        -h * p.wind_cx * p.wind_area_frontal_m2 * (u_rw * speed_rw - u * speed),
        -h * p.wind_cy * p.wind_area_lateral_m2 * (v_rw * speed_rw - v * speed),
        -2.0 * h * p.wind_cn * p.wind_area_lateral_m2 * p.length_oa_m * (u_rw * v_rw - u * v),
    )


def gauss_markov_step(x: float, dt_s: float, time_constant_s: float, std: float, normal: float) -> float:
    """Exact step of ``x_dot = -x / T + w`` with stationary std ``std``; ``normal ~ N(0, 1)``."""
    a = math.exp(-dt_s / time_constant_s)
    return a * x + std * math.sqrt(1.0 - a * a) * normal


class EnvironmentProcess:
    """The seeded, sampled environment of one run: :meth:`advance` once per plant step of ``dt_s``.

    Starts at the means (variation and gust zero). The same params and ``dt_s`` give the same
    sequence of :class:`Flow`; a calm environment draws no random numbers.
    """

    __slots__ = ("_ce", "_cn", "_gust", "_rng", "_wind_dir", "dt_s", "flow", "params")

    def __init__(self, params: EnvironmentParams, dt_s: float) -> None:
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        self.params = params
        self.dt_s = dt_s
        self._rng = random.Random(params.seed)
        self._cn = self._ce = self._gust = 0.0
        self._wind_dir = math.radians(params.wind_from_deg)
        self.flow = self._flow()

    def _flow(self) -> Flow:
        p = self.params
        speed = max(0.0, p.wind_speed_mps + self._gust)
        wn, we = wind_velocity_ned(speed, self._wind_dir) if speed > 0.0 else (0.0, 0.0)
        return Flow(p.current_mps[0] + self._cn, p.current_mps[1] + self._ce, wn, we)

    def advance(self) -> Flow:
        """Step the random processes by ``dt_s``; returns (and keeps) the new :class:`Flow`."""
        p = self.params
        if p.current_variation_mps > 0.0:
            g = self._rng.gauss
            t, sd = p.current_time_constant_s, p.current_variation_mps
            self._cn = gauss_markov_step(self._cn, self.dt_s, t, sd, g(0.0, 1.0))
            self._ce = gauss_markov_step(self._ce, self.dt_s, t, sd, g(0.0, 1.0))
        if p.gust_std_mps > 0.0:
            self._gust = gauss_markov_step(
                self._gust, self.dt_s, p.gust_time_constant_s, p.gust_std_mps, self._rng.gauss(0.0, 1.0)
            )
        if p.current_variation_mps > 0.0 or p.gust_std_mps > 0.0:
            self.flow = self._flow()
        return self.flow
