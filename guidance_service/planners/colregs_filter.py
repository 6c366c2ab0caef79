"""The COLREGs decision module: which candidate waypoints an encounter picture allows.

The thesis' decision module (Algorithm 2, eq. (5.5)) only recognises a head-on vessel moving
along the x axis between own ship and the target, and then removes the candidates "on the port
side of the robot" (Fig. 5.3a). This module generalises it to any geometry and to the other
situations, using the :class:`~guidance_service.encounters.types.Encounter` objects of the
encounter assessment. It works on an array of candidate displacements ``(dn, de)`` from the
segment origin (the current waypoint), so the navigation-function planner and the
stream-function planner can share it.

Rules (``o'`` is the other vessel predicted ``horizon_s`` ahead at constant velocity; "to
starboard of a direction" means a positive NED cross product ``a_n b_e - a_e b_n``; the
line-of-sight rules apply while ``o'`` is forward of own beam - abaft it the manoeuvre is done,
and the line of sight pointing aft would otherwise turn "starboard of it" into a port turn):

* **Head-on, Rule 14** (any role): keep only candidates strictly to starboard of the line of
  sight from the origin to ``o'``. Own ship alters to starboard and passes port to port; this is
  the thesis' "remove the port-side grid points" with the line of sight in place of the x axis.
* **Crossing give-way, Rules 15-16**: (a) the same line-of-sight rule (own ship turns to
  starboard, at least onto the other's predicted position, and so passes astern of it), and
  (b) *not ahead of the bow*: remove candidates whose straight segment crosses the other
  vessel's course line ahead of the other's bow at the moment of crossing (both moving at
  constant velocity over the step, own ship reaching the candidate after ``horizon_s``).
* **Overtaking, Rule 13** (own ship overtakes): rule (b); with ``overtaking_side = "starboard"``
  also the line-of-sight rule (overtake keeping the other on own port side).
* **Stand-on, Rule 17(a)** (crossing stand-on, or being overtaken): keep course, i.e. keep only
  candidates within ``stand_on_half_angle_deg`` of own course over ground (the cone widened to
  the best-aligned allowed candidate when it holds none). The cone is narrow because the
  planner is stateless: a wide one lets the course drift step by step. Speed is the path
  speed of the maneuvering controller and is not the planner's to change.
  While own ship gives way to another vessel (head-on, crossing give-way or overtaking
  encounter acted on, with its CPA below ``safety_cpa_m``), the keep-course rule is suspended
  (noted): keeping out of the way takes precedence (Rules 2(b), 8). The CPA test uses the
  encounter safety distance, not the planners' wider risk (stepwise ``risk_margin_m``), so a
  vessel with no risk at that distance does not release the stand-on obligation.
* **Rule 17(b)/(c)** (:func:`stand_on_acts`, the one implementation both planners call): the
  stand-on vessel acts when the encounter's CPA is below the clearance
  ``min(safety_cpa_m, stand_on_clearance_factor * radius)`` and the closest approach is no farther
  ahead than ``stand_on_act_margin`` times the time the action needs - the planner's step (the
  waypoint chosen now is sailed over the next leg), the turn at ``stand_on_turn_rate_deg_s`` and
  the CPA growing from ``cpa`` to the clearance at the velocity change of a
  ``stand_on_turn_deg`` turn, ``2 u sin(turn / 2)`` (:func:`stand_on_act_time_s`) - and at most
  ``stand_on_act_tcpa_s`` (the give-way vessel is evidently not acting: a stateless planner
  cannot see more than the current CPA). Then the keep-course rule is dropped; if the other vessel
  is on own port side the candidates that turn to port of own course are removed (17(c); "on the
  port side" is a negative relative bearing, so a vessel fine on the port bow counts too); and a
  vessel coming up from astern (overtaken) is got out of the way of: only candidates heading at
  least ``stand_on_turn_deg`` off its course, to the side of its track line own ship is on
  (starboard when on the line), are kept (:func:`turn_away`).

An encounter is acted on when it has a situation and either a role or ``risk`` (the assessment
keeps an established role while the manoeuvre removes the risk, until the vessels are past and
clear; a labelled encounter without role or risk is ignored). Encounters are applied most urgent
first (give-way/head-on before stand-on, then by TCPA, then by distance). A rule that would
remove every remaining candidate is skipped and noted (:func:`narrow_mask`), so the result is
never empty when the input mask is not: the "fall back to the unfiltered set, never return
nothing" rule, applied rule by rule so that the rules that can hold still do.

Own course is ``OwnShip.course_rad`` (course over ground, the heading when nearly stopped); the
origin of the line of sight and of the candidate directions is the segment origin (the planner's
current waypoint), not own ship's present position.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.params.schema import field_spec
from guidance_service.world import Obstacle, OwnShip
from guidance_service.world.obstacles import ObstacleState, state_of

_EPS = 1e-9
_SIT_NONE = Situation.NONE
_ROLE_NONE = Role.NONE
_HEAD_ON = Situation.HEAD_ON
_CROSSING = Situation.CROSSING
_OVERTAKING = Situation.OVERTAKING
_OVERTAKEN = Situation.OVERTAKEN
_GIVE_WAY = Role.GIVE_WAY
_STAND_ON = Role.STAND_ON
_NOTE, _LOS, _MASK, _PORT, _CONE, _AWAY = range(6)


@dataclass(frozen=True, slots=True)
class ColregsFilterParams:
    """Tuning of the generalised decision module (no thesis counterpart; see module doc)."""

    stand_on_half_angle_deg: float = field_spec(
        5.0,
        lo=0.0,
        hi=90.0,
        unit="deg",
        doc="Rule 17(a) keep-course cone half angle about own course (widened to the best-aligned "
        "candidate if empty)",
    )
    safety_cpa_m: float = field_spec(
        2.5,
        lo=0.0,
        unit="m",
        doc="Rule 17(b): the stand-on vessel acts only for a CPA below this (and below "
        "stand_on_clearance_factor x radius); a give-way CPA below it suspends 17(a)",
    )
    stand_on_act_tcpa_s: float = field_spec(
        20.0, lo=0.0, unit="s", doc="Rule 17(b): ... and the closest approach is at most this far ahead"
    )
    stand_on_clearance_factor: float = field_spec(
        1.4,
        lo=0.0,
        unit="",
        doc="Rule 17(b): the stand-on vessel acts for a CPA below this times the obstacle's radius "
        "(and below safety_cpa_m)",
    )
    stand_on_turn_deg: float = field_spec(
        30.0,
        lo=0.0,
        hi=90.0,
        lo_open=True,
        unit="deg",
        doc="Rule 17(b): the action is a turn at least this far away from the other vessel's track",
    )
    stand_on_turn_rate_deg_s: float = field_spec(
        10.0, lo=0.0, unit="deg/s", doc="own turning rate used for the time the action needs (0: instant)"
    )
    stand_on_act_margin: float = field_spec(
        1.3,
        lo=1.0,
        unit="",
        doc="Rule 17(b): act when the TCPA is below this times the time the action needs",
    )
    overtaking_side: str = field_spec(
        "starboard",
        choices=("starboard", "either"),
        doc="Rule 13: 'starboard' also applies the line-of-sight rule when overtaking",
    )
    min_course_speed_mps: float = field_spec(
        0.01, lo=0.0, unit="m/s", doc="below this an obstacle has no course line (rule (b) skipped)"
    )

    @property
    def stand_on_half_angle_rad(self) -> float:
        return math.radians(self.stand_on_half_angle_deg)


@dataclass(frozen=True, slots=True)
class FilterResult:
    """``mask``: allowed candidates (bool array); ``notes``: which rule did what."""

    mask: np.ndarray
    notes: tuple[str, ...]


# --- single rules, vectorised over candidate displacements (dn, de) from the origin ---------


def starboard_of_line(line_n: float, line_e: float, dn: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Candidates strictly to starboard of the direction ``(line_n, line_e)``: NED cross product
    ``line x d > 1e-9 |line|`` (metres; a candidate on the line is not to starboard)."""
    return line_n * de - line_e * dn > _EPS * math.hypot(line_n, line_e)


