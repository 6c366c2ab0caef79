"""What the autopilot reports (pose, status, mission) and what it is commanded (setpoints).

The records between the daemon's loop and the vessel link: NED positions in metres, BODY
velocities, radians. They carry no MAVLink types, so the core and the links both import them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guidance_service.frames import body_to_ned
from guidance_service.models.cse1 import VesselState
from guidance_service.world import OwnShip

Vec3 = tuple[float, float, float]
Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Pose:
    """A measured vessel state at vessel time ``t_s`` (pose in NED, velocity in BODY)."""

    t_s: float
    state: VesselState

    def own_ship(self) -> OwnShip:
        s = self.state
        vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
        return OwnShip(s.north_m, s.east_m, s.heading_rad, vn, ve)


@dataclass(frozen=True, slots=True)
class VesselStatus:
    """What the autopilot reports about itself (HEARTBEAT) and the link.

    ``epoch`` is incremented by the link each time it (re-)establishes contact or sees the
    vessel reboot; the loop re-engages on a new epoch. A heartbeat counts as an answer to a mode
    or arm command only when received more than ``CONFIRM_DELAY_S`` (the loop's) after the command.
    """

    link_up: bool = False
    custom_mode: int | None = None
    armed: bool = False
    failsafe: bool = False
    epoch: int = 0
    heartbeat_t: float = -math.inf
    """Daemon-clock time at which the HEARTBEAT these fields come from was received."""


@dataclass(frozen=True, slots=True)
class Target:
    """One mission target: its mission sequence number and NED position."""

    seq: int
    north_m: float
    east_m: float

    @property
    def point(self) -> Point:
        return (self.north_m, self.east_m)


@dataclass(frozen=True, slots=True)
class MissionPlan:
    """The targets in order; following starts at ``start_index`` (resume)."""

    targets: tuple[Target, ...]
    start_index: int = 0
    source: str = "config"
    revision: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.start_index <= len(self.targets):
            raise ValueError(f"start_index {self.start_index} not in [0, {len(self.targets)}]")
        for t in self.targets:
            if not (math.isfinite(t.north_m) and math.isfinite(t.east_m)):
                raise ValueError(f"target {t.seq} is not finite")


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED content (NED, radians)."""

    north_m: float
    east_m: float
    velocity_north_mps: float
    velocity_east_mps: float
    heading_rad: float
    yaw_rate_rps: float


@dataclass(frozen=True, slots=True)
class ThrustSetpoint:
    """MANUAL_CONTROL content: ``x, y, r`` in [-1000, 1000] and the generalised force they stand for."""

    x: int
    y: int
    r: int
    tau: Vec3
    """Commanded ``(X, Y, N)`` of (6.13) before clipping."""
    saturated: bool
