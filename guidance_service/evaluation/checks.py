"""The checks C1-C9 of the evaluation spec, one small pure function each.

Per-target checks take an :class:`Encounter` (own ship and one target over the run, with the
indices of :mod:`guidance_service.evaluation.onset`); dchi = wrap(chi - chi_0), + = starboard.
Thresholds are the scaled fields of :class:`EvaluationParams`; distance thresholds never go
below the target's keep-out radius (hull overlap is a collision whatever the scale). Sources:
Woerner et al. (2019) [W]; Hagen et al. (2023) and the NTNU colav-simulator [N]; Krasowski and
Althoff (2021), CommonOcean rules R_G1-G5 [C]. ``value`` and ``threshold`` are in the units the
check names (m, s, deg); an infinite value means "never" (no such time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from guidance_service.evaluation.onset import HEAD_ON, Relative
from guidance_service.evaluation.params import EvaluationParams
from guidance_service.evaluation.tracks import Mission


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One pass/fail check: its measured value and the threshold it was held to."""

    name: str
    passed: bool
    value: float
    threshold: float
    note: str = ""


class Encounter(NamedTuple):
    """Own ship and one target over the run, with the encounter's indices and reference."""

    t_s: np.ndarray
    rel: Relative
    own_course_rad: np.ndarray
    own_speed_mps: np.ndarray
    radius_m: float
    situation: str
    k_on: int
    k_ref: int
    k_cpa: int
    k_pc: int

    @property
    def dchi_rad(self) -> np.ndarray:
        """wrap(chi - chi_0), chi_0 = own course at k_ref (+ = starboard)."""
        d = self.own_course_rad - self.own_course_rad[self.k_ref]
        return (d + np.pi) % (2.0 * np.pi) - np.pi

    @property
    def u0_mps(self) -> float:
        return float(self.own_speed_mps[self.k_ref])


def _deg(x: float) -> float:
    return float(np.degrees(x))


def _lengths(d_m: float, p: EvaluationParams) -> str:
    return f"{d_m:.2f} m = {d_m / p.own_length_m:.2f} own-ship lengths"


def _collision_course(e: Encounter, p: EvaluationParams, horizon_s: float) -> np.ndarray:
    """Samples at which the straight-line prediction is a collision within ``horizon_s``."""
    d_coll = p.safe_distance_m(p.collision_m, e.radius_m)
    return (e.rel.dcpa_m < d_coll) & (e.rel.tcpa_s >= 0.0) & (e.rel.tcpa_s <= horizon_s)


def c1_safe_passing(
    distance_m: np.ndarray, t_s: np.ndarray, radius_m: float, p: EvaluationParams
) -> CheckResult:
    """C1 (Rules 8(d), 16) over the whole run: min d >= max(k_L safe_passing_m, r_i) [W], [N]."""
    k = int(np.argmin(distance_m))
    d = float(distance_m[k])
    thr = p.safe_distance_m(p.safe_passing_m, radius_m)
    if d < radius_m:
        kind = f"collision: hull overlap (radius {radius_m:.2f} m)"
    elif d < p.dist(p.collision_m):
        kind = "collision (scaled collision distance)"
    elif d < p.dist(p.near_miss_m):
        kind = "near miss"
    else:
        kind = "safe" if d >= thr else "closer than the safe passing distance"
    return CheckResult("C1", d >= thr, d, thr, f"{kind}; min distance {_lengths(d, p)} at t = {t_s[k]:.1f} s")


