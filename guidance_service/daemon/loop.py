"""The planning / control loop of ``guidance-service``: a pure core with the clock injected.

:func:`step` is called by the daemon's I/O loop for every new pose sample of the vessel (and on
a slow tick when none arrives); it returns a new immutable :class:`LoopState` and a
:class:`StepOutput` (the setpoint or thrust command to send, mode/arm requests, mission progress
and one-line events). Nothing here reads a clock, a socket or a file: the time ``now_s``, the
pose, the vessel's reported status and the obstacles (a function of time) come in as arguments;
the planner step time is measured with the injected ``timer``.

**Time.** All times are on the daemon's clock: by default the *vessel's* time (its MAVLink
``time_boot_ms``, extrapolated between samples at the observed rate, see
:class:`guidance_service.mavlink.clock.VesselClock`). A software-in-the-loop vessel run at a
speedup therefore gets the same control, staleness and prediction as in real time. The control
step uses the pose's own timestamp ``pose.t_s`` (dt between samples); ``now_s`` (>= ``pose.t_s``)
is used for staleness, retries and planning.

**Phases** (:class:`Phase`)::

    IDLE        no mission (or no targets)
    ENGAGING    asking for the mode (GUIDED in position mode, MANUAL in thrust mode) and arming,
                at most once per ``command_retry_s``; meanwhile a hold setpoint is streamed (the
                path reference at the current path variable, zero speed) so the autopilot's own
                setpoint failsafe does not trip before its heartbeat confirms the mode
    FOLLOWING   the vessel reports the mode and armed: planning and following the path
    STALE       the pose is older than ``telemetry_timeout_s`` (or the link is down): HOLD is
                commanded and reported; when fresh poses return the loop re-engages (ENGAGING)
    OVERRIDDEN  while FOLLOWING the vessel left the mode (or was disarmed) without being in
                failsafe: an operator has control, nothing is sent until the mode is back
    ARRIVED     the last target was reached: HOLD is commanded (repeated a few times until the
                vessel reports it), then nothing

A mode change to HOLD reported with ``system_status = CRITICAL`` (the autopilot's failsafe, e.g.
after a setpoint gap) is not an operator override: the loop re-engages. A new link epoch (the
link was re-established or the vessel rebooted) also re-engages.

**Settling.** After a mission is adopted or the link re-established, the loop waits
``settle_s`` (``mission.settle_s``) from the first fresh pose before engaging and planning, so
the first leg is planned with every track that reports at least that often (a track table that
has just started, or was cleared with a rebooted simulator, is empty).

**Planning** (Fig. 3.2, :mod:`guidance_service.guidance.stepwise`). One leg ahead: when the
vessel enters the last planned segment the next waypoint is planned from that segment's end
with the obstacles predicted to the arrival time there. At most one planner call per step
(bounded step time); a call that made no progress is retried after ``replan.check_interval_s``.
Several targets are one continuous path: when the final leg to target ``i`` is planned and more
targets follow, the planner's target becomes ``i + 1``; target ``i`` counts as reached when the
path variable passes that leg's end (:attr:`LoopState.passes`). The stuck-planner fallback is
stepwise's own (the other planner, then a straight step; counted in ``stuck_fallbacks``).

**Replanning on a changed encounter picture.** Every ``replan.check_interval_s`` the obstacles
are assessed from the current own ship (sticky labels as in the planners). The picture has
changed when an obstacle is a risk that was not one at the last plan (or its situation or role
changed), or when an obstacle within the assessment range is more than ``replan.deviation_m``
away from where the last plan predicted it (constant velocity from the plan's snapshot). Then,
at most once per ``replan.min_interval_s``, the *future* leg (the last segment, which the vessel
has not entered) is dropped and planned again from its start waypoint. The segment being
followed is never changed, so the reference never jumps; when the vessel is already on the last
segment no replan is needed (the regular plan of the next leg happens now with fresh data). A
leg ending at an intermediate target is not replanned (the target would be skipped). (The
stepwise docstring's ``replan_next`` does not exist there; :func:`truncate_future_leg` is it.)

**Control.** The path variable is integrated by forward Euler over the pose timestamps (``dt``
capped at ``max_step_s``), with the speed assignment's start ramp (3.4) restarted whenever
following (re)starts. ``thrust`` mode runs the backstepping controller on the live state
(:func:`~guidance_service.control.backstepping.control_law`): ``s_dot`` is its update law
(6.10) and the control law's ``tau`` (6.13), normalised by the force maxima and clipped to
+-1000, is sent. ``position`` mode leaves the feedback to the autopilot's own position loop:
``s_dot = v_s(t, s)`` (the update law with mu = 0, i.e. the reference moves at the assigned path
speed, as an ideal tracker's would) while the vessel is within ``position_leash_m`` of
``p_d(s)``, slowing linearly to a stop at twice that distance so the reference never runs away
from a vessel that cannot follow; it sends ``p_d(s)``, the velocity ``p_d^s s_dot``, the heading
``psi_d(s)`` and the yaw rate ``psi_d^s s_dot``. (Coupling ``s`` to a lagging autopilot through
(6.10) made the planning times, hence the waypoints, depend on that autopilot's lag.)
On resuming (after STALE, an override or a reconnection) a vessel more than
``replan.restart_distance_m`` from the reference restarts the leg from where it is.

**Arrival.** The last target is reached when its final leg is planned, the path variable is at
the path's end and the vessel is within ``arrival_radius_m`` of the target: HOLD, report, stop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

from guidance_service.autopilot.modes import MODE_GUIDED, MODE_HOLD, MODE_MANUAL, MODE_NAMES
from guidance_service.autopilot.records import (
    MissionPlan,
    Pose,
    PositionSetpoint,
    Target,
    ThrustSetpoint,
    VesselStatus,
)
from guidance_service.control.backstepping import SpeedAssignment, assign_speed, control_law
from guidance_service.control.params import ControllerParams
from guidance_service.encounters.assessment import assess
from guidance_service.encounters.types import Encounter
from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams, GuidanceState
from guidance_service.models.cse1 import CSE1_MODEL, Cse1Model
from guidance_service.paths.path import Path
from guidance_service.world import Obstacle, OwnShip, Workspace

Vec3 = tuple[float, float, float]
Point = tuple[float, float]

#: how often ARRIVED repeats its HOLD request at most
ARRIVED_HOLD_REQUESTS = 3
#: a heartbeat received this long (daemon clock) after a mode/arm command reflects it
CONFIRM_DELAY_S = 0.2
_HOLD_SPEED = SpeedAssignment(0.0, 0.0, 0.0, 0.0, True)
_RECENT_PLAN_TIMES = 256


class Phase(StrEnum):
    """What the loop is doing (module docstring)."""

    IDLE = "idle"
    ENGAGING = "engaging"
    FOLLOWING = "following"
    STALE = "stale"
    OVERRIDDEN = "overridden"
    ARRIVED = "arrived"


@dataclass(frozen=True, slots=True)
class ReplanParams:
    """When the future leg is replanned (module docstring); see ``[replan]`` of the config."""

    check_interval_s: float = 0.5
    min_interval_s: float = 1.0
    deviation_m: float = 0.5
    restart_distance_m: float = 1.0
    enabled: bool = True


@dataclass(frozen=True, slots=True)
class LoopParams:
    """Everything the loop needs from the configuration (built by :meth:`from_config`)."""

    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    workspace: Workspace = field(default_factory=Workspace)
    controller: ControllerParams = field(default_factory=ControllerParams)
    model: Cse1Model = CSE1_MODEL
    setpoint_mode: str = "position"
    max_forces_n: Vec3 = (2.06, 4.4915974, 1.740494)
    arrival_radius_m: float = 0.25
    max_step_s: float = 0.5
    position_leash_m: float = 1.0
    telemetry_timeout_s: float = 1.0
    command_retry_s: float = 1.0
    progress_interval_s: float = 10.0
    settle_s: float = 0.0
    replan: ReplanParams = field(default_factory=ReplanParams)

    def __post_init__(self) -> None:
        if self.setpoint_mode not in ("position", "thrust"):
            raise ValueError(f"setpoint_mode must be position or thrust, got {self.setpoint_mode!r}")
        if len(self.max_forces_n) != 3 or not all(f > 0.0 and math.isfinite(f) for f in self.max_forces_n):
            raise ValueError(f"max_forces_n must be three positive numbers, got {self.max_forces_n!r}")

    @property
    def engaged_mode(self) -> int:
        """The autopilot mode the loop drives the vessel in."""
        return MODE_GUIDED if self.setpoint_mode == "position" else MODE_MANUAL

    @classmethod
    def from_config(cls, cfg: Any) -> LoopParams:
        """From a resolved :class:`~guidance_service.daemon.config.DaemonConfig`."""
        r = cfg.replan
        return cls(
            guidance=cfg.guidance,
            workspace=cfg.workspace,
            controller=cfg.controller,
            setpoint_mode=cfg.control.setpoint_mode,
            max_forces_n=tuple(cfg.control.max_forces_n),
            arrival_radius_m=cfg.control.arrival_radius_m,
            max_step_s=cfg.control.max_step_s,
            position_leash_m=cfg.control.position_leash_m,
            telemetry_timeout_s=cfg.timeouts.telemetry_s,
            command_retry_s=cfg.timeouts.command_retry_s,
            progress_interval_s=cfg.logging.progress_interval_s,
            settle_s=cfg.mission.settle_s,
            replan=ReplanParams(
                r.check_interval_s, r.min_interval_s, r.deviation_m, r.restart_distance_m, r.enabled
            ),
        )


@dataclass(frozen=True, slots=True)
class Event:
    """One loggable event: a name and ordered fields."""

    name: str
    fields: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        for k, v in self.fields:
            if k == key:
                return v
        return default


def _ev(name: str, **kw: Any) -> Event:
    return Event(name, tuple(kw.items()))


@dataclass(frozen=True, slots=True)
class StepOutput:
    """What the I/O loop must do after a step."""

    setpoint: PositionSetpoint | None = None
    thrust: ThrustSetpoint | None = None
    mode: int | None = None
    """Custom mode to command now (None: no command)."""
    arm: bool | None = None
    """Arm (True) / disarm (False) now; None: nothing."""
    reached: tuple[int, ...] = ()
    """Mission seqs reached at this step, in order (report them)."""
    progress_index: int | None = None
    """The new index of the first unreached target (persist it), when it changed."""
    events: tuple[Event, ...] = ()


@dataclass(frozen=True, slots=True)
class PlanStats:
    """Planner calls and their duration on the injected timer (microseconds)."""

    count: int = 0
    last_us: float = 0.0
    max_us: float = 0.0
    total_us: float = 0.0
    recent_us: tuple[float, ...] = ()

    def add(self, us: float) -> PlanStats:
        recent = (*self.recent_us[-(_RECENT_PLAN_TIMES - 1) :], us)
        return PlanStats(self.count + 1, us, max(self.max_us, us), self.total_us + us, recent)

    @property
    def mean_us(self) -> float:
        return self.total_us / self.count if self.count else 0.0

    def percentile_us(self, q: float) -> float:
        """``q`` in [0, 1] over the recent calls (nearest rank); 0 without calls."""
        if not self.recent_us:
            return 0.0
        xs = sorted(self.recent_us)
        return xs[min(len(xs) - 1, max(0, math.ceil(q * len(xs)) - 1))]


@dataclass(frozen=True, slots=True)
class LoopState:
    """Everything the loop remembers between steps (immutable)."""

    phase: Phase = Phase.IDLE
    mission: MissionPlan | None = None
    index: int = 0
    """Index of the first target not reached yet."""
    aim_index: int = 0
    """Index of the target the planner steers to (>= ``index``)."""
    passes: tuple[tuple[float, int], ...] = ()
    """``(sigma, target index)`` of intermediate targets on the path, not yet passed."""
    guidance: GuidanceState | None = None
    sigma: float = 0.0
    sigma_dot: float = 0.0
    last_pose_t: float | None = None
    ramp_t0: float = 0.0
    epoch: int = 0
    resume_check: bool = False
    settle_t0: float | None = None
    """First fresh pose after the mission was adopted or the link re-established (settling)."""
    last_command_t: float = -math.inf
    """When the last mode/arm command was sent (retry scheduling; reset to retry at once)."""
    command_sent_t: float = -math.inf
    """When the last mode/arm command was really sent (heartbeats before it do not confirm it)."""
    hold_sent_t: float = -math.inf
    """When the loop itself last commanded HOLD (a HOLD reported soon after is not an override)."""
    hold_requests: int = 0
    plan_retry_t: float = -math.inf
    check_t: float = -math.inf
    replan_t: float = -math.inf
    progress_t: float = -math.inf
    snapshot: tuple[tuple[str, float, float, float, float], ...] = ()
    snapshot_t: float = 0.0
    picture: tuple[tuple[str, str, str], ...] = ()
    check_encounters: Mapping[str, Encounter] = field(default_factory=dict)
    encounters: tuple[Encounter, ...] = ()
    """The latest assessment from the current own ship (for telemetry)."""
    stats: PlanStats = PlanStats()
    replans: int = 0
    stale_events: int = 0
    overrides: int = 0
    restarts: int = 0
    engaged_t: float | None = None
    """When following first started (daemon clock)."""
    setpoint: PositionSetpoint | None = None
    thrust: ThrustSetpoint | None = None
    arrived_t: float | None = None

    # ---- views for telemetry --------------------------------------------------------------
    @property
    def path(self) -> Path | None:
        return self.guidance.path if self.guidance is not None else None

    @property
    def segment_index(self) -> int:
        p = self.path
        return 0 if p is None else p.segment_index(self.sigma)

    @property
    def path_parameter(self) -> float:
        """Local ``s`` in [0, 1] of the current segment."""
        p = self.path
        if p is None:
            return 0.0
        return min(1.0, max(0.0, self.sigma - p.segment_index(self.sigma)))

    @property
    def target(self) -> Target | None:
        m = self.mission
        if m is None or not m.targets:
            return None
        return m.targets[min(self.index, len(m.targets) - 1)]

    @property
    def complete(self) -> bool:
        m = self.mission
        return m is not None and self.index >= len(m.targets)


def initial_state() -> LoopState:
    """The loop before any mission."""
    return LoopState()


# --------------------------------------------------------------------------- mission


def set_mission(
    st: LoopState, mission: MissionPlan | None, now_s: float
) -> tuple[LoopState, tuple[Event, ...]]:
    """Adopt a new mission (or none): the guidance restarts from wherever the vessel is."""
    base = replace(
        st,
        mission=mission,
        guidance=None,
        passes=(),
        sigma=0.0,
        sigma_dot=0.0,
        snapshot=(),
        picture=(),
        check_encounters={},
        plan_retry_t=-math.inf,
        last_command_t=-math.inf,
        hold_requests=0,
        settle_t0=None,
        arrived_t=None,
        setpoint=None,
        thrust=None,
    )
    if mission is None or not mission.targets:
        return replace(base, phase=Phase.IDLE, index=0, aim_index=0), (_ev("mission_none", t=now_s),)
    i = mission.start_index
    ev = _ev(
        "mission",
        t=round(now_s, 3),
        source=mission.source,
        targets=len(mission.targets),
        start_index=i,
        revision=mission.revision,
    )
    if i >= len(mission.targets):
        return replace(
            base, phase=Phase.ARRIVED, index=i, aim_index=i, hold_requests=ARRIVED_HOLD_REQUESTS
        ), (
            ev,
            _ev("mission_complete", t=round(now_s, 3)),
        )
    return replace(base, phase=Phase.ENGAGING, index=i, aim_index=i), (ev,)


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


def _dist(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _thrust(tau: Vec3, maxima: Vec3) -> ThrustSetpoint:
    vals = []
    sat = False
    for t, m in zip(tau, maxima, strict=True):
        x = t / m
        if x > 1.0:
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


def _snapshot(obs: Sequence[Obstacle]) -> tuple[tuple[str, float, float, float, float], ...]:
    return tuple((o.id, o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps) for o in obs)


def _picture(encs: Sequence[Encounter]) -> tuple[tuple[str, str, str], ...]:
    return tuple(sorted((e.obstacle_id, str(e.situation), str(e.role)) for e in encs if e.risk))


def _picture_change(
    st: LoopState, p: LoopParams, now_s: float, own: OwnShip, obs: Sequence[Obstacle], picture: tuple
) -> str | None:
    """Why the encounter picture differs from the last plan's (None: it does not)."""
    base = {i: (s, r) for i, s, r in st.picture}
    for i, s, r in picture:
        if base.get(i) != (s, r):
            return f"risk {i} {s}/{r}"
    snap = {s[0]: s for s in st.snapshot}
    dt = now_s - st.snapshot_t
    rng = p.guidance.encounter.assessment_range_m
    for o in obs:
        s = snap.get(o.id)
        if s is None:
            continue
        dev = math.hypot(o.north_m - (s[1] + s[3] * dt), o.east_m - (s[2] + s[4] * dt))
        if dev > p.replan.deviation_m and math.hypot(o.north_m - own.north_m, o.east_m - own.east_m) <= rng:
            return f"track {o.id} {dev:.2f} m off its prediction"
    return None


