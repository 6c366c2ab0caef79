"""The daemon's clock on the vessel's time (pure: wall times are passed in, no clock is read).

With ``source = "vessel"`` the daemon's time is the vessel's ``time_boot_ms``, extrapolated
between samples at the observed rate of vessel time to wall time (1 for a real vessel, the
speedup for a simulated one): ``t = t_k + (w - w_k) * rate``. With ``"wall"`` the monotonic wall
clock is used and samples are stamped when received. A jump back of more than
``reboot_jump_s`` is a vessel reboot.

With ``lockstep`` (a simulator that waits for the daemon, ``docs/lockstep.md``) vessel time is
the only clock: :meth:`VesselClock.wall` replaces the wall clock by the latest vessel time
(``-inf`` before the first sample), ``now`` is that time, not extrapolated, and ``rate = 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

REBOOT_JUMP_S = 1.0


@dataclass(slots=True)
class VesselClock:
    """The daemon's clock (module docstring). Wall times are passed in; no clock is read here.

    ``observe(vessel_t, wall)`` for every timestamped sample; ``vessel_now(wall)`` extrapolates
    the latest sample at the estimated ``rate`` (vessel seconds per wall second, estimated over at
    least 0.2 s and at most ~2 s of wall time, clamped to ``[1 / max_rate, max_rate]``).
    ``observe`` returns True when vessel time jumped back by more than ``reboot_jump_s``.
    """

    source: str = "vessel"
    max_rate: float = 1000.0
    reboot_jump_s: float = REBOOT_JUMP_S
    rate: float = 1.0
    last_vessel_s: float | None = None
    last_wall_s: float = 0.0
    anchor: tuple[float, float] | None = None
    lockstep: bool = False

    def wall(self, wall_s: float) -> float:
        """The wall time to run on: ``wall_s``, or in lockstep the latest vessel time."""
        if not self.lockstep:
            return wall_s
        return -math.inf if self.last_vessel_s is None else self.last_vessel_s

    def observe(self, vessel_t_s: float, wall_s: float) -> bool:
        reset = self.last_vessel_s is not None and vessel_t_s < self.last_vessel_s - self.reboot_jump_s
        if self.lockstep:
            pass  # vessel time is the clock: no rate to estimate (it stays 1)
        elif reset or self.anchor is None:
            self.anchor = (vessel_t_s, wall_s)
        else:
            v0, w0 = self.anchor
            dw = wall_s - w0
            if dw >= 0.2 and vessel_t_s > v0:
                r = (vessel_t_s - v0) / dw
                self.rate = min(max(r, 1.0 / self.max_rate), self.max_rate)
                if dw >= 2.0:
                    self.anchor = (vessel_t_s, wall_s)
        if self.last_vessel_s is None or reset or vessel_t_s >= self.last_vessel_s:
            self.last_vessel_s = vessel_t_s
            self.last_wall_s = wall_s
        return reset

    def sample_time(self, vessel_t_s: float, wall_s: float) -> float:
        """The daemon-clock time of a sample stamped ``vessel_t_s`` and received at ``wall_s``."""
        return wall_s if self.source == "wall" else vessel_t_s

    def now(self, wall_s: float) -> float:
        """Current time on the daemon clock: the wall clock, or (``"vessel"``) :meth:`vessel_now`."""
        return wall_s if self.source == "wall" else self.vessel_now(wall_s)

    def vessel_now(self, wall_s: float) -> float:
        """The vessel's time now: the latest sample extrapolated at ``rate`` (it steps back when a
        late sample shows that vessel time advanced less, e.g. a paused simulator). Tracked in
        both modes (simulated track timestamps are on it)."""
        if self.last_vessel_s is None:
            return 0.0
        if self.lockstep:
            return self.last_vessel_s
        return self.last_vessel_s + max(0.0, wall_s - self.last_wall_s) * self.rate

    def age(self, wall_then_s: float, wall_now_s: float) -> float:
        """Daemon-clock seconds between two wall instants."""
        dw = max(0.0, wall_now_s - wall_then_s)
        return dw if self.source == "wall" else dw * self.rate