def c1b_no_collision_course(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C1b [C] R_G1: from the reference sample until past and clear, never a predicted collision
    (CPA below the collision distance) within k_T collision_horizon_s; value = shortest such TCPA."""
    thr = p.time(p.collision_horizon_s)
    cc = _collision_course(e, p, thr)[e.k_ref : e.k_pc + 1]
    if not cc.any():
        return CheckResult("C1b", True, math.inf, thr, "never on a short-horizon collision course")
    k = e.k_ref + int(np.argmax(cc))
    tc = float(np.min(e.rel.tcpa_s[e.k_ref : e.k_pc + 1][cc]))
    return CheckResult("C1b", False, tc, thr, f"on a collision course from t = {e.t_s[k]:.1f} s")


def c2_substantial_action(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C2 (Rules 8(b), 16) [W]: over [onset, CPA], max |dchi| >= substantial_course_deg, or (not
    head-on) a speed cut to at most (1 - substantial_speed_fraction) u_0; value = max |dchi| (deg)."""
    sl = slice(e.k_ref, e.k_cpa + 1)
    turn = _deg(float(np.max(np.abs(e.dchi_rad[sl]))))
    u0 = e.u0_mps
    cut = 1.0 - float(np.min(e.own_speed_mps[sl])) / u0 if u0 > 0.0 else 0.0
    by_speed = e.situation != HEAD_ON and cut >= p.substantial_speed_fraction
    ok = turn >= p.substantial_course_deg or by_speed
    note = f"max course change {turn:.1f} deg, speed cut {100.0 * cut:.0f} %"
    if by_speed:
        note += " (passes by the speed cut)"
    return CheckResult("C2", ok, turn, p.substantial_course_deg, note)


def c3_early_action(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C3 (Rules 8(a), 16) [C] R_G3-G5, [W] stage 3. If own ship is ever (onset to CPA) on a
    collision course with TTC <= k_T early_ttc_s (first such time t_c), it must begin a manoeuvre
    (|dchi| >= early_manoeuvre_deg) by t_c + k_T early_manoeuvre_s and be off the collision course
    by t_c + k_T early_resolved_s (CPA at least the collision distance, whatever the TTC, or
    past); or it began that manoeuvre while the range was above
    k_L early_range_m. value = manoeuvre start - t_c (s; negative = before; inf = never)."""
    thr = p.time(p.early_manoeuvre_s)
    cc = _collision_course(e, p, p.time(p.early_ttc_s))
    cc[: e.k_ref] = False
    cc[e.k_cpa + 1 :] = False
    if not cc.any():
        return CheckResult("C3", True, 0.0, thr, "never on a collision course within the TTC limit")
    k_c = int(np.argmax(cc))
    t_c = float(e.t_s[k_c])
    man = np.abs(e.dchi_rad) >= np.radians(p.early_manoeuvre_deg)
    man[: e.k_ref] = False
    if not man[: e.k_cpa + 1].any():
        return CheckResult("C3", False, math.inf, thr, f"collision course at t = {t_c:.1f} s, no manoeuvre")
    k_m = int(np.argmax(man))
    delay = float(e.t_s[k_m]) - t_c
    d_coll = p.safe_distance_m(p.collision_m, e.radius_m)
    off = (e.rel.dcpa_m >= d_coll) | (e.rel.tcpa_s < 0.0)  # resolved: no predicted collision at all
    off[:k_c] = False
    k_r = int(np.argmax(off)) if off.any() else e.t_s.shape[0] - 1
    resolved = float(e.t_s[k_r]) - t_c <= p.time(p.early_resolved_s)
    far = float(e.rel.distance_m[k_m]) > p.dist(p.early_range_m)
    ok = (delay <= thr and resolved) or far
    note = (
        f"collision course at t = {t_c:.1f} s, manoeuvre at t = {e.t_s[k_m]:.1f} s "
        f"(range {e.rel.distance_m[k_m]:.2f} m), resolved at t = {e.t_s[k_r]:.1f} s"
    )
    return CheckResult("C3", ok, delay, thr, note)


def c4_no_port_alteration(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C4a (Rule 14) [W]: from onset until past and clear, min dchi >= -port_alteration_deg."""
    sl = slice(e.k_ref, e.k_pc + 1)
    k = e.k_ref + int(np.argmin(e.dchi_rad[sl]))
    v = _deg(float(e.dchi_rad[k]))
    thr = -p.port_alteration_deg
    note = (
        f"most port course {v:.1f} deg at t = {e.t_s[k]:.1f} s; past and clear at t = {e.t_s[e.k_pc]:.1f} s"
    )
    return CheckResult("C4a", v >= thr, v, thr, note)


def c4_port_to_port(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C4b (Rule 14): at CPA the target is on own port side (beta < 0) and own ship on the
    target's port side (alpha < 0); value = beta at CPA (deg)."""
    b = _deg(float(e.rel.beta_rad[e.k_cpa]))
    a = _deg(float(e.rel.alpha_rad[e.k_cpa]))
    return CheckResult("C4b", b < 0.0 and a < 0.0, b, 0.0, f"at CPA beta {b:.1f} deg, alpha {a:.1f} deg")


def c5_not_ahead(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C5 (Rules 15, 16) [W]: own ship does not pass ahead of the stand-on target: alpha at CPA
    outside the open interval give_way_contact_deg; threshold = the nearer bound. A port
    alteration beyond port_alteration_deg is noted (not failed: Rule 15 forbids crossing ahead,
    not the port turn)."""
    lo, hi = p.give_way_contact_deg
    a = _deg(float(e.rel.alpha_rad[e.k_cpa]))
    ok = not (lo < a < hi)
    thr = lo if abs(a - lo) <= abs(a - hi) else hi
    port = _deg(float(np.min(e.dchi_rad[e.k_ref : e.k_pc + 1])))
    note = f"alpha at CPA {a:.1f} deg (ahead when in ({lo:g}, {hi:g}))"
    if port < -p.port_alteration_deg:
        note += f"; flagged: port alteration {port:.1f} deg"
    return CheckResult("C5", ok, a, thr, note)


def c6_keep_course(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C6a course (Rule 17(a)) [W]: while the range exceeds k_L stand_on_range_m (onset to CPA),
    |dchi| <= stand_on_course_deg; value = the largest |dchi| there (deg)."""
    sl = slice(e.k_ref, e.k_cpa + 1)
    far = e.rel.distance_m[sl] > p.dist(p.stand_on_range_m)
    v = _deg(float(np.max(np.abs(e.dchi_rad[sl][far])))) if far.any() else 0.0
    return CheckResult(
        "C6a_course",
        v <= p.stand_on_course_deg,
        v,
        p.stand_on_course_deg,
        f"while range > {p.dist(p.stand_on_range_m):.2f} m",
    )


def c6_keep_speed(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C6a speed (Rule 17(a)) [W]: while the range exceeds k_L stand_on_range_m (onset to CPA),
    |u / u_0 - 1| <= stand_on_speed_fraction; value = the largest |u / u_0 - 1| there."""
    sl = slice(e.k_ref, e.k_cpa + 1)
    far = e.rel.distance_m[sl] > p.dist(p.stand_on_range_m)
    u0 = e.u0_mps
    v = float(np.max(np.abs(e.own_speed_mps[sl][far] / u0 - 1.0))) if far.any() and u0 > 0.0 else 0.0
    return CheckResult("C6a_speed", v <= p.stand_on_speed_fraction, v, p.stand_on_speed_fraction)


def _acted(e: Encounter, p: EvaluationParams) -> np.ndarray:
    u0 = e.u0_mps
    dev = (
        np.abs(e.own_speed_mps / u0 - 1.0) > p.stand_on_speed_fraction
        if u0 > 0.0
        else np.zeros_like(e.t_s, bool)
    )
    return (np.abs(e.dchi_rad) > np.radians(p.stand_on_course_deg)) | dev


def c6_act_in_extremis(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C6b (Rule 17(b)) [W]: own ship has acted (left the C6a course or speed band) before the
    range falls below k_L stand_on_act_m; value = the range when it first acted (onset to CPA),
    or the minimum range if it never acted."""
    thr = p.dist(p.stand_on_act_m)
    act = _acted(e, p)
    act[: e.k_ref] = False
    act[e.k_cpa + 1 :] = False
    if act.any():
        k = int(np.argmax(act))
        v = float(e.rel.distance_m[k])
        return CheckResult("C6b", v >= thr, v, thr, f"acted at t = {e.t_s[k]:.1f} s")
    v = float(np.min(e.rel.distance_m[e.k_ref : e.k_cpa + 1]))
    return CheckResult("C6b", v >= thr, v, thr, "never acted")


def c6_no_port_for_port(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C6c (Rule 17(c)) [W]: before the target's CPA, no alteration to port beyond
    port_alteration_deg while the target is on own port side; value = the most port dchi then (deg)."""
    sl = slice(e.k_ref, e.k_cpa + 1)
    port_side = e.rel.beta_rad[sl] < 0.0
    v = _deg(float(np.min(e.dchi_rad[sl][port_side]))) if port_side.any() else 0.0
    v = min(v, 0.0)
    return CheckResult("C6c", v >= -p.port_alteration_deg, v, -p.port_alteration_deg)


def c7_no_cut_in(e: Encounter, p: EvaluationParams) -> CheckResult:
    """C7 (Rule 13) [W]: at CPA own ship is not within overtaking_cut_in_deg of the overtaken
    vessel's bow: |alpha_CPA| >= the threshold (keeping clear until past and clear is C1)."""
    a = abs(_deg(float(e.rel.alpha_rad[e.k_cpa])))
    return CheckResult(
        "C7", a >= p.overtaking_cut_in_deg, a, p.overtaking_cut_in_deg, f"|alpha| at CPA {a:.1f} deg"
    )


def c8_all_clear(
    distances_m: Sequence[np.ndarray], radii_m: Sequence[float], p: EvaluationParams
) -> CheckResult:
    """C8a (Rules 8(d), 8(e)): C1 for all targets at once; value = the smallest margin
    min over t and targets of (d_i(t) - C1 threshold_i) (m)."""
    if not distances_m:
        return CheckResult("C8a", True, math.inf, 0.0, "no targets")
    m = min(
        float(np.min(d)) - p.safe_distance_m(p.safe_passing_m, r)
        for d, r in zip(distances_m, radii_m, strict=True)
    )
    return CheckResult("C8a", m >= 0.0, m, 0.0)


def c8_stand_on_kept(stand_on_checks: Sequence[CheckResult]) -> CheckResult:
    """C8b (Rules 8(e), 17(c)): with give-way and stand-on targets in one run, every stand-on
    duty (C6) still holds; value = the number of failing C6 checks."""
    bad = [c.name for c in stand_on_checks if not c.passed]
    return CheckResult("C8b", not bad, float(len(bad)), 0.0, ", ".join(bad))


def c9_mission(
    t_s: np.ndarray, north_m: np.ndarray, east_m: np.ndarray, mission: Mission, p: EvaluationParams
) -> CheckResult:
    """C9: within max(k_L goal_radius_m, arrival radius) of the goal within transit_factor x the
    straight-line transit time; value = the time it first gets there (s; inf = never)."""
    r = max(p.dist(p.goal_radius_m), mission.arrival_radius_m)
    d = np.hypot(north_m - mission.goal_m[0], east_m - mission.goal_m[1])
    thr = p.transit_factor * mission.straight_time_s
    there = d <= r + 1e-9
    v = float(t_s[int(np.argmax(there))] - t_s[0]) if there.any() else math.inf
    return CheckResult("C9", v <= thr, v, thr, f"goal radius {r:.2f} m; final distance {d[-1]:.2f} m")
