"""The daemon loop's data: its parameters, its state (small frozen records) and a step's output.

:class:`LoopState` is the phase plus five records that change together: :class:`MissionProgress`,
:class:`Tracking` (the path and the command computed on it), :class:`Engagement` (mode/arm
commands and the link epoch), :class:`Replanning` (the encounter picture of the last plan) and
:class:`LoopStats`. All times are on the daemon's clock (seconds).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from guidance_service.autopilot.modes import MODE_GUIDED, MODE_MANUAL
from guidance_service.autopilot.records import MissionPlan, PositionSetpoint, Target, ThrustSetpoint
from guidance_service.control.params import ControllerParams
from guidance_service.daemon.phases import Phase, Transition
from guidance_service.encounters.types import Encounter
from guidance_service.guidance.calls import PlannerCall
from guidance_service.guidance.stepwise import GuidanceParams, GuidanceState
from guidance_service.models.cse1 import CSE1_MODEL, Cse1Model
from guidance_service.paths.path import Path
from guidance_service.world import Workspace

if TYPE_CHECKING:
    from guidance_service.daemon.config import DaemonConfig

Vec3 = tuple[float, float, float]
#: ``(id, north_m, east_m, velocity_north_mps, velocity_east_mps)`` of an obstacle at a plan
TrackSnapshot = tuple[str, float, float, float, float]

_RECENT_PLAN_TIMES = 256


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True, slots=True)
class ReplanParams:
    """When the future leg is replanned (``docs/daemon.md``); see ``[replan]`` of the config."""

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
        if len(self.max_forces_n) != 3 or not all(f >= 0.0 and math.isfinite(f) for f in self.max_forces_n):
            raise ValueError(f"max_forces_n must be three numbers >= 0, got {self.max_forces_n!r}")
        if self.setpoint_mode == "thrust" and 0.0 in self.max_forces_n:
            raise ValueError(f"thrust mode needs every axis actuated, got max_forces_n {self.max_forces_n!r}")

    @property
    def engaged_mode(self) -> int:
        """The autopilot mode the loop drives the vessel in."""
        return MODE_GUIDED if self.setpoint_mode == "position" else MODE_MANUAL

    @classmethod
    def from_config(cls, cfg: DaemonConfig) -> LoopParams:
        """From a resolved :class:`~guidance_service.daemon.config.DaemonConfig`."""
        r = cfg.replan
        return cls(
            guidance=cfg.guidance,
            workspace=cfg.workspace,
            controller=cfg.controller,
            model=Cse1Model(cfg.vessel.load().model),
            setpoint_mode=cfg.control.setpoint_mode,
            max_forces_n=tuple(cfg.control.max_forces_n),  # type: ignore[arg-type]  # checked: three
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


# --------------------------------------------------------------------------- output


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


def ev(name: str, **kw: Any) -> Event:
    """An :class:`Event` with the keyword fields in order."""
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
    transitions: tuple[Transition, ...] = ()
    """The phase changes of this step, in order."""
    planner_calls: tuple[PlannerCall, ...] = ()
    """The planner calls of this step (at most one), for the recording."""

    def then(self, later: StepOutput) -> StepOutput:
        """This output followed by ``later`` in the same step: lists concatenated, the later
        command (setpoint, thrust, mode, arm, progress index) wins where it has one."""
        if self is NOTHING:
            return later
        if later is NOTHING:
            return self
        return StepOutput(
            setpoint=later.setpoint if later.setpoint is not None else self.setpoint,
            thrust=later.thrust if later.thrust is not None else self.thrust,
            mode=later.mode if later.mode is not None else self.mode,
            arm=later.arm if later.arm is not None else self.arm,
            reached=(*self.reached, *later.reached),
            progress_index=later.progress_index if later.progress_index is not None else self.progress_index,
            events=(*self.events, *later.events),
            transitions=(*self.transitions, *later.transitions),
            planner_calls=(*self.planner_calls, *later.planner_calls),
        )


NOTHING = StepOutput()


# --------------------------------------------------------------------------- state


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
class MissionProgress:
    """The mission and how far along it the vessel is."""

    mission: MissionPlan | None = None
    index: int = 0
    """Index of the first target not reached yet."""
    aim_index: int = 0
    """Index of the target the planner steers to (>= ``index``)."""
    passes: tuple[tuple[float, int], ...] = ()
    """``(sigma, target index)`` of intermediate targets on the path, not yet passed."""
    progress_t: float = -math.inf
    """When the last ``progress`` event was emitted."""
    arrived_t: float | None = None
    """Pose time of the arrival at the last target."""


@dataclass(frozen=True, slots=True)
class Tracking:
    """The planned path, the path variable on it and the last command computed there."""

    guidance: GuidanceState | None = None
    sigma: float = 0.0
    """Path variable: segment index + local ``s``."""
    sigma_dot: float = 0.0
    last_pose_t: float | None = None
    """Pose time of the last control step (None: the next one does not advance ``sigma``)."""
    ramp_t0: float = 0.0
    """Start of the speed assignment's ramp (3.4), pose time."""
    setpoint: PositionSetpoint | None = None
    thrust: ThrustSetpoint | None = None
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Thrust mode: the backstepping disturbance estimate ``b_hat`` (NED force, N; yaw moment,
    N m), integrated between poses when ``control.backstepping.disturbance_estimate`` is on."""


@dataclass(frozen=True, slots=True)
class Engagement:
    """The link epoch and the mode/arm/HOLD commands the loop sent."""

    epoch: int = 0
    resume_check: bool = False
    """On the next driven step, restart the leg when the vessel is far from the reference."""
    settle_t0: float | None = None
    """First fresh pose after the mission was adopted or the link re-established (settling)."""
    last_command_t: float = -math.inf
    """When the last mode/arm command was sent (retry scheduling; reset to retry at once)."""
    command_sent_t: float = -math.inf
    """When the last mode/arm command was really sent (heartbeats before it do not confirm it)."""
    hold_sent_t: float = -math.inf
    """When the loop itself last commanded HOLD (a HOLD reported soon after is not an override)."""
    hold_requests: int = 0
    """HOLD requests sent since ARRIVED."""
    engaged_t: float | None = None
    """When following first started (pose time)."""


@dataclass(frozen=True, slots=True)
class Replanning:
    """The obstacles and encounter picture of the last plan, and when to check them again."""

    plan_retry_t: float = -math.inf
    check_t: float = -math.inf
    replan_t: float = -math.inf
    snapshot: tuple[TrackSnapshot, ...] = ()
    snapshot_t: float = 0.0
    picture: tuple[tuple[str, str, str], ...] = ()
    """``(id, situation, role)`` of the risks at the last plan, sorted."""
    check_encounters: Mapping[str, Encounter] = field(default_factory=dict)
    """The last assessment by obstacle id (sticky labels)."""
    encounters: tuple[Encounter, ...] = ()
    """The latest assessment from the current own ship (for telemetry)."""


@dataclass(frozen=True, slots=True)
class LoopStats:
    """Counters for the run summary and health telemetry."""

    planner: PlanStats = PlanStats()
    replans: int = 0
    stale_events: int = 0
    overrides: int = 0
    restarts: int = 0


@dataclass(frozen=True, slots=True)
class LoopState:
    """Everything the loop remembers between steps (immutable)."""

    phase: Phase = Phase.IDLE
    progress: MissionProgress = MissionProgress()
    tracking: Tracking = Tracking()
    engagement: Engagement = Engagement()
    replanning: Replanning = Replanning()
    stats: LoopStats = LoopStats()

    # ---- views for telemetry --------------------------------------------------------------
    @property
    def mission(self) -> MissionPlan | None:
        return self.progress.mission

    @property
    def path(self) -> Path | None:
        g = self.tracking.guidance
        return g.path if g is not None else None

    @property
    def segment_index(self) -> int:
        p = self.path
        return 0 if p is None else p.segment_index(self.tracking.sigma)

    @property
    def path_parameter(self) -> float:
        """Local ``s`` in [0, 1] of the current segment."""
        p = self.path
        if p is None:
            return 0.0
        sigma = self.tracking.sigma
        return min(1.0, max(0.0, sigma - p.segment_index(sigma)))

    @property
    def target(self) -> Target | None:
        m = self.progress.mission
        if m is None or not m.targets:
            return None
        return m.targets[min(self.progress.index, len(m.targets) - 1)]

    @property
    def complete(self) -> bool:
        m = self.progress.mission
        return m is not None and self.progress.index >= len(m.targets)


def initial_state() -> LoopState:
    """The loop before any mission."""
    return LoopState()
