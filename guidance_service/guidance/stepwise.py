"""Stepwise guidance: world -> encounter assessment -> waypoint planner -> Bézier segment (Fig. 3.2).

This is the glue of chapter 5 that both the in-process simulation (``guidance-sim run``) and
the daemon call. It is pure: the caller passes the time, the vessel's path variable and the
obstacles, and gets a new immutable :class:`GuidanceState` back.

**When a waypoint is planned.** The thesis plans the next waypoint when the vessel reaches the
current one. To hand the controller a path without a stop at every waypoint, we plan one leg
ahead: whenever the vessel has entered the *last* planned segment (``sigma >= n_segments - 1``),
the planner is run from that segment's end waypoint, with own ship and the obstacles predicted
to the time the vessel will be there (remaining path length / path speed, constant velocities).
The new leg is joined C3 to the last one (:func:`~guidance_service.paths.path.plan_segment`),
so the reference never jumps.

**Arrival time.** The time to the last planned waypoint is not the remaining length over ``U``:
the speed assignment slows the vessel to ``r_max / |curvature|`` in tight corners
(``ControllerParams.max_yaw_rate_rps``), which on the stepwise paths makes it seconds late at
every sharp corner, and the obstacles would be predicted to the wrong place.
:func:`remaining_time_s` integrates ``max(|p^s| / U, |psi^s| / r_max)`` over the rest of the
path (``max_yaw_rate_rps``, default the controller's 0.25 rad/s).

**Workspace.** A ``fixed`` workspace is the grid of every step; a ``follow`` one is placed around
the current waypoint and the target at each step (:func:`step_workspace`).

**Obstacles as columns.** The obstacles are read once per call into an
:class:`~guidance_service.world.obstacles.ObstacleArrays` and predicted all at once; the
assessment and the planners compute on its columns (the same floats as ``Obstacle.predicted``),
so no ``Obstacle`` object is built per obstacle and step.

**Planning risk margin.** The planners see a risk of collision when the CPA is below the
encounter safety distance plus ``risk_margin_m`` (default 1 m): the real vessel runs slower
than planned in turns, so the CPAs it achieves come out smaller than predicted; the post-run
verdict judges at the safety distance itself.

**No short last leg.** (5.27) and its NF analogue take the target when it is within the ring,
which can leave a last leg of one cell; the C3 join then puts control points past the target and
the path turns back on itself (a cusp the controller cannot follow). When the chosen waypoint
is closer than ``min_final_leg_m`` to the target, the planner is asked again with a ring that
just reaches the target and, if it takes it (its own collision checks), the target replaces
the waypoint.

**Duties.** The planners see the encounters after
:func:`~guidance_service.encounters.duties.update_duties`: an encounter's role and own course at
its onset are remembered (``GuidanceState.duties``) until the other vessel is past and clear, and
handed to the planners as the encounter's situation and role and ``PlannerInput.onset_courses``.

**No-progress fallback.** A planned leg ``current -> next`` makes progress
``d(current) - d(next)`` towards the target (``d`` = distance to the target) over its length
``|next - current|``. Over a window of the last ``ProgressParams.window_legs`` legs (the new one
included; judged once the window is full), the progress ratio is the summed progress over the summed length
(1 = straight at the target, 0 = circling, < 0 = retreating). A new leg (not the final one) whose
window ratio is below ``min_ratio`` is *no progress*: counted (``no_progress_steps``), and for this
step only the fallback chain is asked in turn, the first alternative whose own leg makes more
progress than the planner's one and has a leg ratio of at least ``accept_ratio`` is taken
(``no_progress_fallbacks``, noted in the step's notes and ``PlanEvent.progress_fallback``):
(1) the method's planner with a ``wider_factor`` x wider ring (``n_r`` and the step time scaled
together: the same speed), (2) the non-amending planners of ``GuidanceParams.fallback`` (the
other method; with its own COLREGs rules), (3) ``straight`` (``n_r`` cells at the target), only
when no encounter is a risk of collision and no duty lasts. If none qualifies the planner's
choice is kept (counted as detected only).

**Stuck planner fallback.** A planner step is *stuck* when it flags ``stuck`` (a local minimum
or saddle of the potential, a stagnation point of the flow) or does not move. Then, for this
step only, the planners of ``GuidanceParams.fallback`` (unset: the method's registered
``default_fallback``) are asked in turn and the first step that is not stuck is taken; a
fallback that *amends* (``straight``: ``n_r`` cells towards the target, if outside every
obstacle) replaces only the waypoint. If every fallback is stuck the planner's own choice is
kept. Every fallback is counted (``stuck_fallbacks``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from guidance_service.encounters.assessment import assess_indexed
from guidance_service.encounters.duties import Duty, DutyParams, update_duties
from guidance_service.encounters.params import EncounterParams
from guidance_service.encounters.types import Encounter
from guidance_service.params.schema import ParamError, field_spec
from guidance_service.paths.bezier import BezierCurve, Point
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path, plan_segment
from guidance_service.planners import navigation_function as nf
from guidance_service.planners import registry
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import PlannerInput, PlannerStep
from guidance_service.planners.registry import Registration
from guidance_service.world import Obstacle, OwnShip, Workspace, placement
from guidance_service.world.obstacles import ObstacleArrays

#: the planners selectable as ``guidance.method`` (:func:`~guidance_service.planners.registry.methods`)
METHODS = registry.methods()


@dataclass(frozen=True, slots=True)
class ProgressParams:
    """No-progress detection and its fallback chain (module docstring, "No-progress fallback")."""

    enabled: bool = field_spec(True, doc="detect legs that make no progress towards the target")
    window_legs: int = field_spec(
        4, lo=1, hi=100, doc="legs in the progress window, the new one included (judged once full)"
    )
    min_ratio: float = field_spec(
        0.2,
        lo=-1.0,
        hi=1.0,
        doc="a window whose progress towards the target over its path length is below this is no "
        "progress (1 = straight at the target, 0 = no net progress, < 0 = retreating)",
    )
    accept_ratio: float = field_spec(
        0.3,
        lo=-1.0,
        hi=1.0,
        doc="a fallback's leg is taken when its own progress ratio is at least this (and more "
        "progress than the planner's leg)",
    )
    wider_factor: int = field_spec(
        1, lo=1, hi=10, doc="first fallback: the planner with n_r (and the step time) x this; 1 = off"
    )
    max_turn_deg: float = field_spec(
        90.0,
        lo=0.0,
        hi=180.0,
        unit="deg",
        doc="a fallback's leg may turn at most this far from own course at the waypoint (a sharper "
        "turn makes a cusp at the C3 join that the vessel cannot follow)",
    )
    straight_when_clear: bool = field_spec(
        True, doc="last fallback: the straight step, only without a risk of collision or a lasting duty"
    )


@dataclass(frozen=True, slots=True)
class GuidanceParams:
    """Method choice and the parameters of every stage of the stepwise guidance."""

    method: str = field_spec("sf", choices=METHODS, doc="waypoint planner and variant")
    fallback: tuple[str, ...] | None = field_spec(
        None,
        choices=registry.names(),
        doc="planners asked in turn, for that step only, when the method's step is stuck; unset = "
        "the method's registered chain (nf: sf, straight; sf: nf, straight; nf-original: "
        "sf-original, straight; sf-original: nf-original, straight); [] = none",
    )
    speed_mps: float = field_spec(0.2, lo=0.0, lo_open=True, hi=10.0, unit="m/s", doc="path speed U")
    nf: nf.NavigationFunctionParams = field_spec(nf.NavigationFunctionParams(), doc="Table 7.3")
    sf: sf.StreamFunctionParams = field_spec(sf.StreamFunctionParams(), doc="Table 7.4")
    encounter: EncounterParams = field_spec(EncounterParams(), doc="encounter assessment")
    duties: DutyParams = field_spec(DutyParams(), doc="duties that last until past and clear")
    progress: ProgressParams = field_spec(ProgressParams(), doc="no-progress detection and fallback")
    path: PathParams = field_spec(PathParams(), doc="Bézier path generation (section 5.3)")
    max_waypoints: int = field_spec(
        2000, lo=2, hi=1_000_000, doc="stop planning after this many waypoints (a bound, not a goal)"
    )
    risk_margin_m: float = field_spec(
        1.0,
        lo=0.0,
        hi=100.0,
        unit="m",
        doc="the planners see a risk of collision when the CPA is below the encounter safety distance "
        "plus this (the vessel runs slower than planned in turns, so real CPAs come out smaller)",
    )
    max_yaw_rate_rps: float = field_spec(
        0.25,
        lo=0.0,
        hi=10.0,
        unit="rad/s",
        doc="the controller's yaw-rate limit (ControllerParams.max_yaw_rate_rps) for the arrival-time "
        "estimate: the vessel runs at min(U, r_max / |curvature|); 0 = constant speed U",
    )
    min_final_leg_m: float = field_spec(
        1.0,
        lo=0.0,
        hi=100.0,
        unit="m",
        doc="a waypoint closer than this to the target is replaced by the target when the planner, "
        "asked with a ring reaching the target, takes it (a short last leg makes a cusp at the C3 join)",
    )

    @property
    def planning_encounter(self) -> EncounterParams:
        """The assessment the planners use: ``encounter`` with the safety distance widened by
        ``risk_margin_m``."""
        if self.risk_margin_m == 0.0:
            return self.encounter
        wider = self.encounter.safety_distance_m + self.risk_margin_m
        return replace(self.encounter, safety_distance_m=wider)

    def validate(self) -> None:
        if self.method not in METHODS:
            raise ParamError("method", f"must be one of {', '.join(METHODS)}; got {self.method!r}")
        if self.fallback is not None:
            registry.check_chain(self.fallback, "fallback")

    @property
    def planner(self) -> Registration:
        """The registered planner of ``method``."""
        return registry.get(self.method)

    @property
    def planner_params(self) -> Any:
        """The parameters of ``method``'s planner (its GuidanceParams field)."""
        return registry.get(self.method).params_of(self)

    @property
    def fallback_chain(self) -> tuple[str, ...]:
        """``fallback``, or the method's registered default chain when unset."""
        return registry.get(self.method).default_fallback if self.fallback is None else self.fallback