def within_course(
    course_rad: float,
    half_angle_rad: float,
    dn: np.ndarray,
    de: np.ndarray,
    among: np.ndarray | None = None,
) -> np.ndarray:
    """Candidates whose direction from the origin is within ``half_angle_rad`` of ``course_rad``.

    The cone is widened, if needed, to the best-aligned candidate ``among`` the allowed ones
    (all if ``None``), so a grid without a node inside a narrow cone still keeps the course as
    well as it can instead of losing the rule.
    """
    norm = np.hypot(dn, de)
    cos_dev = (math.cos(course_rad) * dn + math.sin(course_rad) * de) / np.where(norm > 0.0, norm, 1.0)
    limit = math.cos(half_angle_rad)
    pool = cos_dev if among is None else cos_dev[among]
    if pool.size:
        limit = min(limit, float(pool.max()))
    return cos_dev >= limit - 1e-12


def no_port_turn(course_rad: float, dn: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Candidates not to port of ``course_rad`` (straight ahead and starboard turns kept)."""
    cross = math.cos(course_rad) * de - math.sin(course_rad) * dn
    return cross >= -_EPS * np.hypot(dn, de)


def not_ahead_of_bow(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    other: Obstacle,
    horizon_s: float,
    reach_m: float | None = None,
) -> np.ndarray:
    """Candidates whose segment does not cross ``other``'s course line ahead of its bow.

    ``reach_m`` (optional) bounds the candidates' distance from the origin: when the origin is
    farther than that from the course line no segment can cross it (all candidates kept, cheaply).

    Own ship moves ``origin -> origin + (dn, de)`` and the other ``p -> p + v horizon_s`` over
    the same interval ``s in [0, 1]``. With ``u`` the other's unit course vector, the signed
    side of own ship relative to the course line is ``c(s) = u x (own(s) - p)``, linear in ``s``
    (the line is fixed in space). If ``c`` changes sign at ``s*``, the crossing point's
    along-track distance ahead of the other's bow *at that moment* is
    ``a(s*) = u . (own(s*) - p) - s* |v| horizon_s``; ``a > 0`` is crossing ahead: removed.
    Requires a moving obstacle (the caller checks the speed).
    """
    keep = _not_ahead_of_bow(origin, dn, de, other, horizon_s, reach_m)
    return np.ones(dn.shape, dtype=bool) if keep is None else keep


def _not_ahead_of_bow(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    other: Obstacle,
    horizon_s: float,
    reach_m: float | None,
) -> np.ndarray | None:
    """:func:`not_ahead_of_bow`, ``None`` when it keeps every candidate (no array built)."""
    return _not_ahead_of_bow_state(origin, dn, de, state_of(other), other.speed_mps, horizon_s, reach_m)


def _not_ahead_of_bow_state(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    other: ObstacleState,
    speed: float,
    horizon_s: float,
    reach_m: float | None,
) -> np.ndarray | None:
    """:func:`_not_ahead_of_bow` for an obstacle given as its state and speed."""
    o_n, o_e, o_vn, o_ve = other[0], other[1], other[2], other[3]
    un = o_vn / speed
    ue = o_ve / speed
    rn0 = origin[0] - o_n
    re0 = origin[1] - o_e
    c0 = un * re0 - ue * rn0
    if reach_m is not None and abs(c0) > reach_m:
        return None
    c1 = c0 + (un * de - ue * dn)
    if c0 > 0.0:
        crosses = c1 <= 0.0
    elif c0 < 0.0:
        crosses = c1 >= 0.0
    else:  # on the course line already: leaving it is not crossing it
        return None
    denom = np.where(crosses, c0 - c1, 1.0)
    s = np.minimum(np.maximum(c0 / denom, 0.0), 1.0)
    along = un * (rn0 + s * dn) + ue * (re0 + s * de) - s * speed * horizon_s
    return ~(crosses & (along > 0.0))


# --- the decision module ---------------------------------------------------------------------


def stand_on_act_time_s(
    cpa_m: float, clearance_m: float, speed_mps: float, turn_rad: float, turn_rate_rps: float
) -> float:
    """Time the stand-on vessel needs to raise the CPA from ``cpa_m`` to ``clearance_m`` by a turn
    of ``turn_rad``: ``turn / rate + (clearance - cpa) / (2 u sin(turn / 2))``, the turn itself then
    the CPA growing at the change of own velocity ``|dv| = 2 u sin(turn / 2)`` (the CPA of two
    constant-velocity vessels changes at the relative velocity change times the time left).
    ``inf`` when own ship is (nearly) stopped; ``turn_rate_rps`` 0 means an instant turn."""
    gain = 2.0 * speed_mps * math.sin(0.5 * turn_rad)
    if gain <= _EPS:
        return math.inf
    t_turn = turn_rad / turn_rate_rps if turn_rate_rps > 0.0 else 0.0
    return t_turn + max(clearance_m - cpa_m, 0.0) / gain


def stand_on_acts(
    cpa_m: float,
    tcpa_s: float,
    clearance_m: float,
    speed_mps: float,
    turn_rad: float,
    turn_rate_rps: float,
    margin: float,
    max_tcpa_s: float,
    lead_s: float = 0.0,
) -> bool:
    """Rule 17(b) (both planners): the stand-on vessel acts alone when the closest approach is
    below ``clearance_m`` and no farther ahead than ``margin`` times the time its action needs,
    ``lead_s`` (the planner's step: a waypoint chosen now is sailed over the next leg) plus
    :func:`stand_on_act_time_s` at its present speed, and at most ``max_tcpa_s``: not earlier
    (17(a)(i), keep course and speed while the give-way vessel may still act) and not at the
    last moment (17(b))."""
    if not (cpa_m < clearance_m and 0.0 <= tcpa_s <= max_tcpa_s):
        return False
    need = lead_s + stand_on_act_time_s(cpa_m, clearance_m, speed_mps, turn_rad, turn_rate_rps)
    return tcpa_s <= margin * need


def turn_away_side(origin_n: float, origin_e: float, other: ObstacleState, speed: float) -> float:
    """The side, +1 (to starboard of the other vessel's course) or -1, away from its track line
    for own ship at the origin: the sign of ``u x (origin - p)`` (``u`` its unit course); +1 on the
    line (move out of its track to starboard). Requires ``speed > 0``."""
    c0 = (other[2] * (origin_e - other[1]) - other[3] * (origin_n - other[0])) / speed
    return -1.0 if c0 < 0.0 else 1.0


def turn_away(
    un: float, ue: float, side: float, sin_turn: float, dn: np.ndarray, de: np.ndarray
) -> np.ndarray:
    """Rule 17(b) action: candidates heading at least ``asin(sin_turn)`` to ``side`` of the other
    vessel's course ``(un, ue)`` (unit), i.e. ``side (u x d) >= sin_turn |d|``: own ship moves out of
    its track (overtaken) or turns away from it (crossing), never back towards it."""
    return side * (un * de - ue * dn) >= sin_turn * np.hypot(dn, de) - _EPS


def must_act(
    enc: Encounter, radius_m: float, speed_mps: float, params: ColregsFilterParams, lead_s: float = 0.0
) -> bool:
    """:func:`stand_on_acts` with the decision module's parameters: clearance
    ``min(safety_cpa_m, stand_on_clearance_factor * radius_m)``."""
    return stand_on_acts(
        enc.cpa_m,
        enc.tcpa_s,
        min(params.safety_cpa_m, params.stand_on_clearance_factor * radius_m),
        speed_mps,
        math.radians(params.stand_on_turn_deg),
        math.radians(params.stand_on_turn_rate_deg_s),
        params.stand_on_act_margin,
        params.stand_on_act_tcpa_s,
        lead_s,
    )


def gives_way(enc: Encounter) -> bool:
    """Own ship keeps out of the way in this encounter: head-on (Rule 14), crossing give-way
    (Rule 15) or overtaking (Rule 13)."""
    return (
        enc.situation is Situation.HEAD_ON
        or enc.situation is Situation.OVERTAKING
        or (enc.situation is Situation.CROSSING and enc.role is Role.GIVE_WAY)
    )


def acted_on(enc: Encounter) -> bool:
    """Whether the decision module applies a rule for this encounter: it has a situation and
    either a role or a risk of collision (module docstring)."""
    return enc.situation is not Situation.NONE and (enc.role is not Role.NONE or enc.risk)


def acted_on_positions(
    encounters: Sequence[Encounter], index: Sequence[int]
) -> tuple[list[Encounter], list[int]]:
    """The encounters :func:`acted_on` selects (in order) and their entries of the parallel
    ``index`` (e.g. ``PlannerInput.encounter_index``), without a function call per encounter."""
    chosen: list[Encounter] = []
    positions: list[int] = []
    for e, k in zip(encounters, index, strict=True):
        if e.situation is not _SIT_NONE and (e.role is not _ROLE_NONE or e.risk):  # acted_on(e)
            chosen.append(e)
            positions.append(k)
    return chosen, positions


def colregs_filter(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    own: OwnShip,
    encounters: Iterable[Encounter],
    obstacles: Mapping[str, Obstacle],
    horizon_s: float,
    params: ColregsFilterParams,
    mask: np.ndarray | None = None,
    reach_m: float | None = None,
) -> FilterResult:
    """Allowed candidates ``origin + (dn, de)`` under the encounters (rules in the module doc).

    ``obstacles`` maps obstacle id to the obstacle at the current time; ``horizon_s`` is the
    time own ship takes to reach a candidate (the planner's step time). ``mask`` restricts the
    starting set (e.g. the collision-free candidates). The returned mask is a subset of it and is
    non-empty whenever ``mask`` is. ``reach_m`` is ``sqrt(max(dn^2 + de^2))`` if the caller has it.
    """
    active = [e for e in encounters if acted_on(e)]
    states = [None if (o := obstacles.get(e.obstacle_id)) is None else state_of(o) for e in active]
    return colregs_filter_states(origin, dn, de, own, active, states, horizon_s, params, mask, reach_m)


def colregs_filter_states(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    own: OwnShip,
    active: Sequence[Encounter],
    states: Sequence[ObstacleState | None],
    horizon_s: float,
    params: ColregsFilterParams,
    mask: np.ndarray | None = None,
    reach_m: float | None = None,
) -> FilterResult:
    """:func:`colregs_filter` for the acted-on encounters ``active`` (:func:`acted_on`) with their
    obstacles' states (``None``: the encounter has no obstacle), so the caller need not build
    ``Obstacle`` objects."""
    if not active:
        return FilterResult(np.ones(dn.shape, dtype=bool) if mask is None else mask.copy(), ())
    n = dn.size
    allowed = (1 << n) - 1 if mask is None else mask_bits(mask.ravel())
    if reach_m is None:
        reach_m = float(np.sqrt(np.max(dn * dn + de * de))) if dn.size else 0.0
    allowed, notes = colregs_filter_bits(
        origin, dn.ravel(), de.ravel(), own.course_rad, active, states, horizon_s, params, allowed, reach_m,
        own.speed_mps,
    )  # fmt: skip
    return FilterResult(bits_mask(allowed, n).reshape(dn.shape), tuple(notes))


def mask_bits(mask: np.ndarray) -> int:
    """A 1-D boolean mask as a Python int, element ``i`` at bit ``i``."""
    return int.from_bytes(np.packbits(mask, bitorder="little").tobytes(), "little")


def bits_mask(bits: int, n: int) -> np.ndarray:
    """The inverse of :func:`mask_bits`: a new boolean array of ``n`` elements."""
    raw = np.frombuffer(bits.to_bytes((n + 7) >> 3, "little"), dtype=np.uint8)
    return np.unpackbits(raw, count=n, bitorder="little").view(bool)


def _row_bits(rows: np.ndarray) -> list[int]:
    """:func:`mask_bits` of each row of a 2-D boolean array (one packing call)."""
    packed = np.packbits(rows, axis=1, bitorder="little")
    width = packed.shape[1]
    if not width:
        return [0] * packed.shape[0]
    raw = packed.tobytes()
    return [int.from_bytes(raw[k : k + width], "little") for k in range(0, len(raw), width)]


def colregs_filter_bits(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    course: float,
    active: Sequence[Encounter],
    states: Sequence[ObstacleState | None],
    horizon_s: float,
    params: ColregsFilterParams,
    allowed: int,
    reach_m: float,
    own_speed_mps: float = 0.0,
) -> tuple[int, list[str]]:
    """:func:`colregs_filter_states` on 1-D candidates with the masks as bitsets (bit ``i`` =
    candidate ``i``), own course ``course`` (``OwnShip.course_rad``) and ``reach_m`` given: the
    allowed set in, the narrowed set and the notes out. Each rule's mask is built with numpy (the
    line-of-sight and the not-ahead-of-bow rules of all encounters in one array operation each)
    and packed once; the narrowing is then ``&`` and ``bit_count`` on Python ints."""
    notes: list[str] = []
    if not active:
        return allowed, notes
    cos_c, sin_c = math.cos(course), math.sin(course)
    min_speed = max(params.min_course_speed_mps, _EPS)
    # most urgent first: give-way/head-on before stand-on, then by TCPA (past: last), then by
    # distance; sorted() compares only the keys and is stable
    keys = []
    for e in active:
        sit = e.situation
        tcpa = e.tcpa_s
        stand = sit is _OVERTAKEN or (sit is _CROSSING and e.role is _STAND_ON)
        keys.append((1 if stand else 0, tcpa if tcpa >= 0.0 else math.inf, e.distance_m))
    giving_way: list[str] | None = None  # built when a stand-on encounter needs it
    # pass 1 (plain floats): the rules in the order they apply, notes in between
    plan: list[tuple[str, str, int, int]] = []  # (obstacle id, rule name or note, kind, row)
    lines: list[list[float]] = [[], [], []]  # line of sight north, east, threshold 1e-9 |line|
    ln, le, lt = lines
    bows: list[tuple[float, float, float, float, float, float, float]] = []
    o_n0, o_e0 = origin[0], origin[1]
    aways: list[tuple[float, float, float]] = []  # the other's unit course, the side away from it
    sin_turn = math.sin(math.radians(params.stand_on_turn_deg))
    for i in sorted(range(len(keys)), key=keys.__getitem__):
        enc = active[i]
        other = states[i]
        oid = enc.obstacle_id
        if other is None:
            plan.append((oid, f"{oid}: encounter without obstacle, ignored", _NOTE, 0))
            continue
        o_n, o_e, o_vn, o_ve = other[0], other[1], other[2], other[3]
        pn = o_n + o_vn * horizon_s
        pe = o_e + o_ve * horizon_s
        los_n = pn - o_n0
        los_e = pe - o_e0
        forward = los_n * cos_c + los_e * sin_c > 0.0  # forward of own beam
        sit = enc.situation
        if sit is _HEAD_ON:
            if forward:
                plan.append((oid, "Rule 14 starboard of line of sight", _LOS, len(ln)))
                ln.append(los_n)
                le.append(los_e)
                lt.append(_EPS * math.hypot(los_n, los_e))
        elif sit is _CROSSING and enc.role is _GIVE_WAY:
            if forward:
                plan.append((oid, "Rule 15 starboard of line of sight", _LOS, len(ln)))
                ln.append(los_n)
                le.append(los_e)
                lt.append(_EPS * math.hypot(los_n, los_e))
            speed = math.hypot(o_vn, o_ve)  # Obstacle.speed_mps
            if speed >= min_speed:
                row = _bow_row(o_n0, o_e0, other, speed, reach_m, bows)
                plan.append((oid, "Rule 15 not ahead of bow", _MASK, row))
        elif sit is _OVERTAKING:
            speed = math.hypot(o_vn, o_ve)
            if speed >= min_speed:
                row = _bow_row(o_n0, o_e0, other, speed, reach_m, bows)
                plan.append((oid, "Rule 13 not ahead of bow", _MASK, row))
            if forward and params.overtaking_side == "starboard":
                plan.append((oid, "Rule 13 starboard of line of sight", _LOS, len(ln)))
                ln.append(los_n)
                le.append(los_e)
                lt.append(_EPS * math.hypot(los_n, los_e))
        elif sit is _OVERTAKEN or (sit is _CROSSING and enc.role is _STAND_ON):  # stand-on
            if must_act(enc, other[4], own_speed_mps, params, horizon_s):
                plan.append((oid, f"{oid}: Rule 17(b) stand-on acts (cpa {enc.cpa_m:.2f} m)", _NOTE, 0))
                if enc.relative_bearing_rad < 0.0:  # port side, also within the bow sector
                    plan.append((oid, "Rule 17(c) no port turn", _PORT, 0))
                speed = math.hypot(o_vn, o_ve)
                if sit is _OVERTAKEN and speed >= min_speed:  # out of the overtaking vessel's track
                    plan.append((oid, "Rule 17(b) turn away from its track", _AWAY, len(aways)))
                    aways.append((o_vn / speed, o_ve / speed, turn_away_side(o_n0, o_e0, other, speed)))
                continue
            if giving_way is None:
                safety = params.safety_cpa_m
                giving_way = [  # gives_way(e), inline
                    e.obstacle_id
                    for e in active
                    if (
                        (s := e.situation) is _HEAD_ON
                        or s is _OVERTAKING
                        or (s is _CROSSING and e.role is _GIVE_WAY)
                    )
                    and e.cpa_m < safety
                ]
            if giving_way:
                note = f"{oid}: Rule 17(a) suspended, giving way to {', '.join(giving_way)}"
                plan.append((oid, note, _NOTE, 0))
            else:
                plan.append((oid, "Rule 17(a) keep course", _CONE, 0))
    # the rule masks as bitsets, each family in one array operation
    sight = _row_bits(_starboard_rows(lines, dn, de)) if ln else []
    full = (1 << dn.shape[0]) - 1
    bow = [full ^ b for b in _row_bits(_ahead_of_bow_rows(bows, dn, de, horizon_s))] if bows else []
    port: int | None = None
    # pass 2: narrow rule by rule (each rule that would empty the set is skipped), as _narrow
    kept = allowed.bit_count()
    for oid, name, kind, row in plan:
        if kind == _NOTE:
            notes.append(name)
            continue
        if kind == _LOS:
            rule = sight[row]
        elif kind == _MASK:
            if row < 0:  # keeps every candidate
                if not kept:
                    notes.append(f"{oid}: {name} would remove all candidates, skipped")
                continue
            rule = bow[row]
        elif kind == _PORT:
            if port is None:
                port = mask_bits(no_port_turn(course, dn, de))
            rule = port
        elif kind == _AWAY:
            rule = mask_bits(turn_away(*aways[row], sin_turn, dn, de))
        else:
            among = bits_mask(allowed, dn.shape[0])
            rule = mask_bits(within_course(course, params.stand_on_half_angle_rad, dn, de, among))
        narrowed = allowed & rule
        k = narrowed.bit_count()
        if not k:
            notes.append(f"{oid}: {name} would remove all candidates, skipped")
            continue
        if k < kept:
            notes.append(f"{oid}: {name} removed {kept - k}")
        allowed, kept = narrowed, k
    return allowed, notes


def _bow_row(
    o_n0: float,
    o_e0: float,
    other: ObstacleState,
    speed: float,
    reach_m: float,
    bows: list[tuple[float, float, float, float, float, float, float]],
) -> int:
    """The scalar part of :func:`_not_ahead_of_bow_state` for the origin ``(o_n0, o_e0)``: -1
    when the rule keeps every candidate, else the row of its parameters appended to ``bows``."""
    un = other[2] / speed
    ue = other[3] / speed
    rn0 = o_n0 - other[0]
    re0 = o_e0 - other[1]
    c0 = un * re0 - ue * rn0
    if abs(c0) > reach_m or not (c0 > 0.0 or c0 < 0.0):  # far from the course line, or on it
        return -1
    bows.append((un, ue, rn0, re0, c0, 1.0 if c0 > 0.0 else -1.0, speed))
    return len(bows) - 1


def _ahead_of_bow_rows(
    bows: Sequence[tuple[float, float, float, float, float, float, float]],
    dn: np.ndarray,
    de: np.ndarray,
    horizon_s: float,
) -> np.ndarray:
    """The candidates :func:`_not_ahead_of_bow_state` removes, one row per ``bows`` entry (its
    scalar part, :func:`_bow_row`), with the same arithmetic element by element; the side test
    ``c1 <= 0`` (``c0 > 0``) or ``c1 >= 0`` (``c0 < 0``) is ``sign(c0) c1 <= 0`` (exact)."""
    if len(bows) == 1:  # plain floats: the same values, fewer numpy calls
        un, ue, rn0, re0, c0, sign, speed = bows[0]
    else:
        un, ue, rn0, re0, c0, sign, speed = np.array(bows).T[:, :, None]
    c1 = c0 + (un * de - ue * dn)
    crosses = c1 * sign <= 0.0
    s = c0 / np.where(crosses, c0 - c1, 1.0)
    np.maximum(s, 0.0, out=s)
    np.minimum(s, 1.0, out=s)
    along = un * (rn0 + s * dn) + ue * (re0 + s * de) - s * speed * horizon_s
    return (crosses & (along > 0.0)).reshape(len(bows), dn.shape[0])


def _starboard_rows(lines: list[list[float]], dn: np.ndarray, de: np.ndarray) -> np.ndarray:
    """:func:`starboard_of_line` for several lines at once, one row per line (the same values);
    the lines as three lists: north, east and the threshold ``1e-9 |line|`` (``math.hypot``)."""
    if len(lines[0]) == 1:
        return (lines[0][0] * de - lines[1][0] * dn > lines[2][0])[None, :]
    a, b, thr = np.array(lines)[:, :, None]
    return a * de - b * dn > thr


def _narrow(
    allowed: np.ndarray, kept: int, rule: np.ndarray | None, oid: str, name: str, notes: list[str]
) -> tuple[np.ndarray, int]:
    """:func:`narrow_mask` for the rule ``name`` of obstacle ``oid``, with ``kept`` the number of
    allowed candidates (counted once, not per rule); ``rule`` ``None`` keeps every candidate."""
    if rule is None:
        if not kept:
            notes.append(f"{oid}: {name} would remove all candidates, skipped")
        return allowed, kept
    narrowed = allowed & rule
    k = int(np.count_nonzero(narrowed))
    if not k:
        notes.append(f"{oid}: {name} would remove all candidates, skipped")
        return allowed, kept
    if k < kept:
        notes.append(f"{oid}: {name} removed {kept - k}")
    return narrowed, k


def narrow_mask(allowed: np.ndarray, rule: np.ndarray, name: str, notes: list[str]) -> np.ndarray:
    """``allowed & rule``, unless that is empty: then ``allowed`` (the rule is skipped). Notes
    what happened."""
    narrowed = allowed & rule
    kept = np.count_nonzero(narrowed)
    if not kept:
        notes.append(f"{name} would remove all candidates, skipped")
        return allowed
    removed = np.count_nonzero(allowed) - kept
    if removed:
        notes.append(f"{name} removed {removed}")
    return narrowed


def algorithm2_head_on_flag(
    current: tuple[float, float],
    target: tuple[float, float],
    obstacles: Iterable[Obstacle],
    d_y: float,
    n_h: int,
    tol_mps: float = 1e-9,
) -> int:
    """The thesis' literal decision module, Algorithm 2 with condition (5.5), for reference.

    Returns ``head_on_flag``: 0 when some obstacle moves along x only (``v_y = 0``), is within
    ``n_h d_y`` of own ship in y, and lies between own ship and the target in x; 1 otherwise.
    Only valid for the thesis' simplified geometry (Fig. 5.3a); the planners use
    :func:`colregs_filter` instead.
    """
    xc, yc = current
    xt = target[0]
    for o in obstacles:
        if (
            abs(o.velocity_east_mps) <= tol_mps
            and abs(o.east_m - yc) <= n_h * d_y
            and (o.north_m - xc) * (o.north_m - xt) < 0.0
        ):
            return 0
    return 1
