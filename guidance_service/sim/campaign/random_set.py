"""Seeded Monte Carlo encounter set: ``random_set(seed, count) -> tuple[Scenario, ...]``.

Drawn the way DNV's trafficgen draws an encounter (``trafficgen.encounter``; every draw uniform),
on the basin scale of :mod:`guidance_service.sim.campaign.standard_set`:

* own ship: from ``OWN_START_M`` on course 000 to ``OWN_TARGET_M``, speed u_o ~ U(0.2, 0.3) m/s;
* scenario ``i``: first target of type ``TYPES[i % 5]``, ``1 + (i // 5) % 4`` targets, the others'
  types ~ uniform over the five;
* per target: relative bearing beta ~ U(sector of the type, ``BETA_DEG``: trafficgen's sectors cut
  to the entry criteria of the evaluation, e.g. head-on +-13 deg), speed ratio u_t/u_o ~
  U(trafficgen's ``relativeSpeed`` range, ``SPEED_RATIO``), TCPA T ~ U(``TCPA_S``), CPA: the
  target's position at T is own ship's nominal position at T plus ``d`` at angle ``theta``,
  d ~ U(0, ``MAX_MEETING_M``), theta ~ U(0, 2 pi) (trafficgen ``assign_future_position_to_target_ship``).
  The start is where the ray from own start at beta meets the circle of radius u_t T about that
  future position; the course points from the start to the future position.
* a draw is kept when, at t = 0 with own ship at its nominal velocity, it is of the wanted type by
  the entry criteria (:func:`entry_situation`), lies inside the workspace, is 2 r from the other
  targets' starts and keeps ``r + MARGIN_M`` from own start and from the target point, also while
  own ship would arrive there (t in [T_arr, T_arr + ``ARRIVAL_WINDOW_S``], T_arr = straight
  distance / u_o): no target parked on the goal. Otherwise the target is drawn again (at most
  ``MAX_TRIES``). Own ship's course at t = 0 is its heading; it starts underway at u_o
  (``initial_speed_mps``).
"""

from __future__ import annotations

import math

import numpy as np

from guidance_service.evaluation.geometry import relative_bearing
from guidance_service.evaluation.onset import classify
from guidance_service.evaluation.params import EvaluationParams
from guidance_service.params.schema import ParamError
from guidance_service.sim.campaign.standard_set import OWN_START_M, OWN_TARGET_M, RADIUS_M, TYPE_ABBREV
from guidance_service.sim.scenario import ObstacleSpec, OwnSpec, Scenario
from guidance_service.world import Workspace

TYPES = ("head-on", "overtaking-give-way", "overtaking-stand-on", "crossing-give-way", "crossing-stand-on")
BETA_DEG = {
    "head-on": (-13.0, 13.0),
    "overtaking-give-way": (-45.0, 45.0),
    "overtaking-stand-on": (112.5, 247.5),
    "crossing-give-way": (0.0, 112.5),
    "crossing-stand-on": (-112.5, 0.0),
}
SPEED_RATIO = {
    "head-on": (0.5, 1.5),
    "overtaking-give-way": (0.25, 0.75),
    "overtaking-stand-on": (1.5, 2.0),
    "crossing-give-way": (0.5, 1.5),
    "crossing-stand-on": (0.5, 1.5),
}
OWN_SPEED_MPS = (0.2, 0.3)
TCPA_S = (15.0, 40.0)
MAX_MEETING_M = 1.0
MARGIN_M = 0.5
ARRIVAL_WINDOW_S = 20.0
MAX_TRIES = 2000
DURATION_S = 150.0
MAX_COUNT = 100_000


_TYPE_OF = {
    ("head_on", "give_way"): "head-on",
    ("overtaking", "overtaking"): "overtaking-give-way",
    ("overtaken", "overtaken"): "overtaking-stand-on",
    ("crossing", "give_way"): "crossing-give-way",
    ("crossing", "stand_on"): "crossing-stand-on",
}
_EVAL = EvaluationParams()


def entry_situation(
    own_n: float,
    own_e: float,
    own_course_rad: float,
    own_speed_mps: float,
    ts_n: float,
    ts_e: float,
    ts_course_rad: float,
    ts_speed_mps: float,
) -> str:
    """The target's type (``TYPES``, or ``"none"``) by the evaluator's entry criteria
    (:func:`guidance_service.evaluation.onset.classify`) at these positions, courses and speeds."""
    beta = relative_bearing(own_n, own_e, ts_n, ts_e, own_course_rad)
    alpha = relative_bearing(ts_n, ts_e, own_n, own_e, ts_course_rad)
    return _TYPE_OF.get(classify(float(beta), float(alpha), own_speed_mps, ts_speed_mps, _EVAL), "none")


