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
    initial_speed_mps = 0.0       # optional: surge speed at t = 0 (0 = at rest)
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
    [environment]                 # optional: current and wind (guidance_service.models.environment)
    current_mps = [0.05, 0.0]     # north, east
    wind_speed_mps = 2.0
    wind_from_deg = 270.0         # where the wind comes from, clockwise from north
    gust_std_mps = 0.5
    seed = 1
    [plant]                       # optional: simulated plant unlike the design model
    mismatch = 0.2                # each mass, added-mass, damping term x U[1-F, 1+F]
    seed = 1

Open water (``docs/open_water.md``)::

    [workspace]
    mode = "follow"               # a grid per planning step around own ship and the target
    [origin]                      # geodetic origin of the local NED frame (WGS-84)
    latitude_deg = 63.44
    longitude_deg = 10.40
    [own]
    start_deg = [63.44, 10.40]    # latitude, longitude: instead of start_m
    target_deg = [63.458, 10.40]  # instead of target_m
    [[obstacles]]
    position_deg = [63.45, 10.41] # instead of position_m
    [guidance]                    # optional overrides of GuidanceParams (not method, speed, nf, sf)
    risk_margin_m = 30.0
    [guidance.encounter]
    assessment_range_m = 1500.0
    [evaluation]
    profile = "small_craft"       # basin (default), small_craft or ship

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

from guidance_service.evaluation.params import EvaluationSpec
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned, ned_to_geodetic
from guidance_service.models.environment import EnvironmentParams
from guidance_service.models.mismatch import MAX_FRACTION
from guidance_service.params.load import read_toml
from guidance_service.params.profile import VesselConfig, is_path
from guidance_service.params.schema import ParamError, field_spec, from_mapping
from guidance_service.planners import registry
from guidance_service.world import Obstacle, Workspace
from guidance_service.world.placement import follow_cell_m, follow_margin_m, follow_workspace


@dataclass(frozen=True, slots=True)
class OwnSpec:
    """Own ship's start, target, desired path speed and surge speed at t = 0.

    ``initial_speed_mps`` 0 starts at rest (the thesis' basin runs); the DNV encounter set and
    the random set start own ship underway at its service speed (``speed_mps``), on its heading
    (and without the controller's start ramp, ``ControllerParams.start_ramp_s``).
    """

    start_m: tuple[float, float] = field_spec((8.0, 0.0), length=2, unit="m", doc="north, east")
    heading_deg: float = field_spec(180.0, lo=-360.0, hi=360.0, unit="deg", doc="clockwise from north")
    target_m: tuple[float, float] = field_spec((-8.0, 0.0), length=2, unit="m", doc="north, east")
    speed_mps: float = field_spec(0.2, lo=0.0, hi=5.0, lo_open=True, unit="m/s", doc="path speed")
    initial_speed_mps: float = field_spec(
        0.0, lo=0.0, hi=5.0, unit="m/s", doc="surge speed u at t = 0 (0 = at rest)"
    )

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
class PlantSpec:
    """``[plant]``: how the simulated plant differs from the controller's model."""

    mismatch: float = field_spec(
        0.0,
        lo=0.0,
        hi=MAX_FRACTION,
        doc="F: each mass, added-mass and damping coefficient times a seeded factor in [1-F, 1+F]",
    )
    seed: int = field_spec(0, lo=0, hi=2**63 - 1, doc="seed of the mismatch factors")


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
    environment: EnvironmentParams | None = None
    """``[environment]``, None when the file has none (still water, no wind)."""
    plant: PlantSpec = field(default_factory=PlantSpec)
    origin: GeodeticOrigin | None = None
    """``[origin]``: the geodetic origin of the local frame (``*_deg`` keys), or none."""
    guidance: Mapping[str, Any] = field(default_factory=dict)
    """The raw ``[guidance]`` overrides of :class:`~guidance_service.guidance.stepwise.GuidanceParams`."""
    evaluation: EvaluationSpec = field(default_factory=EvaluationSpec)

    @property
    def vessel_profile(self) -> str:
        """The profile the scenario sails: its ``[vessel] profile``, else ``cse1``."""
        return self.vessel.profile if self.vessel is not None else VesselConfig().profile

    def obstacles_at(self, t_s: float) -> tuple[Obstacle, ...]:
        """All obstacles at time ``t_s`` (constant-velocity motion from t = 0)."""
        return tuple(o.to_obstacle().predicted(t_s) for o in self.obstacles)


_TOP_KEYS = {
    "name", "description", "duration_s", "workspace", "own", "obstacles", "planner", "origin",
    "guidance", "evaluation", "environment", "plant", "vessel",
}  # fmt: skip
#: ``[guidance]`` keys a scenario may not set (the method is chosen per run, the speed is
#: ``own.speed_mps``, the planner tables are ``[planner.*]``)
_GUIDANCE_RESERVED = ("method", "speed_mps", "nf", "sf")
#: ``*_deg`` key -> the ``*_m`` key it replaces, per table
_GEODETIC_KEYS = {
    "own": {"start_deg": "start_m", "target_deg": "target_m"},
    "obstacles": {"position_deg": "position_m"},
}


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
    origin = _origin(data)
    data = geodetic_to_local(data, origin)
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
    obstacles = tuple(from_mapping(ObstacleSpec, o, f"obstacles[{i}]") for i, o in enumerate(raw_obs))
    ids = [o.id for o in obstacles]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise ParamError("obstacles", f"duplicate obstacle id(s): {', '.join(sorted(dup))}")
    planner = data.get("planner", {})
    validate_planner_overrides(planner)
    env = data.get("environment")
    environment = None if env is None else from_mapping(EnvironmentParams, env, "environment")
    plant = from_mapping(PlantSpec, data.get("plant", {}), "plant")
    guidance = data.get("guidance", {})
    validate_guidance_overrides(guidance)
    if workspace.follows:
        _check_follow(workspace, own, planner, guidance)
    else:
        for key, pt in (("own.start_m", own.start_m), ("own.target_m", own.target_m)):
            if not workspace.contains(*pt):
                raise ParamError(key, f"{list(pt)} lies outside the workspace")
    evaluation = from_mapping(EvaluationSpec, data.get("evaluation", {}), "evaluation")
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
        environment=environment,
        plant=plant,
        origin=origin,
        guidance=_plain(guidance),
        evaluation=evaluation,
    )


