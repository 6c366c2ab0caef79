"""Vessel parameters: rigid body and hydrodynamics (Table 7.1) and thrusters (Table 6.1).

The defaults are the CSE1 values as the bundled profile ``guidance_service/vessels/cse1.toml``
holds them (one source of truth: that file; :mod:`guidance_service.params.profile` loads whole
profiles). Table 7.1 is garbled in the thesis' text extraction; the CSE1 values are those of the
MCLab (m = 14.11 kg, I_z = 1.76 kg m^2, ...), as the project's issue 2 states them.
Coefficients follow SNAME notation: ``X_udot`` is the added mass in surge, ``X_u`` the
linear surge damping, and so on; damping coefficients are negative numbers.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Any

from guidance_service.params.schema import ParamError, field_spec

THRUSTER_KINDS = ("vsp", "tunnel", "fixed")


def bundled_profile_data(name: str) -> dict[str, Any]:
    """The parsed TOML of the bundled profile ``guidance_service/vessels/<name>.toml``."""
    ref = resources.files("guidance_service").joinpath("vessels", f"{name}.toml")
    with ref.open("rb") as fh:
        return tomllib.load(fh)


_CSE1 = bundled_profile_data("cse1")
_M = _CSE1["model"]


@dataclass(frozen=True, slots=True)
class VesselParams:
    """Rigid-body and hydrodynamic coefficients of eqs. (4.6)-(4.8), Table 7.1 (defaults: CSE1)."""

    mass_kg: float = field_spec(_M["mass_kg"], lo=0.0, lo_open=True, unit="kg", doc="m")
    inertia_z_kgm2: float = field_spec(_M["inertia_z_kgm2"], lo=0.0, lo_open=True, unit="kg m^2", doc="I_z")
    x_g_m: float = field_spec(_M["x_g_m"], lo=-10.0, hi=10.0, unit="m", doc="x_g, centre of gravity")
    X_udot: float = field_spec(_M["X_udot"], hi=0.0, unit="kg", doc="surge added mass")
    Y_vdot: float = field_spec(_M["Y_vdot"], hi=0.0, unit="kg", doc="sway added mass")
    Y_rdot: float = field_spec(_M["Y_rdot"], unit="kg m", doc="sway-yaw added mass")
    N_vdot: float = field_spec(_M["N_vdot"], unit="kg m", doc="yaw-sway added mass (unused by (4.6))")
    N_rdot: float = field_spec(_M["N_rdot"], hi=0.0, unit="kg m^2", doc="yaw added inertia")
    X_u: float = field_spec(_M["X_u"], hi=0.0, unit="kg/s", doc="linear surge damping")
    Y_v: float = field_spec(_M["Y_v"], hi=0.0, unit="kg/s", doc="linear sway damping")
    Y_r: float = field_spec(_M["Y_r"], unit="kg m/s", doc="sway damping due to yaw rate")
    N_v: float = field_spec(_M["N_v"], unit="kg m/s", doc="yaw damping due to sway")
    N_r: float = field_spec(_M["N_r"], hi=0.0, unit="kg m^2/s", doc="linear yaw damping")


@dataclass(frozen=True, slots=True)
class ThrusterParams:
    """One thruster of Table 6.1.

    ``kind``: ``vsp`` (force in any direction, ``|f| <= max_force_n``), ``tunnel`` (lateral,
    ``|f| <= max_force_n``) or ``fixed`` (a fixed propeller: force along BODY x in
    ``[-max_reverse_force_n, max_force_n]``; ``max_reverse_force_n`` unset = ``max_force_n``).
    """

    name: str = field_spec("vsp1", doc="label")
    kind: str = field_spec("vsp", choices=THRUSTER_KINDS, doc="thruster type")
    x_m: float = field_spec(0.0, lo=-100.0, hi=100.0, unit="m", doc="l_x, BODY x position")
    y_m: float = field_spec(0.0, lo=-100.0, hi=100.0, unit="m", doc="l_y, BODY y position")
    max_force_n: float = field_spec(1.0, lo=0.0, lo_open=True, unit="N", doc="F_max (fixed: forward)")
    max_reverse_force_n: float | None = field_spec(
        None, lo=0.0, unit="N", doc="fixed only: largest astern force (unset = max_force_n; 0 = none)"
    )

    def validate(self) -> None:
        if self.max_reverse_force_n is not None and self.kind != "fixed":
            raise ParamError("max_reverse_force_n", f"only for kind = 'fixed', not {self.kind!r}")

    @property
    def reverse_force_n(self) -> float:
        """The largest force against the positive direction: ``max_force_n`` except for a
        ``fixed`` thruster with ``max_reverse_force_n`` set."""
        return self.max_force_n if self.max_reverse_force_n is None else self.max_reverse_force_n


def _thrusters_from(data: dict[str, Any]) -> tuple[ThrusterParams, ...]:
    return tuple(
        ThrusterParams(
            t["name"], t["kind"], t["x_m"], t["y_m"], t["max_force_n"], t.get("max_reverse_force_n")
        )
        for t in data["thrusters"]
    )


@dataclass(frozen=True, slots=True)
class ThrusterLayout:
    """The thrusters of the vessel (Table 6.1) and the allocator's polygon resolution."""

    thrusters: tuple[ThrusterParams, ...] = field_spec(_thrusters_from(_CSE1["thrusters"]), doc="Table 6.1")
    polygon_sides: int = field_spec(
        _CSE1["thrusters"]["polygon_sides"],
        lo=4,
        hi=128,
        doc="sides of the polygon inscribed in each VSP force circle",
    )

    def validate(self) -> None:
        if not self.thrusters:
            raise ParamError("thrusters", "at least one thruster is required")
        names = [t.name for t in self.thrusters]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParamError("thrusters", f"duplicate thruster name(s): {', '.join(dup)}")


CSE1 = VesselParams()
"""CSE1's coefficients: the ``[model]`` table of ``vessels/cse1.toml``."""
CSE1_THRUSTERS = ThrusterLayout()
"""CSE1's thrusters: the ``[thrusters]`` table of ``vessels/cse1.toml``."""