@dataclass(frozen=True, slots=True)
class PlanEvent:
    """One planner call: what it saw and decided (for telemetry and reports)."""

    time_s: float
    plan_time_s: float
    """The (predicted) time at which the vessel will be at ``from_waypoint``."""
    from_waypoint: Point
    step: PlannerStep
    encounters: tuple[Encounter, ...]
    used_qp: bool
    qp_fallback: str | None
    stuck_fallback: str | None
    progress_fallback: str | None = None
    """Set when the leg was detected as no progress: which fallback was taken, or kept."""


@dataclass(frozen=True, slots=True)
class GuidanceState:
    """Everything the stepwise guidance remembers between calls (immutable)."""

    target: Point
    waypoints: tuple[Point, ...]
    path: Path | None = None
    final_planned: bool = False
    encounters: Mapping[str, Encounter] = field(default_factory=dict)
    planner_steps: int = 0
    qp_solves: int = 0
    qp_fallbacks: int = 0
    stuck_fallbacks: int = 0
    last_event: PlanEvent | None = None
    duties: Mapping[str, Duty] = field(default_factory=dict)
    """Each encounter's role and own course at its onset, until past and clear
    (:func:`~guidance_service.encounters.duties.update_duties`)."""
    legs: tuple[tuple[float, float], ...] = ()
    """``(progress_m, length_m)`` of the last planned legs (the no-progress window)."""
    no_progress_steps: int = 0
    no_progress_fallbacks: int = 0

    @property
    def next_waypoint(self) -> Point:
        return self.waypoints[-1]


