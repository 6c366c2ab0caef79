"""Vessel profiles: everything vessel-specific in one TOML file (``docs/vessels.md``).

A profile names the 3-DOF model coefficients of (4.6)-(4.8) (``[model]``, :class:`VesselParams`),
the thrusters (``[thrusters]``, :class:`ThrusterLayout`), the main dimensions, the speeds, which
degrees of freedom are actuated and the turning ability. ``load_profile("otter")`` reads the
bundled ``guidance_service/vessels/otter.toml``; a name with a ``/`` or ending in ``.toml`` is a
path, so a new vessel is a new file and no code. Errors are :class:`ParamError` naming the key
(``otter.toml: model.X_u: must be <= 0.0, got 1.0``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from guidance_service.params.load import read_toml
from guidance_service.params.schema import ParamError, field_spec, from_mapping
from guidance_service.params.vessel import ThrusterLayout, VesselParams, bundled_profile_data

ACTUATIONS = ("full", "underactuated")
DEFAULT_PROFILE = "cse1"
#: keys every profile file must set (no silent CSE1 default for another hull)
REQUIRED_KEYS = (
    "name", "length_m", "beam_m", "actuation", "service_speed_mps", "max_speed_mps", "max_yaw_rate_rps",
    "model", "thrusters",
)  # fmt: skip

_D = bundled_profile_data(DEFAULT_PROFILE)


@dataclass(frozen=True, slots=True)
class VesselProfile:
    """One vessel (see the module docstring). Defaults: CSE1 (``vessels/cse1.toml``)."""

    name: str = field_spec(_D["name"], doc="profile name (logs, reports)")
    description: str = field_spec(_D["description"], doc="one line")
    length_m: float = field_spec(
        _D["length_m"], lo=0.0, lo_open=True, hi=500.0, unit="m", doc="length overall"
    )
    beam_m: float = field_spec(_D["beam_m"], lo=0.0, lo_open=True, hi=100.0, unit="m", doc="beam")
    actuation: str = field_spec(
        _D["actuation"],
        choices=ACTUATIONS,
        doc="full: X, Y, N actuated; underactuated: X and N only (no sway force)",
    )
    service_speed_mps: float = field_spec(
        _D["service_speed_mps"],
        lo=0.0,
        lo_open=True,
        hi=30.0,
        unit="m/s",
        doc="path speed used when a config sets none",
    )
    max_speed_mps: float = field_spec(
        _D["max_speed_mps"], lo=0.0, lo_open=True, hi=30.0, unit="m/s", doc="maximum speed"
    )
    max_yaw_rate_rps: float = field_spec(
        _D["max_yaw_rate_rps"],
        lo=0.0,
        lo_open=True,
        hi=10.0,
        unit="rad/s",
        doc="turning ability: largest commanded yaw rate",
    )
    model: VesselParams = field_spec(VesselParams(), doc="coefficients of (4.6)-(4.8)")
    thrusters: ThrusterLayout = field_spec(ThrusterLayout(), doc="thrusters (Table 6.1 form)")

    @property
    def fully_actuated(self) -> bool:
        """Surge, sway and yaw are all actuated."""
        return self.actuation == "full"

    @property
    def min_turning_radius_m(self) -> float:
        """``U / r_max`` at the service speed [m]: the tightest path curvature is its inverse."""
        return self.service_speed_mps / self.max_yaw_rate_rps

    def validate(self) -> None:
        if self.service_speed_mps > self.max_speed_mps:
            raise ParamError(
                "service_speed_mps",
                f"must be <= max_speed_mps ({self.max_speed_mps:g}), got {self.service_speed_mps:g}",
            )
        kinds = {t.kind for t in self.thrusters.thrusters}
        if self.actuation == "full" and kinds <= {"fixed"}:
            raise ParamError("actuation", "'full' needs a thruster with a sway force (vsp or tunnel)")
        if self.actuation == "underactuated" and kinds - {"fixed"}:
            raise ParamError("actuation", "'underactuated' takes fixed thrusters only (no sway force)")
        m = self.model
        m22 = m.mass_kg - m.Y_vdot
        m23 = m.mass_kg * m.x_g_m - m.Y_rdot
        m33 = m.inertia_z_kgm2 - m.N_rdot
        if not m22 * m33 - m23 * m23 > 0.0 or not math.isfinite(m22 * m33):
            raise ParamError("model", "mass matrix (4.6) is not positive definite")


def bundled_profiles() -> tuple[str, ...]:
    """Names of the profiles shipped in ``guidance_service/vessels/``."""
    root = resources.files("guidance_service").joinpath("vessels")
    return tuple(sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml")))


def is_path(name_or_path: str) -> bool:
    """A profile reference is a path when it contains a ``/`` or ends in ``.toml``."""
    return "/" in name_or_path or name_or_path.endswith(".toml")


def profile_from_mapping(data: Mapping[str, Any], source: str = "") -> VesselProfile:
    """Validate a parsed profile; errors name ``source: key``. Every key of :data:`REQUIRED_KEYS`,
    every coefficient of ``[model]`` and ``thrusters.thrusters`` must be given."""
    try:
        if not isinstance(data, Mapping):
            raise ParamError("", "expected a table")
        for key in REQUIRED_KEYS:
            if key not in data:
                raise ParamError(key, "missing (every profile sets it: docs/vessels.md)")
        model = data["model"]
        if isinstance(model, Mapping):
            for f in fields(VesselParams):
                if f.name not in model:
                    raise ParamError(f"model.{f.name}", "missing (every profile sets it)")
        thrusters = data["thrusters"]
        if isinstance(thrusters, Mapping) and "thrusters" not in thrusters:
            raise ParamError("thrusters.thrusters", "missing: at least one [[thrusters.thrusters]]")
        return from_mapping(VesselProfile, data)
    except ParamError as exc:
        if not source:
            raise
        raise ParamError(f"{source}: {exc.key}" if exc.key else source, str(exc).split(": ", 1)[-1]) from None


def load_profile(name_or_path: str | Path = DEFAULT_PROFILE) -> VesselProfile:
    """The profile of a bundled name (``cse1``, ``otter``) or a TOML file path."""
    ref = str(name_or_path)
    if isinstance(name_or_path, Path) or is_path(ref):
        return profile_from_mapping(read_toml(ref), ref)
    names = bundled_profiles()
    if ref not in names:
        raise ParamError(
            "", f"unknown vessel profile {ref!r} (bundled: {', '.join(names)}; or a path to a .toml)"
        )
    return profile_from_mapping(bundled_profile_data(ref), f"{ref}.toml")


@dataclass(frozen=True, slots=True)
class VesselConfig:
    """``[vessel]`` of the guidance-service and sil-vessel configs and of scenario files."""

    profile: str = field_spec(
        DEFAULT_PROFILE, doc="vessel profile: a bundled name (cse1, otter) or a path to a profile TOML"
    )

    def validate(self) -> None:
        if not self.profile:
            raise ParamError("profile", "must not be empty")

    def load(self) -> VesselProfile:
        """The profile this table names; errors name ``vessel.profile``."""
        try:
            return load_profile(self.profile)
        except ParamError as exc:
            raise ParamError("vessel.profile", str(exc)) from None
