"""The COLREGs decision module: which candidate waypoints an encounter picture allows.

The thesis' decision module (Algorithm 2, eq. (5.5)) only recognises a head-on vessel moving
along the x axis between own ship and the target, and then removes the candidates "on the port
side of the robot" (Fig. 5.3a). This module generalises it to any geometry and to the other
situations, using the :class:`~guidance_service.encounters.types.Encounter` objects of the
encounter assessment, on candidate displacements ``(dn, de)`` from the segment origin (the
current waypoint). This module holds the parameters and the single rules both planners call
(Rule 17(b) :func:`stand_on_acts`, :func:`bow_line` / :func:`crosses_ahead`, :func:`turn_away`,
...); the navigation function applies the rule set in one compiled kernel
(``_nf_kernels.colregs_rules``; reference: ``tests/oracles/colregs_reference.py``), the stream
function in ``stream_function._apply_rules``.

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
  ahead than ``stand_on.act_margin`` times the time the action needs - the planner's step (the
  waypoint chosen now is sailed over the next leg), the turn at ``stand_on.turn_rate_deg_s`` and
  the CPA growing from ``cpa`` to the clearance at the velocity change of a
  ``stand_on.turn_deg`` turn, ``2 u sin(turn / 2)`` (:func:`stand_on_act_time_s`) - and at most
  ``stand_on.act_tcpa_s`` (the give-way vessel is evidently not acting: a stateless planner
  cannot see more than the current CPA). Then the keep-course rule is dropped; if the other vessel
  is on own port side the candidates that turn to port of own course are removed (17(c); "on the
  port side" is a negative relative bearing, so a vessel fine on the port bow counts too); and a
  vessel coming up from astern (overtaken) is got out of the way of: only candidates heading at
  least ``stand_on.turn_deg`` off its course, to the side of its track line own ship is on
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
from collections.abc import Iterable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.params.schema import field_spec
from guidance_service.world import Obstacle
from guidance_service.world.obstacles import ObstacleState, state_of

_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class StandOnParams:
    """The stand-on vessel's Rule 17(b) action (:func:`stand_on_acts`), one record for both planners
    (``guidance.nf.colregs.stand_on``, ``guidance.sf.stand_on``)."""

    act_tcpa_s: float = field_spec(
        20.0, lo=0.0, unit="s", doc="Rule 17(b): ... and the closest approach is at most this far ahead"
    )
    turn_deg: float = field_spec(
        30.0,
        lo=0.0,
        hi=90.0,
        lo_open=True,
        unit="deg",
        doc="Rule 17(b): the action is a turn at least this far away from the other vessel's track",
    )
    turn_rate_deg_s: float = field_spec(
        10.0, lo=0.0, unit="deg/s", doc="own turning rate used for the time the action needs (0: instant)"
    )
    act_margin: float = field_spec(
        1.3,
        lo=1.0,
        unit="",
        doc="Rule 17(b): act when the TCPA is below this times the time the action needs",
    )
    hold_range_factor: float = field_spec(
        3.0,
        lo=0.0,
        unit="",
        doc="Rule 17(a) window: beyond this times the obstacle's radius (the evaluator's 3000 m over "
        "the radius' 1000 m) the stand-on vessel acts only at the latest moment; inside it, as soon as "
        "the CPA is below the clearance (0: no window, the timing rule everywhere)",
    )
    crossing_turn: bool = field_spec(
        True,
        doc="Rule 17(b) in a crossing: the action is a turn at least turn_deg to starboard of the onset "
        "course (of own course without a duty)",
    )
    band_deg: float = field_spec(
        10.0,
        lo=0.0,
        hi=90.0,
        unit="deg",
        doc="Rule 17(a) with a duty: the keep-course cone is about the onset course while own course "
        "is within this of it (the evaluator's C6a band), else about own course (an action is kept)",
    )

    def keep_course_ref(self, course_rad: float, onset_rad: float) -> float:
        """The keep-course cone's reference: ``onset_rad`` while ``course_rad`` is within
        ``band_deg`` of it (``cos`` of the difference ``>= cos(band)``), else ``course_rad``;
        ``course_rad`` without an onset (``nan``)."""
        if onset_rad != onset_rad:
            return course_rad
        near = math.cos(course_rad) * math.cos(onset_rad) + math.sin(course_rad) * math.sin(onset_rad)
        return onset_rad if near >= math.cos(math.radians(self.band_deg)) else course_rad


#: keys of the flat layout before :class:`StandOnParams` -> their key now (a clear error names it)
STAND_ON_RENAMED = {
    "stand_on_turn_deg": "stand_on.turn_deg",
    "stand_on_turn_rate_deg_s": "stand_on.turn_rate_deg_s",
    "stand_on_act_margin": "stand_on.act_margin",
}


@dataclass(frozen=True, slots=True)
class ColregsFilterParams:
    """Tuning of the generalised decision module (no thesis counterpart; see module doc)."""

    RENAMED_KEYS: ClassVar[dict[str, str]] = {
        **STAND_ON_RENAMED,
        "stand_on_act_tcpa_s": "stand_on.act_tcpa_s",
    }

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
    stand_on_clearance_factor: float = field_spec(
        1.4,
        lo=0.0,
        unit="",
        doc="Rule 17(b): the stand-on vessel acts for a CPA below this times the obstacle's radius "
        "(and below safety_cpa_m)",
    )
    stand_on: StandOnParams = field_spec(StandOnParams(), doc="Rule 17(b) action (StandOnParams)")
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


class BowLine(NamedTuple):
    """The other vessel's course line as seen from the segment origin (:func:`bow_line`): its unit
    course ``(un, ue)``, the origin relative to it ``(rn0, re0)``, own signed side
    ``c0 = u x (origin - p)`` (m) and its speed (m/s)."""

    un: float
    ue: float
    rn0: float
    re0: float
    c0: float
    speed: float


def bow_line(
    origin_n: float, origin_e: float, other: ObstacleState, speed: float, reach_m: float
) -> BowLine | None:
    """The not-ahead-of-bow rule's line for own ship at the origin, ``None`` when the rule keeps
    every candidate: the origin farther than ``reach_m`` (the candidates' largest distance from
    the origin) from the course line, or on it (leaving the line is not crossing it). Requires
    ``speed = |v| > 0``."""
    un = other[2] / speed
    ue = other[3] / speed
    rn0 = origin_n - other[0]
    re0 = origin_e - other[1]
    c0 = un * re0 - ue * rn0
    if abs(c0) > reach_m or not (c0 > 0.0 or c0 < 0.0):  # far from the course line, on it, or nan
        return None
    return BowLine(un, ue, rn0, re0, c0, speed)


def crosses_ahead(line: BowLine, dn: float, de: float, horizon_s: float) -> bool:
    """Whether the segment ``origin -> origin + (dn, de)`` crosses the other vessel's course line
    ahead of its bow (Rules 13, 15: removed).

    Own ship and the other move over the same interval ``s in [0, 1]`` (the other ``p -> p + v
    horizon_s``). Own side of the fixed line, ``c(s) = u x (own(s) - p)``, is linear in ``s``; if it
    changes sign at ``s*`` the crossing point lies ``a(s*) = u . (own(s*) - p) - s* |v| horizon_s``
    ahead of the other's bow at that moment; ``a > 0`` is crossing ahead."""
    un, ue, rn0, re0, c0, speed = line
    c1 = c0 + (un * de - ue * dn)
    if c1 <= 0.0 if c0 > 0.0 else c1 >= 0.0:
        s = min(max(c0 / (c0 - c1), 0.0), 1.0)
        return un * (rn0 + s * dn) + ue * (re0 + s * de) - s * speed * horizon_s > 0.0
    return False


