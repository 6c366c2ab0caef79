"""The planning / control loop of ``guidance-service``: a pure state machine, the clock injected.

:func:`step` is called by the daemon's I/O loop for every new pose sample of the vessel (and on a
slow tick when none arrives): ``step(state, params, now_s, pose, vessel, obstacles_at, timer)``
returns a new immutable :class:`LoopState` and a :class:`StepOutput` (the setpoint or thrust
command to send, mode/arm requests, mission progress, events, phase transitions). Nothing here
reads a clock, a socket or a file; ``obstacles_at(t)`` gives the obstacles predicted to ``t`` and
``timer()`` (seconds) measures planner calls. The control step uses the pose's own timestamp
``pose.t_s``; ``now_s >= pose.t_s`` (daemon clock) is used for staleness, retries and planning.
:func:`set_mission` adopts a mission.

One handler per phase (:data:`HANDLERS`), each ``(state, inputs) -> (state, output)``; the phase
changes are looked up in :data:`guidance_service.daemon.phases.TRANSITIONS`. A handler that
changes the phase may go on in the new phase within the same step (e.g. STALE -> ENGAGING ->
FOLLOWING on a fresh pose with the vessel already engaged). Phases, transitions, planning,
replanning and control are described in ``docs/daemon.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from guidance_service.autopilot.modes import MODE_GUIDED, MODE_HOLD, MODE_MANUAL, MODE_NAMES
from guidance_service.autopilot.records import (
    MissionPlan,
    Pose,
    PositionSetpoint,
    Target,
    ThrustSetpoint,
    VesselStatus,
)
from guidance_service.control.backstepping import SpeedAssignment, assign_speed, control_law, next_bias
from guidance_service.daemon.loop_state import (
    NOTHING,
    Engagement,
    Event,
    LoopParams,
    LoopState,
    LoopStats,
    MissionProgress,
    PlanStats,
    Replanning,
    ReplanParams,
    StepOutput,
    Tracking,
    TrackSnapshot,
    ev,
    initial_state,
)
from guidance_service.daemon.phases import TRANSITIONS, Cause, Phase, Transition, transition
from guidance_service.encounters.assessment import assess
from guidance_service.encounters.types import Encounter
from guidance_service.guidance import stepwise
from guidance_service.guidance.calls import PlannerCall
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.paths.path import Path
from guidance_service.world import Obstacle, OwnShip

__all__ = [
    "ARRIVED_HOLD_REQUESTS",
    "CONFIRM_DELAY_S",
    "HANDLERS",
    "MODE_GUIDED",
    "MODE_HOLD",
    "MODE_MANUAL",
    "TRANSITIONS",
    "Cause",
    "Engagement",
    "Event",
    "LoopParams",
    "LoopState",
    "LoopStats",
    "MissionPlan",
    "MissionProgress",
    "Phase",
    "PlanStats",
    "Pose",
    "PositionSetpoint",
    "ReplanParams",
    "Replanning",
    "StepInputs",
    "StepOutput",
    "Target",
    "ThrustSetpoint",
    "Tracking",
    "Transition",
    "VesselStatus",
    "assign_speed",
    "control_law",
    "initial_state",
    "set_mission",
    "step",
    "stepwise",
    "truncate_future_leg",
]

Vec3 = tuple[float, float, float]
Point = tuple[float, float]
ObstaclesAt = Callable[[float], Sequence[Obstacle]]

#: how often ARRIVED repeats its HOLD request at most
ARRIVED_HOLD_REQUESTS = 3
#: a heartbeat received this long (daemon clock) after a mode/arm command reflects it
CONFIRM_DELAY_S = 0.2
_HOLD_SPEED = SpeedAssignment(0.0, 0.0, 0.0, 0.0, True)
_ACTIVE = (Phase.FOLLOWING, Phase.OVERRIDDEN, Phase.STALE, Phase.ENGAGING)


@dataclass(frozen=True, slots=True)
class StepInputs:
    """What one step sees: the parameters, the daemon time, the latest pose (None: none yet), the
    vessel's status, the obstacles as a function of time and the planner-call timer."""

    params: LoopParams
    now_s: float
    pose: Pose | None
    vessel: VesselStatus
    obstacles_at: ObstaclesAt
    timer: Callable[[], float]

    @property
    def awaiting_vessel(self) -> bool:
        """No pose and no heartbeat ever: nothing to command yet."""
        return self.pose is None and not self.vessel.link_up and self.vessel.epoch == 0

    @property
    def fresh(self) -> bool:
        """A pose no older than ``telemetry_timeout_s`` with the link up."""
        pose = self.pose
        return (
            pose is not None
            and self.vessel.link_up
            and self.now_s - pose.t_s <= self.params.telemetry_timeout_s
        )

    @property
    def in_mode(self) -> bool:
        """The vessel reports the engaged mode and armed."""
        return self.vessel.custom_mode == self.params.engaged_mode and self.vessel.armed


