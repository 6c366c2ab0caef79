"""The decision module's COLREGs rules in numpy on bitsets: the reference of the one production
implementation, the kernel :func:`guidance_service.planners._nf_kernels.colregs_rules` (through
``navigation_function._colregs_compiled``). Encounters are looked up by obstacle id (or given
with their states); ``tests/test_nf_kernels.py`` holds the kernel to it (the same allowed set
and notes)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.planners.colregs_filter import (
    ColregsFilterParams,
    acted_on,
    altered_from,
    bow_line,
    must_act,
    no_port_turn,
    turn_away,
    turn_away_side,
    within_course,
)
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
_NOTE, _LOS, _MASK, _PORT, _CONE, _AWAY, _SUBST = range(7)
_ONSET_NAME = "Rule 8(d) no port of the onset course until past and clear"
_SUBST_NAME = "Rule 8(b) substantial alteration from the onset course"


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
    onsets: Sequence[float] = (),
    alterations: Sequence[float] = (),
) -> tuple[int, list[str]]:
    """:func:`colregs_filter_states` on 1-D candidates with the masks as bitsets (bit ``i`` =
    candidate ``i``), own course ``course`` (``OwnShip.course_rad``) and ``reach_m`` given: the
    allowed set in, the narrowed set and the notes out. Each rule's mask is built with numpy (the
    line-of-sight and the not-ahead-of-bow rules of all encounters in one array operation each)
    and packed once; the narrowing is then ``&`` and ``bit_count`` on Python ints. ``onsets``
    (parallel to ``active``, ``nan``: none) is own course at the onset of each encounter's duty:
    head-on and crossing give-way then keep no candidate to port of it, and the stand-on cone
    is about it while ``course`` is within ``stand_on.band_deg`` of it; ``alterations`` (parallel,
    0: none) the give-way alteration still required from it (:func:`altered_from`)."""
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
    sin_turn = math.sin(math.radians(params.stand_on.turn_deg))
    alts: list[tuple[float, float]] = []  # the onset course and the required alteration
    refs: list[float] = [course]  # the reference course of each encounter's no-port and cone rules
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
        onset = onsets[i] if onsets else math.nan
        ref = len(refs)
        refs.append(course if onset != onset else onset)
        cone = len(refs)
        refs.append(params.stand_on.keep_course_ref(course, onset))
        alt = alterations[i] if alterations and onset == onset else 0.0
        subst = len(alts)
        alts.append((onset, alt))
        if sit is _HEAD_ON:
            if forward:
                plan.append((oid, "Rule 14 starboard of line of sight", _LOS, len(ln)))
                ln.append(los_n)
                le.append(los_e)
                lt.append(_EPS * math.hypot(los_n, los_e))
            if onset == onset:
                plan.append((oid, _ONSET_NAME, _PORT, ref))
            if alt != 0.0:
                plan.append((oid, _SUBST_NAME, _SUBST, subst))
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
            if onset == onset:
                plan.append((oid, _ONSET_NAME, _PORT, ref))
            if alt != 0.0:
                plan.append((oid, _SUBST_NAME, _SUBST, subst))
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
            if alt != 0.0:
                plan.append((oid, _SUBST_NAME, _SUBST, subst))
        elif sit is _OVERTAKEN or (sit is _CROSSING and enc.role is _STAND_ON):  # stand-on
            if must_act(enc, other[4], own_speed_mps, params, horizon_s):
                plan.append((oid, f"{oid}: Rule 17(b) stand-on acts (cpa {enc.cpa_m:.2f} m)", _NOTE, 0))
                if enc.relative_bearing_rad < 0.0:  # port side, also within the bow sector
                    plan.append((oid, "Rule 17(c) no port turn", _PORT, 0))
                speed = math.hypot(o_vn, o_ve)
                if sit is _OVERTAKEN and speed >= min_speed:  # out of the overtaking vessel's track
                    plan.append((oid, "Rule 17(b) turn away from its track", _AWAY, len(aways)))
                    aways.append((o_vn / speed, o_ve / speed, turn_away_side(o_n0, o_e0, other, speed)))
                elif sit is _CROSSING and params.stand_on.crossing_turn:  # starboard of the onset course
                    plan.append((oid, "Rule 17(b) substantial starboard alteration", _AWAY, len(aways)))
                    aways.append((math.cos(refs[ref]), math.sin(refs[ref]), 1.0))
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
                plan.append((oid, "Rule 17(a) keep course", _CONE, cone))
    # the rule masks as bitsets, each family in one array operation
    sight = _row_bits(_starboard_rows(lines, dn, de)) if ln else []
    full = (1 << dn.shape[0]) - 1
    bow = [full ^ b for b in _row_bits(_ahead_of_bow_rows(bows, dn, de, horizon_s))] if bows else []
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
            rule = mask_bits(no_port_turn(refs[row], dn, de))
        elif kind == _SUBST:
            rule = mask_bits(altered_from(*alts[row], dn, de))
        elif kind == _AWAY:
            rule = mask_bits(turn_away(*aways[row], sin_turn, dn, de))
        else:
            among = bits_mask(allowed, dn.shape[0])
            rule = mask_bits(within_course(refs[row], params.stand_on_half_angle_rad, dn, de, among))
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
    """:func:`bow_line` for the origin ``(o_n0, o_e0)``: -1 when the rule keeps every candidate,
    else the row of its parameters appended to ``bows``."""
    line = bow_line(o_n0, o_e0, other, speed, reach_m)
    if line is None:
        return -1
    un, ue, rn0, re0, c0, _ = line
    bows.append((un, ue, rn0, re0, c0, 1.0 if c0 > 0.0 else -1.0, speed))
    return len(bows) - 1


def _ahead_of_bow_rows(
    bows: Sequence[tuple[float, float, float, float, float, float, float]],
    dn: np.ndarray,
    de: np.ndarray,
    horizon_s: float,
) -> np.ndarray:
    """The candidates :func:`crosses_ahead` removes, one row per ``bows`` entry (its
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