def start(start_point: Point, target: Point) -> GuidanceState:
    """Guidance at the start of a mission: one waypoint (the start), nothing planned yet."""
    pts = (float(start_point[0]), float(start_point[1]))
    tgt = (float(target[0]), float(target[1]))
    if not all(math.isfinite(v) for v in (*pts, *tgt)):
        raise ValueError("start and target must be finite")
    return GuidanceState(target=tgt, waypoints=(pts,))


def _is_stuck(step: PlannerStep, current: Point) -> bool:
    moved = math.hypot(step.next_waypoint[0] - current[0], step.next_waypoint[1] - current[1])
    return step.stuck or moved < 1e-9


def _fallback(
    step: PlannerStep,
    inp: PlannerInput,
    params: GuidanceParams,
    planner: Registration,
    planner_params: Any,
    current: Point,
) -> tuple[PlannerStep, str]:
    """The stuck ``step`` replaced by the first step of ``params.fallback_chain`` that is not
    stuck (an amending planner replaces only the waypoint), or kept; and the note saying which."""
    tried = [planner.label]
    for i, name in enumerate(params.fallback_chain):
        fb = registry.get(name, f"guidance.fallback[{i}]")
        alt = fb.step(inp, planner_params if fb.params_key is None else fb.params_of(params))
        if not _is_stuck(alt, current):
            if fb.amends:
                note = f"{_who(tried)} stuck: {fb.label} step towards the target"
                return replace(step, next_waypoint=alt.next_waypoint, reached=alt.reached, stuck=False), note
            return alt, f"{planner.label} stuck: took the {fb.label} step"
        if not fb.amends:
            tried.append(fb.label)
    return step, f"{_who(tried)} stuck: kept the planner's choice"


