"""Thresholds of the COLREGs evaluator, at full scale, and the scale factors that map them onto a run.

Every distance field ``*_m`` is a full-scale value and is multiplied by ``length_scale`` (k_L);
every time field ``*_s`` is multiplied by ``time_scale`` (k_T) - except ``course_window_s``,
which belongs to the recorded vessel's path follower, not to a rule, and is used as given.
Angles and fractions do not scale. Sources (docs/evaluation.md lists them in full):
Woerner et al. (2019) [W], Minne (2017), Hagen et al. (2023) and the NTNU colav-simulator
evaluator [N], Krasowski and Althoff (2021) / CommonOcean rules [C].

**Basin default.** The default scale maps the literature's full-scale encounter ring of 6 NM
(11 112 m) onto the ~9 m encounter ring of the 20 m CSE1 basin and a 12 kn own ship onto the
thesis scenarios' 0.2 m/s: k_L = 9 / 11 112 = 8.10e-4, k_V = 0.2 / 6.173 = 0.0324,
k_T = k_L / k_V = 0.025 (1/40; at 0.3 m/s it would be 1/60). :func:`basin_scale` computes
them for another ring or speed. The full-scale ship column is used, not the small-craft
one: k_L is derived from a ship-scale encounter geometry, so the thresholds must come from
the same (ship) scale; the small-craft values at this k_L would be 8 cm, far below the path
follower's weave. Collision is hull overlap (centre distance below the target's keep-out radius)
whatever the scaled radius: the scaled thresholds never go below it (:meth:`safe_distance_m`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from guidance_service.params.schema import ParamError, field_spec

NM_M = 1852.0
KN_MPS = NM_M / 3600.0
CSE1_LENGTH_M = 1.255
"""Own-ship length of CSE1 (thesis section 4.1): ranges are also reported in own-ship lengths."""


def basin_scale(
    ring_radius_m: float = 9.0,
    own_speed_mps: float = 0.2,
    full_ring_m: float = 6.0 * NM_M,
    full_speed_mps: float = 12.0 * KN_MPS,
) -> tuple[float, float]:
    """``(k_L, k_T)``: k_L = ring / full ring, k_V = speed / full speed, k_T = k_L / k_V."""
    for name, v in (
        ("ring_radius_m", ring_radius_m),
        ("own_speed_mps", own_speed_mps),
        ("full_ring_m", full_ring_m),
        ("full_speed_mps", full_speed_mps),
    ):
        if not (math.isfinite(v) and v > 0.0):
            raise ParamError(name, f"must be finite and > 0, got {v!r}")
    k_l = ring_radius_m / full_ring_m
    return k_l, k_l / (own_speed_mps / full_speed_mps)


_K_L, _K_T = basin_scale()


@dataclass(frozen=True, slots=True)
class EvaluationParams:
    """Evaluator thresholds (full scale) and scale factors; see the module docstring."""

    length_scale: float = field_spec(
        _K_L, lo=0.0, lo_open=True, hi=1.0, unit="1", doc="k_L: run distance / full-scale distance"
    )
    time_scale: float = field_spec(
        _K_T, lo=0.0, lo_open=True, hi=1.0, unit="1", doc="k_T: run time / full-scale time"
    )
    course_window_s: float = field_spec(
        10.0,
        lo=0.0,
        hi=600.0,
        unit="s",
        doc="course and speed over ground are means of the velocity over this trailing window "
        "(two 1 m waypoint legs at 0.2 m/s: the weave of a stepwise path is not a manoeuvre); not scaled",
    )
    underway_fraction: float = field_spec(
        0.8,
        lo=0.0,
        hi=1.0,
        unit="1",
        doc="own ship is under way from the first sample whose windowed speed reaches this "
        "fraction of its median speed; before, its course is its heading",
    )
    own_length_m: float = field_spec(
        CSE1_LENGTH_M,
        lo=0.0,
        lo_open=True,
        unit="m",
        doc="own-ship length (run scale): ranges also in lengths",
    )
    # entry criteria [W], [N]
    head_on_deg: float = field_spec(
        13.0, lo=0.0, hi=90.0, lo_open=True, unit="deg", doc="head-on: |beta| and |alpha| below this [W], [N]"
    )
    overtaking_abaft_deg: float = field_spec(
        112.5,
        lo=90.0,
        hi=180.0,
        unit="deg",
        doc="overtaking: |alpha| at least this (22.5 deg abaft the beam, Rule 13(b)) [W], [N]",
    )
    overtaking_ahead_deg: float = field_spec(
        45.0, lo=0.0, hi=90.0, lo_open=True, unit="deg", doc="overtaking: |beta| below this [W]"
    )
    crossing_deg: float = field_spec(
        112.5, lo=90.0, hi=180.0, unit="deg", doc="crossing: |beta| at most this (else no encounter) [W]"
    )
    stationary_speed_mps: float = field_spec(
        0.5 * KN_MPS,
        lo=0.0,
        unit="m/s",
        doc="a target slower than this (0.5 kn; scaled by k_V = k_L / k_T) has no course: an "
        "obstacle, not a vessel in an encounter (situation none, C1 only)",
    )
    risk_range_m: float = field_spec(
        12.0 * NM_M,
        lo=0.0,
        lo_open=True,
        unit="m",
        doc="onset: a target counts only within this range (12 NM: two vessels on opposite sides "
        "of the 6 NM encounter ring; the scenarios start there)",
    )
    risk_cpa_m: float = field_spec(
        1000.0,
        lo=0.0,
        lo_open=True,
        unit="m",
        doc="onset: predicted CPA below this (= safe_passing_m: a CPA that would fail C1) is a risk",
    )
    risk_tcpa_s: float = field_spec(
        1800.0,
        lo=0.0,
        lo_open=True,
        unit="s",
        doc="onset: ... with the CPA at most this far ahead (30 min: 12 NM closing at 24 kn)",
    )
    clear_bearing_deg: float = field_spec(
        112.5,
        lo=90.0,
        hi=180.0,
        unit="deg",
        doc="past and clear: after the CPA, range opening and the target at least this far "
        "from own bow (22.5 deg abaft the beam, the Rule 13(b) sector) or beyond risk_range_m",
    )
    # C1 / C1b [W], [N], [C]
    safe_passing_m: float = field_spec(
        1000.0, lo=0.0, lo_open=True, unit="m", doc="C1: min distance at least this (8(d)) [W], [N]"
    )
    near_miss_m: float = field_spec(800.0, lo=0.0, unit="m", doc="C1 note: near miss below this [N]")
    collision_m: float = field_spec(
        200.0, lo=0.0, unit="m", doc="collision below this or hull overlap; C1b/C3 collision course [N]"
    )
    collision_horizon_s: float = field_spec(
        300.0, lo=0.0, lo_open=True, unit="s", doc="C1b: no predicted collision within this [C] R_G1"
    )
    # C2 [W], [N]
    substantial_course_deg: float = field_spec(
        30.0, lo=0.0, hi=180.0, lo_open=True, unit="deg", doc="C2: course alteration at least this [W]"
    )
    substantial_speed_fraction: float = field_spec(
        0.5, lo=0.0, hi=1.0, lo_open=True, unit="1", doc="C2: or a speed cut of at least this fraction [W]"
    )
    # C3 [C] R_G3-G5, [W] stage 3
    early_ttc_s: float = field_spec(
        420.0, lo=0.0, lo_open=True, unit="s", doc="C3: on a collision course with TTC at most this [C]"
    )
    early_manoeuvre_deg: float = field_spec(
        20.0,
        lo=0.0,
        hi=180.0,
        lo_open=True,
        unit="deg",
        doc="C3: a manoeuvre is a course change this large [C]",
    )
    early_manoeuvre_s: float = field_spec(
        120.0, lo=0.0, unit="s", doc="C3: ... begun within this after the collision course is seen [C]"
    )
    early_resolved_s: float = field_spec(
        180.0, lo=0.0, unit="s", doc="C3: ... and the collision course resolved within this [C]"
    )
    early_range_m: float = field_spec(
        3000.0, lo=0.0, unit="m", doc="C3 alternative: manoeuvre begun while range above this [W] stage 3"
    )
    # C4, C5, C7
    port_alteration_deg: float = field_spec(
        10.0,
        lo=0.0,
        hi=90.0,
        lo_open=True,
        unit="deg",
        doc="C4 / C5 note / C6c: an alteration to port larger than this is a port alteration [W]",
    )
    give_way_contact_deg: tuple[float, float] = field_spec(
        (-25.0, 165.0),
        lo=-180.0,
        hi=180.0,
        length=2,
        unit="deg",
        doc="C5: the OS passes ahead when alpha at CPA lies in this open interval [W]",
    )
    overtaking_cut_in_deg: float = field_spec(
        45.0, lo=0.0, hi=180.0, unit="deg", doc="C7: |alpha| at CPA at least this (no cutting in) [W]"
    )
    # C6 [W], [N]
    stand_on_course_deg: float = field_spec(
        10.0, lo=0.0, hi=90.0, lo_open=True, unit="deg", doc="C6a: keep |dchi| at most this [W]"
    )
    stand_on_speed_fraction: float = field_spec(
        0.2, lo=0.0, hi=1.0, lo_open=True, unit="1", doc="C6a: keep speed within this fraction [W]"
    )
    stand_on_range_m: float = field_spec(
        3000.0, lo=0.0, unit="m", doc="C6a: ... while the range is above this [W]"
    )
    stand_on_act_m: float = field_spec(400.0, lo=0.0, unit="m", doc="C6b: must have acted by this range [W]")
    # C9
    goal_radius_m: float = field_spec(
        500.0, lo=0.0, unit="m", doc="C9: reached = within this of the goal (or the mission's arrival radius)"
    )
    transit_factor: float = field_spec(
        2.0, lo=1.0, unit="1", doc="C9: within this times the straight-line transit time"
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            meta = f.metadata
            value = getattr(self, f.name)
            for v in value if isinstance(value, tuple) else (value,):
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ParamError(f.name, f"expected a finite number, got {v!r}")
                lo, hi = meta.get("lo"), meta.get("hi")
                if lo is not None and (v < lo or (meta.get("lo_open") and v == lo)):
                    raise ParamError(
                        f.name, f"{v!r} out of range ({'>' if meta.get('lo_open') else '>='} {lo})"
                    )
                if hi is not None and (v > hi or (meta.get("hi_open") and v == hi)):
                    raise ParamError(
                        f.name, f"{v!r} out of range ({'<' if meta.get('hi_open') else '<='} {hi})"
                    )
        lo_c, hi_c = self.give_way_contact_deg
        if lo_c >= hi_c:
            raise ParamError("give_way_contact_deg", "lower bound must be below the upper bound")
        if self.near_miss_m > self.safe_passing_m or self.collision_m > self.near_miss_m:
            raise ParamError("near_miss_m", "need collision_m <= near_miss_m <= safe_passing_m")

    def scaled(self, length_scale: float, time_scale: float) -> EvaluationParams:
        """The same thresholds judged at scale factors ``(k_L, k_T)``."""
        return dataclasses.replace(self, length_scale=length_scale, time_scale=time_scale)

    def dist(self, full_scale_m: float) -> float:
        """A full-scale distance at the run's scale: ``k_L * d``."""
        return self.length_scale * full_scale_m

    def time(self, full_scale_s: float) -> float:
        """A full-scale time at the run's scale: ``k_T * t``."""
        return self.time_scale * full_scale_s

    def speed(self, full_scale_mps: float) -> float:
        """A full-scale speed at the run's scale: ``k_V * u`` with k_V = k_L / k_T."""
        return self.length_scale / self.time_scale * full_scale_mps

    def safe_distance_m(self, full_scale_m: float, radius_m: float) -> float:
        """A scaled distance threshold, never below the target's keep-out radius (hull overlap)."""
        return max(self.dist(full_scale_m), radius_m)


