"""Parameters of the backstepping maneuvering controller (thesis section 6.1).

The thesis gives no numeric gains; the defaults below were chosen by closed-loop simulation of
CSE1 (m = 14.11 kg, VSPs 1.03 N each, bow tunnel 2.629 N) on the default zig-zag path at
0.2 m/s (see ``guidance_service.control.backstepping`` for the design and the final report
of the control work for the numbers):

* ``k2`` sets the velocity loop ``M z2_dot = -z1 - (K2 + C + D) z2`` (6.13). With the
  Table 7.1 damping the symmetric part of D is indefinite (``Y_r = -7.25``, ``N_v = 0``), so
  ``V2_dot <= 0`` needs ``K2 + sym(D) > 0``, i.e. ``(k2_v + 1.33)(k2_r + 1.9) > 3.625**2``;
  :meth:`ControllerParams.validate` does not know D;
  :func:`guidance_service.control.backstepping.check_gains` checks it against a model.
* ``k1`` (position loop, 1/s) is a few times slower than the velocity loop ``(K2 + D) M^-1``
  (about 1.9, 1.9 and 5 1/s in surge, sway and yaw for the defaults), so a 0.5 m / 20 deg start
  offset is removed in about 7 s while the commanded forces stay mostly within reach.
* ``k2``: on paths with corners the vessel cannot take at 0.2 m/s the allocator saturates; a
  stiffer velocity loop then keeps the tracking error smallest. In a sweep over K2 = s (10, 15, 4)
  for s = 0.5..5 on the default zig-zag, a +-1 m zig-zag and two random 1 m-leg stepwise paths,
  the error fell monotonically with s (rms on the 1 m-leg paths 0.08 -> 0.02 m); s = 3 is
  taken, which keeps the yaw loop (12 + 1.9)/2.76 = 5 1/s well inside a 10 Hz control rate
  (checked: same errors at dt = 0.1 s).
* ``max_yaw_rate_rps = 0.25``: the path speed is lowered where the path is too curved for the
  desired heading ``psi_d`` to turn faster than this (not in the thesis, whose ``v_s`` is
  constant; ``0`` restores it). A steady turn at ``r = 0.25 rad/s`` and 0.2 m/s needs a sway
  force ``m11 u r - Y_r r`` of about 2.6 N, inside the thrusters' 4.5 N. The stepwise paths
  of the planners (legs of ~1 m) have corners of curvature 5-30 1/m; without the limit the
  vessel fell far behind the path in 9 of the 24 scenario runs (rms tracking error 1-19 m),
  with 0.25 all 24 arrived and 21 had an rms error below 0.13 m (0.15: slower, 3 runs out of
  time; 0.3 and 0.4: larger errors).
* ``mu``: 0.5, 1 and 2 gave tracking errors within about 15 % of each other, none uniformly
  better; 0.5 is taken.
"""

from __future__ import annotations

from dataclasses import dataclass

from guidance_service.params.schema import ParamError, field_spec


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Gains of eqs. (6.8), (6.10), (6.13) and the speed assignment ``v_s`` of (3.4)."""

    k1: tuple[float, float, float] = field_spec(
        (0.5, 0.5, 0.8),
        lo=0.0,
        lo_open=True,
        hi=100.0,
        length=3,
        unit="1/s",
        doc="K1 = diag(k_x, k_y, k_psi) of (6.8): pose error -> velocity command",
    )
    k2: tuple[float, float, float] = field_spec(
        (30.0, 45.0, 12.0),
        lo=0.0,
        lo_open=True,
        hi=1000.0,
        length=3,
        unit="kg/s, kg/s, kg m^2/s",
        doc="K2 = diag of (6.13): velocity error -> force",
    )
    mu: float = field_spec(
        0.5,
        lo=0.0,
        hi=100.0,
        unit="1/(m s)",
        doc="unit-tangent gradient update-law gain of (6.10); 0 gives s_dot = v_s",
    )
    speed_mps: float = field_spec(
        0.2, lo=0.0, lo_open=True, hi=5.0, unit="m/s", doc="desired path speed U: v_s = U / |p_d^s(s)|"
    )
    end_ramp_m: float = field_spec(
        0.5,
        lo=0.0,
        hi=100.0,
        unit="m",
        doc="over the last end_ramp_m of the path the speed falls linearly to end_speed_mps",
    )
    end_speed_mps: float = field_spec(
        0.02,
        lo=0.0,
        lo_open=True,
        hi=5.0,
        unit="m/s",
        doc="path speed at the end of the path (then s stops at its end and the vessel holds the pose)",
    )
    start_ramp_s: float = field_spec(
        5.0,
        lo=0.0,
        hi=1000.0,
        unit="s",
        doc="the speed rises linearly from 0 to U over the first start_ramp_s seconds (0: no ramp)",
    )

    max_yaw_rate_rps: float = field_spec(
        0.25,
        lo=0.0,
        hi=10.0,
        unit="rad/s",
        doc="path speed limited to max_yaw_rate_rps / |curvature| so psi_d turns no faster (0: off)",
    )

    disturbance_estimate: bool = field_spec(
        False,
        doc="estimate a constant NED disturbance force and cancel it (integral action, docs/environment.md)",
    )
    disturbance_gain: tuple[float, float, float] = field_spec(
        (3.0, 5.0, 1.5),
        lo=0.0,
        lo_open=True,
        hi=1000.0,
        length=3,
        unit="kg/s^2, kg/s^2, kg m^2/s^2",
        doc="Gamma of b_hat_dot = Gamma R z2 (north, east, yaw): 10-20 s to settle with the defaults",
    )
    disturbance_max: tuple[float, float, float] = field_spec(
        (2.0, 2.0, 1.0),
        lo=0.0,
        lo_open=True,
        hi=1e4,
        length=3,
        unit="N, N, N m",
        doc="box the estimate b_hat is kept in (north force, east force, yaw moment)",
    )

    def validate(self) -> None:
        if self.end_speed_mps > self.speed_mps:
            raise ParamError(
                "end_speed_mps", f"must be <= speed_mps ({self.speed_mps}), got {self.end_speed_mps}"
            )


DEFAULT_CONTROLLER = ControllerParams()