def _draw_target(
    rng: np.random.Generator, kind: str, u_o: float, ws: Workspace, others: list[tuple[float, float]]
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    sn, se = OWN_START_M
    gn, ge = OWN_TARGET_M
    chi_o = math.atan2(ge - se, gn - sn)
    t_arr = math.hypot(gn - sn, ge - se) / u_o
    keep = RADIUS_M + MARGIN_M
    for _ in range(MAX_TRIES):
        beta = math.radians(rng.uniform(*BETA_DEG[kind]))
        u_t = u_o * rng.uniform(*SPEED_RATIO[kind])
        tcpa = rng.uniform(*TCPA_S)
        d, theta = rng.uniform(0.0, MAX_MEETING_M), rng.uniform(0.0, 2.0 * math.pi)
        fn = sn + u_o * tcpa * math.cos(chi_o) + d * math.cos(theta)
        fe = se + u_o * tcpa * math.sin(chi_o) + d * math.sin(theta)
        # start = S + rho w, w = (cos, sin)(chi_o + beta), |F - start| = L = u_t T:
        # rho^2 - 2 rho (w . D) + |D|^2 - L^2 = 0 with D = F - S
        wn, we = math.cos(chi_o + beta), math.sin(chi_o + beta)
        dn, de = fn - sn, fe - se
        b = wn * dn + we * de
        disc = b * b - (dn * dn + de * de) + (u_t * tcpa) ** 2
        if disc < 0.0:
            continue
        roots = [r for r in (b + math.sqrt(disc), b - math.sqrt(disc)) if r > 0.0]
        if not roots:
            continue
        rho = roots[int(rng.integers(len(roots)))]
        pn, pe = sn + rho * wn, se + rho * we
        chi_t = math.atan2(fe - pe, fn - pn)
        vn, ve = u_t * math.cos(chi_t), u_t * math.sin(chi_t)
        pos, vel = (round(pn, 3), round(pe, 3)), (round(vn, 4), round(ve, 4))
        if entry_situation(sn, se, chi_o, u_o, *pos, math.atan2(vel[1], vel[0]), math.hypot(*vel)) != kind:
            continue
        if not (
            ws.north_min_m + RADIUS_M <= pos[0] <= ws.north_min_m + ws.size_m[0] - RADIUS_M
            and ws.east_min_m + RADIUS_M <= pos[1] <= ws.east_min_m + ws.size_m[1] - RADIUS_M
        ):
            continue
        if math.hypot(pos[0] - sn, pos[1] - se) < keep or math.hypot(pos[0] - gn, pos[1] - ge) < keep:
            continue
        if any(math.hypot(pos[0] - on, pos[1] - oe) < 2.0 * RADIUS_M for on, oe in others):
            continue
        ts = np.linspace(t_arr, t_arr + ARRIVAL_WINDOW_S, 41)
        if np.min(np.hypot(pos[0] + vel[0] * ts - gn, pos[1] + vel[1] * ts - ge)) < keep:
            continue
        return pos, vel
    return None


def random_scenario(rng: np.random.Generator, index: int, seed: int) -> Scenario:
    """Scenario ``index`` of the set drawn from ``rng`` (see the module docstring)."""
    ws = Workspace(size_m=(20.0, 20.0), cells=(100, 100))
    u_o = round(float(rng.uniform(*OWN_SPEED_MPS)), 3)
    n_targets = 1 + (index // len(TYPES)) % 4
    kinds = [TYPES[index % len(TYPES)]] + [TYPES[int(rng.integers(len(TYPES)))] for _ in range(n_targets - 1)]
    obstacles: list[ObstacleSpec] = []
    for k, kind in enumerate(kinds, start=1):
        drawn = _draw_target(rng, kind, u_o, ws, [o.position_m for o in obstacles])
        if drawn is None:  # not seen with these sectors; a clear error rather than a bad scenario
            raise RuntimeError(f"random set seed {seed}: no {kind} target found for scenario {index}")
        obstacles.append(ObstacleSpec(f"ts{k}-{TYPE_ABBREV[kind]}", drawn[0], drawn[1], RADIUS_M))
    heading = math.degrees(math.atan2(OWN_TARGET_M[1] - OWN_START_M[1], OWN_TARGET_M[0] - OWN_START_M[0]))
    slug = "_".join(TYPE_ABBREV[k].lower().replace("-", "") for k in kinds)
    return Scenario(
        name=f"random_{seed}_{index:04d}_{slug}",
        duration_s=DURATION_S,
        workspace=ws,
        own=OwnSpec(OWN_START_M, heading, OWN_TARGET_M, u_o, initial_speed_mps=u_o),
        obstacles=tuple(obstacles),
        description=f"Random set (seed {seed}), scenario {index}: {', '.join(kinds)}; own speed {u_o} m/s.",
        source=f"random:{seed}:{index}",
    )


def random_set(seed: int, count: int) -> tuple[Scenario, ...]:
    """``count`` scenarios drawn with ``numpy.random.default_rng(seed)``; same (seed, count), same set.

    Raises :class:`~guidance_service.params.ParamError` for a negative seed or a count outside
    [1, 100000].
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParamError("seed", f"must be an integer >= 0, got {seed!r}")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_COUNT:
        raise ParamError("count", f"must be an integer in [1, {MAX_COUNT}], got {count!r}")
    rng = np.random.default_rng(seed)
    return tuple(random_scenario(rng, i, seed) for i in range(count))