FULL_SCALE = EvaluationParams(length_scale=1.0, time_scale=1.0)
"""The literature's thresholds as they are (ships of 100-300 m at 10-15 kn)."""


# --------------------------------------------------------------------------- profiles

EVALUATION_PROFILES = ("basin", "small_craft", "ship")
"""``[evaluation] profile`` of a scenario (:func:`profile_params`)."""

#: small-craft / ship ratio of the passing distances (100 / 1000 m: Woerner et al. 2019's small-craft
#: and ship values, docs/evaluation.md)
SMALL_CRAFT_FACTOR = 0.1


def small_craft_params(base: EvaluationParams | None = None) -> EvaluationParams:
    """The small-craft thresholds at length and time scale 1 (a USV of a few metres among ships
    of 50-200 m, judged at real scale): C1 safe passing 100 m, near miss 50 m, collision 30 m (the
    small-craft column of the literature); the ranges that derive from the passing distance (the
    onset CPA, C3's range, C6's ranges, C9's goal radius) at the same 1/10 of their ship values.
    The onset ring ``risk_range_m`` stays 12 NM: it follows from the onset TCPA (a time, unscaled)
    and the traffic's speed, which are ship values whatever own ship's size. Times, angles and
    fractions are those of ``base`` (default the defaults)."""
    b = base if base is not None else EvaluationParams()
    f = SMALL_CRAFT_FACTOR
    return dataclasses.replace(
        b,
        length_scale=1.0,
        time_scale=1.0,
        safe_passing_m=100.0,
        near_miss_m=50.0,
        collision_m=30.0,
        risk_cpa_m=100.0,
        early_range_m=f * b.early_range_m,
        stand_on_range_m=f * b.stand_on_range_m,
        stand_on_act_m=f * b.stand_on_act_m,
        goal_radius_m=f * b.goal_radius_m,
    )


