import math
from dataclasses import replace

import pytest

from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.params import ParamError, from_mapping
from guidance_service.planners import navigation_function as nf
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import PlannerStep
from guidance_service.world import Obstacle, OwnShip, Workspace

WS = Workspace()
START, TARGET = (8.0, 0.0), (-8.0, 0.0)
OWN = OwnShip(8.0, 0.0, math.pi, -0.2, 0.0)


def test_first_leg_is_a_straight_segment_from_the_start():
    g = stepwise.plan_next(stepwise.start(START, TARGET), GuidanceParams(method="nf"), WS, 0.0, OWN, 0.0, ())
    assert g.path is not None and g.path.n_segments == 1
    seg = g.path.segments[0]
    assert seg.points[0] == START
    d = [math.hypot(p[0] - START[0], p[1] - START[1]) for p in seg.points]
    assert d == sorted(d)  # collinear, evenly spread: a straight line
    assert g.waypoints[0] == START and g.waypoints[-1] == seg.points[-1]


def test_plans_only_when_the_vessel_is_on_the_last_segment():
    p = GuidanceParams(method="sf")
    g = stepwise.update(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, ())
    g = stepwise.update(g, p, WS, 1.0, OWN, 0.5, ())  # on the last (only) segment: plan one ahead
    assert g.path.n_segments == 2
    assert stepwise.update(g, p, WS, 2.0, OWN, 0.9, ()) is g  # not yet on the last segment
    g3 = stepwise.update(g, p, WS, 3.0, OWN, 1.0, ())
    assert g3.path.n_segments == 3 and g3.planner_steps == 3


@pytest.mark.parametrize("method", ["nf", "sf", "nf-original", "sf-original"])
def test_planning_to_the_end_marks_the_final_leg_and_joins_segments_c3(method):
    p = GuidanceParams(method=method)
    g = stepwise.start(START, TARGET)
    sigma = 0.0
    for _ in range(60):
        g = stepwise.update(g, p, WS, 0.0, OWN, sigma, ())
        sigma = g.path.n_segments - 1 if g.path else 0.0
        if g.final_planned:
            break
    assert g.final_planned and g.waypoints[-1] == pytest.approx(TARGET)
    for a, b in zip(g.path.segments, g.path.segments[1:], strict=False):
        for k in range(4):
            assert a.derivative(1.0, k) == pytest.approx(b.derivative(0.0, k), abs=1e-9)
    assert not stepwise.needs_plan(g, sigma)


def test_a_stuck_planner_falls_back_to_the_other_method_and_counts_it(monkeypatch):
    def stuck(inp, params, variant):
        return PlannerStep(inp.current_waypoint, False, 1.0, 0, stuck=True)

    monkeypatch.setattr(nf, "step", stuck)
    g = stepwise.plan_next(stepwise.start(START, TARGET), GuidanceParams(method="nf"), WS, 0.0, OWN, 0.0, ())
    assert g.stuck_fallbacks == 1 and g.waypoints[-1] != START
    assert "took the sf step" in g.last_event.stuck_fallback


def test_when_both_planners_are_stuck_a_free_straight_step_is_taken(monkeypatch):
    def stuck(inp, params, variant):
        return PlannerStep(inp.current_waypoint, False, 1.0, 0, stuck=True)

    monkeypatch.setattr(nf, "step", stuck)
    monkeypatch.setattr(sf, "step", stuck)
    g = stepwise.plan_next(stepwise.start(START, TARGET), GuidanceParams(method="sf"), WS, 0.0, OWN, 0.0, ())
    assert g.waypoints[-1] == pytest.approx((7.0, 0.0))
    blocked = (Obstacle("b", 7.0, 0.0, 0.0, 0.0, 0.5),)
    g2 = stepwise.plan_next(
        stepwise.start(START, TARGET), GuidanceParams(method="sf"), WS, 0.0, OWN, 0.0, blocked
    )
    assert g2.path is None and g2.stuck_fallbacks == 1  # nothing safe to do: hold, try again later


def test_obstacles_are_predicted_to_the_arrival_at_the_last_waypoint():
    p = GuidanceParams(method="nf")
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, ())
    moving = (Obstacle("m", 0.0, -5.0, 0.0, 0.1, 1.5),)
    g2 = stepwise.plan_next(g, p, WS, 10.0, OWN, 0.0, moving)
    ev = g2.last_event
    remaining = g.path.segments[0].length()
    assert ev.plan_time_s == pytest.approx(10.0 + remaining / 0.2, rel=0.05)