def _plain(table: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_plain(v) if isinstance(v, Mapping) else v) for k, v in table.items()}


def validate_guidance_overrides(guidance: Any) -> None:
    """Check ``[guidance]`` against :class:`~guidance_service.guidance.stepwise.GuidanceParams`
    (the keys of :data:`_GUIDANCE_RESERVED` are refused: they have their own place)."""
    from guidance_service.guidance.stepwise import GuidanceParams

    if not isinstance(guidance, Mapping):
        raise ParamError("guidance", "expected a table")
    for key in guidance:
        if key in _GUIDANCE_RESERVED:
            where = (
                "own.speed_mps"
                if key == "speed_mps"
                else "--method"
                if key == "method"
                else f"[planner.{key}]"
            )
            raise ParamError(f"guidance.{key}", f"not settable here: use {where}")
    from_mapping(GuidanceParams, guidance, "guidance")


def _origin(data: Mapping[str, Any]) -> GeodeticOrigin | None:
    raw = data.get("origin")
    if raw is None:
        return None
    return from_mapping(GeodeticOrigin, raw, "origin")


def geodetic_to_local(data: Mapping[str, Any], origin: GeodeticOrigin | None) -> dict[str, Any]:
    """``data`` with the ``*_deg`` keys (``[latitude, longitude]``) of ``[own]`` and
    ``[[obstacles]]`` replaced by their ``*_m`` (north, east) through ``origin`` (the tangent plane
    of :mod:`guidance_service.geodesy`). ``ParamError`` for ``*_deg`` without ``[origin]``, for both
    keys of a pair, and for a latitude/longitude out of range."""
    out = dict(data)
    own = data.get("own")
    if isinstance(own, Mapping):
        out["own"] = _local_table(own, _GEODETIC_KEYS["own"], origin, "own")
    obs = data.get("obstacles")
    if not isinstance(obs, list):
        if obs is not None:
            raise ParamError("obstacles", "expected an array of tables ([[obstacles]])")
        return out
    out["obstacles"] = [
        _local_table(o, _GEODETIC_KEYS["obstacles"], origin, f"obstacles[{i}]")
        if isinstance(o, Mapping)
        else o
        for i, o in enumerate(obs)
    ]
    return out


def _local_table(
    table: Mapping[str, Any], keys: Mapping[str, str], origin: GeodeticOrigin | None, prefix: str
) -> dict[str, Any]:
    out = dict(table)
    for deg_key, m_key in keys.items():
        if deg_key not in table:
            continue
        key = f"{prefix}.{deg_key}"
        if origin is None:
            raise ParamError(key, "latitude/longitude need an [origin] table")
        if m_key in table:
            raise ParamError(key, f"give either {deg_key} or {m_key}, not both")
        lat, lon = _lat_lon(key, table[deg_key])
        out[m_key] = list(geodetic_to_ned(origin, lat, lon))
        del out[deg_key]
    return out


def _lat_lon(key: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ParamError(key, f"expected [latitude_deg, longitude_deg], got {value!r}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ParamError(key, f"expected two finite numbers, got {value!r}")
    lat, lon = float(value[0]), float(value[1])
    if not -90.0 <= lat <= 90.0:
        raise ParamError(key, f"latitude {lat} out of range [-90, 90]")
    if not -180.0 <= lon <= 180.0:
        raise ParamError(key, f"longitude {lon} out of range [-180, 180]")
    return lat, lon


def local_to_geodetic(origin: GeodeticOrigin, point_m: tuple[float, float]) -> list[float]:
    """``[latitude_deg, longitude_deg]`` of a local point (the inverse of the ``*_deg`` keys)."""
    return list(ned_to_geodetic(origin, point_m[0], point_m[1]))


def _check_follow(
    workspace: Workspace, own: OwnSpec, planner: Mapping[str, Any], guidance: Mapping[str, Any]
) -> None:
    """A following workspace can be placed from the start to the target within the cell bound
    (with the finest grid any planner's ``n_r`` gives); ``planner`` and ``guidance`` validated."""
    from guidance_service.guidance.stepwise import GuidanceParams

    g = from_mapping(GuidanceParams, guidance, "guidance")
    rings = [
        from_mapping(cls, planner.get(name, {}), f"planner.{name}").n_r
        for name, cls in registry.params_types().items()
        if hasattr(cls, "n_r")
    ]
    n_r = max(rings, default=1)
    rng = g.encounter.assessment_range_m
    try:
        d = follow_cell_m(workspace.follow, own.speed_mps, n_r)
        margin = follow_margin_m(workspace.follow, d, n_r, rng)
        follow_workspace(own.start_m, own.start_m, own.target_m, d, margin)
    except ValueError as exc:
        raise ParamError("workspace.follow", str(exc)) from None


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
