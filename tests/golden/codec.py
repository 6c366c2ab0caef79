"""JSON form of one planner call of the golden corpus (:mod:`tests.golden.record`) and back.

Floats are written by ``json`` as their shortest repr, which reads back to the same float64, so a
decoded :class:`PlannerInput` is bit-identical to the recorded one. Obstacles are stored as the
``(N, 5)`` columns of :class:`ObstacleArrays` (the form the guidance passes); parameter objects
once per distinct value in a per-file table.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.params.schema import from_mapping, to_mapping
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant
from guidance_service.planners.navigation_function import NavigationFunctionParams
from guidance_service.planners.stream_function import StreamFunctionParams
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays

PARAMS = {"nf": NavigationFunctionParams, "sf": StreamFunctionParams}


def _encounter(e: Encounter) -> list[Any]:
    return [getattr(e, f.name) for f in dataclasses.fields(Encounter)]


def _decode_encounter(row: list[Any]) -> Encounter:
    names = [f.name for f in dataclasses.fields(Encounter)]
    kw = dict(zip(names, row, strict=True))
    kw["situation"] = Situation(kw["situation"])
    kw["role"] = Role(kw["role"])
    kw["side"] = Side(kw["side"])
    return Encounter(**kw)


def encode_call(
    planner: str,
    inp: PlannerInput,
    params: Any,
    variant: Variant,
    result: PlannerStep,
    params_table: list[dict],
    params_index: dict[str, int],
) -> dict[str, Any]:
    """One call as a JSON-ready dict; ``params`` goes into ``params_table`` (deduplicated)."""
    key = json.dumps([planner, to_mapping(params)], sort_keys=True)
    if key not in params_index:
        params_index[key] = len(params_table)
        params_table.append({"planner": planner, "values": to_mapping(params)})
    obs = inp.obstacles
    if isinstance(obs, ObstacleArrays):
        obstacles = {"arrays": True, "ids": list(obs.ids), "values": obs.values.tolist()}
    else:
        rows = [[o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps, o.radius_m] for o in obs]
        obstacles = {"arrays": False, "ids": [o.id for o in obs], "values": rows}
    ws = inp.workspace
    own = inp.own
    return {
        "planner": planner,
        "variant": variant.value,
        "params": params_index[key],
        "input": {
            "workspace": [list(ws.size_m), list(ws.cells), list(ws.center_m)],
            "own": [own.north_m, own.east_m, own.heading_rad, own.velocity_north_mps, own.velocity_east_mps],
            "current_waypoint": list(inp.current_waypoint),
            "target": list(inp.target),
            "obstacles": obstacles,
            "encounters": [_encounter(e) for e in inp.encounters],
            "encounter_index": list(inp.encounter_index),
            "onset_courses": list(inp.onset_courses),
            "alterations": list(inp.alterations),
            "time_s": inp.time_s,
            "step_dt_s": inp.step_dt_s,
        },
        "step": {
            "next_waypoint": list(result.next_waypoint),
            "reached": bool(result.reached),
            "cost": float(result.cost),
            "candidates": int(result.candidates),
            "stuck": bool(result.stuck),
            "notes": list(result.notes),
        },
    }


def _migrate(cls: type, values: dict) -> dict:
    """Old flat keys of a recorded parameter table moved to their record (``cls.RENAMED_KEYS``,
    e.g. ``stand_on_turn_deg`` -> ``stand_on.turn_deg``), nested tables migrated likewise."""
    out = dict(values)
    renamed = getattr(cls, "RENAMED_KEYS", {})
    for old, new in renamed.items():
        if old in out:
            head, leaf = new.split(".")
            out.setdefault(head, {})[leaf] = out.pop(old)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]) and isinstance(out.get(f.name), dict):
            out[f.name] = _migrate(hints[f.name], out[f.name])
    return out


def decode_params(entry: dict) -> Any:
    cls = PARAMS[entry["planner"]]
    return from_mapping(cls, _migrate(cls, entry["values"]), entry["planner"])


def decode_input(d: dict) -> PlannerInput:
    size, cells, center = d["workspace"]
    ws = Workspace(size_m=tuple(size), cells=tuple(cells), center_m=tuple(center))
    own = OwnShip(*d["own"])
    o = d["obstacles"]
    values = np.array(o["values"], dtype=float).reshape(len(o["ids"]), 5)
    if o["arrays"]:
        obstacles: Any = ObstacleArrays(tuple(o["ids"]), values)
    else:
        obstacles = tuple(Obstacle(i, *row) for i, row in zip(o["ids"], values.tolist(), strict=True))
    return PlannerInput(
        workspace=ws,
        own=own,
        current_waypoint=tuple(d["current_waypoint"]),
        target=tuple(d["target"]),
        obstacles=obstacles,
        encounters=tuple(_decode_encounter(r) for r in d["encounters"]),
        time_s=d["time_s"],
        step_dt_s=d["step_dt_s"],
        encounter_index=tuple(d["encounter_index"]),
        onset_courses=tuple(float(c) for c in d.get("onset_courses", ())),
        alterations=tuple(float(c) for c in d.get("alterations", ())),
    )


def decode_step(d: dict) -> PlannerStep:
    return PlannerStep(
        tuple(d["next_waypoint"]), d["reached"], d["cost"], d["candidates"], d["stuck"], tuple(d["notes"])
    )
