"""CSE1 vessel parameters: rigid body and hydrodynamics (Table 7.1) and thrusters (Table 6.1).

Table 7.1 is garbled in the thesis' text extraction; the values here are the CSE1 values of
the MCLab (m = 14.11 kg, I_z = 1.76 kg m^2, ...), as the project's issue 2 states them.
Coefficients follow SNAME notation: ``X_udot`` is the added mass in surge, ``X_u`` the
linear surge damping, and so on; damping coefficients are negative numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from guidance_service.params.schema import ParamError, field_spec


@dataclass(frozen=True, slots=True)
class VesselParams:
    """Rigid-body and hydrodynamic coefficients of eqs. (4.6)-(4.8), Table 7.1."""

    mass_kg: float = field_spec(14.11, lo=0.0, lo_open=True, unit="kg", doc="m")
    inertia_z_kgm2: float = field_spec(1.76, lo=0.0, lo_open=True, unit="kg m^2", doc="I_z")
    x_g_m: float = field_spec(0.0375, lo=-10.0, hi=10.0, unit="m", doc="x_g, centre of gravity")
    X_udot: float = field_spec(-2.0, hi=0.0, unit="kg", doc="surge added mass")
    Y_vdot: float = field_spec(-10.0, hi=0.0, unit="kg", doc="sway added mass")
    Y_rdot: float = field_spec(0.0, unit="kg m", doc="sway-yaw added mass")
    N_vdot: float = field_spec(0.0, unit="kg m", doc="yaw-sway added mass (unused by (4.6))")
    N_rdot: float = field_spec(-1.0, hi=0.0, unit="kg m^2", doc="yaw added inertia")
    X_u: float = field_spec(-0.6555, hi=0.0, unit="kg/s", doc="linear surge damping")
    Y_v: float = field_spec(-1.33, hi=0.0, unit="kg/s", doc="linear sway damping")
    Y_r: float = field_spec(-7.25, unit="kg m/s", doc="sway damping due to yaw rate")
    N_v: float = field_spec(0.0, unit="kg m/s", doc="yaw damping due to sway")
    N_r: float = field_spec(-1.9, hi=0.0, unit="kg m^2/s", doc="linear yaw damping")
    # wind load (guidance_service.models.environment.wind_load); CSE1-sized estimates, not measured:
    # length 1.255 m, beam 0.29 m, about 0.1 m freeboard plus the low deckhouse (docs/environment.md)
    length_oa_m: float = field_spec(
        1.255, lo=0.0, lo_open=True, hi=1000.0, unit="m", doc="L_oa, wind moment arm"
    )
    wind_area_frontal_m2: float = field_spec(
        0.04, lo=0.0, hi=1e5, unit="m^2", doc="A_Fw, frontal projected area above the waterline"
    )
    wind_area_lateral_m2: float = field_spec(
        0.15, lo=0.0, hi=1e6, unit="m^2", doc="A_Lw, lateral projected area above the waterline"
    )
    wind_cx: float = field_spec(
        0.7, lo=0.0, hi=2.0, doc="c_x of C_X = -c_x cos(gamma_rw), Fossen (2021) 10.1"
    )
    wind_cy: float = field_spec(0.8, lo=0.0, hi=2.0, doc="c_y of C_Y = c_y sin(gamma_rw)")
    wind_cn: float = field_spec(0.1, lo=0.0, hi=1.0, doc="c_n of C_N = c_n sin(2 gamma_rw)")


@dataclass(frozen=True, slots=True)
class ThrusterParams:
    """One thruster of Table 6.1. ``kind`` is ``vsp`` (any angle) or ``tunnel`` (lateral)."""

    name: str = field_spec("vsp1", doc="label")
    kind: str = field_spec("vsp", choices=("vsp", "tunnel"), doc="thruster type")
    x_m: float = field_spec(0.0, lo=-100.0, hi=100.0, unit="m", doc="l_x, BODY x position")
    y_m: float = field_spec(0.0, lo=-100.0, hi=100.0, unit="m", doc="l_y, BODY y position")
    max_force_n: float = field_spec(1.0, lo=0.0, lo_open=True, unit="N", doc="F_max")


def _cse1_thrusters() -> tuple[ThrusterParams, ...]:
    return (
        ThrusterParams("vsp_port", "vsp", -0.4574, -0.055, 1.03),
        ThrusterParams("vsp_starboard", "vsp", -0.4574, 0.055, 1.03),
        ThrusterParams("bow_tunnel", "tunnel", 0.3875, 0.0, 2.629),
    )


@dataclass(frozen=True, slots=True)
class ThrusterLayout:
    """The thrusters of the vessel (Table 6.1) and the allocator's polygon resolution."""

    thrusters: tuple[ThrusterParams, ...] = field_spec(_cse1_thrusters(), doc="Table 6.1")
    polygon_sides: int = field_spec(
        16, lo=4, hi=128, doc="sides of the polygon inscribed in each VSP force circle"
    )

    def validate(self) -> None:
        if not self.thrusters:
            raise ParamError("thrusters", "at least one thruster is required")


CSE1 = VesselParams()
CSE1_THRUSTERS = ThrusterLayout()