def altered_from(course_rad: float, alteration_rad: float, dn: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Rules 8(b), 16: candidates heading at least ``|alteration_rad|`` off ``course_rad`` (the
    onset course): to starboard when ``alteration_rad > 0``, to either side when ``< 0``; i.e.
    ``u x d >= sin|alteration| |d|`` (``|u x d|`` either side), a turn between the alteration and
    its supplement (never a reversal)."""
    cross = math.cos(course_rad) * de - math.sin(course_rad) * dn
    if alteration_rad < 0.0:
        cross = np.abs(cross)
    return cross >= math.sin(abs(alteration_rad)) * np.hypot(dn, de) - _EPS


def not_ahead_of_bow(
    origin: tuple[float, float],
    dn: np.ndarray,
    de: np.ndarray,
    other: Obstacle,
    horizon_s: float,
    reach_m: float | None = None,
) -> np.ndarray:
    """Candidates ``origin + (dn, de)`` whose segment does not cross ``other``'s course line ahead
    of its bow (:func:`crosses_ahead`), as a boolean array. ``reach_m`` bounds the candidates'
    distance from the origin (computed when ``None``). Requires a moving obstacle."""
    if reach_m is None:
        reach_m = float(np.sqrt(np.max(dn * dn + de * de))) if dn.size else 0.0
    line = bow_line(origin[0], origin[1], state_of(other), other.speed_mps, reach_m)
    if line is None:
        return np.ones(dn.shape, dtype=bool)
    pairs = zip(dn.ravel().tolist(), de.ravel().tolist(), strict=True)
    flat = [not crosses_ahead(line, a, b, horizon_s) for a, b in pairs]
    return np.array(flat, dtype=bool).reshape(dn.shape)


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
    range_m: float = math.inf,
    hold_range_m: float = 0.0,
) -> bool:
    """Rules 17(a)(ii), 17(b) (both planners): whether the stand-on vessel acts alone. Never while
    the closest approach is at or above ``clearance_m`` or behind. Inside the 17(a) window
    (``range_m <= hold_range_m``, the present centre distance) it acts as soon as the give-way
    vessel has evidently not acted (the CPA still below the clearance; 17(a)(ii)). Beyond it
    (17(a)(i), keep course and speed) only when the closest approach is no farther ahead than
    ``margin`` times the time its action needs, ``lead_s`` (the planner's step: a waypoint chosen
    now is sailed over the next leg) plus :func:`stand_on_act_time_s` at its present speed, and
    at most ``max_tcpa_s``: the latest moment the action still keeps the clearance (17(b))."""
    if not (cpa_m < clearance_m and tcpa_s >= 0.0):
        return False
    if range_m <= hold_range_m:
        return True
    if tcpa_s > max_tcpa_s:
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
    ``min(safety_cpa_m, stand_on_clearance_factor * radius_m)``, the 17(a) window
    ``stand_on.hold_range_factor * radius_m`` about the encounter's range."""
    return stand_on_acts(
        enc.cpa_m,
        enc.tcpa_s,
        min(params.safety_cpa_m, params.stand_on_clearance_factor * radius_m),
        speed_mps,
        math.radians(params.stand_on.turn_deg),
        math.radians(params.stand_on.turn_rate_deg_s),
        params.stand_on.act_margin,
        params.stand_on.act_tcpa_s,
        lead_s,
        enc.distance_m,
        params.stand_on.hold_range_factor * radius_m,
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
    Only valid for the thesis' simplified geometry (Fig. 5.3a); the planners use the generalised
    rules of this module instead.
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
