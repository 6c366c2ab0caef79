"""The recording of every planner call: :class:`~guidance_service.guidance.calls.PlannerCall`
to and from a JSON object, and its JSON Schema (an MCAP ``json`` channel Foxglove decodes).

One object per call of :func:`~guidance_service.guidance.stepwise.plan_next` by the daemon loop::

    {"t_s": 12.5, "sigma": 1.0, "replan": null | "<reason>",
     "own": [north_m, east_m, heading_rad, velocity_north_mps, velocity_east_mps],
     "obstacles": [[id, north_m, east_m, velocity_north_mps, velocity_east_mps, radius_m], ...],
     "waypoints": [[north_m, east_m], ...], "target": [north_m, east_m],
     "next_waypoint": [north_m, east_m] | null}

NED metres, radians (the planner's own units: this is its input, not an edge). Floats are written
as Python's shortest round-trip representation, so a decoded call is bit for bit the one made.
``ValueError`` (naming the field) for a non-finite number, a missing field or a wrong shape.
"""

from __future__ import annotations

import json
import math
from typing import Any

from guidance_service.guidance.calls import PlannerCall
from guidance_service.world import Obstacle, OwnShip

#: the MCAP topic of the calls, under the vessel's telemetry prefix (not a Zenoh key: never published)
TOPIC = "planner_calls"
#: the schema name of the MCAP channel
SCHEMA_NAME = "seaguide.PlannerCall"

_PAIR = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
#: JSON Schema of one call (for the MCAP channel's ``jsonschema`` schema)
JSON_SCHEMA: dict[str, Any] = {
    "title": SCHEMA_NAME,
    "type": "object",
    "required": ["t_s", "sigma", "replan", "own", "obstacles", "waypoints", "target", "next_waypoint"],
    "properties": {
        "t_s": {"type": "number", "description": "daemon clock, s"},
        "sigma": {"type": "number", "description": "path variable: segment index + s"},
        "replan": {"type": ["string", "null"], "description": "the replan's reason; null for a plan"},
        "own": {"type": "array", "items": {"type": "number"}, "minItems": 5, "maxItems": 5},
        "obstacles": {"type": "array", "items": {"type": "array", "minItems": 6, "maxItems": 6}},
        "waypoints": {"type": "array", "items": _PAIR},
        "target": _PAIR,
        "next_waypoint": {"oneOf": [_PAIR, {"type": "null"}]},
    },
}


def _f(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"planner call: {name} must be a finite number, got {v!r}")
    return float(v)


def _pt(v: Any, name: str) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ValueError(f"planner call: {name} must be [north_m, east_m], got {v!r}")
    return (_f(v[0], name), _f(v[1], name))


def to_json(call: PlannerCall) -> bytes:
    """The call as UTF-8 JSON (module docstring)."""
    o = call.own
    d = {
        "t_s": call.t_s,
        "sigma": call.sigma,
        "replan": call.replan,
        "own": [o.north_m, o.east_m, o.heading_rad, o.velocity_north_mps, o.velocity_east_mps],
        "obstacles": [
            [b.id, b.north_m, b.east_m, b.velocity_north_mps, b.velocity_east_mps, b.radius_m]
            for b in call.obstacles
        ],
        "waypoints": [list(w) for w in call.waypoints],
        "target": list(call.target),
        "next_waypoint": None if call.next_waypoint is None else list(call.next_waypoint),
    }
    try:
        return json.dumps(d, allow_nan=False, separators=(",", ":")).encode()
    except ValueError:
        from_mapping(d)  # names the field
        raise


def from_json(data: bytes | str) -> PlannerCall:
    """A call back from :func:`to_json` (``ValueError`` for anything else)."""
    try:
        d = json.loads(data)
    except ValueError as exc:
        raise ValueError(f"planner call: not JSON ({exc})") from None
    return from_mapping(d)


def from_mapping(d: Any) -> PlannerCall:
    """A call from its decoded JSON object (``ValueError`` naming the field that is wrong)."""
    if not isinstance(d, dict):
        raise ValueError("planner call: not an object")
    missing = [k for k in JSON_SCHEMA["required"] if k not in d]
    if missing:
        raise ValueError(f"planner call: missing {', '.join(missing)}")
    own = d["own"]
    if not isinstance(own, list) or len(own) != 5:
        raise ValueError(f"planner call: own must have 5 numbers, got {own!r}")
    obstacles = []
    for i, b in enumerate(d["obstacles"] if isinstance(d["obstacles"], list) else [None]):
        if not isinstance(b, list) or len(b) != 6 or not isinstance(b[0], str):
            raise ValueError(f"planner call: obstacles[{i}] must be [id, n, e, vn, ve, r], got {b!r}")
        obstacles.append(Obstacle(b[0], *(_f(x, f"obstacles[{i}]") for x in b[1:])))
    replan = d["replan"]
    if replan is not None and not isinstance(replan, str):
        raise ValueError(f"planner call: replan must be a string or null, got {replan!r}")
    if not isinstance(d["waypoints"], list) or not d["waypoints"]:
        raise ValueError("planner call: waypoints must be a non-empty list")
    nxt = d["next_waypoint"]
    return PlannerCall(
        t_s=_f(d["t_s"], "t_s"),
        sigma=_f(d["sigma"], "sigma"),
        own=OwnShip(*(_f(x, "own") for x in own)),
        obstacles=tuple(obstacles),
        waypoints=tuple(_pt(w, "waypoints") for w in d["waypoints"]),
        target=_pt(d["target"], "target"),
        replan=replan,
        next_waypoint=None if nxt is None else _pt(nxt, "next_waypoint"),
    )
