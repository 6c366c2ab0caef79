"""Pacing of the fixed-step simulation against the wall clock.

The plant always advances in fixed steps of ``dt_s`` simulated seconds; only the wall time
between steps depends on the speedup: step ``k`` is due at wall time
``t0 + k dt_s / speedup`` (absolute deadlines, so sleep jitter does not accumulate), and at
``speedup = inf`` (``--speedup max``) nothing waits. :class:`Pacer` takes its clock and sleep
functions as arguments so it can be tested without real time; it records how far behind its
deadline each step started (``max_lag_s``, ``late_steps``: steps that began more than one step
late).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


def wall_deadline_s(start_wall_s: float, step: int, dt_s: float, speedup: float) -> float:
    """Wall time at which step ``step`` is due (``start_wall_s`` for ``speedup = inf``)."""
    if math.isinf(speedup):
        return start_wall_s
    return start_wall_s + step * dt_s / speedup


@dataclass(slots=True)
class Pacer:
    """Sleeps until each step's deadline; tracks lag. ``speedup = inf`` never sleeps."""

    dt_s: float
    speedup: float
    clock: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep
    start_wall_s: float = math.nan
    max_lag_s: float = 0.0
    late_steps: int = 0

    def __post_init__(self) -> None:
        if not (self.dt_s > 0.0 and math.isfinite(self.dt_s)):
            raise ValueError(f"dt_s must be positive and finite, got {self.dt_s!r}")
        if not self.speedup > 0.0:
            raise ValueError(f"speedup must be positive, got {self.speedup!r}")

    def start(self) -> None:
        """Set step 0's wall time to now."""
        self.start_wall_s = self.clock()

    @property
    def step_wall_s(self) -> float:
        """Wall seconds per step (0 at max speed)."""
        return 0.0 if math.isinf(self.speedup) else self.dt_s / self.speedup

    def wait_for(self, step: int) -> float:
        """Block until step ``step`` is due; returns how late it starts [wall s] (0 if early)."""
        if math.isinf(self.speedup):
            return 0.0
        if math.isnan(self.start_wall_s):
            self.start()
        deadline = wall_deadline_s(self.start_wall_s, step, self.dt_s, self.speedup)
        now = self.clock()
        if now < deadline:
            self.sleep(deadline - now)
            return 0.0
        lag = now - deadline
        if lag > self.max_lag_s:
            self.max_lag_s = lag
        if lag > self.step_wall_s:
            self.late_steps += 1
        return lag

    @property
    def max_lag_steps(self) -> float:
        """Worst lag in plant steps."""
        w = self.step_wall_s
        return 0.0 if w == 0.0 else self.max_lag_s / w


# --------------------------------------------------------------------------- lockstep

#: the pose stream whose every sample the controller answers in lockstep
LOCKSTEP_STREAM = "LOCAL_POSITION_NED"
#: messages whose ``time_boot_ms`` answers a lockstep sample
ANSWER_MESSAGES = frozenset({"SYSTEM_TIME", "SET_POSITION_TARGET_LOCAL_NED"})
#: NAMED_VALUE_INT sent before each lockstep sample: the traffic reports published so far
TRACKS_COUNTER = "LS_TRACKS"
#: telemetry order within one plant step: everything else, then the pose messages, LOCAL last
_POSE_RANK = {"ATTITUDE": 1, "GLOBAL_POSITION_INT": 2, "LOCAL_POSITION_NED": 3}


def pose_last(out: list[tuple[int | None, Any]]) -> list[tuple[int | None, Any]]:
    """``out`` stably reordered so that ATTITUDE, GLOBAL_POSITION_INT and LOCAL_POSITION_NED come
    last (in that order): a controller that acts on LOCAL_POSITION_NED has then read every other
    message of the step, however its reads split the datagrams."""
    return sorted(out, key=lambda x: _POSE_RANK.get(x[1].get_type(), 0))


def answer_stamp(msg: Any) -> int | None:
    """The vessel time [ms] a lockstep answer carries (None: ``msg`` is no answer)."""
    if msg.get_type() in ANSWER_MESSAGES:
        return int(msg.time_boot_ms)
    return None


@dataclass(slots=True)
class Lockstep:
    """Lockstep bookkeeping of ``sil-vessel --lockstep`` (no I/O; ``docs/lockstep.md``).

    After a plant step that sent a :data:`LOCKSTEP_STREAM` sample stamped ``t`` [ms] on
    ``link``, simulated time stops until that link answers with a message stamped ``t``
    (:data:`ANSWER_MESSAGES`) or ``timeout_s`` of wall time has passed (counted in
    ``timeouts``). ``pending`` is the stamp waited for (None: nothing).
    """

    link: int = 0
    timeout_s: float = 1.0
    pending: int | None = None
    answered: int = 0
    timeouts: int = 0
    stale_answers: int = 0
    max_wait_s: float = 0.0
    total_wait_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.timeout_s > 0.0 and math.isfinite(self.timeout_s)):
            raise ValueError(f"timeout_s must be positive and finite, got {self.timeout_s!r}")

    def sent(self, out: list[tuple[int | None, Any]]) -> bool:
        """Whether ``out`` (one step's messages) holds a lockstep sample for :attr:`link`; if so
        its stamp becomes :attr:`pending`."""
        for dest, msg in out:
            if dest == self.link and msg.get_type() == LOCKSTEP_STREAM:
                self.pending = int(msg.time_boot_ms)
                return True
        return False

    def offer(self, link: int, msg: Any) -> bool:
        """A received message; True when it is the answer waited for (``pending`` cleared).
        An answer with another stamp (late, after a timeout) is counted in ``stale_answers``."""
        if link != self.link or self.pending is None:
            return False
        stamp = answer_stamp(msg)
        if stamp is None:
            return False
        if stamp != self.pending:
            self.stale_answers += 1
            return False
        self.pending = None
        self.answered += 1
        return True

    def waited(self, wall_s: float, timed_out: bool) -> None:
        """Record one wait of ``wall_s``; a timeout gives up on :attr:`pending`."""
        self.total_wait_s += wall_s
        self.max_wait_s = max(self.max_wait_s, wall_s)
        if timed_out:
            self.timeouts += 1
            self.pending = None
