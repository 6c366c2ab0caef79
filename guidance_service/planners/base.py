"""Types shared by the stepwise waypoint planners (thesis chapter 5, Fig. 3.2).

A planner (:class:`Planner`) is a pure function ``step(PlannerInput, params) -> PlannerStep``:
given the world at the current waypoint, choose the next waypoint on the grid. The guidance
finds it by name in :mod:`guidance_service.planners.registry`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

from guidance_service.encounters.types import Encounter
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays, ObstacleState, obstacles_by_id, state_of


class Variant(StrEnum):
    """``colregs``: the thesis' proposed method, generalised; ``original``: the baseline of
    Figs. 8.5-8.14 (no decision module and no delta U for NF; no vortex terms for SF)."""

    COLREGS = "colregs"
    ORIGINAL = "original"


@dataclass(frozen=True, slots=True)
class PlannerInput:
    """What a planner sees at one step. Obstacles are at ``time_s`` (already predicted).

    ``obstacles`` is a tuple of :class:`Obstacle` or, on the per-step hot path, an
    :class:`~guidance_service.world.obstacles.ObstacleArrays` (the same obstacles as columns;
    the planners then read the columns instead of building ``Obstacle`` objects).
    """

    workspace: Workspace
    own: OwnShip
    current_waypoint: tuple[float, float]
    target: tuple[float, float]
    obstacles: Sequence[Obstacle]
    encounters: tuple[Encounter, ...] = ()
    time_s: float = 0.0
    step_dt_s: float = 5.0  # expected time to the next waypoint (delta U horizon, eq. (5.4))
    encounter_index: tuple[int, ...] = ()
    """Optional: the position in ``obstacles`` of each encounter's obstacle (parallel to
    ``encounters``, as :func:`~guidance_service.encounters.assessment.assess_indexed` returns
    it); empty: the planners look the obstacles up by id."""
    onset_courses: tuple[float, ...] = ()
    """Optional, parallel to ``encounters``: own course over ground (rad) at the onset of each
    encounter's duty (:mod:`~guidance_service.encounters.duties`), ``nan`` without one; empty: no
    duties (the rules refer to own present course)."""
    alterations: tuple[float, ...] = ()
    """Optional, parallel to ``encounters``: the give-way alteration from the onset course still
    required (rad; > 0 to starboard, < 0 ``|value|`` to either side, 0 none; Rules 8(b), 16)."""


def encounter_obstacles(inp: PlannerInput, wanted: Callable[[Encounter], bool]) -> dict[str, Obstacle]:
    """``{id: obstacle}`` for the encounters ``wanted`` selects: through ``encounter_index`` when it
    is given, else by id (the last obstacle with that id). Ids are unique in valid input (the
    assessment, the scenario loader and the traffic model reject duplicates), so both agree."""
    encounters = inp.encounters
    index = inp.encounter_index
    obstacles = inp.obstacles
    if len(index) == len(encounters):
        return {e.obstacle_id: obstacles[k] for e, k in zip(encounters, index, strict=True) if wanted(e)}
    return obstacles_by_id(obstacles, {e.obstacle_id for e in encounters if wanted(e)})


@dataclass(frozen=True, slots=True)
class PlannerStep:
    """A planner's decision.

    ``reached`` is true when ``next_waypoint`` is the target (eq. (5.27) or its NF analogue).
    ``stuck`` flags a step that made no progress (a saddle / stagnation point); the caller
    applies the documented fallback. ``notes`` carries short diagnostics (e.g. which rule
    removed candidates).
    """

    next_waypoint: tuple[float, float]
    reached: bool
    cost: float
    candidates: int
    stuck: bool = False
    notes: tuple[str, ...] = field(default_factory=tuple)


def encounter_states(
    inp: PlannerInput, wanted: Callable[[Encounter], bool]
) -> tuple[list[Encounter], list[ObstacleState | None]]:
    """The encounters ``wanted`` selects (in order) and their obstacles' states (``None`` for an
    encounter without an obstacle): through ``encounter_index`` when given (no ``Obstacle``
    objects, no id look-up), else as :func:`encounter_obstacles`."""
    encounters = inp.encounters
    index = inp.encounter_index
    obstacles = inp.obstacles
    if len(index) == len(encounters):
        picked = [(e, k) for e, k in zip(encounters, index, strict=True) if wanted(e)]
        chosen = [e for e, _ in picked]
        positions = [k for _, k in picked]
        if isinstance(obstacles, ObstacleArrays):
            return chosen, list(obstacles.states(positions))
        return chosen, [state_of(obstacles[k]) for k in positions]
    by_id = encounter_obstacles(inp, wanted)
    chosen = [e for e in encounters if wanted(e)]
    states = [None if (o := by_id.get(e.obstacle_id)) is None else state_of(o) for e in chosen]
    return chosen, states


class Planner(Protocol):
    """A waypoint planner: ``step(PlannerInput, params) -> PlannerStep`` with parameters of type
    ``params_type`` (its registration: :mod:`guidance_service.planners.registry`)."""

    @property
    def name(self) -> str: ...

    @property
    def params_type(self) -> type: ...

    def step(self, inp: PlannerInput, params: Any) -> PlannerStep: ...