def test_unknown_method_is_rejected_naming_the_key():
    from guidance_service.params import ParamError, from_mapping

    with pytest.raises(ParamError, match="method"):
        from_mapping(GuidanceParams, {"method": "astar"})


# --- arrival-time estimate, last leg, planning risk margin (issue 3 tuning) -----------------------


def test_arrival_time_counts_the_slow_down_in_a_sharp_corner():
    from guidance_service.paths.params import PathParams
    from guidance_service.paths.path import Path

    straight, _ = Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], PathParams())
    corner, _ = Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)], PathParams())
    for path in (straight, corner):  # at constant speed: the length over U
        t = stepwise.remaining_time_s(path, 1.0, 0.2, 0.0)
        assert t == pytest.approx(path.segments[1].length() / 0.2, rel=0.02)
    assert stepwise.remaining_time_s(straight, 1.0, 0.2, 0.25) == pytest.approx(
        stepwise.remaining_time_s(straight, 1.0, 0.2, 0.0), rel=1e-6
    )
    # the 90 deg corner: psi^s / r_max dominates where the curve is tight -> later arrival
    slow = stepwise.remaining_time_s(corner, 1.0, 0.2, 0.25)
    assert slow > 1.2 * stepwise.remaining_time_s(corner, 1.0, 0.2, 0.0)
    assert slow >= (math.pi / 2) / 0.25 - 1e-6  # the heading turns 90 deg at most r_max
    assert stepwise.remaining_time_s(None, 0.0, 0.2, 0.25) == 0.0


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_no_last_leg_shorter_than_min_final_leg(method):
    # (-6.8, 0) is 6 cells from the target: a plain ring step would leave a 0.2 m last leg
    p = GuidanceParams(method=method)
    g = stepwise.start((-5.8, 0.0), TARGET)
    own = OwnShip(-5.8, 0.0, math.pi, -0.2, 0.0)
    sigma = 0.0
    for _ in range(10):
        g = stepwise.update(g, p, WS, 0.0, own, sigma, ())
        sigma = g.path.n_segments - 1
        if g.final_planned:
            break
    assert g.final_planned and g.waypoints[-1] == pytest.approx(TARGET)
    legs = [math.dist(a, b) for a, b in zip(g.waypoints, g.waypoints[1:], strict=False)]
    assert min(legs) >= p.min_final_leg_m - 1e-9
    off = GuidanceParams(method=method, min_final_leg_m=0.0)
    g0 = stepwise.start((-5.8, 0.0), TARGET)
    sigma = 0.0
    for _ in range(10):
        g0 = stepwise.update(g0, off, WS, 0.0, own, sigma, ())
        sigma = g0.path.n_segments - 1
        if g0.final_planned:
            break
    assert math.dist(g0.waypoints[-2], TARGET) < p.min_final_leg_m  # the plain rule leaves a short leg


def test_planners_see_risk_with_the_margin_on_the_safety_distance():
    p = GuidanceParams()
    assert p.planning_encounter.safety_distance_m == p.encounter.safety_distance_m + p.risk_margin_m
    assert GuidanceParams(risk_margin_m=0.0).planning_encounter == p.encounter
    # a crosser with CPA 3 m: no risk for the verdict (2.5 m), a risk for the planner (3.5 m)
    crosser = (Obstacle("c", 3.0, -5.0 - 3.0 * math.sqrt(2.0), 0.0, 0.2, 1.5),)
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, crosser)
    from guidance_service.encounters.assessment import assess

    seen = assess(OWN, crosser, p.encounter)[0]
    assert seen.cpa_m == pytest.approx(3.0) and not seen.risk
    assert g.encounters["c"].risk


def test_planner_warm_up_compiles_the_kernels_for_one_signature_each():
    import numba

    from guidance_service import planners
    from guidance_service.planners import _nf_kernels, _sf_kernels

    planners.warm_up()
    for mod in (_nf_kernels, _sf_kernels):
        kernels = [v for v in vars(mod).values() if isinstance(v, numba.core.registry.CPUDispatcher)]
        compiled = [k for k in kernels if k.signatures]
        assert compiled, mod.__name__
        assert all(len(k.signatures) == 1 for k in compiled), mod.__name__