Handler = Callable[[LoopState, StepInputs], tuple[LoopState, StepOutput]]


# --------------------------------------------------------------------------- record updates


def _engagement(st: LoopState, **kw: object) -> LoopState:
    return replace(st, engagement=replace(st.engagement, **kw))  # type: ignore[arg-type]


def _tracking(st: LoopState, **kw: object) -> LoopState:
    return replace(st, tracking=replace(st.tracking, **kw))  # type: ignore[arg-type]


def _go(st: LoopState, cause: Cause, event: Event) -> tuple[LoopState, StepOutput]:
    """Change phase as :data:`TRANSITIONS` says for ``(st.phase, cause)``, with its event."""
    tr = transition(st.phase, cause)
    return replace(st, phase=tr.dst), StepOutput(events=(event,), transitions=(tr,))


def _confirmed(st: LoopState, inp: StepInputs) -> bool:
    """The vessel's status comes from a heartbeat sent after the last mode/arm command."""
    return inp.vessel.heartbeat_t > st.engagement.command_sent_t + CONFIRM_DELAY_S


def _sent(st: LoopState, now_s: float, *, hold: bool) -> LoopState:
    e = st.engagement
    return replace(
        st,
        engagement=replace(
            e, last_command_t=now_s, command_sent_t=now_s, hold_sent_t=now_s if hold else e.hold_sent_t
        ),
    )


# --------------------------------------------------------------------------- mission


def set_mission(
    st: LoopState, mission: MissionPlan | None, now_s: float
) -> tuple[LoopState, tuple[Event, ...]]:
    """Adopt a new mission (or none): the guidance restarts from wherever the vessel is. The phase
    changes on ``mission``, ``mission_none`` or ``mission_complete`` (the last event)."""
    e = st.engagement
    base = replace(
        st,
        progress=MissionProgress(mission=mission, progress_t=st.progress.progress_t),
        tracking=Tracking(last_pose_t=st.tracking.last_pose_t, ramp_t0=st.tracking.ramp_t0),
        engagement=replace(e, last_command_t=-math.inf, hold_requests=0, settle_t0=None),
        replanning=replace(
            st.replanning, snapshot=(), picture=(), check_encounters={}, plan_retry_t=-math.inf
        ),
    )
    if mission is None or not mission.targets:
        return replace(base, phase=transition(st.phase, Cause.MISSION_NONE).dst), (
            ev("mission_none", t=now_s),
        )
    i = mission.start_index
    started = ev(
        "mission",
        t=round(now_s, 3),
        source=mission.source,
        targets=len(mission.targets),
        start_index=i,
        revision=mission.revision,
    )
    base = replace(base, progress=replace(base.progress, index=i, aim_index=i))
    if i >= len(mission.targets):
        done = replace(
            base,
            phase=transition(st.phase, Cause.MISSION_COMPLETE).dst,
            engagement=replace(base.engagement, hold_requests=ARRIVED_HOLD_REQUESTS),
        )
        return done, (started, ev("mission_complete", t=round(now_s, 3)))
    return replace(base, phase=transition(st.phase, Cause.MISSION).dst), (started,)


def truncate_future_leg(g: GuidanceState, target: Point) -> GuidanceState:
    """Drop the last planned segment (and its end waypoint) so that leg can be planned again
    towards ``target``. Requires at least two segments (``ValueError`` otherwise)."""
    if g.path is None or g.path.n_segments < 2:
        raise ValueError("need at least two planned segments to drop the last one")
    return replace(
        g,
        target=target,
        waypoints=g.waypoints[:-1],
        path=Path(g.path.segments[:-1]),
        final_planned=False,
    )


