"""Duties that last until past and clear: the role of each encounter and own course at its onset.

The assessment (:mod:`~guidance_service.encounters.assessment`) labels an encounter at one
instant and keeps an established label until the range opens beyond the safety distance. The
COLREGs duties last longer (Rules 8(d), 13(d), 14, 16, 17; the evaluator's "past and clear",
docs/evaluation.md): a :class:`Duty` per obstacle id remembers the situation, the role and own
course over ground at the onset (the reference course chi_0 of the evaluator) until

* head-on and overtaking (give way): the other vessel is **past and clear** -
  after its CPA (``tcpa_s <= 0``, the range opening) and at least ``clear_bearing_deg`` off own
  bow (22.5 deg abaft the beam) or farther than ``clear_range_m`` - the evaluator's definition
  (``evaluation.onset.past_and_clear_index``) on the instantaneous geometry - and, overtaking,
  not before the assessment has released the overtaking label (Rule 13(d): own ship
  ``overtaking_clear_m`` ahead along the other's course);
* crossing give-way and stand on (crossing stand-on, overtaken): the **CPA** (``tcpa_s <= 0``):
  Rule 17 binds the stand-on vessel until the closest approach (the evaluator's C6 window), and
  a give-way vessel that has passed astern of a crosser can turn back without crossing ahead of
  it (held longer, a crosser moving away on a similar course kept own ship from its goal);
  a stand-on duty also ends earlier when the risk has gone (``risk`` false: the CPA is above the
  safe distance, the give-way vessel has acted), so own ship resumes its way.

A duty is created when an encounter has a role and a risk of collision and is closing
(``tcpa_s > 0``); while it lasts, the encounter handed to the planners carries the duty's
situation and role (so the rules stay on after the assessment has released it) and the onset
course (``PlannerInput.onset_courses``). An encounter past its CPA (``tcpa_s <= 0``) without a
duty (and not overtaking), or stand-on without a duty and without risk, is handed on released
(role none, no risk): the assessment's own memory would otherwise keep e.g. the stand-on
keep-course rule on after the closest approach or after the risk has gone.
Pure functions; the memory is the immutable mapping the caller keeps (``GuidanceState.duties``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.params.schema import field_spec


@dataclass(frozen=True, slots=True)
class DutyParams:
    """When a duty ends (module docstring)."""

    enabled: bool = field_spec(
        True, doc="remember each encounter's role and onset course until past and clear"
    )
    clear_bearing_deg: float = field_spec(
        112.5,
        lo=90.0,
        hi=180.0,
        unit="deg",
        doc="give-way duty ends after the CPA with the other at least this far off own bow (22.5 deg "
        "abaft the beam; evaluation.clear_bearing_deg)",
    )
    clear_range_m: float = field_spec(
        18.0,
        lo=0.0,
        lo_open=True,
        unit="m",
        doc="... or after the CPA farther than this (the evaluator's 12 NM risk range at k_L = 8.1e-4)",
    )
    substantial_deg: float = field_spec(
        35.0,
        lo=0.0,
        hi=80.0,
        unit="deg",
        doc="Rules 8(b), 16: a give-way action alters at least this far from the onset course (the "
        "evaluator's 30 deg, plus the weave of the path); 0 = no such rule",
    )
    substantial_hold_s: float = field_spec(
        10.0,
        lo=0.0,
        unit="s",
        doc="... held for this long before the CPA (the evaluator's course window: the windowed "
        "course then shows the whole alteration)",
    )


@dataclass(frozen=True, slots=True)
class Duty:
    """Own ship's duty towards one vessel, from the onset until past and clear (module docstring).
    ``onset_course_rad``: own course over ground at the onset (NED, rad); ``onset_bearing_rad``:
    the other's relative bearing then (< 0: on own port side)."""

    obstacle_id: str
    situation: Situation
    role: Role
    onset_time_s: float
    onset_course_rad: float
    onset_bearing_rad: float
    altered_s: float = 0.0
    """How long own course has been altered substantially (:func:`substantial`) since the onset."""
    updated_s: float = math.nan
    """The time of the last update (``nan``: the onset)."""

    @property
    def gives_way(self) -> bool:
        return self.role is Role.GIVE_WAY


def _duty_role(e: Encounter) -> Role:
    """The role of an encounter as a duty: give way in head-on, crossing give-way and overtaking;
    stand on in crossing stand-on and overtaken."""
    sit = e.situation
    if sit is Situation.OVERTAKEN or (sit is Situation.CROSSING and e.role is Role.STAND_ON):
        return Role.STAND_ON
    return Role.GIVE_WAY


def past_and_clear(duty: Duty, e: Encounter, params: DutyParams) -> bool:
    """Whether ``duty`` has ended at the geometry ``e`` (module docstring): after the CPA, and for a
    head-on or overtaking duty also ``|beta| >= clear_bearing_deg`` or ``distance > clear_range_m``
    (overtaking: and the assessment no longer overtaking)."""
    if duty.role is Role.STAND_ON and not e.risk:  # the risk has gone: own ship may resume
        return True
    if e.tcpa_s > 0.0:
        return False
    if duty.role is Role.STAND_ON or duty.situation is Situation.CROSSING:
        return True
    if e.situation is Situation.OVERTAKING:  # Rule 13(d): the assessment's "finally past and clear"
        return False
    return (
        abs(e.relative_bearing_rad) >= math.radians(params.clear_bearing_deg)
        or e.distance_m > params.clear_range_m
    )


