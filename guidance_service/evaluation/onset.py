"""The encounter with one target: its onset, the classification at onset (entry criteria), its
CPA and the moment it is past and clear.

* **Onset** k_on: the first sample at which there is a risk of collision: the target is within
  ``risk_range_m`` and the straight-line prediction from the windowed velocities has
  CPA < max(k_L risk_cpa_m, r_i) with 0 <= TCPA <= k_T risk_tcpa_s (t = 0 if it already is).
  A target slower than ``stationary_speed_mps`` (k_V-scaled) is an obstacle: no encounter.
* **Reference course** chi_0 and speed u_0: own ship's at k_ref - the course at the onset, not
  the initial course of the run. Before own ship is under way (k_u) its course is its heading
  and its speed its median speed (geometry.motion: a vessel about to get under way), so an
  encounter that exists from t = 0 is judged against the initial heading: k_ref = k_on when
  k_on < max(k_u, 1) - also for own ship under way from t = 0 (k_u = 0) with the encounter at
  t = 0, judged against its course at t = 0 (a full window later would already hold the
  manoeuvre) - else max(k_on, k_window), k_window the first sample with a full
  ``course_window_s`` of history (before it the windowed course is not a mean over the window).
* **Entry criteria** at k_on (Woerner et al. 2019; NTNU colav-simulator ``evaluator.yaml``):
  overtaking |alpha| >= 112.5 deg, |beta| < 45 deg, u_OS > u_TS; overtaken the mirror image;
  head-on |beta| < 13 deg and |alpha| < 13 deg; else crossing, 0 <= beta <= 112.5 deg give-way
  (beta = 0 exactly, a target dead ahead that is not head-on, is given way to), -112.5 <= beta < 0
  stand-on; a target farther aft than 112.5 deg that is not overtaking is no encounter.
* **CPA** k_cpa: the sample of minimum distance from k_on, or from k_u when own ship is not yet
  under way at the onset, to the end of the run (one encounter per target: the first). Before
  k_u own ship is judged as a vessel about to get under way; a range that opens only while it
  gets under way (a slower target ahead) is not the passing, whose CPA comes later even when it
  is wider than the starting range (else the windows [onset, CPA] of C2 and C3 are one sample
  and no action can pass).
* **Past and clear** k_pc: the first sample from k_cpa on at which the range is opening and the
  target is at least ``clear_bearing_deg`` off own bow (abaft the beam by 22.5 deg), or beyond
  the encounter ring; the last sample if never. Every duty lasts until then (Rule 8(d)).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from guidance_service.evaluation.geometry import Motion, cpa, relative_bearing
from guidance_service.evaluation.params import EvaluationParams

HEAD_ON, CROSSING, OVERTAKING, OVERTAKEN, NONE = "head_on", "crossing", "overtaking", "overtaken", "none"
GIVE_WAY, STAND_ON = "give_way", "stand_on"


class Relative(NamedTuple):
    """Own ship and one target over the run: range, beta, alpha (rad), predicted CPA and TCPA
    (from the windowed velocities), the target's course and speed."""

    distance_m: np.ndarray
    beta_rad: np.ndarray
    alpha_rad: np.ndarray
    dcpa_m: np.ndarray
    tcpa_s: np.ndarray
    target_course_rad: np.ndarray
    target_speed_mps: np.ndarray


def relative(
    own_n: np.ndarray,
    own_e: np.ndarray,
    own: Motion,
    tgt_n: np.ndarray,
    tgt_e: np.ndarray,
    tgt: Motion,
) -> Relative:
    dn, de = tgt_n - own_n, tgt_e - own_e
    dcpa, tcpa = cpa(
        dn, de, tgt.velocity_north_mps - own.velocity_north_mps, tgt.velocity_east_mps - own.velocity_east_mps
    )
    return Relative(
        np.hypot(dn, de),
        relative_bearing(own_n, own_e, tgt_n, tgt_e, own.course_rad),
        relative_bearing(tgt_n, tgt_e, own_n, own_e, tgt.course_rad),
        dcpa,
        tcpa,
        tgt.course_rad,
        tgt.speed_mps,
    )


def risk(rel: Relative, radius_m: float, p: EvaluationParams) -> np.ndarray:
    """Samples with a risk of collision (module docstring, onset)."""
    return (
        (rel.distance_m <= p.dist(p.risk_range_m))
        & (rel.dcpa_m < p.safe_distance_m(p.risk_cpa_m, radius_m))
        & (rel.tcpa_s >= 0.0)
        & (rel.tcpa_s <= p.time(p.risk_tcpa_s))
        & (rel.target_speed_mps >= p.speed(p.stationary_speed_mps))
    )


def onset_index(rel: Relative, radius_m: float, p: EvaluationParams) -> int | None:
    """The first sample with a risk of collision, or None."""
    r = risk(rel, radius_m, p)
    return int(np.argmax(r)) if bool(r.any()) else None


def classify(
    beta_rad: float, alpha_rad: float, own_speed_mps: float, target_speed_mps: float, p: EvaluationParams
) -> tuple[str, str]:
    """``(situation, role)`` from the entry criteria (module docstring)."""
    b, a = abs(np.degrees(beta_rad)), abs(np.degrees(alpha_rad))
    beta_deg = float(np.degrees(beta_rad))
    if a >= p.overtaking_abaft_deg and b < p.overtaking_ahead_deg and own_speed_mps > target_speed_mps:
        return OVERTAKING, OVERTAKING
    if b >= p.overtaking_abaft_deg and a < p.overtaking_ahead_deg and target_speed_mps > own_speed_mps:
        return OVERTAKEN, OVERTAKEN
    if b < p.head_on_deg and a < p.head_on_deg:
        return HEAD_ON, GIVE_WAY
    if 0.0 <= beta_deg <= p.crossing_deg:
        return CROSSING, GIVE_WAY
    if -p.crossing_deg <= beta_deg < 0.0:
        return CROSSING, STAND_ON
    return NONE, NONE


def past_and_clear_index(rel: Relative, k_cpa: int, p: EvaluationParams) -> int:
    """The first sample from ``k_cpa`` at which the target is past and clear (module docstring)."""
    d = rel.distance_m
    n = d.shape[0]
    opening = np.zeros(n, dtype=bool)
    opening[1:] = d[1:] > d[:-1]
    clear = opening & (
        (np.abs(rel.beta_rad) >= np.radians(p.clear_bearing_deg)) | (d > p.dist(p.risk_range_m))
    )
    clear[:k_cpa] = False
    return int(np.argmax(clear)) if bool(clear.any()) else n - 1