def profile_params(profile: str, own_speed_mps: float) -> EvaluationParams:
    """The evaluator's parameters of a profile: ``basin`` (the defaults at :func:`basin_scale` for
    the own-ship speed: the thesis basin), ``small_craft`` (:func:`small_craft_params`, scale 1)
    or ``ship`` (:data:`FULL_SCALE`). ``ParamError`` naming ``evaluation.profile`` otherwise."""
    if profile == "basin":
        return EvaluationParams().scaled(*basin_scale(own_speed_mps=own_speed_mps))
    if profile == "small_craft":
        return small_craft_params()
    if profile == "ship":
        return FULL_SCALE
    raise ParamError(
        "evaluation.profile", f"must be one of {', '.join(EVALUATION_PROFILES)}; got {profile!r}"
    )


@dataclass(frozen=True, slots=True)
class EvaluationSpec:
    """``[evaluation]`` of a scenario: which thresholds judge it."""

    profile: str = field_spec(
        "basin",
        choices=EVALUATION_PROFILES,
        doc="basin: ship thresholds scaled onto the 20 m basin at the own-ship speed; small_craft: "
        "100 / 50 / 30 m at scale 1 (real-size encounters); ship: the ship thresholds at scale 1",
    )

    def params(self, own_speed_mps: float) -> EvaluationParams:
        return profile_params(self.profile, own_speed_mps)