@pytest.mark.parametrize("method", ["nf", "sf"])
def test_a_duty_is_remembered_with_the_onset_course_in_the_guidance_state(method):
    """A head-on vessel ahead (own ship heading south, pi): the first plan opens a
    duty with own course then; later plans keep that onset course while own ship has turned, and
    the duties off (guidance.duties.enabled = false) keep none."""
    from dataclasses import replace

    head_on = (Obstacle("h", -4.0, 0.0, 0.2, 0.0, 1.0),)
    p = GuidanceParams(method=method)
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, head_on)
    duty = g.duties["h"]
    assert duty.role.value == "give_way" and duty.onset_course_rad == pytest.approx(OWN.course_rad)
    turned = OwnShip(8.0, 0.0, math.pi - 0.6, -0.2 * math.cos(0.6), 0.2 * math.sin(0.6))
    g2 = stepwise.plan_next(g, p, WS, 4.0, turned, 1.0, head_on)
    assert g2.duties["h"].onset_course_rad == duty.onset_course_rad
    off = replace(p, duties=replace(p.duties, enabled=False))
    assert stepwise.plan_next(stepwise.start(START, TARGET), off, WS, 0.0, OWN, 0.0, head_on).duties == {}


# --- no-progress detection and its fallback chain --------------------------------------------------


def _planner_towards(angle_deg: float, length_m: float = 1.0, calls: list | None = None):
    """A planner step that sails ``length_m`` at ``angle_deg`` off the bearing to the target (+ =
    clockwise seen from above, NED); records ``(n_r, step_dt_s)`` in ``calls``."""

    def step(inp, params, variant=None):
        if calls is not None:
            calls.append((params.n_r, inp.step_dt_s))
        cn, ce = inp.current_waypoint
        b = math.atan2(inp.target[1] - ce, inp.target[0] - cn) + math.radians(angle_deg)
        return PlannerStep((cn + length_m * math.cos(b), ce + length_m * math.sin(b)), False, 1.0, 3)

    return step


def _legs(p: GuidanceParams, n: int, obstacles=()):
    g = stepwise.start(START, TARGET)
    for _ in range(n):
        g = stepwise.plan_next(g, p, WS, 0.0, OWN, float(g.path.n_segments - 1) if g.path else 0.0, obstacles)
    return g


def test_progress_ratio_is_the_progress_towards_the_target_over_the_path_length():
    assert stepwise.progress_ratio([(1.0, 1.0), (0.0, 1.0)]) == pytest.approx(0.5)
    assert stepwise.progress_ratio([(-0.5, 1.0), (-0.5, 1.0)]) == pytest.approx(-0.5)
    assert stepwise.progress_ratio([]) == 1.0


def test_legs_that_make_progress_are_not_flagged(monkeypatch):
    """60 deg off the target bearing: ratio cos(60 deg) = 0.5 > 0, never detected."""
    monkeypatch.setattr(nf, "step", _planner_towards(60.0))
    g = _legs(GuidanceParams(method="nf"), 8)
    assert g.no_progress_steps == 0 and g.no_progress_fallbacks == 0 and len(g.waypoints) == 9
    assert g.last_event.progress_fallback is None


def test_retreating_legs_are_detected_once_the_window_is_full_and_the_other_planner_takes_over(monkeypatch):
    """The planner sails 100 deg off the bearing to the target (ratio cos(100 deg) < 0): the first
    window_legs - 1 legs are not judged; the 4th is, and the sf step (45 deg off: ratio 0.71,
    more progress, a turn of 55 deg) replaces it; the wider ring is tried first (the same planner,
    n_r and step time doubled together, wider_factor 2) and rejected (it retreats too)."""
    calls: list = []
    monkeypatch.setattr(nf, "step", _planner_towards(100.0, calls=calls))
    monkeypatch.setattr(sf, "step", _planner_towards(45.0))
    p = GuidanceParams(method="nf")
    p = replace(p, progress=replace(p.progress, wider_factor=2))
    g = _legs(p, 3)
    assert g.no_progress_steps == 0 and len(calls) == 3
    g = _legs(p, 4)
    assert (g.no_progress_steps, g.no_progress_fallbacks) == (1, 1)
    note = g.last_event.progress_fallback
    ratio = float(note.split("progress ratio ")[1].split(" ")[0])
    assert ratio < -0.1 and "over 4 legs" in note and note.endswith("took the sf step")
    assert note in g.last_event.step.notes
    wide = calls[-1]
    assert wide[0] == 2 * p.nf.n_r and wide[1] == pytest.approx(2 * calls[0][1])
    a, b = g.waypoints[-2], g.waypoints[-1]
    progress = math.dist(a, TARGET) - math.dist(b, TARGET)
    assert progress == pytest.approx(math.cos(math.radians(45.0)), abs=0.03)