def _who(labels: list[str]) -> str:
    return labels[0] if len(labels) == 1 else "both planners" if len(labels) == 2 else "all planners"


def _own_at(state: GuidanceState, own: OwnShip, speed_mps: float) -> OwnShip:
    """Own ship as it will be at the last planned waypoint (heading along the path's end)."""
    if state.path is None:
        c, s = math.cos(own.heading_rad), math.sin(own.heading_rad)
        return OwnShip(own.north_m, own.east_m, own.heading_rad, speed_mps * c, speed_mps * s)
    last = state.path.segments[-1]
    north, east = last.position(1.0)  # = last.sample(1.0): pose and heading (3.2) at the end
    xs, ys = last.derivative(1.0, 1)
    heading = math.atan2(ys, xs)
    c, s = math.cos(heading), math.sin(heading)
    return OwnShip(north, east, heading, speed_mps * c, speed_mps * s)


def needs_plan(state: GuidanceState, sigma: float) -> bool:
    """Whether the next leg should be planned now (the vessel is on the last planned segment)."""
    if state.final_planned:
        return False
    return state.path is None or sigma >= state.path.n_segments - 1


def _approx_length(curve: BezierCurve) -> float:
    """Arc length estimate: the mean of chord and control-polygon lengths (both bound it)."""
    pts = curve.points
    poly = sum(math.dist(a, b) for a, b in itertools.pairwise(pts))
    return 0.5 * (poly + math.dist(pts[0], pts[-1]))


def remaining_length_m(path: Path | None, sigma: float) -> float:
    """Approximate path length from ``sigma`` to the end (the rest of its segment and the next)."""
    if path is None:
        return 0.0
    k = min(int(sigma), path.n_segments - 1)
    frac = max(0.0, min(1.0, sigma - k))
    total = (1.0 - frac) * _approx_length(path.segments[k])
    for seg in path.segments[k + 1 :]:
        total += _approx_length(seg)
    return total


def remaining_time_s(
    path: Path | None, sigma: float, speed_mps: float, max_yaw_rate_rps: float, samples: int = 8
) -> float:
    """Time to run the last planned segment from ``sigma`` to its end at the controller's speed
    ``min(U, r_max / |curvature|)`` (the yaw-rate limit of the speed assignment), by the midpoint
    rule in the path variable: ``dt = max(|p^s| / U, |psi^s| / r_max) dsigma``. Earlier segments
    (not yet entered when this is called) are added at their approximate length over ``U``."""
    if path is None:
        return 0.0
    n = path.n_segments
    k = min(int(sigma), n - 1)
    lo = max(sigma, float(k))
    total = sum(_approx_length(seg) for seg in path.segments[k + 1 :]) / speed_mps
    span = float(k + 1) - lo
    if span <= 0.0:
        return total
    h = span / samples
    acc = 0.0
    derivative = path.first_derivative
    for i in range(samples):
        xs, ys, psi_s = derivative(lo + (i + 0.5) * h)
        dt = math.hypot(xs, ys) / speed_mps
        if max_yaw_rate_rps > 0.0:
            dt = max(dt, abs(psi_s) / max_yaw_rate_rps)
        acc += dt
    return total + acc * h


def _final_leg(
    step: PlannerStep, inp: PlannerInput, params: GuidanceParams, current: Point
) -> PlannerStep | None:
    """The target as the next waypoint instead of ``step``'s one when that lies within
    ``min_final_leg_m`` of the target and the planner, with a ring just reaching the target,
    takes it (its own collision checks); else ``None``."""
    if step.reached or math.dist(step.next_waypoint, inp.target) >= params.min_final_leg_m:
        return None
    cells = math.ceil(inp.workspace.chebyshev_cells(current, inp.target) - 1e-9) + 1
    planner = params.planner
    own = planner.params_of(params)
    alt = planner.step(inp, replace(own, n_r=max(cells, own.n_r)))
    return alt if alt.reached else None


