"""The COLREGs evaluation of a recorded run: per target the situation at onset and its checks,
per run C8 and C9 (``docs/evaluation.md``; the spec's checks table).

Applies (spec): head-on C1, C1b, C2, C3, C4a, C4b; crossing give-way C1, C1b, C2, C3, C5;
crossing stand-on C1, C1b, C6a_course, C6a_speed, C6b, C6c; overtaken the same without C6c
(Rule 17(c) is for crossings); overtaking C1, C1b, C2, C3, C7; no encounter C1 only. Every run
C8a and C9; C8b when the run has both a give-way (head-on, crossing give-way, overtaking) and a
stand-on (crossing stand-on, overtaken) target.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from guidance_service.evaluation import checks as c
from guidance_service.evaluation.checks import CheckResult, Encounter
from guidance_service.evaluation.geometry import motion
from guidance_service.evaluation.onset import (
    CROSSING,
    GIVE_WAY,
    HEAD_ON,
    NONE,
    OVERTAKEN,
    OVERTAKING,
    STAND_ON,
    classify,
    onset_index,
    past_and_clear_index,
    relative,
)
from guidance_service.evaluation.params import CSE1_LENGTH_M, EvaluationParams
from guidance_service.evaluation.tracks import Mission, OwnTrajectory, TargetTrajectory


@dataclass(frozen=True, slots=True)
class TargetResult:
    """One target: situation and own role at onset, onset and CPA times, min distance, checks.

    situation: head_on | crossing | overtaking | overtaken | none;
    role: give_way | stand_on | overtaking | overtaken | none."""

    id: str
    situation: str
    role: str
    onset_t_s: float | None
    cpa_t_s: float
    min_distance_m: float
    checks: tuple[CheckResult, ...]

    @property
    def passed(self) -> bool:
        return all(ch.passed for ch in self.checks)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        return tuple(ch for ch in self.checks if not ch.passed)


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Per-target results and the run checks (C8a, C8b, C9), with the scale judged at."""

    targets: tuple[TargetResult, ...]
    run_checks: tuple[CheckResult, ...]
    length_scale: float = 1.0
    time_scale: float = 1.0
    own_length_m: float = CSE1_LENGTH_M
    """Own-ship length the ranges are also reported in."""

    @property
    def compliant(self) -> bool:
        """Every check of every target and every run check passes."""
        return all(t.passed for t in self.targets) and all(ch.passed for ch in self.run_checks)


_GIVE_WAY_ROLES = (GIVE_WAY, OVERTAKING)
_STAND_ON_ROLES = (STAND_ON, OVERTAKEN)


def _checks(e: Encounter, role: str, p: EvaluationParams) -> list[CheckResult]:
    out = [c.c1b_no_collision_course(e, p)]
    if e.situation == HEAD_ON:
        out += [
            c.c2_substantial_action(e, p),
            c.c3_early_action(e, p),
            c.c4_no_port_alteration(e, p),
            c.c4_port_to_port(e, p),
        ]
    elif e.situation == CROSSING and role == GIVE_WAY:
        out += [c.c2_substantial_action(e, p), c.c3_early_action(e, p), c.c5_not_ahead(e, p)]
    elif role in _STAND_ON_ROLES:
        out += [c.c6_keep_course(e, p), c.c6_keep_speed(e, p), c.c6_act_in_extremis(e, p)]
        if e.situation == CROSSING:
            out.append(c.c6_no_port_for_port(e, p))
    elif e.situation == OVERTAKING:
        out += [c.c2_substantial_action(e, p), c.c3_early_action(e, p), c.c7_no_cut_in(e, p)]
    return out


def evaluate(
    own: OwnTrajectory,
    targets: Sequence[TargetTrajectory],
    mission: Mission,
    params: EvaluationParams = EvaluationParams(),  # noqa: B008 - frozen, immutable default
) -> Evaluation:
    """Judge a recorded run: one :class:`TargetResult` per target (in order) and the run checks.

    Targets are interpolated onto own ship's sample times; their ids must be unique."""
    p = params
    ids = [tg.id for tg in targets]
    if len(set(ids)) != len(ids):
        raise ValueError(f"target ids must be unique, got {ids}")
    t = own.t_s
    om = motion(
        t,
        own.velocity_north_mps,
        own.velocity_east_mps,
        own.heading_rad,
        p.course_window_s,
        p.underway_fraction,
    )  # type: ignore[arg-type]
    # the first sample whose trailing window is full (before it the mean course is biased)
    k_full = int(np.searchsorted(t, t[0] + p.course_window_s - 1e-9, side="left"))
    results: list[TargetResult] = []
    distances: list[np.ndarray] = []
    stand_on_checks: list[CheckResult] = []
    roles: set[str] = set()
    for tg in targets:
        tn, te, tvn, tve = tg.at(t)
        tm = motion(t, tvn, tve, None, p.course_window_s, 0.0)
        rel = relative(own.north_m, own.east_m, om, tn, te, tm)
        distances.append(rel.distance_m)
        k_min = int(np.argmin(rel.distance_m))
        c1 = c.c1_safe_passing(rel.distance_m, t, tg.radius_m, p)
        k_on = onset_index(rel, tg.radius_m, p)
        situation, role = NONE, NONE
        if k_on is not None:
            u_os = float(om.speed_mps[max(k_on, om.k_underway)])
            beta, alpha = float(rel.beta_rad[k_on]), float(rel.alpha_rad[k_on])
            situation, role = classify(beta, alpha, u_os, float(tm.speed_mps[k_on]), p)
        if situation == NONE:
            results.append(
                TargetResult(
                    tg.id,
                    NONE,
                    NONE,
                    None if k_on is None else float(t[k_on]),
                    float(t[k_min]),
                    float(rel.distance_m[k_min]),
                    (c1,),
                )
            )
            continue
        assert k_on is not None
        k_ref = k_on if k_on < max(om.k_underway, 1) else max(k_on, k_full)
        k_from = max(k_on, om.k_underway)  # the CPA of the pass, once own ship is under way
        k_cpa = k_from + int(np.argmin(rel.distance_m[k_from:]))
        k_ref = min(k_ref, k_cpa)
        k_pc = past_and_clear_index(rel, k_cpa, p)
        e = Encounter(t, rel, om.course_rad, om.speed_mps, tg.radius_m, situation, k_on, k_ref, k_cpa, k_pc)
        checks = [c1, *_checks(e, role, p)]
        roles.add(role)
        if role in _STAND_ON_ROLES:
            stand_on_checks += [ch for ch in checks if ch.name.startswith("C6")]
        results.append(
            TargetResult(
                tg.id,
                situation,
                role,
                float(t[k_on]),
                float(t[k_cpa]),
                float(rel.distance_m[k_min]),
                tuple(checks),
            )
        )
    run = [c.c8_all_clear(distances, [tg.radius_m for tg in targets], p)]
    if roles & set(_GIVE_WAY_ROLES) and roles & set(_STAND_ON_ROLES):
        run.append(c.c8_stand_on_kept(stand_on_checks))
    run.append(c.c9_mission(t, own.north_m, own.east_m, mission, p))
    return Evaluation(tuple(results), tuple(run), p.length_scale, p.time_scale, p.own_length_m)
