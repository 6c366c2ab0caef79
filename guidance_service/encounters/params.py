"""Parameters of the encounter assessment (replaces the head-on test (5.5) of Algorithm 2).

Defaults are scaled to the thesis' set-up: a 20 m x 20 m basin (Table 7.2), obstacles of
keep-out radius r_i = 1.5 m and the "obstacle is close" radius R = 2 m of eq. (5.6) (Tables
7.3-7.4), own ship at ~0.2 m/s and obstacles at ~0.1 m/s (chapter 7).

Sources of the angular defaults:

* Rule 13(b): a vessel is overtaking when "coming up with another vessel from a direction more
  than 22.5 degrees abaft her beam", i.e. own ship's bearing from the other's bow is in
  (112.5, 247.5) deg. This value is exact (the rule text), not a tuning choice.
* Rule 14 gives no number ("ahead or nearly ahead", "reciprocal or nearly reciprocal courses").
  Published classifiers use a bow sector of about +-6 deg (the value usually attributed to Tam
  & Bucknall, 2010) up to +-10..15 deg (e.g. the sectors evaluated by Woerner, 2016) and a
  reciprocal-course tolerance of about +-10..20 deg (a course difference within 170..190 deg is
  common). We take the wider bow sector, +-10 deg, because the thesis' vessels are small and
  slow and the basin is short (an early, unambiguous head-on label matters more than in open
  sea), and +-15 deg for reciprocal courses. These literature ranges are quoted from secondary
  summaries of those works, not re-derived here.

Distances and times (basin scale, not from the literature):

* ``safety_distance_m`` = 2.5 m: r_i = 1.5 m plus 1 m of margin, just above the thesis' R = 2 m
  at which its planners switch to COLREGs-constrained waypoints (eq. (5.6)).
* ``tcpa_horizon_s`` = 60 s: at the chapter-7 closing speeds (0.1..0.3 m/s) that is 6..18 m, i.e.
  one basin width; a closest approach further out is not a risk yet.
* ``assessment_range_m`` = 12 m: more than half the basin diagonal from its centre; beyond it an
  obstacle is pruned (not assessed at all).
* ``min_speed_mps`` = 0.02 m/s: a fifth of the obstacles' 0.1 m/s; slower means "not underway",
  i.e. a plain obstacle with no COLREGs role.
* ``overtaking_clear_m`` = 5 m: Rule 13(d) "until she is finally past and clear": the assessment
  keeps the overtaking encounter (and the planners' rules for it) until the overtaking vessel is
  this far ahead of the other, so it does not cut across the other's course line close ahead.
"""

from __future__ import annotations

from dataclasses import dataclass

from guidance_service.params.schema import ParamError, field_spec


@dataclass(frozen=True, slots=True)
class EncounterParams:
    """Thresholds of :func:`guidance_service.encounters.assessment.assess` (degrees at the edge)."""

    safety_distance_m: float = field_spec(
        2.5,
        lo=0.0,
        lo_open=True,
        unit="m",
        doc="CPA below this (or the obstacle's radius if larger) is a risk of collision; "
        "r_i = 1.5 m plus 1 m margin (Tables 7.3-7.4)",
    )
    tcpa_horizon_s: float = field_spec(
        60.0, lo=0.0, lo_open=True, unit="s", doc="a closest approach later than this is not a risk yet"
    )
    head_on_sector_deg: float = field_spec(
        10.0,
        lo=0.0,
        hi=45.0,
        lo_open=True,
        unit="deg",
        doc="Rule 14 'ahead or nearly ahead': half-angle each side of the bow, for both vessels "
        "(literature +-6..15 deg)",
    )
    reciprocal_tolerance_deg: float = field_spec(
        15.0,
        lo=0.0,
        hi=45.0,
        lo_open=True,
        unit="deg",
        doc="Rule 14 'nearly reciprocal courses': |course difference - 180 deg| below this "
        "(literature +-10..20 deg)",
    )
    overtaking_sector_deg: float = field_spec(
        112.5,
        lo=90.0,
        hi=180.0,
        lo_open=True,
        hi_open=True,
        unit="deg",
        doc="Rule 13(b): |bearing from the bow| above this is the stern sector (22.5 deg abaft the beam)",
    )
    hysteresis_deg: float = field_spec(
        3.0,
        lo=0.0,
        unit="deg",
        doc="a previous label is kept until the geometry is this far outside its sector",
    )
    assessment_range_m: float = field_spec(
        12.0, lo=0.0, lo_open=True, unit="m", doc="obstacles farther than this are not assessed (pruned)"
    )
    min_speed_mps: float = field_spec(
        0.02,
        lo=0.0,
        unit="m/s",
        doc="an obstacle slower than this is not underway: situation NONE, no role",
    )
    overtaking_clear_m: float = field_spec(
        5.0,
        lo=0.0,
        unit="m",
        doc="Rule 13(d): an established overtaking ends only when the overtaking vessel is at least this "
        "far ahead of the other along the other's course (and the range opens beyond the safety "
        "distance); = the verdict's overtaking_cross_ahead_m",
    )

    def validate(self) -> None:
        m = self.hysteresis_deg
        if m >= self.head_on_sector_deg or m >= self.reciprocal_tolerance_deg:
            raise ParamError(
                "hysteresis_deg", "must be smaller than head_on_sector_deg and reciprocal_tolerance_deg"
            )
        if m >= 180.0 - self.overtaking_sector_deg:
            raise ParamError("hysteresis_deg", "must be smaller than 180 - overtaking_sector_deg")
        if self.head_on_sector_deg + m >= self.overtaking_sector_deg - m:
            raise ParamError("head_on_sector_deg", "head-on and stern sectors (with hysteresis) overlap")