def substantial(duty: Duty, course_rad: float, params: DutyParams) -> bool:
    """Whether ``course_rad`` is a substantial alteration from the duty's onset course: at least
    ``substantial_deg`` (less 1 deg for the candidate grid) to starboard (head-on, crossing
    give-way) or to either side (overtaking)."""
    dev = math.remainder(course_rad - duty.onset_course_rad, math.tau)
    need = math.radians(params.substantial_deg - 1.0)
    return abs(dev) >= need if duty.situation is Situation.OVERTAKING else dev >= need


def _with_role(
    e: Encounter, role: Role, rule: str, risk: bool, situation: Situation | None = None
) -> Encounter:
    """``e`` with another role, rule, risk (and situation): ``dataclasses.replace`` written out
    (it is called for many encounters at every planning step)."""
    return Encounter(
        e.obstacle_id,
        e.situation if situation is None else situation,
        role,
        rule,
        e.side,
        e.distance_m,
        e.relative_bearing_rad,
        e.aspect_rad,
        e.course_difference_rad,
        e.cpa_m,
        e.tcpa_s,
        risk,
    )


class DutyView(NamedTuple):
    """:func:`update_duties`: the duties and the encounters as the planners see them, with, parallel
    to them, each encounter's onset course (``nan``: no duty) and the alteration still required from
    it (rad; > 0: to starboard, < 0: ``|value|`` to either side, 0: none); both empty without duties."""

    duties: dict[str, Duty]
    encounters: tuple[Encounter, ...]
    onset_courses: tuple[float, ...]
    alterations: tuple[float, ...]


def update_duties(
    previous: Mapping[str, Duty],
    encounters: Sequence[Encounter],
    own_course_rad: float,
    t_s: float,
    params: DutyParams,
) -> DutyView:
    """The duties after the assessment ``encounters`` at time ``t_s`` with own course over ground
    ``own_course_rad`` (the course sailed since the last update); the encounters as the planners
    see them (an ongoing duty's situation and role restored where the assessment released them),
    the onset courses and the required alterations: a give-way duty before its CPA requires
    ``substantial_deg`` until own course has been substantially altered for
    ``substantial_hold_s``. A vessel no longer assessed (out of range, gone) has no duty. With
    ``params.enabled`` false: no duties, the encounters unchanged."""
    if not params.enabled:
        return DutyView({}, tuple(encounters), (), ())
    duties: dict[str, Duty] = {}
    out: list[Encounter] = []
    onsets: list[float] = []
    alter: list[float] = []
    any_duty = False
    need = math.radians(params.substantial_deg)
    nan = math.nan
    sit_none, overtaking, role_none, stand_on, give_way = (
        Situation.NONE,
        Situation.OVERTAKING,
        Role.NONE,
        Role.STAND_ON,
        Role.GIVE_WAY,
    )
    for e in encounters:
        oid = e.obstacle_id
        duty = previous.get(oid) if previous else None
        if duty is not None and past_and_clear(duty, e, params):
            duty = None
        tcpa = e.tcpa_s
        if duty is None and e.risk and tcpa > 0.0 and e.role is not role_none and e.situation is not sit_none:
            duty = Duty(
                oid, e.situation, _duty_role(e), t_s, own_course_rad, e.relative_bearing_rad, 0.0, t_s
            )
        if duty is None:
            if (tcpa <= 0.0 and (e.risk or e.role is not role_none) and e.situation is not overtaking) or (
                e.role is stand_on and not e.risk
            ):
                e = _with_role(e, role_none, "", False)  # past, or a stand-on without risk: released
            out.append(e)
            onsets.append(nan)
            alter.append(0.0)
            continue
        gives_way = duty.role is give_way
        if gives_way and need > 0.0:
            dt = t_s - duty.updated_s
            if dt > 0.0 and substantial(duty, own_course_rad, params):
                duty = replace(duty, altered_s=duty.altered_s + dt, updated_s=t_s)
            elif dt != 0.0:
                duty = replace(duty, updated_s=t_s)
        any_duty = True
        duties[oid] = duty
        if e.situation is not duty.situation or e.role is role_none:
            e = _with_role(e, stand_on if duty.role is stand_on else give_way, e.rule, e.risk, duty.situation)
        out.append(e)
        onsets.append(duty.onset_course_rad)
        required = gives_way and need > 0.0 and tcpa > 0.0 and duty.altered_s < params.substantial_hold_s
        alter.append(0.0 if not required else (-need if duty.situation is overtaking else need))
    if not any_duty:
        return DutyView(duties, tuple(out), (), ())
    return DutyView(duties, tuple(out), tuple(onsets), tuple(alter))
