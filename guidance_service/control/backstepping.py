"""Backstepping maneuvering controller, thesis section 6.1 (eqs. (6.1)-(6.13)), after Skjetne (2005).

Plant (4.2): ``eta_dot = R(psi) nu``, ``M nu_dot + C(nu) nu + D nu = tau`` with ``M = M^T > 0``
and ``C(nu)`` skew-symmetric (4.6)-(4.8). Desired pose ``eta_d(s) = [x_d, y_d, psi_d]`` (3.6)
with s-derivatives ``eta_d^s``, ``eta_d^ss`` (6.2)-(6.4); maneuvering objective (3.3), (3.4),
(3.7) with speed assignment ``s_dot -> v_s(t, s)``.

Error variables (6.1)::

    z1    = R(psi)^T (eta - eta_d(s))     heading entry: angle_diff(psi, psi_d)  (wrapped)
    z2    = nu - alpha1
    omega = s_dot - v_s(t, s)

Step 1. ``d/dt R^T = -r S R^T`` (4.5) with ``S = [[0,-1,0],[1,0,0],[0,0,0]]`` gives (6.6)::

    z1_dot = nu - r S z1 - rho s_dot,         rho := R^T eta_d^s   (first tuning function, (6.9))

and with the virtual control (6.8) ``alpha1 = -K1 z1 + rho v_s``::

    z1_dot = z2 - K1 z1 - r S z1 - rho omega
    V1 = 1/2 z1^T z1                                                      (6.5)
    V1_dot = -z1^T K1 z1 + z1^T z2 - (rho^T z1) omega                     (S skew)

Update law (6.10), unit-tangent gradient: ``omega = mu eta_d^s^T R z1 / |eta_d^s|``; since
``rho^T z1 = eta_d^s^T R z1`` this makes the last term ``-mu (eta_d^s^T R z1)^2 / |eta_d^s| <= 0``.
``|eta_d^s|`` is the norm of the 3-vector ``(x_d^s, y_d^s, psi_d^s)``, as in the thesis.

Derivative of the virtual control. The thesis' (6.12) is incomplete (it drops the s-dependence
of ``eta_d^s`` and ``v_s``). Exactly, with ``s_dot`` the update law above and
``rho_dot = -r S rho + R^T eta_d^ss s_dot``::

    alpha1_dot = -K1 z1_dot + rho_dot v_s + rho (v_s^s s_dot + v_s^t)
               = -K1 (nu - r S z1 - rho s_dot)                   d/d eta (via z1, R) and d/d s via eta_d
                 + (-r S rho + R^T eta_d^ss s_dot) v_s            d/d psi of R^T (the r in R^T) and eta_d^ss
                 + rho (v_s^s s_dot + v_s^t)                      speed assignment v_s(t, s)

Every term is a function of the measured (eta, nu, s) and t, so ``alpha1_dot`` is computed, not
differentiated numerically.

Step 2. ``V2 = V1 + 1/2 z2^T M z2`` (6.13); ``M z2_dot = tau - (C + D)(z2 + alpha1) - M alpha1_dot``.
The control law (6.13)::

    tau = -z1 + (C(nu) + D) alpha1 + M alpha1_dot - K2 z2

gives ``V2_dot = -z1^T K1 z1 - mu (eta_d^s^T R z1)^2/|eta_d^s| - z2^T (K2 + D) z2`` (``C(nu)``
skew). With the CSE1 damping the symmetric part of D is indefinite, so K2 must make
``K2 + sym(D)`` positive definite (:func:`check_gains`); the thesis' final bound ``<= -z2^T K2 z2``
assumes ``D > 0``.

Speed assignment (:func:`assign_speed`). The path variable ``s`` is the global path variable of
:class:`~guidance_service.paths.path.Path` (segment ``k`` for ``s in [k, k+1]``), so the path speed
in m/s is ``|p_d^s| s_dot``. For a desired speed ``U`` in m/s::

    v_s(t, s) = U(t, s) / |p_d^s(s)|
    v_s^s     = U^s / |p_d^s| - U (p_d^s . p_d^ss) / |p_d^s|^3
    v_s^t     = U^t / |p_d^s|

``U(t, s) = g(t) h(s)`` with a start ramp ``g(t) = min(1, t / start_ramp_s)`` and an end ramp
``h(s) = U_end + (U - U_end) min(1, d(s) / end_ramp_m)``, ``d(s) = (s_end - s) |p_d^s(s)|`` the
remaining arc length to first order (exact for a constant parametric speed);
``d^s = -|p_d^s| + (s_end - s) (p_d^s . p_d^ss)/|p_d^s|``.

Yaw-rate limit (not in the thesis, whose ``v_s`` is constant; ``max_yaw_rate_rps = 0`` turns it
off): the desired heading turns at ``psi_d_dot = psi_d^s v_s = kappa U`` with ``kappa`` the
path curvature, which at the corners of stepwise paths (5-30 1/m) is far beyond what CSE1 can
do at 0.2 m/s. So ``U`` is replaced by ``U_r = r_max |p_d^s| / |psi_d^s|`` where that is
smaller, with ``U_r^s = r_max (p_d^s . p_d^ss / |p_d^s| - |p_d^s| |psi_d^s|^s / |psi_d^s|) / |psi_d^s|``
and ``U_r^t = 0``; then ``|psi_d_dot| <= r_max`` and ``v_s = r_max / |psi_d^s|`` stays finite even
where ``|p_d^s|`` nearly vanishes. The maneuvering design admits any ``v_s(t, s)``, and the exact
``v_s^s`` keeps ``V2_dot`` as above (``U`` is only piecewise smooth: ``alpha1_dot`` jumps where
the active branch changes, which leaves ``V2`` continuous and non-increasing).

When ``s`` reaches ``s_end`` it is
clamped: ``v_s = 0`` and ``s_dot = 0`` (``omega = 0``), and the law reduces to pose keeping at
``eta_d(s_end)``: ``alpha1 = -K1 z1``, ``V2_dot = -z1^T K1 z1 - z2^T (K2 + D) z2``. Reaching an
integer joint between segments needs nothing special since the Path is C3 there.

Disturbance estimate (not in the thesis; off unless ``disturbance_estimate``). A current or wind
and a plant unlike the model act, to the controller, as an unknown force ``b`` in NED (yaw:
moment): ``M nu_dot + C(nu) nu + D nu = tau + R(psi)^T b``. With the estimate ``b_hat`` the law is
``tau = (6.13) - R^T b_hat`` and the update ``b_hat_dot = Gamma R z2`` (``Gamma`` diagonal > 0);
for ``V3 = V2 + 1/2 b~^T Gamma^-1 b~``, ``b~ = b - b_hat`` and a constant ``b``,
``V3_dot = -z1^T K1 z1 - mu (eta_d^s^T R z1)^2/|eta_d^s| - z2^T (K2 + D) z2 <= 0`` (the ``z2^T R^T b~``
term cancels), so the errors stay bounded and, by Barbalat, ``z1, z2 -> 0``: integral action that
removes the steady-state offset. The caller integrates ``b_hat`` (forward Euler) and clips each
component to ``+-disturbance_max`` (a box projection, which does not increase ``V3`` while the
true ``b`` lies inside the box); docs/environment.md.

Everything is plain floats: one :func:`control_law` call is a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guidance_service.control.params import ControllerParams
from guidance_service.frames import angle_diff
from guidance_service.models.cse1 import Cse1Model
from guidance_service.paths.bezier import PathSample

Vec3 = tuple[float, float, float]
_ZERO_BIAS: Vec3 = (0.0, 0.0, 0.0)

_MIN_TANGENT = 1e-9


@dataclass(frozen=True, slots=True)
class SpeedAssignment:
    """``v_s(t, s)`` of (3.4) in path-variable units per second, and its partial derivatives.

    ``at_end``: ``s`` has reached the end of the path and is held there (``s_dot = 0``).
    ``speed_mps = |p_d^s| v_s`` is the desired speed along the path.
    """

    v_s: float
    v_s_sigma: float
    v_s_t: float
    speed_mps: float
    at_end: bool


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Result of one evaluation of the control law (6.13) and the update law (6.10)."""

    tau: Vec3
    """``(X, Y, N)`` commanded force (N, N, N m) of (6.13)."""
    sigma_dot: float
    """``s_dot = v_s + omega`` of (6.10) (0 once ``s`` is held at the end)."""
    z1: Vec3
    """Pose error in BODY, (6.1); heading entry wrapped to [-pi, pi)."""
    z2: Vec3
    """Velocity error ``nu - alpha1``, (6.1)."""
    omega: float
    """``s_dot - v_s`` of (6.1), (6.10)."""
    alpha1: Vec3
    """Virtual control (6.8)."""
    alpha1_dot: Vec3
    """Time derivative of ``alpha1`` (exact, see the module docstring)."""
    v_s: float
    """Speed assignment used, path-variable units per second."""
    V1: float
    """``1/2 z1^T z1`` (6.5)."""
    V2: float
    """``V1 + 1/2 z2^T M z2`` (6.13)."""
    bias_dot: Vec3 = (0.0, 0.0, 0.0)
    """``b_hat_dot = Gamma R z2`` of the disturbance estimate (zero when it is off)."""