def _leg(current: Point, nxt: Point, target: Point) -> tuple[float, float]:
    """``(progress_m, length_m)`` of the leg ``current -> nxt`` towards ``target``."""
    return math.dist(current, target) - math.dist(nxt, target), math.dist(current, nxt)


def progress_ratio(legs: Sequence[tuple[float, float]]) -> float:
    """Summed progress over summed length of ``legs`` (``(progress_m, length_m)``); 1 without length."""
    length = sum(b for _, b in legs)
    return sum(a for a, _ in legs) / length if length > 0.0 else 1.0


def _no_progress(
    step: PlannerStep,
    inp: PlannerInput,
    params: GuidanceParams,
    planner: Registration,
    planner_params: Any,
    current: Point,
    history: Sequence[tuple[float, float]],
    duty_held: bool,
) -> tuple[PlannerStep, str | None]:
    """``step`` or the first fallback that makes progress (module docstring), and the note; the
    note is ``None`` when the window of ``history`` + ``step``'s leg makes progress."""
    pp = params.progress
    target = inp.target
    if not pp.enabled or step.reached:
        return step, None
    own_leg = _leg(current, step.next_waypoint, target)
    if len(history) + 1 < pp.window_legs or progress_ratio((*history, own_leg)) >= pp.min_ratio:
        return step, None
    window = f"progress ratio {progress_ratio((*history, own_leg)):.2f} over {len(history) + 1} legs"

    course = inp.own.course_rad
    max_turn = math.radians(pp.max_turn_deg)

    def good(alt: PlannerStep) -> bool:
        if _is_stuck(alt, current):
            return False
        a = _leg(current, alt.next_waypoint, target)
        heading = math.atan2(alt.next_waypoint[1] - current[1], alt.next_waypoint[0] - current[0])
        turn = abs((heading - course + math.pi) % (2.0 * math.pi) - math.pi)
        return a[0] > own_leg[0] + 1e-9 and progress_ratio((a,)) >= pp.accept_ratio and turn <= max_turn

    if pp.wider_factor > 1:
        wide = replace(planner_params, n_r=planner_params.n_r * pp.wider_factor)
        alt = planner.step(replace(inp, step_dt_s=inp.step_dt_s * pp.wider_factor), wide)
        if good(alt):
            note = f"no progress ({window}): took the {planner.label} step with a {pp.wider_factor}x ring"
            return alt, note
    risk = any(e.risk for e in inp.encounters) or duty_held
    for i, name in enumerate(params.fallback_chain):
        fb = registry.get(name, f"guidance.fallback[{i}]")
        if fb.amends and (risk or not pp.straight_when_clear):
            continue
        alt = fb.step(inp, planner_params if fb.params_key is None else fb.params_of(params))
        if good(alt):
            if fb.amends:
                alt = replace(step, next_waypoint=alt.next_waypoint, reached=alt.reached, stuck=False)
                return alt, f"no progress ({window}): {fb.label} step towards the target (no risk)"
            return alt, f"no progress ({window}): took the {fb.label} step"
    return step, f"no progress ({window}): kept the planner's choice"


def step_workspace(
    state: GuidanceState, params: GuidanceParams, workspace: Workspace, current: Point, n_r: int
) -> Workspace:
    """The grid of this planning step: ``workspace`` (``mode = "fixed"``), or one placed around
    ``current`` and the target on the lattice through the first waypoint (``mode = "follow"``,
    :func:`guidance_service.world.placement.place`)."""
    if not workspace.follows:
        return workspace
    return placement.place(
        workspace, state.waypoints[0], current, state.target, params.speed_mps, n_r,
        params.encounter.assessment_range_m,
    )  # fmt: skip