# --------------------------------------------------------------------------- step


def step(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose | None,
    vessel: VesselStatus,
    obstacles_at: ObstaclesAt,
    timer: Callable[[], float],
) -> tuple[LoopState, StepOutput]:
    """One loop step at time ``now_s``: a new link epoch first (``reconnected`` in every active
    phase), then the handler of the phase."""
    inp = StepInputs(p, now_s, pose, vessel, obstacles_at, timer)
    st, out = _on_epoch(st, inp)
    handler = HANDLERS[st.phase] if st.progress.mission is not None else _idle
    st, more = handler(st, inp)
    return st, out.then(more)


def _on_epoch(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    epoch = inp.vessel.epoch
    if epoch == st.engagement.epoch:
        return st, NOTHING
    st = _engagement(st, epoch=epoch)
    if st.phase not in _ACTIVE:
        return st, NOTHING
    st, out = _go(st, Cause.RECONNECTED, ev("reconnected", t=round(inp.now_s, 3), epoch=epoch))
    return _engagement(st, resume_check=True, last_command_t=-math.inf, settle_t0=None), out


# ---- one handler per phase


def _idle(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """IDLE: no mission; nothing to do."""
    return st, NOTHING


def _arrived(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """ARRIVED: repeat the HOLD request (at most ``ARRIVED_HOLD_REQUESTS``) until reported."""
    p, v, e = inp.params, inp.vessel, st.engagement
    if (
        e.hold_requests < ARRIVED_HOLD_REQUESTS
        and v.link_up
        and v.custom_mode != MODE_HOLD
        and inp.now_s - e.last_command_t >= p.command_retry_s
    ):
        st = _engagement(_sent(st, inp.now_s, hold=True), hold_requests=e.hold_requests + 1)
        return st, StepOutput(mode=MODE_HOLD)
    return st, NOTHING


def _stale(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """STALE: repeat HOLD while the pose is stale; a fresh pose re-engages (and goes on)."""
    if inp.awaiting_vessel:
        return st, NOTHING
    if not inp.fresh:
        v = inp.vessel
        out = NOTHING
        if (
            v.link_up
            and v.custom_mode != MODE_HOLD
            and inp.now_s - st.engagement.last_command_t >= inp.params.command_retry_s
        ):
            st, out = _sent(st, inp.now_s, hold=True), StepOutput(mode=MODE_HOLD)
        return _tracking(st, setpoint=None, thrust=None), out
    st, out = _go(st, Cause.TELEMETRY_FRESH, ev("telemetry_fresh", t=round(inp.now_s, 3)))
    st = _engagement(st, resume_check=True, last_command_t=-math.inf)
    st, more = _engaging(st, inp)
    return st, out.then(more)


def _engaging(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """ENGAGING: after settling, command the mode and arm (once per ``command_retry_s``) while
    holding the reference; the vessel confirming both starts FOLLOWING (and goes on)."""
    guarded = _guard(st, inp)
    if guarded is not None:
        return guarded
    st = _settle_start(st, inp.now_s)
    if inp.now_s - st.engagement.settle_t0 < inp.params.settle_s:  # type: ignore[operator]
        return st, NOTHING  # let the track picture fill before the first leg is planned and engaged
    return _engage(st, inp)


def _following(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """FOLLOWING: plan, control and report progress; the vessel leaving the mode is a failsafe
    or the loop's own HOLD (re-engage, and go on) or an operator override."""
    guarded = _guard(st, inp)
    if guarded is not None:
        return guarded
    st = _settle_start(st, inp.now_s)
    v = inp.vessel
    if not inp.in_mode and _confirmed(st, inp):
        now = inp.now_s
        own_hold = (
            v.custom_mode == MODE_HOLD and now - st.engagement.hold_sent_t < 3.0 * inp.params.command_retry_s
        )
        if v.failsafe or own_hold:
            cause = Cause.VESSEL_FAILSAFE if v.failsafe else Cause.REENGAGE
            st, out = _go(st, cause, ev(str(cause), t=round(now, 3), mode=v.custom_mode))
            st = _engagement(st, resume_check=True, last_command_t=-math.inf)
            st, more = _engage(st, inp)
            return st, out.then(more)
        st, out = _go(
            st,
            Cause.OPERATOR_OVERRIDE,
            ev("operator_override", t=round(now, 3), mode=v.custom_mode, armed=v.armed),
        )
        st = replace(st, stats=replace(st.stats, overrides=st.stats.overrides + 1))
        return _tracking(st, setpoint=None, thrust=None), out
    return _follow(st, inp)


def _overridden(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """OVERRIDDEN: send nothing until the vessel reports the mode and armed again (then goes on)."""
    guarded = _guard(st, inp)
    if guarded is not None:
        return guarded
    st = _settle_start(st, inp.now_s)
    if not (inp.in_mode and _confirmed(st, inp)):
        return st, NOTHING
    st, out = _go(st, Cause.OVERRIDE_END, ev("override_end", t=round(inp.now_s, 3)))
    st, more = _follow(_engagement(st, resume_check=True), inp)
    return st, out.then(more)


#: the handler of each phase
HANDLERS: dict[Phase, Handler] = {
    Phase.IDLE: _idle,
    Phase.ENGAGING: _engaging,
    Phase.FOLLOWING: _following,
    Phase.STALE: _stale,
    Phase.OVERRIDDEN: _overridden,
    Phase.ARRIVED: _arrived,
}


# ---- shared steps of the handlers


def _guard(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput] | None:
    """Before the vessel's first heartbeat: nothing; a stale pose: HOLD and STALE."""
    if inp.awaiting_vessel:
        return st, NOTHING
    if inp.fresh:
        return None
    now = inp.now_s
    pose = inp.pose
    age = None if pose is None else round(now - pose.t_s, 3)
    st, out = _go(
        st,
        Cause.TELEMETRY_STALE,
        ev("telemetry_stale", t=round(now, 3), age_s=age, link_up=inp.vessel.link_up),
    )
    st = replace(st, stats=replace(st.stats, stale_events=st.stats.stale_events + 1))
    st = _tracking(_sent(st, now, hold=True), setpoint=None, thrust=None)
    return st, replace(out, mode=MODE_HOLD)


def _settle_start(st: LoopState, now_s: float) -> LoopState:
    return st if st.engagement.settle_t0 is not None else _engagement(st, settle_t0=now_s)


def _engage(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """ENGAGING past its guards: start FOLLOWING when confirmed, else (re)send the commands and
    hold the reference."""
    p, v, now = inp.params, inp.vessel, inp.now_s
    pose = inp.pose
    assert pose is not None
    want = p.engaged_mode
    confirmed = _confirmed(st, inp)
    if inp.in_mode and confirmed:
        st, out = _go(st, Cause.ENGAGED, ev("engaged", t=round(now, 3), mode=MODE_NAMES.get(want, want)))
        e = st.engagement
        st = _tracking(st, ramp_t0=pose.t_s, last_pose_t=None)
        st = _engagement(st, engaged_t=e.engaged_t if e.engaged_t is not None else pose.t_s)
        st, more = _follow(st, inp)
        return st, out.then(more)
    out = NOTHING
    if now - st.engagement.last_command_t >= p.command_retry_s:
        mode = want if (v.custom_mode != want or not confirmed) else None
        arm = True if (not v.armed or not confirmed) else None
        st = _sent(st, now, hold=False)
        if mode is not None or arm is not None:
            out = StepOutput(mode=mode, arm=arm)
    st, more = _prepare_and_plan(st, inp, following=False)
    if st.path is None:
        return _tracking(st, setpoint=None, thrust=None), out.then(more)
    st, ctl = _control(st, p, pose, moving=False)
    return st, out.then(more).then(ctl)


def _follow(st: LoopState, inp: StepInputs) -> tuple[LoopState, StepOutput]:
    """FOLLOWING past its guards: plan, advance the path variable, command, report progress."""
    pose = inp.pose
    assert pose is not None
    st, out = _prepare_and_plan(st, inp, following=True)
    if st.path is None:
        return _tracking(st, setpoint=None, thrust=None), out
    st, ctl = _control(st, inp.params, pose, moving=True)
    return _progress(st, inp, out, ctl)


def _prepare_and_plan(st: LoopState, inp: StepInputs, *, following: bool) -> tuple[LoopState, StepOutput]:
    """Start the leg (or restart it when resuming far from the reference), then at most one
    planner call: the next leg when due, else (FOLLOWING) the encounter check."""
    pose = inp.pose
    assert pose is not None
    p, now = inp.params, inp.now_s
    events: tuple[Event, ...] = ()
    if st.tracking.guidance is None:
        st = _start_leg(st, pose)
    elif st.engagement.resume_check:
        st, events = _restart_if_far(st, p, pose)
    g = st.tracking.guidance
    assert g is not None
    more: tuple[Event, ...] = ()
    calls: tuple[PlannerCall, ...] = ()
    if stepwise.needs_plan(g, st.tracking.sigma):
        if now - st.replanning.plan_retry_t >= p.replan.check_interval_s:
            st, more, calls = _plan(st, p, now, pose, inp.obstacles_at, inp.timer)
    elif following and now - st.replanning.check_t >= p.replan.check_interval_s:
        st, more, calls = _maybe_replan(st, p, now, pose, inp.obstacles_at, inp.timer)
    events = (*events, *more)
    return st, (StepOutput(events=events, planner_calls=calls) if events or calls else NOTHING)


def _progress(
    st: LoopState, inp: StepInputs, out: StepOutput, ctl: StepOutput
) -> tuple[LoopState, StepOutput]:
    """Intermediate targets passed, arrival at the last one (ARRIVED), the periodic progress event.
    ``out`` holds this step's events so far, ``ctl`` the command (dropped on arrival)."""
    pose = inp.pose
    assert pose is not None
    p, now = inp.params, inp.now_s
    pr = st.progress
    m = pr.mission
    path = st.path
    assert m is not None and path is not None
    sigma = st.tracking.sigma
    events: list[Event] = []
    reached: list[int] = []
    index = pr.index
    passes = pr.passes
    while passes and sigma >= passes[0][0] - 1e-9:
        _, i = passes[0]
        passes = passes[1:]
        reached.append(m.targets[i].seq)
        events.append(ev("target_reached", t=round(pose.t_s, 3), seq=m.targets[i].seq, index=i))
        index = i + 1
    if _at_last_target(st, p, pose):
        passed = StepOutput(reached=tuple(reached), events=tuple(events))
        return _arrive(st, inp, out.then(passed), passes)
    last = len(m.targets) - 1
    s = pose.state
    progress_t = pr.progress_t
    if p.progress_interval_s > 0 and now - progress_t >= p.progress_interval_s:
        tgt = m.targets[min(index, last)]
        events.append(
            ev(
                "progress",
                t=round(pose.t_s, 3),
                north_m=round(s.north_m, 3),
                east_m=round(s.east_m, 3),
                sigma=round(sigma, 3),
                segments=path.n_segments,
                to_target_m=round(_dist((s.north_m, s.east_m), tgt.point), 3),
            )
        )
        progress_t = now
    changed = index != pr.index
    st = replace(st, progress=replace(pr, index=index, passes=passes, progress_t=progress_t))
    tail = StepOutput(reached=tuple(reached), progress_index=index if changed else None, events=tuple(events))
    return st, out.then(ctl).then(tail)


def _at_last_target(st: LoopState, p: LoopParams, pose: Pose) -> bool:
    """The final leg to the last target is planned, the path variable is at the path's end and
    the vessel is within ``arrival_radius_m`` of the target."""
    m = st.progress.mission
    path = st.path
    g = st.tracking.guidance
    assert m is not None and path is not None and g is not None
    s = pose.state
    return (
        st.progress.aim_index == len(m.targets) - 1
        and g.final_planned
        and st.tracking.sigma >= path.end_sigma - 1e-9
        and _dist((s.north_m, s.east_m), m.targets[-1].point) <= p.arrival_radius_m
    )


def _arrive(
    st: LoopState, inp: StepInputs, out: StepOutput, passes: tuple[tuple[float, int], ...]
) -> tuple[LoopState, StepOutput]:
    """ARRIVED: report the last target, command HOLD; no setpoint is sent at this step."""
    pose = inp.pose
    m = st.progress.mission
    path = st.path
    g = st.tracking.guidance
    assert pose is not None and m is not None and path is not None and g is not None
    last = len(m.targets) - 1
    seq = m.targets[last].seq
    s = pose.state
    reached = ev("target_reached", t=round(pose.t_s, 3), seq=seq, index=last)
    arrived = ev(
        "arrived",
        t=round(pose.t_s, 3),
        distance_m=round(_dist((s.north_m, s.east_m), m.targets[last].point), 3),
        waypoints=len(g.waypoints),
        path_length_m=round(path.length(), 3),
    )
    st, tr = _go(st, Cause.ARRIVED, arrived)
    st = replace(st, progress=replace(st.progress, index=last + 1, passes=passes, arrived_t=pose.t_s))
    st = _engagement(_sent(st, inp.now_s, hold=True), hold_requests=1)
    st = _tracking(st, setpoint=None, thrust=None)
    final = StepOutput(
        mode=MODE_HOLD,
        reached=(seq,),
        progress_index=last + 1,
        events=(reached, *tr.events),
        transitions=tr.transitions,
    )
    return st, out.then(final)


# --------------------------------------------------------------------------- planning


def _dist(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _snapshot(obs: Sequence[Obstacle]) -> tuple[TrackSnapshot, ...]:
    return tuple((o.id, o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps) for o in obs)


def _picture(encs: Sequence[Encounter]) -> tuple[tuple[str, str, str], ...]:
    return tuple(sorted((e.obstacle_id, str(e.situation), str(e.role)) for e in encs if e.risk))


def _picture_change(
    rp: Replanning,
    p: LoopParams,
    now_s: float,
    own: OwnShip,
    obs: Sequence[Obstacle],
    picture: tuple[tuple[str, str, str], ...],
) -> str | None:
    """Why the encounter picture differs from the last plan's (None: it does not)."""
    base = {i: (s, r) for i, s, r in rp.picture}
    for i, s, r in picture:
        if base.get(i) != (s, r):
            return f"risk {i} {s}/{r}"
    snap = {s[0]: s for s in rp.snapshot}
    dt = now_s - rp.snapshot_t
    rng = p.guidance.encounter.assessment_range_m
    for o in obs:
        s = snap.get(o.id)
        if s is None:
            continue
        dev = math.hypot(o.north_m - (s[1] + s[3] * dt), o.east_m - (s[2] + s[4] * dt))
        if dev > p.replan.deviation_m and math.hypot(o.north_m - own.north_m, o.east_m - own.east_m) <= rng:
            return f"track {o.id} {dev:.2f} m off its prediction"
    return None


def _plan_event(name: str, g: GuidanceState, us: float, n_obs: int, **extra: object) -> Event:
    e = g.last_event
    wp = g.waypoints[-1]
    fields: dict[str, object] = {
        "t": round(e.time_s, 3) if e else None,
        "k": len(g.waypoints) - 1,
        "wp_n": round(wp[0], 3),
        "wp_e": round(wp[1], 3),
        "step_us": round(us, 1),
        "obstacles": n_obs,
    }
    if e is not None:
        risky = [f"{x.obstacle_id}:{x.situation}/{x.role}" for x in e.encounters if x.risk]
        if risky:
            fields["risks"] = ",".join(risky)
        if e.stuck_fallback:
            fields["stuck_fallback"] = e.stuck_fallback
        if e.qp_fallback:
            fields["qp_fallback"] = e.qp_fallback
    if g.final_planned:
        fields["final"] = True
    fields.update(extra)
    return Event(name, tuple(fields.items()))


def _start_leg(st: LoopState, pose: Pose) -> LoopState:
    m = st.progress.mission
    assert m is not None
    s = pose.state
    g = stepwise.start((s.north_m, s.east_m), m.targets[st.progress.index].point)
    return replace(
        st,
        progress=replace(st.progress, aim_index=st.progress.index, passes=()),
        tracking=replace(st.tracking, guidance=g, sigma=0.0, sigma_dot=0.0, ramp_t0=pose.t_s),
        replanning=replace(st.replanning, snapshot=(), picture=(), plan_retry_t=-math.inf),
    )


def _plan(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose,
    obstacles_at: ObstaclesAt,
    timer: Callable[[], float],
    replan_reason: str | None = None,
) -> tuple[LoopState, tuple[Event, ...], tuple[PlannerCall, ...]]:
    """One planner call (a regular plan, or a replan of the future leg when ``replan_reason``),
    its events and its :class:`PlannerCall` record."""
    g = st.tracking.guidance
    m = st.progress.mission
    assert g is not None and m is not None
    obs = tuple(obstacles_at(now_s))
    own = pose.own_ship()
    pr = st.progress
    rp = st.replanning
    if replan_reason is not None:
        g = truncate_future_leg(g, m.targets[pr.aim_index].point)
    t0 = timer()
    g2 = stepwise.plan_next(g, p.guidance, p.workspace, now_s, own, st.tracking.sigma, obs)
    us = (timer() - t0) * 1e6
    added = g2.waypoints[-1] if len(g2.waypoints) > len(g.waypoints) else None
    call = (PlannerCall(now_s, st.tracking.sigma, own, obs, g.waypoints, g.target, replan_reason, added),)
    stats = replace(st.stats, planner=st.stats.planner.add(us))
    encs = assess(own, obs, p.guidance.encounter, rp.check_encounters)
    rp = replace(
        rp,
        snapshot=_snapshot(obs),
        snapshot_t=now_s,
        picture=_picture(encs),
        check_encounters={e.obstacle_id: e for e in encs},
        encounters=encs,
        check_t=now_s,
    )
    if len(g2.waypoints) == len(g.waypoints):  # no progress: try again later
        if replan_reason is not None:  # keep the leg we had
            kept = replace(rp, replan_t=now_s, plan_retry_t=now_s)
            return replace(st, stats=stats, replanning=kept), (), call
        none = ev("plan_none", t=round(now_s, 3), step_us=round(us, 1), obstacles=len(obs))
        st = replace(st, stats=stats, replanning=replace(rp, plan_retry_t=now_s))
        return _tracking(st, guidance=g2), (none,), call
    passes = pr.passes
    aim = pr.aim_index
    if g2.final_planned and aim < len(m.targets) - 1:
        passes = (*passes, (g2.path.end_sigma, aim))  # type: ignore[union-attr]
        aim += 1
        g2 = replace(g2, target=m.targets[aim].point, final_planned=False)
    st = replace(st, progress=replace(pr, passes=passes, aim_index=aim))
    st = _tracking(st, guidance=g2)
    if replan_reason is not None:
        event = _plan_event("replan", g2, us, len(obs), reason=replan_reason)
        stats = replace(stats, replans=stats.replans + 1)
        return replace(st, stats=stats, replanning=replace(rp, replan_t=now_s)), (event,), call
    return replace(st, stats=stats, replanning=rp), (_plan_event("plan", g2, us, len(obs)),), call


def _can_replan(st: LoopState) -> bool:
    path = st.path
    if path is None or path.n_segments < 2 or st.tracking.sigma >= path.n_segments - 1:
        return False
    return not any(abs(s - path.end_sigma) < 1e-9 for s, _ in st.progress.passes)


def _maybe_replan(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose,
    obstacles_at: ObstaclesAt,
    timer: Callable[[], float],
) -> tuple[LoopState, tuple[Event, ...], tuple[PlannerCall, ...]]:
    """The encounter check: replan the future leg when the picture changed (``docs/daemon.md``)."""
    obs = tuple(obstacles_at(now_s))
    own = pose.own_ship()
    rp = st.replanning
    encs = assess(own, obs, p.guidance.encounter, rp.check_encounters)
    picture = _picture(encs)
    reason = _picture_change(rp, p, now_s, own, obs, picture)
    rp = replace(rp, check_t=now_s, check_encounters={e.obstacle_id: e for e in encs}, encounters=encs)
    st = replace(st, replanning=rp)
    if (
        reason is None
        or not p.replan.enabled
        or now_s - rp.replan_t < p.replan.min_interval_s
        or not _can_replan(st)
    ):
        return st, (), ()
    return _plan(st, p, now_s, pose, lambda _t: obs, timer, replan_reason=reason)


# --------------------------------------------------------------------------- control


def _thrust(tau: Vec3, maxima: Vec3) -> ThrustSetpoint:
    """MANUAL_CONTROL values ``round(1000 tau_i / max_i)`` clipped to [-1000, 1000]; a non-finite
    component commands 0 and reads as saturated (never an exception, never a NaN on the wire)."""
    vals = []
    sat = False
    for t, m in zip(tau, maxima, strict=True):
        x = t / m
        if not math.isfinite(x):
            x, sat = 0.0, True
        elif x > 1.0:
            x, sat = 1.0, True
        elif x < -1.0:
            x, sat = -1.0, True
        vals.append(round(1000.0 * x))
    return ThrustSetpoint(vals[0], vals[1], vals[2], tau, sat)


def _leash(error_m: float, leash_m: float) -> float:
    """1 within ``leash_m`` of the reference, falling linearly to 0 at ``2 leash_m``."""
    if error_m <= leash_m:
        return 1.0
    return max(0.0, 2.0 - error_m / leash_m)


def _control(st: LoopState, p: LoopParams, pose: Pose, moving: bool) -> tuple[LoopState, StepOutput]:
    """Advance the path variable to ``pose.t_s`` and compute the command at the pose."""
    path = st.path
    assert path is not None
    tk = st.tracking
    sigma = tk.sigma
    dt = 0.0
    if tk.last_pose_t is not None:
        dt = min(max(pose.t_s - tk.last_pose_t, 0.0), p.max_step_s)
    if moving and dt > 0.0:
        sigma = min(max(sigma + tk.sigma_dot * dt, 0.0), path.end_sigma)
    s = pose.state
    smp = path.sample(sigma)
    spd = assign_speed(smp, path.end_sigma, pose.t_s - tk.ramp_t0, p.controller) if moving else _HOLD_SPEED
    if p.setpoint_mode == "position":
        sd = spd.v_s * _leash(math.hypot(s.north_m - smp.north_m, s.east_m - smp.east_m), p.position_leash_m)
        xs, ys, ps = smp.d1
        sp = PositionSetpoint(smp.north_m, smp.east_m, xs * sd, ys * sd, smp.heading_rad, ps * sd)
        tk = replace(tk, sigma=sigma, sigma_dot=sd, last_pose_t=pose.t_s, setpoint=sp, thrust=None)
        return replace(st, tracking=tk), StepOutput(setpoint=sp)
    estimate = p.controller.disturbance_estimate
    out = control_law(p.model, s.eta, s.nu, smp, spd, p.controller, tk.bias if estimate else None)
    sd = out.sigma_dot if moving else 0.0
    th = _thrust(out.tau, p.max_forces_n)
    bias = next_bias(tk.bias, out.bias_dot, dt, p.controller) if estimate else tk.bias
    tk = replace(tk, sigma=sigma, sigma_dot=sd, last_pose_t=pose.t_s, thrust=th, setpoint=None, bias=bias)
    return replace(st, tracking=tk), StepOutput(thrust=th)


def _restart_if_far(st: LoopState, p: LoopParams, pose: Pose) -> tuple[LoopState, tuple[Event, ...]]:
    """Resuming: restart the leg from the vessel when it is farther than ``restart_distance_m``
    from the reference."""
    st = _engagement(_tracking(st, ramp_t0=pose.t_s, last_pose_t=None), resume_check=False)
    path = st.path
    if path is None:
        return st, ()
    d = _dist(path.position(st.tracking.sigma), (pose.state.north_m, pose.state.east_m))
    if d <= p.replan.restart_distance_m:
        return st, ()
    event = ev("leg_restart", t=round(pose.t_s, 3), distance_m=round(d, 3), index=st.progress.index)
    st = _start_leg(st, pose)
    return replace(st, stats=replace(st.stats, restarts=st.stats.restarts + 1)), (event,)