def assign_speed(
    sample: PathSample, end_sigma: float, t_s: float, params: ControllerParams
) -> SpeedAssignment:
    """Speed assignment ``v_s(t, s) = U(t, s) / |p_d^s(s)|``: ramps and yaw-rate limit (module docstring).

    ``sample`` is the path sample at the current ``s = sample.s``; ``end_sigma`` the path's end.
    Raises ``ValueError`` where the path tangent vanishes (no path speed can be assigned).
    """
    sigma = sample.s
    if sigma >= end_sigma:
        return SpeedAssignment(0.0, 0.0, 0.0, 0.0, True)
    xs, ys, _ = sample.d1
    xss, yss, _ = sample.d2
    q = xs * xs + ys * ys
    n = math.sqrt(q)
    if n < _MIN_TANGENT:
        raise ValueError(f"path tangent vanishes at s={sigma!r}: cannot assign a path speed")
    dot = xs * xss + ys * yss  # p^s . p^ss
    speed = params.speed_mps
    u_end = params.end_speed_mps
    ramp = params.end_ramp_m
    # end ramp h(s) and h^s
    rem = end_sigma - sigma
    dist = rem * n
    if ramp > 0.0 and dist < ramp:
        slope = (speed - u_end) / ramp
        h = u_end + slope * dist
        h_s = slope * (-n + rem * dot / n)
    else:
        h = speed
        h_s = 0.0
    # start ramp g(t) and g^t
    t_ramp = params.start_ramp_s
    if t_ramp > 0.0 and t_s < t_ramp:
        g = max(t_s, 0.0) / t_ramp
        g_t = 1.0 / t_ramp if t_s >= 0.0 else 0.0
    else:
        g = 1.0
        g_t = 0.0
    u = g * h
    u_s = g * h_s
    u_t = g_t * h
    # yaw-rate limit: |psi_d_dot| = |psi_d^s| v_s = |kappa| U <= r_max, i.e. U <= r_max |p^s| / |psi^s|
    r_max = params.max_yaw_rate_rps
    ps = sample.d1[2]
    aps = abs(ps)
    if r_max > 0.0 and aps * u > r_max * n:
        u = r_max * n / aps
        aps_s = sample.d2[2] if ps > 0.0 else -sample.d2[2]  # d|psi^s|/ds
        u_s = r_max * (dot / n - n * aps_s / aps) / aps
        u_t = 0.0
    inv = 1.0 / n
    return SpeedAssignment(
        v_s=u * inv,
        v_s_sigma=u_s * inv - u * dot * inv * inv * inv,
        v_s_t=u_t * inv,
        speed_mps=u,
        at_end=False,
    )