def plan_next(
    state: GuidanceState,
    params: GuidanceParams,
    workspace: Workspace,
    t_s: float,
    own: OwnShip,
    sigma: float,
    obstacles: Sequence[Obstacle],
) -> GuidanceState:
    """Plan one more leg from the last waypoint (module docstring); obstacles are at ``t_s``."""
    if state.final_planned:
        return state
    if len(state.waypoints) >= params.max_waypoints:
        return state
    dt_ahead = remaining_time_s(state.path, sigma, params.speed_mps, params.max_yaw_rate_rps)
    t_plan = t_s + dt_ahead
    own_then = _own_at(state, own, params.speed_mps)
    obs_then = ObstacleArrays.predicted_from(obstacles, dt_ahead)  # columns, predicted at once
    # the planning assessment (GuidanceParams.planning_encounter), with each obstacle's position
    encounters, positions = assess_indexed(
        own_then, obs_then, params.encounter, state.encounters, safety_margin_m=params.risk_margin_m
    )
    view = update_duties(state.duties, encounters, own_then.course_rad, t_plan, params.duties)
    duties = view.duties
    current = state.waypoints[-1] if state.path is None else state.path.end_point
    planner = params.planner
    planner_params = planner.params_of(params)
    n_r = planner_params.n_r
    ws = step_workspace(state, params, workspace, current, n_r)
    step_dt = n_r * min(ws.d_x, ws.d_y) / params.speed_mps
    inp = PlannerInput(
        workspace=ws,
        own=own_then,
        current_waypoint=current,
        target=state.target,
        obstacles=obs_then,
        encounters=view.encounters,
        time_s=t_plan,
        step_dt_s=step_dt,
        encounter_index=positions,
        onset_courses=view.onset_courses,
        alterations=view.alterations,
    )
    step = planner.step(inp, planner_params)
    stuck_note: str | None = None
    if _is_stuck(step, current):
        step, stuck_note = _fallback(step, inp, params, planner, planner_params, current)
    back = params.progress.window_legs - 1
    history = state.legs[-back:] if back > 0 else ()
    step, progress_note = _no_progress(
        step, inp, params, planner, planner_params, current, history, bool(duties)
    )
    if progress_note is not None:
        step = replace(step, notes=(*step.notes, progress_note))
    final = _final_leg(step, inp, params, current)
    if final is not None:
        step = replace(final, notes=(*final.notes, "short last leg: target taken"))
    nxt = (float(step.next_waypoint[0]), float(step.next_waypoint[1]))
    if math.dist(nxt, current) < 1e-9:  # nothing to plan: try again at the next call
        return replace(
            state,
            encounters={e.obstacle_id: e for e in encounters},
            planner_steps=state.planner_steps + 1,
            stuck_fallbacks=state.stuck_fallbacks + (stuck_note is not None),
            duties=duties,
            no_progress_steps=state.no_progress_steps + (progress_note is not None),
        )
    prev: BezierCurve | None = state.path.segments[-1] if state.path is not None else None
    seg = plan_segment(prev, current, nxt, params.path)
    path = Path((seg.curve,)) if state.path is None else state.path.append(seg)
    event = PlanEvent(
        time_s=t_s,
        plan_time_s=t_plan,
        from_waypoint=current,
        step=step,
        encounters=encounters,
        used_qp=seg.used_qp,
        qp_fallback=seg.fallback_reason,
        stuck_fallback=stuck_note,
        progress_fallback=progress_note,
    )
    taken = progress_note is not None and not progress_note.endswith("kept the planner's choice")
    return GuidanceState(
        target=state.target,
        waypoints=(*state.waypoints, nxt),
        path=path,
        final_planned=bool(step.reached) or math.dist(nxt, state.target) < 1e-9,
        encounters={e.obstacle_id: e for e in encounters},
        planner_steps=state.planner_steps + 1,
        qp_solves=state.qp_solves + (prev is not None),
        qp_fallbacks=state.qp_fallbacks + (seg.fallback_reason is not None),
        stuck_fallbacks=state.stuck_fallbacks + (stuck_note is not None),
        last_event=event,
        duties=duties,
        legs=(*state.legs, _leg(current, nxt, state.target))[-max(params.progress.window_legs, 1) :],
        no_progress_steps=state.no_progress_steps + (progress_note is not None),
        no_progress_fallbacks=state.no_progress_fallbacks + taken,
    )


def update(
    state: GuidanceState,
    params: GuidanceParams,
    workspace: Workspace,
    t_s: float,
    own: OwnShip,
    sigma: float,
    obstacles: Sequence[Obstacle],
) -> GuidanceState:
    """Plan the next leg if the vessel has entered the last planned segment; else unchanged."""
    if not needs_plan(state, sigma):
        return state
    return plan_next(state, params, workspace, t_s, own, sigma, obstacles)
