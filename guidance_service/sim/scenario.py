"""Scenario files: the TOML that ``guidance-sim run`` and ``sil-vessel --scenario`` read.

::

    name = "head-on"
    description = "..."          # optional
    duration_s = 150.0
    [workspace]                   # Table 7.2 (see guidance_service.world.Workspace)
    size_m = [20.0, 20.0]
    cells = [100, 100]
    [own]
    start_m = [8.0, 0.0]          # north, east
    heading_deg = 180.0           # clockwise from north
    target_m = [-8.0, 0.0]
    speed_mps = 0.2               # optional: default the profile's service speed
    [[obstacles]]
    id = "ts1"
    position_m = [-2.0, 0.3]
    velocity_mps = [0.1, 0.0]     # north, east
    radius_m = 1.5
    [vessel]                      # optional: the vessel profile (docs/vessels.md); default cse1
    profile = "otter"             # a bundled name or a path (relative: to the scenario file)
    [planner.nf]                  # optional overrides of Table 7.3
    kappa = 1.6
    [planner.sf]                  # optional overrides of Table 7.4
    vortex = [0.1]

Unknown keys and bad values raise :class:`~guidance_service.params.ParamError` naming the key.
The planner tables are validated against the parameter classes of the registered planners
(:func:`guidance_service.planners.registry.params_types`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from guidance_service.params.load import read_toml
from guidance_service.params.profile import VesselConfig, is_path
from guidance_service.params.schema import ParamError, field_spec, from_mapping
from guidance_service.planners import registry
from guidance_service.world import Obstacle, Workspace


@dataclass(frozen=True, slots=True)
class OwnSpec:
    """Own ship's start, target and desired path speed."""

    start_m: tuple[float, float] = field_spec((8.0, 0.0), length=2, unit="m", doc="north, east")
    heading_deg: float = field_spec(180.0, lo=-360.0, hi=360.0, unit="deg", doc="clockwise from north")
    target_m: tuple[float, float] = field_spec((-8.0, 0.0), length=2, unit="m", doc="north, east")
    speed_mps: float = field_spec(0.2, lo=0.0, hi=5.0, lo_open=True, unit="m/s", doc="path speed")

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_deg)


@dataclass(frozen=True, slots=True)
class ObstacleSpec:
    """One obstacle of the scenario, moving at constant velocity."""

    id: str = field_spec("ts", doc="track id")
    position_m: tuple[float, float] = field_spec((0.0, 0.0), length=2, unit="m", doc="north, east at t=0")
    velocity_mps: tuple[float, float] = field_spec(
        (0.0, 0.0), lo=-20.0, hi=20.0, length=2, unit="m/s", doc="north, east"
    )
    radius_m: float = field_spec(1.5, lo=0.0, hi=1000.0, unit="m", doc="r_i, keep-out radius")

    def to_obstacle(self) -> Obstacle:
        return Obstacle(
            self.id,
            self.position_m[0],
            self.position_m[1],
            self.velocity_mps[0],
            self.velocity_mps[1],
            self.radius_m,
        )


@dataclass(frozen=True, slots=True)
class Scenario:
    """A validated scenario. ``planner`` holds the raw ``[planner.nf]``/``[planner.sf]`` tables;
    ``vessel`` is None without a ``[vessel]`` table (the caller's vessel, CSE1 by default)."""

    name: str
    duration_s: float
    workspace: Workspace
    own: OwnSpec
    obstacles: tuple[ObstacleSpec, ...]
    planner: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    vessel: VesselConfig | None = None

    @property
    def vessel_profile(self) -> str:
        """The profile the scenario sails: its ``[vessel] profile``, else ``cse1``."""
        return self.vessel.profile if self.vessel is not None else VesselConfig().profile

    def obstacles_at(self, t_s: float) -> tuple[Obstacle, ...]:
        """All obstacles at time ``t_s`` (constant-velocity motion from t = 0)."""
        return tuple(o.to_obstacle().predicted(t_s) for o in self.obstacles)


_TOP_KEYS = {"name", "description", "duration_s", "workspace", "own", "obstacles", "planner", "vessel"}


def validate_planner_overrides(planner: Mapping[str, Any]) -> None:
    """Check ``[planner.*]`` tables against the planners' parameter classes."""
    if not isinstance(planner, Mapping):
        raise ParamError("planner", "expected a table")
    types = registry.params_types()
    for name, table in planner.items():
        cls = types.get(name)
        if cls is None:
            raise ParamError(f"planner.{name}", f"unknown planner (allowed: {', '.join(types)})")
        from_mapping(cls, table, f"planner.{name}")


def scenario_from_mapping(data: Mapping[str, Any], source: str = "") -> Scenario:
    """Validate a parsed scenario mapping."""
    for key in data:
        if key not in _TOP_KEYS:
            raise ParamError(str(key), f"unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name", Path(source).stem if source else "scenario")
    if not isinstance(name, str) or not name:
        raise ParamError("name", f"expected a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ParamError("description", "expected a string")
    duration = data.get("duration_s", 150.0)
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not 0 < duration <= 1e6:
        raise ParamError("duration_s", f"must be in (0, 1e6] seconds, got {duration!r}")
    workspace = from_mapping(Workspace, data.get("workspace", {}), "workspace")
    vessel = None
    if "vessel" in data:
        vessel = from_mapping(VesselConfig, data["vessel"], "vessel")
        if is_path(vessel.profile) and source and not Path(vessel.profile).is_absolute():
            vessel = VesselConfig(str(Path(source).parent / vessel.profile))
        profile = vessel.load()  # errors name vessel.profile
    own_data = dict(data.get("own", {})) if isinstance(data.get("own", {}), Mapping) else data.get("own")
    if vessel is not None and isinstance(own_data, dict) and "speed_mps" not in own_data:
        own_data["speed_mps"] = profile.service_speed_mps
    own = from_mapping(OwnSpec, own_data if own_data is not None else {}, "own")
    raw_obs = data.get("obstacles", [])
    if not isinstance(raw_obs, list):
        raise ParamError("obstacles", "expected an array of tables ([[obstacles]])")
    obstacles = tuple(from_mapping(ObstacleSpec, o, f"obstacles[{i}]") for i, o in enumerate(raw_obs))
    ids = [o.id for o in obstacles]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise ParamError("obstacles", f"duplicate obstacle id(s): {', '.join(sorted(dup))}")
    for key, pt in (("own.start_m", own.start_m), ("own.target_m", own.target_m)):
        if not workspace.contains(*pt):
            raise ParamError(key, f"{list(pt)} lies outside the workspace")
    planner = data.get("planner", {})
    validate_planner_overrides(planner)
    return Scenario(
        name=name,
        duration_s=float(duration),
        workspace=workspace,
        own=own,
        obstacles=obstacles,
        planner={k: dict(v) for k, v in planner.items()},
        description=description,
        source=source,
        vessel=vessel,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file, or a bundled one named ``bundled:SET/NAME.toml``
    (:mod:`guidance_service.sim.bundled`; its source is that name)."""
    from guidance_service.sim import bundled

    if bundled.is_bundled(path):
        try:
            file = bundled.bundled_path(str(path))
        except ValueError as exc:
            raise ParamError(str(path), str(exc)) from None
        return scenario_from_mapping(read_toml(file), str(path))
    return scenario_from_mapping(read_toml(path), str(path))
