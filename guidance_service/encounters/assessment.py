"""Encounter assessment: geometry, risk of collision and the COLREGs situation of each obstacle.

This replaces the thesis' decision-making module (section 5.1.3, eq. (5.5), Algorithm 2), which
only recognises a head-on situation with an obstacle moving along the x axis, by the standard
sector geometry of Rules 13-17 (sections 2.5 and 3.2.4) for any headings.

Geometry (NED, angles clockwise from north, see ``guidance_service.frames``):

* ``relative_bearing_rad`` beta: bearing of the other vessel from own **heading** (the bow),
  in [-pi, pi), positive to starboard. COLREGs sectors are defined from the bow (sidelight and
  sternlight arcs), so the heading, not the course over ground, is used.
* ``aspect_rad`` alpha: own ship's bearing from the other's bow. An obstacle only has a
  velocity, so its bow is its **course over ground** (0 for a stationary obstacle).
* ``course_difference_rad`` = other's course - own course, in [-pi, pi). Own course is the
  course over ground when own ship moves at least ``min_speed_mps``, else its heading.
* ``cpa_m``/``tcpa_s``: :func:`~guidance_service.encounters.cpa.cpa_tcpa` with the
  velocities (course over ground), not the headings.
* ``risk``: ``d < d_s`` or ``(cpa < d_s and 0 <= tcpa <= tcpa_horizon_s)`` with
  ``d_s = max(safety_distance_m, obstacle.radius_m)`` (an obstacle larger than the safety
  distance is a risk once its own radius would be entered).
* ``side``: AHEAD when ``|beta| <= head_on_sector``, ASTERN when ``|beta| >= overtaking_sector``,
  else STARBOARD (beta > 0) or PORT. Always the current geometry (no hysteresis).

Situation (labels are checked in this order; Rule 13(a) puts overtaking before the others).
A situation is labelled only when the obstacle is underway (speed >= ``min_speed_mps``),
within ``assessment_range_m`` and **closing** (``tcpa_s > 0``, i.e. the range is decreasing);
otherwise it is NONE:

* OVERTAKING (Rule 13, own ship gives way): ``|alpha| > overtaking_sector`` - own ship comes up
  from more than 22.5 deg abaft the other's beam. Closing from there implies own ship is faster
  along the other's track.
* OVERTAKEN (Rules 13/17, own ship stands on): ``|beta| > overtaking_sector`` - the other comes
  up from abaft own beam.
* HEAD_ON (Rule 14, give way, alter to starboard): ``|beta| < head_on_sector`` and
  ``|alpha| < head_on_sector`` and ``|course_difference - pi| < reciprocal_tolerance``.
* CROSSING otherwise: give way (Rule 15) when the other is on the starboard side
  (``beta >= 0``), stand on (Rule 17) when on the port side.

On a collision course the interior angles of the triangle (own, other, collision point) are
``|beta|``, ``|alpha|`` and the crossing angle, so ``|alpha| + |beta| < pi``: OVERTAKING and
OVERTAKEN exclude each other and beta, alpha have opposite signs in a crossing, which makes the
roles of the two vessels complementary.

Role: the situation's role (above) applies when ``risk`` is true; a labelled situation without
risk has role NONE and rule "". ``rule`` is "Rule 13" (overtaking), "Rule 14" (head-on),
"Rule 15" (crossing, give way) or "Rule 17" (crossing or overtaken, stand on).

Memory (``previous``, the last encounter of the same obstacle id):

* **Sticky encounter.** Once an encounter is established (the previous encounter had a role,
  i.e. it was labelled with risk), its situation, role and rule are kept - whatever the bearing
  does and even if the risk disappears because of the manoeuvre - until the vessels are past and
  clear: not closing (``tcpa_s <= 0``) and farther than ``d_s``. A navigator does not
  re-classify mid-manoeuvre. Leaving the assessment range, or the obstacle stopping, also ends it.
* **Rule 13(d).** "Any subsequent alteration of the bearing between the two vessels shall not
  make the overtaking vessel a crossing vessel ... until she is finally past and clear." An
  established OVERTAKING encounter is kept, even when the range opens, until own ship is at
  least ``overtaking_clear_m`` ahead of the other vessel along its course
  (``distance cos(alpha) >= overtaking_clear_m``): a wide pass abeam opens the range long before
  own ship is past. Likewise OVERTAKEN until the other vessel is that far ahead along own
  heading (``distance cos(beta)``). Without this, a vessel overtaken abeam and then approached
  again as own ship turned for its target was re-labelled a crossing in which own ship stands
  on, and own ship cut across its bow.
* **Hysteresis.** Otherwise, a previous non-NONE label is kept while the geometry stays within
  that label's sector widened by ``hysteresis_deg`` (for CROSSING: until the geometry is more
  than ``hysteresis_deg`` inside another sector); so a label does not flicker at a sector
  boundary. Without a previous label the sectors are used as they are.

The functions are pure. ``assess`` prunes by range first (a box test, then the distance); given
an :class:`~guidance_service.world.obstacles.ObstacleArrays` with many obstacles it runs the same
tests vectorised before the loop. :func:`assess_indexed` also returns each encounter's obstacle
position (the stepwise guidance hands it to the planners, which then need no look-up by id).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from guidance_service.encounters.cpa import REL_SPEED_EPS
from guidance_service.encounters.params import EncounterParams
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.frames import angle_diff, course_rad, rad, wrap_pi
from guidance_service.world.obstacles import Obstacle, ObstacleArrays, OwnShip

DEFAULT_PARAMS = EncounterParams()

_NONE = Situation.NONE
_HEAD_ON = Situation.HEAD_ON
_CROSSING = Situation.CROSSING
_OVERTAKING = Situation.OVERTAKING
_OVERTAKEN = Situation.OVERTAKEN
_ROLE_NONE = Role.NONE
_GIVE_WAY = Role.GIVE_WAY
_STAND_ON = Role.STAND_ON
_AHEAD = Side.AHEAD
_ASTERN = Side.ASTERN
_PORT = Side.PORT
_STARBOARD = Side.STARBOARD
_PI = math.pi


@dataclass(slots=True)
class _Limits:
    """EncounterParams in radians, built once per call (private, never mutated)."""

    safety_m: float
    horizon_s: float
    head_on: float
    reciprocal: float
    stern: float
    margin: float
    range_m: float
    min_speed: float
    min_speed_sq: float
    clear_m: float


def _limits(p: EncounterParams, safety_margin_m: float = 0.0) -> _Limits:
    return _Limits(
        p.safety_distance_m + safety_margin_m if safety_margin_m else p.safety_distance_m,
        p.tcpa_horizon_s,
        rad(p.head_on_sector_deg),
        rad(p.reciprocal_tolerance_deg),
        rad(p.overtaking_sector_deg),
        rad(p.hysteresis_deg),
        p.assessment_range_m,
        p.min_speed_mps,
        p.min_speed_mps * p.min_speed_mps,
        p.overtaking_clear_m,
    )


_ENCOUNTER_FIELDS = (
    "obstacle_id",
    "situation",
    "role",
    "rule",
    "side",
    "distance_m",
    "relative_bearing_rad",
    "aspect_rad",
    "course_difference_rad",
    "cpa_m",
    "tcpa_s",
    "risk",
)


def _encounter_blank() -> type | None:
    """A plain class with ``Encounter``'s slots (same names, same order): the assessment loop
    fills one with ordinary slot stores (cheap, specialised by the interpreter) and then retypes
    it to ``Encounter`` by ``__class__`` assignment, which CPython allows between classes of the
    same layout; about 3x cheaper than setting the frozen slots through their descriptors.
    ``None`` (the loop then calls the dataclass constructor) if ``Encounter`` changes its fields,
    grows a ``__post_init__`` or the retyped object is not equal to the constructed one."""
    if tuple(f.name for f in dataclasses.fields(Encounter)) != _ENCOUNTER_FIELDS:
        return None
    if hasattr(Encounter, "__post_init__") or getattr(Encounter, "__slots__", None) != _ENCOUNTER_FIELDS:
        return None
    blank = type("_EncounterBlank", (), {"__slots__": _ENCOUNTER_FIELDS})
    args = ("a", _CROSSING, _GIVE_WAY, "Rule 15", _PORT, 1.0, 0.1, 0.2, 0.3, 0.4, 5.0, True)
    e = object.__new__(blank)
    for name, value in zip(_ENCOUNTER_FIELDS, args, strict=True):
        setattr(e, name, value)
    try:
        e.__class__ = Encounter
    except TypeError:
        return None
    ref = Encounter(*args)
    if type(e) is not Encounter or e != ref or hash(e) != hash(ref):
        return None
    return blank


_EncounterBlank = _encounter_blank()


def _head_on(beta: float, alpha: float, dchi: float, lim: _Limits, m: float) -> bool:
    w = lim.head_on + m
    return abs(beta) < w and abs(alpha) < w and abs(angle_diff(dchi, _PI)) < lim.reciprocal + m


def _classify(beta: float, alpha: float, dchi: float, lim: _Limits, prev: Situation) -> Situation:
    """Sector classification of a closing, underway obstacle, with hysteresis on ``prev``."""
    m = lim.margin
    stern = lim.stern
    if prev == _OVERTAKING:
        if abs(alpha) > stern - m:
            return prev
    elif prev == _OVERTAKEN:
        if abs(beta) > stern - m:
            return prev
    elif prev == _HEAD_ON:
        if _head_on(beta, alpha, dchi, lim, m):
            return prev
    elif prev == _CROSSING and not (
        abs(alpha) > stern + m or abs(beta) > stern + m or _head_on(beta, alpha, dchi, lim, -m)
    ):
        return prev
    if abs(alpha) > stern:
        return _OVERTAKING
    if abs(beta) > stern:
        return _OVERTAKEN
    if _head_on(beta, alpha, dchi, lim, 0.0):
        return _HEAD_ON
    return _CROSSING


_Row = tuple[int, str, float, float, float, float, float]
#: up to this many obstacles the range test runs on plain floats (cheaper than numpy calls)
_FEW = 96


def _object_rows(obstacles: Iterable[Obstacle], own_n: float, own_e: float, r: float) -> Iterator[_Row]:
    """``(position, id, north, east, v_north, v_east, radius)`` of the obstacles within range
    ``r``: a box test first (most far obstacles stop there), then the distance."""
    r2 = r * r
    for k, obs in enumerate(obstacles):
        dn = obs.north_m - own_n
        if dn > r or dn < -r:
            continue
        de = obs.east_m - own_e
        if de > r or de < -r or dn * dn + de * de > r2:
            continue
        yield k, obs.id, obs.north_m, obs.east_m, obs.velocity_north_mps, obs.velocity_east_mps, obs.radius_m


def _rows(
    obstacles: Iterable[Obstacle], own_n: float, own_e: float, r: float, prune: bool
) -> tuple[Iterable[_Row], bool]:
    """The obstacles to assess as plain-float rows in input order, and whether the loop must still
    test the range: objects are pruned by :func:`_object_rows`; :class:`ObstacleArrays` rows are
    tested in the loop for a few obstacles and pruned with the same tests, vectorised, for many."""
    if not isinstance(obstacles, ObstacleArrays):
        if prune:
            return _object_rows(obstacles, own_n, own_e, r), False
        rows = (
            (k, o.id, o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps, o.radius_m)
            for k, o in enumerate(obstacles)
        )
        return rows, False
    v = obstacles.values
    ids = obstacles.ids
    if not prune or len(ids) <= _FEW:
        return zip(range(len(ids)), ids, *v.T.tolist(), strict=True), prune
    dn = v[:, 0] - own_n
    de = v[:, 1] - own_e
    ok = np.abs(dn) <= r  # the box test (|x| <= r is -r <= x <= r), then dn * dn + de * de <= r * r
    ok &= np.abs(de) <= r
    dn *= dn
    de *= de
    dn += de
    ok &= dn <= r * r
    idx = np.flatnonzero(ok)
    keep = idx.tolist()
    return zip(keep, [ids[k] for k in keep], *v[idx].T.tolist(), strict=True), False


def _assess_all(
    own: OwnShip,
    obstacles: Iterable[Obstacle],
    lim: _Limits,
    previous: Callable[[str], Encounter | None] | None,
    prune: bool,
    positions: list[int] | None = None,
) -> list[Encounter]:
    """The assessment loop (one function, locals only: this is the per-step hot path); appends
    each encounter's obstacle position to ``positions`` if given."""
    own_n, own_e, heading = own.north_m, own.east_m, own.heading_rad
    own_vn, own_ve = own.velocity_north_mps, own.velocity_east_mps
    if not math.isfinite(own_n + own_e + heading + own_vn + own_ve):
        raise ValueError(f"own ship: non-finite state {own!r}")
    moving = math.hypot(own_vn, own_ve) >= lim.min_speed and (own_vn or own_ve)
    own_course = course_rad(own_vn, own_ve) if moving else heading
    r = lim.range_m
    r2 = r * r
    safety, horizon, sector, stern, min_speed_sq, clear_m = (
        lim.safety_m,
        lim.horizon_s,
        lim.head_on,
        lim.stern,
        lim.min_speed_sq,
        lim.clear_m,
    )
    out: list[Encounter] = []
    append = out.append
    blank = _EncounterBlank
    new = object.__new__
    seen: set[str] = set()
    rows, check = _rows(obstacles, own_n, own_e, r, prune)
    for k, oid, obs_n, obs_e, ovn, ove, radius in rows:
        dn = obs_n - own_n
        if check and (dn > r or dn < -r):  # box test first: most far obstacles stop here
            continue
        de = obs_e - own_e
        if check and (de > r or de < -r or dn * dn + de * de > r2):
            continue
        if oid in seen:
            raise ValueError(f"duplicate obstacle id {oid!r}")
        seen.add(oid)
        prev = previous(oid) if previous is not None else None
        dist = math.hypot(dn, de)
        # raw atan2 angles; every difference is wrapped by frames.wrap_pi (= angle_diff)
        true_bearing = math.atan2(de, dn)
        beta = wrap_pi(true_bearing - heading)
        other_course = math.atan2(ove, ovn)  # 0 for a stationary obstacle, as Obstacle.course_rad
        alpha = wrap_pi(true_bearing + _PI - other_course)
        dchi = wrap_pi(other_course - own_course)
        # cpa_tcpa_relative inlined (inputs are finite: Obstacle and own state are validated)
        vx = ovn - own_vn
        vy = ove - own_ve
        vv = vx * vx + vy * vy
        if vv < REL_SPEED_EPS:
            cpa, tcpa = dist, 0.0
        else:
            tcpa = -(dn * vx + de * vy) / vv
            cpa = dist if tcpa < 0.0 else math.hypot(dn + vx * tcpa, de + vy * tcpa)
        d_safe = safety if safety >= radius else radius
        risk = dist < d_safe or (cpa < d_safe and 0.0 <= tcpa <= horizon)

        ab = beta if beta >= 0.0 else -beta
        if ab <= sector:
            side = _AHEAD
        elif ab >= stern:
            side = _ASTERN
        else:
            side = _STARBOARD if beta > 0.0 else _PORT

        situation = _NONE
        role = _ROLE_NONE
        rule = ""
        closing = tcpa > 0.0
        if ovn * ovn + ove * ove >= min_speed_sq and dist <= r:
            if (
                prev is not None
                and prev.role != _ROLE_NONE
                and (
                    closing
                    or dist <= d_safe
                    or (prev.situation is _OVERTAKING and dist * math.cos(alpha) < clear_m)
                    or (prev.situation is _OVERTAKEN and dist * math.cos(beta) < clear_m)
                )
            ):
                situation, role, rule = prev.situation, prev.role, prev.rule  # sticky (Rule 13(d))
            elif closing:
                situation = _classify(beta, alpha, dchi, lim, prev.situation if prev is not None else _NONE)
                if risk:
                    if situation is _CROSSING:
                        if beta >= 0.0:
                            role, rule = _GIVE_WAY, "Rule 15"
                        else:
                            role, rule = _STAND_ON, "Rule 17"
                    elif situation is _HEAD_ON:
                        role, rule = _GIVE_WAY, "Rule 14"
                    elif situation is _OVERTAKING:
                        role, rule = _GIVE_WAY, "Rule 13"
                    else:
                        role, rule = _STAND_ON, "Rule 17"
        if blank is None:
            e = Encounter(oid, situation, role, rule, side, dist, beta, alpha, dchi, cpa, tcpa, risk)
        else:  # see _encounter_blank
            e = new(blank)
            e.obstacle_id = oid
            e.situation = situation
            e.role = role
            e.rule = rule
            e.side = side
            e.distance_m = dist
            e.relative_bearing_rad = beta
            e.aspect_rad = alpha
            e.course_difference_rad = dchi
            e.cpa_m = cpa
            e.tcpa_s = tcpa
            e.risk = risk
            e.__class__ = Encounter
        append(e)
        if positions is not None:
            positions.append(k)
    return out