def test_the_wider_ring_is_taken_first_when_it_makes_progress(monkeypatch):
    def step(inp, params, variant=None):
        return _planner_towards(100.0 if params.n_r == 5 else 30.0, 0.2 * params.n_r)(inp, params)

    monkeypatch.setattr(nf, "step", step)
    p = GuidanceParams(method="nf")
    assert _legs(p, 4).no_progress_fallbacks == 0  # off by default (wider_factor 1)
    g = _legs(replace(p, progress=replace(p.progress, wider_factor=2)), 4)
    assert g.no_progress_fallbacks == 1 and g.last_event.progress_fallback.endswith("with a 2x ring")
    assert math.dist(g.waypoints[-2], g.waypoints[-1]) == pytest.approx(2.0)


def test_a_fallback_that_turns_too_sharply_or_is_not_better_is_not_taken(monkeypatch):
    """sf towards the target: a turn of 100 deg from own course (> max_turn_deg 90) is refused;
    with max_turn_deg 180 it is taken. A fallback retreating as much is never taken."""
    monkeypatch.setattr(nf, "step", _planner_towards(100.0))
    monkeypatch.setattr(sf, "step", _planner_towards(0.0))
    p = GuidanceParams(method="nf", fallback=("sf",))
    g = _legs(p, 4)
    assert (g.no_progress_steps, g.no_progress_fallbacks) == (1, 0)
    assert g.last_event.progress_fallback.endswith("kept the planner's choice")
    wide = replace(p, progress=replace(p.progress, max_turn_deg=180.0))
    g = _legs(wide, 4)
    assert g.no_progress_fallbacks == 1 and g.last_event.progress_fallback.endswith("took the sf step")
    monkeypatch.setattr(sf, "step", _planner_towards(-100.0))
    g = _legs(wide, 4)
    assert (g.no_progress_steps, g.no_progress_fallbacks) == (1, 0)


def test_the_straight_step_is_a_fallback_only_without_risk(monkeypatch):
    monkeypatch.setattr(nf, "step", _planner_towards(100.0))
    monkeypatch.setattr(sf, "step", _planner_towards(100.0))
    p = GuidanceParams(method="nf")
    p = replace(p, progress=replace(p.progress, max_turn_deg=180.0, wider_factor=1))
    g = _legs(p, 4)
    assert g.no_progress_fallbacks == 1
    assert g.last_event.progress_fallback.endswith("towards the target (no risk)")
    # a vessel on a collision course (a risk): straight is not asked, the planner's choice is kept
    g3 = _legs(p, 3)
    (an, ae), (bn, be) = g3.waypoints[-2], g3.waypoints[-1]
    un, ue = (bn - an) / math.dist((an, ae), (bn, be)), (be - ae) / math.dist((an, ae), (bn, be))
    head_on = (Obstacle("h", bn + 4.0 * un, be + 4.0 * ue, -0.2 * un, -0.2 * ue, 1.0),)
    g = stepwise.plan_next(g3, p, WS, 0.0, OWN, float(g3.path.n_segments - 1), head_on)
    assert any(e.risk for e in g.last_event.encounters)
    assert (g.no_progress_steps, g.no_progress_fallbacks) == (1, 0)
    off = replace(p, progress=replace(p.progress, enabled=False))
    assert _legs(off, 6).no_progress_steps == 0


def test_no_progress_parameters_are_validated_data():
    with pytest.raises(ParamError, match=r"progress\.window_legs"):
        from_mapping(GuidanceParams, {"progress": {"window_legs": 0}}, "guidance")
    with pytest.raises(ParamError, match=r"progress\.max_turn_deg"):
        from_mapping(GuidanceParams, {"progress": {"max_turn_deg": 200.0}}, "guidance")
