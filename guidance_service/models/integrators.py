"""Fixed-step integration of the CSE1 model (4.2).

:func:`rk4_step` is the classical 4th-order Runge-Kutta step with ``tau`` held constant
(zero-order hold) over the step. The heading is integrated unwrapped inside the step and
wrapped once, after it, with :func:`guidance_service.frames.wrap_pi`. The step is written
out in plain floats (no numpy, one model call per stage) because it runs once per
simulator tick.

:func:`rk4_step_env` is the same step of the relative-velocity model in a current and wind
(:mod:`guidance_service.models.environment`), the :class:`~guidance_service.models.environment.Flow`
held over the step; with a calm ``Flow`` it returns exactly (bit for bit) what :func:`rk4_step`
returns. Still-water callers keep :func:`rk4_step`, the hot path.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from guidance_service.frames import body_to_ned, wrap_pi
from guidance_service.models.cse1 import Cse1Model, VesselState
from guidance_service.models.environment import Flow, wind_load

Vec3 = tuple[float, float, float]

_isfinite = math.isfinite


def rk4_step(model: Cse1Model, state: VesselState, tau: Vec3, dt_s: float) -> VesselState:
    """One RK4 step of eq. (4.2) over ``dt_s`` seconds with ``tau = (X, Y, N)`` held constant.

    Raises ``ValueError`` if ``dt_s`` is not positive or the step is not finite (e.g. a
    non-finite ``tau``).
    """
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    X, Y, N = tau
    if not (_isfinite(X) and _isfinite(Y) and _isfinite(N)):
        raise ValueError(f"rk4_step: non-finite tau {tau!r}")
    acc = model.acceleration
    h2 = 0.5 * dt_s

    x0 = state.north_m
    y0 = state.east_m
    p0 = state.heading_rad
    u0 = state.surge_mps
    v0 = state.sway_mps
    r0 = state.yaw_rate_rps

    # stage 1
    ax1, ay1 = body_to_ned(u0, v0, p0)
    au1, av1, ar1 = acc(u0, v0, r0, X, Y, N)
    # stage 2
    p = p0 + h2 * r0
    u = u0 + h2 * au1
    v = v0 + h2 * av1
    r = r0 + h2 * ar1
    ax2, ay2 = body_to_ned(u, v, p)
    au2, av2, ar2 = acc(u, v, r, X, Y, N)
    r2 = r
    # stage 3
    p = p0 + h2 * r2
    u = u0 + h2 * au2
    v = v0 + h2 * av2
    r = r0 + h2 * ar2
    ax3, ay3 = body_to_ned(u, v, p)
    au3, av3, ar3 = acc(u, v, r, X, Y, N)
    r3 = r
    # stage 4
    p = p0 + dt_s * r3
    u = u0 + dt_s * au3
    v = v0 + dt_s * av3
    r = r0 + dt_s * ar3
    ax4, ay4 = body_to_ned(u, v, p)
    au4, av4, ar4 = acc(u, v, r, X, Y, N)
    r4 = r

    h6 = dt_s / 6.0
    xn = x0 + h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
    yn = y0 + h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
    pn = p0 + h6 * (r0 + 2.0 * (r2 + r3) + r4)
    un = u0 + h6 * (au1 + 2.0 * (au2 + au3) + au4)
    vn = v0 + h6 * (av1 + 2.0 * (av2 + av3) + av4)
    rn = r0 + h6 * (ar1 + 2.0 * (ar2 + ar3) + ar4)
    if not (
        _isfinite(xn)
        and _isfinite(yn)
        and _isfinite(pn)
        and _isfinite(un)
        and _isfinite(vn)
        and _isfinite(rn)
    ):
        raise ValueError(
            f"rk4_step produced a non-finite state (tau={tau!r}, dt_s={dt_s!r}, state={state!r})"
        )
    return VesselState(xn, yn, wrap_pi(pn), un, vn, rn)


def _env_derivative(
    model: Cse1Model, flow: Flow, p: float, u: float, v: float, r: float, X: float, Y: float, N: float
) -> tuple[float, float, float, float, float]:
    """``(x_dot, y_dot, u_dot, v_dot, r_dot)`` of the relative-velocity model (environment docstring)."""
    c = math.cos(p)
    s = math.sin(p)
    cn = flow.current_north_mps
    ce = flow.current_east_mps
    uc = c * cn + s * ce
    vc = -s * cn + c * ce
    if flow.wind_north_mps != 0.0 or flow.wind_east_mps != 0.0:
        xw, yw, nw = wind_load(model.params, u, v, p, flow)
        X += xw
        Y += yw
        N += nw
    au, av, ar = model.acceleration(u - uc, v - vc, r, X, Y, N)
    return c * u - s * v, s * u + c * v, au + r * vc, av - r * uc, ar


def rk4_step_env(model: Cse1Model, state: VesselState, tau: Vec3, dt_s: float, flow: Flow) -> VesselState:
    """One RK4 step of ``M nu_r_dot + C(nu_r) nu_r + D nu_r = tau + tau_wind``, ``eta_dot = R nu``.

    ``tau`` and ``flow`` are held over the step; errors as :func:`rk4_step`.
    """
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    X, Y, N = tau
    if not (_isfinite(X) and _isfinite(Y) and _isfinite(N)):
        raise ValueError(f"rk4_step_env: non-finite tau {tau!r}")
    h2 = 0.5 * dt_s
    x0 = state.north_m
    y0 = state.east_m
    p0 = state.heading_rad
    u0 = state.surge_mps
    v0 = state.sway_mps
    r0 = state.yaw_rate_rps
    ax1, ay1, au1, av1, ar1 = _env_derivative(model, flow, p0, u0, v0, r0, X, Y, N)
    r2 = r0 + h2 * ar1
    ax2, ay2, au2, av2, ar2 = _env_derivative(
        model, flow, p0 + h2 * r0, u0 + h2 * au1, v0 + h2 * av1, r2, X, Y, N
    )
    r3 = r0 + h2 * ar2
    ax3, ay3, au3, av3, ar3 = _env_derivative(
        model, flow, p0 + h2 * r2, u0 + h2 * au2, v0 + h2 * av2, r3, X, Y, N
    )
    r4 = r0 + dt_s * ar3
    ax4, ay4, au4, av4, ar4 = _env_derivative(
        model, flow, p0 + dt_s * r3, u0 + dt_s * au3, v0 + dt_s * av3, r4, X, Y, N
    )
    h6 = dt_s / 6.0
    xn = x0 + h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
    yn = y0 + h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
    pn = p0 + h6 * (r0 + 2.0 * (r2 + r3) + r4)
    un = u0 + h6 * (au1 + 2.0 * (au2 + au3) + au4)
    vn = v0 + h6 * (av1 + 2.0 * (av2 + av3) + av4)
    rn = r0 + h6 * (ar1 + 2.0 * (ar2 + ar3) + ar4)
    if not (
        _isfinite(xn)
        and _isfinite(yn)
        and _isfinite(pn)
        and _isfinite(un)
        and _isfinite(vn)
        and _isfinite(rn)
    ):
        raise ValueError(
            f"rk4_step_env produced a non-finite state (tau={tau!r}, dt_s={dt_s!r}, state={state!r})"
        )
    return VesselState(xn, yn, wrap_pi(pn), un, vn, rn)


def simulate(
    model: Cse1Model,
    state: VesselState,
    tau_fn: Callable[[float, VesselState], Vec3],
    dt_s: float,
    steps: int,
) -> list[VesselState]:
    """Integrate ``steps`` RK4 steps; ``tau_fn(t_s, state)`` is sampled at the start of each step.

    Returns the ``steps + 1`` states including the initial one.
    """
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps!r}")
    out = [state]
    for k in range(steps):
        state = rk4_step(model, state, tau_fn(k * dt_s, state), dt_s)
        out.append(state)
    return out
