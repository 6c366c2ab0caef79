"""A time barrier between the ``sil-vessel`` processes of a fleet, over Zenoh.

Every member puts its plant step on ``<prefix>/<member_id>`` each barrier period (0.1 s of
simulated time) and steps on only when every other member has put a step at least as far
(``members`` in all), so the fleet's simulated clocks stay within one period of each other at
any speedup, ``max`` included. The put may carry a count (``"<step>:<count>"``: in lockstep,
the track reports the member puts on Zenoh once it has passed that step, :mod:`sil_vessel.main`);
:meth:`FleetBarrier.others_count` sums the other members' counts of one step. A wait longer
than ``timeout_s`` (``start_timeout_s`` for step 0, while the others start) is counted in
``timeouts``; after ``MAX_CONSECUTIVE_TIMEOUTS`` in a row the barrier counts as broken (a
member gone) and no longer waits. ``docs/fleet.md``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from guidance_service.identifiers import check_chunk, check_prefix

log = logging.getLogger("sil-vessel")

DEFAULT_PREFIX = "seaguide/sil/clock"
MAX_CONSECUTIVE_TIMEOUTS = 3
#: counts kept per member (the others are at most one period apart: a few suffice)
_KEEP_COUNTS = 8


class FleetBarrier:
    """The barrier (module docstring); ``arrive(step)`` blocks until the others are there."""

    def __init__(
        self,
        session: Any,
        member_id: str,
        members: int,
        *,
        prefix: str = DEFAULT_PREFIX,
        timeout_s: float = 5.0,
        start_timeout_s: float = 120.0,
    ) -> None:
        check_chunk(member_id, "barrier member id")
        check_prefix(prefix, "barrier prefix")
        if members < 2:
            raise ValueError(f"a barrier needs at least 2 members, got {members}")
        self.member_id = member_id
        self.members = members
        self.timeout_s = timeout_s
        self.start_timeout_s = start_timeout_s
        self.steps: dict[str, int] = {}
        #: member -> {step: count} of the recent puts that carried a count
        self.counts: dict[str, dict[int, int]] = {}
        self.timeouts = 0
        self.waits = 0
        self.broken = False
        self._consecutive = 0
        self._cond = threading.Condition()
        self._pub = session.declare_publisher(f"{prefix}/{member_id}")
        self._sub = session.declare_subscriber(f"{prefix}/*", self._on_sample)

    def _on_sample(self, sample: Any) -> None:  # a Zenoh thread
        try:
            who = str(sample.key_expr).rsplit("/", 1)[1]
            text = sample.payload.to_bytes().decode("ascii")
            step_s, sep, count_s = text.partition(":")
            step = int(step_s)
            count = int(count_s) if sep else None
        except (ValueError, IndexError, UnicodeDecodeError):
            return
        if who == self.member_id:
            return
        with self._cond:
            if count is not None:
                recent = self.counts.setdefault(who, {})
                recent[step] = count
                if len(recent) > _KEEP_COUNTS:
                    del recent[min(recent)]
            if step > self.steps.get(who, -1):
                self.steps[who] = step
                self._cond.notify_all()

    def _ready(self, step: int) -> bool:
        return sum(1 for s in self.steps.values() if s >= step) >= self.members - 1

    def others_count(self, step: int) -> int:
        """The sum over the other members of the count each put with ``step`` (0 for a member
        that put none: a member gone, or one that carries no counts)."""
        with self._cond:
            return sum(c.get(step, 0) for c in self.counts.values())

    def arrive(self, step: int, stop: threading.Event | None = None, count: int | None = None) -> bool:
        """Publish ``step`` (with ``count``, if given) and wait for the others; False on a timeout
        (counted) or when ``stop`` is set (not counted)."""
        self._pub.put((str(step) if count is None else f"{step}:{count}").encode())
        if self.broken:
            return False
        timeout = self.start_timeout_s if step == 0 else self.timeout_s
        deadline = time.monotonic() + timeout
        with self._cond:
            if self._ready(step):
                self._consecutive = 0
                return True
            self.waits += 1
            ok = False
            while not ok and (stop is None or not stop.is_set()):
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                ok = self._cond.wait_for(lambda: self._ready(step), min(left, 0.1))
        if stop is not None and stop.is_set():
            return False
        if ok:
            self._consecutive = 0
            return True
        self.timeouts += 1
        self._consecutive += 1
        log.warning("fleet barrier: members %s not at step %d within %.1f s", self.steps, step, timeout)
        if self._consecutive >= MAX_CONSECUTIVE_TIMEOUTS:
            self.broken = True
            log.warning(
                "fleet barrier: broken after %d timeouts in a row; running on alone", self._consecutive
            )
        return False

    def close(self) -> None:
        for obj in (self._sub, self._pub):
            try:
                obj.undeclare()
            except Exception as exc:  # a closed session
                log.debug("barrier undeclare failed: %s", exc)