def control_law(
    model: Cse1Model,
    eta: Vec3,
    nu: Vec3,
    sample: PathSample,
    speed: SpeedAssignment,
    params: ControllerParams,
    bias: Vec3 | None = None,
) -> ControlOutput:
    """Control law (6.13) with the update law (6.10) and the exact ``alpha1_dot`` (module docstring).

    ``eta = (x, y, psi)`` in NED and ``nu = (u, v, r)`` in BODY (4.3); ``sample`` is
    ``eta_d(s)`` with its s-derivatives at the current ``s``; ``speed`` is ``v_s`` there.
    ``bias`` is the disturbance estimate ``b_hat`` (NED force, N; yaw moment, N m), used only with
    ``params.disturbance_estimate``.
    """
    x, y, psi = eta
    u, v, r = nu
    xs, ys, ps = sample.d1
    xss, yss, pss = sample.d2
    k1x, k1y, k1p = params.k1
    k2x, k2y, k2p = params.k2

    c = math.cos(psi)
    s = math.sin(psi)
    ex = x - sample.north_m
    ey = y - sample.east_m
    ep = angle_diff(psi, sample.heading_rad)
    # z1 = R^T (eta - eta_d), (6.1)
    z1x = c * ex + s * ey
    z1y = -s * ex + c * ey
    z1p = ep
    # rho = R^T eta_d^s, (6.9)
    rx = c * xs + s * ys
    ry = -s * xs + c * ys
    rp = ps

    v_s = speed.v_s
    if speed.at_end:
        omega = 0.0
        sd = 0.0
    else:
        nrm = math.sqrt(xs * xs + ys * ys + ps * ps)
        omega = params.mu * (xs * ex + ys * ey + ps * ep) / nrm if nrm > _MIN_TANGENT else 0.0  # (6.10)
        sd = v_s + omega

    # alpha1 (6.8), z2 (6.1)
    a1x = -k1x * z1x + rx * v_s
    a1y = -k1y * z1y + ry * v_s
    a1p = -k1p * z1p + rp * v_s
    z2x = u - a1x
    z2y = v - a1y
    z2p = r - a1p

    # z1_dot = nu - r S z1 - rho s_dot, with S z1 = (-z1y, z1x, 0)
    z1dx = u + r * z1y - rx * sd
    z1dy = v - r * z1x - ry * sd
    z1dp = r - rp * sd
    # rho_dot = -r S rho + R^T eta_d^ss s_dot
    rdx = r * ry + (c * xss + s * yss) * sd
    rdy = -r * rx + (-s * xss + c * yss) * sd
    rdp = pss * sd
    w = speed.v_s_sigma * sd + speed.v_s_t
    a1dx = -k1x * z1dx + rdx * v_s + rx * w
    a1dy = -k1y * z1dy + rdy * v_s + ry * w
    a1dp = -k1p * z1dp + rdp * v_s + rp * w

    m11 = model.m11
    m22 = model.m22
    m23 = model.m23
    m33 = model.m33
    # C(nu) of (4.7): rows (0, 0, c02), (0, 0, c12), (-c02, -c12, 0)
    c02 = -m23 * r - m22 * v
    c12 = m11 * u
    X = -z1x + c02 * a1p + model.d11 * a1x + m11 * a1dx - k2x * z2x
    Y = -z1y + c12 * a1p + model.d22 * a1y + model.d23 * a1p + m22 * a1dy + m23 * a1dp - k2y * z2y
    N = -z1p - c02 * a1x - c12 * a1y + model.d32 * a1y + model.d33 * a1p + m23 * a1dy + m33 * a1dp - k2p * z2p

    V1 = 0.5 * (z1x * z1x + z1y * z1y + z1p * z1p)
    V2 = V1 + 0.5 * (m11 * z2x * z2x + m22 * z2y * z2y + 2.0 * m23 * z2y * z2p + m33 * z2p * z2p)
    bias_dot = _ZERO_BIAS
    if params.disturbance_estimate:
        bn, be, bp = bias if bias is not None else (0.0, 0.0, 0.0)
        X -= c * bn + s * be  # tau - R^T b_hat
        Y -= -s * bn + c * be
        N -= bp
        gn, ge, gp = params.disturbance_gain
        bias_dot = (gn * (c * z2x - s * z2y), ge * (s * z2x + c * z2y), gp * z2p)  # Gamma R z2
    return ControlOutput(
        (X, Y, N),
        sd,
        (z1x, z1y, z1p),
        (z2x, z2y, z2p),
        omega,
        (a1x, a1y, a1p),
        (a1dx, a1dy, a1dp),
        v_s,
        V1,
        V2,
        bias_dot,
    )


