"""The navigation-function planner step on scenes that exercise its other code paths.

:mod:`benchmarks.bench_planning` times the planner on the issue-3 scene (a head-on vessel and
N - 1 slow obstacles spread thinly). These cases time
:func:`guidance_service.planners.navigation_function.step` where that scene does not go:

* ``crowded``: 30 moving obstacles on a 2.6 m circle about own ship (every one near: the
  per-obstacle table from numpy, several 64-bit words per row), COLREGs and original variants;
* ``encounters``: 50 obstacles, 20 of them in crossing / head-on / stand-on / overtaking
  encounters 3-6 m ahead whose course lines pass near own ship (the not-ahead-of-bow rule of
  several encounters in one array operation, many line-of-sight rules);
* ``200 obstacles``: the issue-3 scene with 200 obstacles (the logs taken in place by row runs).
"""

from __future__ import annotations

import math

from benchmarks.bench_planning import _scene
from benchmarks.harness import Case
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.planners.base import PlannerInput, Variant
from guidance_service.planners.navigation_function import NavigationFunctionParams, step
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays

_WS = Workspace()
_START = (8.0, 0.0)
_TARGET = (-8.0, 0.0)
_OWN = OwnShip(_START[0], _START[1], math.pi, -0.2, 0.0)
_PARAMS = NavigationFunctionParams()


def _crowded() -> PlannerInput:
    ring = [
        Obstacle(
            f"r{k}", 8.0 + 2.6 * math.cos(a), 2.6 * math.sin(a), 0.05 * math.sin(a), -0.05 * math.cos(a), 0.4
        )
        for k, a in enumerate(2.0 * math.pi * j / 30 for j in range(30))
    ]
    return PlannerInput(_WS, _OWN, _START, _TARGET, ObstacleArrays.of(ring), step_dt_s=5.0)


def _encounters() -> PlannerInput:
    obs = list(_scene(50))
    encs: list[Encounter] = []
    index: list[int] = []
    kinds = [
        (Situation.CROSSING, Role.GIVE_WAY),
        (Situation.HEAD_ON, Role.GIVE_WAY),
        (Situation.CROSSING, Role.STAND_ON),
        (Situation.OVERTAKING, Role.GIVE_WAY),
    ]
    for j in range(20):  # vessels 3-6 m ahead, from both sides, their course lines near own ship
        pn, pe = 5.0 - 0.15 * j, (-1.0) ** j * (2.0 + 0.1 * j)
        aim = (8.0 + 0.05 * j, 0.3 * (-1.0) ** (j // 2))
        u = math.dist((pn, pe), aim)
        vn, ve = 0.15 * (aim[0] - pn) / u, 0.15 * (aim[1] - pe) / u
        obs[j + 1] = Obstacle(f"e{j}", pn, pe, vn, ve, 0.5)
        sit, role = kinds[j % 4]
        d = math.dist(_START, (pn, pe))
        bearing = 0.1 * (-1) ** j
        encs.append(Encounter(f"e{j}", sit, role, "", Side.AHEAD, d, bearing, 0.0, 0.0, 1.5, 8.0, True))
        index.append(j + 1)
    return PlannerInput(
        _WS, _OWN, _START, _TARGET, ObstacleArrays.of(obs), tuple(encs), 0.0, 5.0, tuple(index)
    )


def _many(n: int) -> PlannerInput:
    return PlannerInput(_WS, _OWN, _START, _TARGET, ObstacleArrays.of(_scene(n)), step_dt_s=5.0)


def cases() -> list[Case]:
    crowded = _crowded()
    encounters = _encounters()
    many = _many(200)
    return [
        Case("nf step, crowded (30 near)", lambda: step(crowded, _PARAMS), number=300, repeat=9),
        Case(
            "nf step, crowded (30 near), original",
            lambda: step(crowded, _PARAMS, Variant.ORIGINAL),
            number=300,
            repeat=9,
        ),
        Case("nf step, 50 obstacles, 20 encounters", lambda: step(encounters, _PARAMS), number=300, repeat=9),
        Case("nf step, 200 obstacles", lambda: step(many, _PARAMS), number=200, repeat=9),
    ]