def _plan_event(name: str, st: LoopState, g: GuidanceState, us: float, n_obs: int, **extra: Any) -> Event:
    e = g.last_event
    wp = g.waypoints[-1]
    fields: dict[str, Any] = {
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
    m = st.mission
    assert m is not None
    s = pose.state
    g = stepwise.start((s.north_m, s.east_m), m.targets[st.index].point)
    return replace(
        st,
        guidance=g,
        aim_index=st.index,
        passes=(),
        sigma=0.0,
        sigma_dot=0.0,
        ramp_t0=pose.t_s,
        snapshot=(),
        picture=(),
        plan_retry_t=-math.inf,
    )


def _plan(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose,
    obstacles_at: Callable[[float], Sequence[Obstacle]],
    timer: Callable[[], float],
    events: list[Event],
    replan_reason: str | None = None,
) -> LoopState:
    """One planner call (a regular plan, or a replan of the future leg when ``replan_reason``)."""
    g = st.guidance
    m = st.mission
    assert g is not None and m is not None
    obs = tuple(obstacles_at(now_s))
    own = pose.own_ship()
    if replan_reason is not None:
        g = truncate_future_leg(g, m.targets[st.aim_index].point)
    t0 = timer()
    g2 = stepwise.plan_next(g, p.guidance, p.workspace, now_s, own, st.sigma, obs)
    us = (timer() - t0) * 1e6
    stats = st.stats.add(us)
    encs = assess(own, obs, p.guidance.encounter, st.check_encounters)
    common = {
        "stats": stats,
        "snapshot": _snapshot(obs),
        "snapshot_t": now_s,
        "picture": _picture(encs),
        "check_encounters": {e.obstacle_id: e for e in encs},
        "encounters": encs,
        "check_t": now_s,
    }
    if len(g2.waypoints) == len(g.waypoints):  # no progress: try again later
        if replan_reason is not None:  # keep the leg we had
            return replace(st, replan_t=now_s, plan_retry_t=now_s, **common)
        events.append(_ev("plan_none", t=round(now_s, 3), step_us=round(us, 1), obstacles=len(obs)))
        return replace(st, guidance=g2, plan_retry_t=now_s, **common)
    passes = st.passes
    aim = st.aim_index
    if g2.final_planned and aim < len(m.targets) - 1:
        passes = (*passes, (g2.path.end_sigma, aim))  # type: ignore[union-attr]
        aim += 1
        g2 = replace(g2, target=m.targets[aim].point, final_planned=False)
    if replan_reason is not None:
        events.append(_plan_event("replan", st, g2, us, len(obs), reason=replan_reason))
        return replace(
            st, guidance=g2, passes=passes, aim_index=aim, replans=st.replans + 1, replan_t=now_s, **common
        )
    events.append(_plan_event("plan", st, g2, us, len(obs)))
    return replace(st, guidance=g2, passes=passes, aim_index=aim, **common)


def _can_replan(st: LoopState) -> bool:
    path = st.path
    if path is None or path.n_segments < 2 or st.sigma >= path.n_segments - 1:
        return False
    return not any(abs(s - path.end_sigma) < 1e-9 for s, _ in st.passes)


def _maybe_replan(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose,
    obstacles_at: Callable[[float], Sequence[Obstacle]],
    timer: Callable[[], float],
    events: list[Event],
) -> LoopState:
    obs = tuple(obstacles_at(now_s))
    own = pose.own_ship()
    encs = assess(own, obs, p.guidance.encounter, st.check_encounters)
    picture = _picture(encs)
    reason = _picture_change(st, p, now_s, own, obs, picture)
    st = replace(st, check_t=now_s, check_encounters={e.obstacle_id: e for e in encs}, encounters=encs)
    if (
        reason is None
        or not p.replan.enabled
        or now_s - st.replan_t < p.replan.min_interval_s
        or not _can_replan(st)
    ):
        return st
    return _plan(st, p, now_s, pose, lambda _t: obs, timer, events, replan_reason=reason)


def _control(st: LoopState, p: LoopParams, pose: Pose, moving: bool) -> tuple[LoopState, StepOutput]:
    """Advance the path variable to ``pose.t_s`` and compute the command at the pose."""
    path = st.path
    assert path is not None
    sigma = st.sigma
    if moving and st.last_pose_t is not None:
        dt = min(max(pose.t_s - st.last_pose_t, 0.0), p.max_step_s)
        sigma = min(max(sigma + st.sigma_dot * dt, 0.0), path.end_sigma)
    s = pose.state
    smp = path.sample(sigma)
    spd = assign_speed(smp, path.end_sigma, pose.t_s - st.ramp_t0, p.controller) if moving else _HOLD_SPEED
    if p.setpoint_mode == "position":
        sd = spd.v_s * _leash(math.hypot(s.north_m - smp.north_m, s.east_m - smp.east_m), p.position_leash_m)
        st = replace(st, sigma=sigma, sigma_dot=sd, last_pose_t=pose.t_s)
        xs, ys, ps = smp.d1
        sp = PositionSetpoint(smp.north_m, smp.east_m, xs * sd, ys * sd, smp.heading_rad, ps * sd)
        return replace(st, setpoint=sp, thrust=None), StepOutput(setpoint=sp)
    out = control_law(p.model, s.eta, s.nu, smp, spd, p.controller)
    sd = out.sigma_dot if moving else 0.0
    st = replace(st, sigma=sigma, sigma_dot=sd, last_pose_t=pose.t_s)
    th = _thrust(out.tau, p.max_forces_n)
    return replace(st, thrust=th, setpoint=None), StepOutput(thrust=th)


def _restart_if_far(st: LoopState, p: LoopParams, pose: Pose, events: list[Event]) -> LoopState:
    st = replace(st, resume_check=False, ramp_t0=pose.t_s, last_pose_t=None)
    path = st.path
    if path is None:
        return st
    ref = path.position(st.sigma)
    d = _dist(ref, (pose.state.north_m, pose.state.east_m))
    if d <= p.replan.restart_distance_m:
        return st
    events.append(_ev("leg_restart", t=round(pose.t_s, 3), distance_m=round(d, 3), index=st.index))
    return replace(_start_leg(st, pose), restarts=st.restarts + 1, resume_check=False)


def step(
    st: LoopState,
    p: LoopParams,
    now_s: float,
    pose: Pose | None,
    vessel: VesselStatus,
    obstacles_at: Callable[[float], Sequence[Obstacle]],
    timer: Callable[[], float],
) -> tuple[LoopState, StepOutput]:
    """One loop step at time ``now_s`` (module docstring). ``obstacles_at(t)`` gives the obstacles
    predicted to ``t``; ``timer()`` measures planner calls (seconds)."""
    events: list[Event] = []
    mode_cmd: int | None = None
    arm_cmd: bool | None = None
    if vessel.epoch != st.epoch:
        st = replace(st, epoch=vessel.epoch)
        if st.phase in (Phase.FOLLOWING, Phase.OVERRIDDEN, Phase.STALE, Phase.ENGAGING):
            events.append(_ev("reconnected", t=round(now_s, 3), epoch=vessel.epoch))
            st = replace(
                st, phase=Phase.ENGAGING, resume_check=True, last_command_t=-math.inf, settle_t0=None
            )

    def done(s: LoopState, out: StepOutput | None = None, **kw: Any) -> tuple[LoopState, StepOutput]:
        o = out if out is not None else StepOutput()
        return s, replace(o, mode=mode_cmd, arm=arm_cmd, events=(*events, *o.events), **kw)

    if st.phase is Phase.IDLE or st.mission is None:
        return done(st)
    if st.phase is Phase.ARRIVED:
        if (
            st.hold_requests < ARRIVED_HOLD_REQUESTS
            and vessel.link_up
            and vessel.custom_mode != MODE_HOLD
            and now_s - st.last_command_t >= p.command_retry_s
        ):
            mode_cmd = MODE_HOLD
            st = replace(
                st,
                last_command_t=now_s,
                command_sent_t=now_s,
                hold_sent_t=now_s,
                hold_requests=st.hold_requests + 1,
            )
        return done(st)

    if pose is None and not vessel.link_up and vessel.epoch == 0:
        return done(st)  # waiting for the vessel's first heartbeat: nothing to hold yet
    fresh = pose is not None and vessel.link_up and now_s - pose.t_s <= p.telemetry_timeout_s
    if not fresh:
        if st.phase is not Phase.STALE:
            age = None if pose is None else round(now_s - pose.t_s, 3)
            events.append(_ev("telemetry_stale", t=round(now_s, 3), age_s=age, link_up=vessel.link_up))
            st = replace(
                st,
                phase=Phase.STALE,
                stale_events=st.stale_events + 1,
                last_command_t=now_s,
                command_sent_t=now_s,
                hold_sent_t=now_s,
            )
            mode_cmd = MODE_HOLD
        elif (
            vessel.link_up
            and vessel.custom_mode != MODE_HOLD
            and now_s - st.last_command_t >= p.command_retry_s
        ):
            mode_cmd = MODE_HOLD
            st = replace(st, last_command_t=now_s, command_sent_t=now_s, hold_sent_t=now_s)
        return done(replace(st, setpoint=None, thrust=None))
    assert pose is not None
    if st.phase is Phase.STALE:
        events.append(_ev("telemetry_fresh", t=round(now_s, 3)))
        st = replace(st, phase=Phase.ENGAGING, resume_check=True, last_command_t=-math.inf)

    if st.settle_t0 is None:
        st = replace(st, settle_t0=now_s)
    if st.phase is Phase.ENGAGING and now_s - st.settle_t0 < p.settle_s:
        return done(st)  # let the track picture fill before the first leg is planned and engaged

    want = p.engaged_mode
    in_mode = vessel.custom_mode == want and vessel.armed
    confirmed = vessel.heartbeat_t > st.command_sent_t + CONFIRM_DELAY_S
    if st.phase is Phase.OVERRIDDEN:
        if not (in_mode and confirmed):
            return done(st)
        events.append(_ev("override_end", t=round(now_s, 3)))
        st = replace(st, phase=Phase.FOLLOWING, resume_check=True)
    elif st.phase is Phase.FOLLOWING and not in_mode and confirmed:
        own_hold = vessel.custom_mode == MODE_HOLD and now_s - st.hold_sent_t < 3.0 * p.command_retry_s
        if vessel.failsafe or own_hold:
            events.append(
                _ev(
                    "vessel_failsafe" if vessel.failsafe else "reengage",
                    t=round(now_s, 3),
                    mode=vessel.custom_mode,
                )
            )
            st = replace(st, phase=Phase.ENGAGING, resume_check=True, last_command_t=-math.inf)
        else:
            events.append(
                _ev("operator_override", t=round(now_s, 3), mode=vessel.custom_mode, armed=vessel.armed)
            )
            return done(
                replace(st, phase=Phase.OVERRIDDEN, overrides=st.overrides + 1, setpoint=None, thrust=None)
            )

    if st.phase is Phase.ENGAGING:
        if in_mode and confirmed:
            events.append(_ev("engaged", t=round(now_s, 3), mode=MODE_NAMES.get(want, want)))
            st = replace(
                st,
                phase=Phase.FOLLOWING,
                ramp_t0=pose.t_s,
                last_pose_t=None,
                engaged_t=st.engaged_t if st.engaged_t is not None else pose.t_s,
            )
        elif now_s - st.last_command_t >= p.command_retry_s:
            if vessel.custom_mode != want or not confirmed:
                mode_cmd = want
            if not vessel.armed or not confirmed:
                arm_cmd = True
            st = replace(st, last_command_t=now_s, command_sent_t=now_s)

    if st.guidance is None:
        st = _start_leg(st, pose)
    elif st.resume_check:
        st = _restart_if_far(st, p, pose, events)

    # ---- planning: at most one planner call per step
    g = st.guidance
    assert g is not None
    if stepwise.needs_plan(g, st.sigma):
        if now_s - st.plan_retry_t >= p.replan.check_interval_s:
            st = _plan(st, p, now_s, pose, obstacles_at, timer, events)
    elif st.phase is Phase.FOLLOWING and now_s - st.check_t >= p.replan.check_interval_s:
        st = _maybe_replan(st, p, now_s, pose, obstacles_at, timer, events)

    if st.path is None:
        return done(replace(st, setpoint=None, thrust=None))

    moving = st.phase is Phase.FOLLOWING
    st, out = _control(st, p, pose, moving)
    if not moving:
        return done(st, out)

    # ---- progress: intermediate targets passed, arrival at the last one
    m = st.mission
    assert m is not None
    reached: list[int] = []
    index = st.index
    passes = st.passes
    while passes and st.sigma >= passes[0][0] - 1e-9:
        _, i = passes[0]
        passes = passes[1:]
        reached.append(m.targets[i].seq)
        events.append(_ev("target_reached", t=round(pose.t_s, 3), seq=m.targets[i].seq, index=i))
        index = i + 1
    path = st.path
    assert path is not None and st.guidance is not None
    last = len(m.targets) - 1
    s = pose.state
    if (
        st.aim_index == last
        and st.guidance.final_planned
        and st.sigma >= path.end_sigma - 1e-9
        and _dist((s.north_m, s.east_m), m.targets[last].point) <= p.arrival_radius_m
    ):
        seq = m.targets[last].seq
        reached.append(seq)
        index = last + 1
        d = _dist((s.north_m, s.east_m), m.targets[last].point)
        events.append(_ev("target_reached", t=round(pose.t_s, 3), seq=seq, index=last))
        events.append(
            _ev(
                "arrived",
                t=round(pose.t_s, 3),
                distance_m=round(d, 3),
                waypoints=len(st.guidance.waypoints),
                path_length_m=round(path.length(), 3),
            )
        )
        mode_cmd = MODE_HOLD
        st = replace(
            st,
            phase=Phase.ARRIVED,
            index=index,
            passes=passes,
            arrived_t=pose.t_s,
            last_command_t=now_s,
            command_sent_t=now_s,
            hold_sent_t=now_s,
            hold_requests=1,
            setpoint=None,
            thrust=None,
        )
        return done(st, StepOutput(), reached=tuple(reached), progress_index=index)
    if p.progress_interval_s > 0 and now_s - st.progress_t >= p.progress_interval_s:
        tgt = m.targets[min(index, last)]
        events.append(
            _ev(
                "progress",
                t=round(pose.t_s, 3),
                north_m=round(s.north_m, 3),
                east_m=round(s.east_m, 3),
                sigma=round(st.sigma, 3),
                segments=path.n_segments,
                to_target_m=round(_dist((s.north_m, s.east_m), tgt.point), 3),
            )
        )
        st = replace(st, progress_t=now_s)
    changed = index != st.index
    st = replace(st, index=index, passes=passes)
    return done(st, out, reached=tuple(reached), progress_index=index if changed else None)