def check_gains(model: Cse1Model, params: ControllerParams) -> None:
    """Raise ``ValueError`` unless ``K2 + sym(D)`` is positive definite (needed for ``V2_dot <= 0``).

    ``sym(D) = (D + D^T)/2`` of (4.8); the CSE1 values make it indefinite on its own.
    """
    k2x, k2y, k2p = params.k2
    a = k2x + model.d11
    b = k2y + model.d22
    d = k2p + model.d33
    off = 0.5 * (model.d23 + model.d32)
    if not (a > 0.0 and b > 0.0 and b * d - off * off > 0.0):
        raise ValueError(
            f"control.k2={params.k2!r}: K2 + sym(D) is not positive definite "
            f"(need (k2_v + {model.d22:g})(k2_r + {model.d33:g}) > {off * off:g})"
        )


def next_bias(bias: Vec3, bias_dot: Vec3, dt_s: float, params: ControllerParams) -> Vec3:
    """``clip(b_hat + b_hat_dot dt, +-disturbance_max)`` (forward Euler, box projection)."""
    ln, le, lp = params.disturbance_max
    n = bias[0] + bias_dot[0] * dt_s
    e = bias[1] + bias_dot[1] * dt_s
    p = bias[2] + bias_dot[2] * dt_s
    return (
        ln if n > ln else (-ln if n < -ln else n),
        le if e > le else (-le if e < -le else e),
        lp if p > lp else (-lp if p < -lp else p),
    )