def assess_one(
    own: OwnShip,
    obstacle: Obstacle,
    params: EncounterParams = DEFAULT_PARAMS,
    previous: Encounter | None = None,
) -> Encounter:
    """Assess one obstacle (even beyond ``assessment_range_m``: it is then labelled NONE).

    ``previous`` is this obstacle's encounter from the last step (sticky label / hysteresis).
    """
    if previous is not None and previous.obstacle_id != obstacle.id:
        raise ValueError(f"previous encounter is for {previous.obstacle_id!r}, not {obstacle.id!r}")
    return _assess_all(own, (obstacle,), _limits(params), (lambda _id: previous), prune=False)[0]


def assess(
    own: OwnShip,
    obstacles: Iterable[Obstacle],
    params: EncounterParams = DEFAULT_PARAMS,
    previous: Mapping[str, Encounter] | None = None,
) -> tuple[Encounter, ...]:
    """Encounters of the obstacles within ``assessment_range_m`` of own ship, in input order.

    Obstacles beyond the range are pruned (not returned). ``previous`` maps obstacle id to its
    encounter from the last step, e.g. ``{e.obstacle_id: e for e in last}``. Raises
    ``ValueError`` on a non-finite own state or on two assessed obstacles sharing an id.
    """
    return tuple(_assess_all(own, obstacles, _limits(params), previous.get if previous else None, prune=True))


def assess_indexed(
    own: OwnShip,
    obstacles: Iterable[Obstacle],
    params: EncounterParams = DEFAULT_PARAMS,
    previous: Mapping[str, Encounter] | None = None,
    *,
    safety_margin_m: float = 0.0,
) -> tuple[tuple[Encounter, ...], tuple[int, ...]]:
    """:func:`assess` with ``safety_distance_m`` widened by ``safety_margin_m``, and the position in
    ``obstacles`` of each encounter's obstacle (so a caller holding the obstacles needs no look-up
    by id)."""
    positions: list[int] = []
    lim = _limits(params, safety_margin_m)
    out = _assess_all(own, obstacles, lim, previous.get if previous else None, True, positions)
    return tuple(out), tuple(positions)
