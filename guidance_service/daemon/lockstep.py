"""The daemon's side of lockstep with a simulator (``clock.lockstep``): the answer, the wait for
the counted track reports, the counters; the iteration is ``Daemon._iterate_lockstep``.

The simulator (``sil-vessel --lockstep``) stops after each LOCAL_POSITION_NED sample until it
is answered, so the daemon runs on vessel time only (:meth:`VesselClock.wall`) and acts once
per pose sample: the periodic link work, the track reports the vessel counted (NAMED_VALUE_INT
``LS_TRACKS``: the simulator's traffic reports published so far; waited for at most
``clock.lockstep_tracks_timeout_s``, a shortfall counted once in ``lockstep_tracks_lost``), one
loop step, telemetry, then the answer: the setpoint when it was the last message sent and is
stamped with the sample's time, else SYSTEM_TIME with ``time_boot_ms`` = the sample's time.
Between samples the daemon only reads (and, before the vessel is heard, sends the discovery
heartbeats); while it waits for HOLD at shutdown it answers every sample (:func:`answer_sample`).
Same message sequence in, same commands out, at any host load (``docs/lockstep.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from guidance_service.mavlink.dialect import mavlink

#: poll period of the wait for counted track reports [s wall]
_TRACK_POLL_S = 0.0002


@dataclass(slots=True)
class LockstepStats:
    """Counters of the lockstep iteration (in the run summary)."""

    answers: int = 0
    setpoint_answers: int = 0
    tracks_waits: int = 0
    tracks_timeouts: int = 0
    tracks_lost: int = 0
    tracks_wait_s: float = 0.0


def answer_message(time_boot_ms: int) -> Any:
    """SYSTEM_TIME answering the sample stamped ``time_boot_ms`` (no UNIX time: 0)."""
    return mavlink.MAVLink_system_time_message(0, time_boot_ms & 0xFFFFFFFF)


def answer_sample(link: Any) -> bool:
    """Answer the pose sample the last ``link.poll`` brought (SYSTEM_TIME with its stamp), if any:
    the shutdown's wait for HOLD, where the vessel must keep stepping to act on the command and
    report it. True when an answer was sent."""
    pose = link.pose
    if not link.new_pose or pose is None:
        return False
    link.send(answer_message(round(pose.t_s * 1000.0)))
    return True


def is_answer(msg: Any, time_boot_ms: int) -> bool:
    """Whether ``msg`` (the last message sent) already answers the sample at ``time_boot_ms``."""
    return (
        msg is not None
        and msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
        and int(msg.time_boot_ms) == time_boot_ms & 0xFFFFFFFF
    )


def await_tracks(
    counts: dict[str, int], source: str, expected: int, timeout_s: float, stats: LockstepStats
) -> int:
    """Wait (at most ``timeout_s`` of wall time) until ``counts[source]`` (reports pushed so far,
    written by a Zenoh thread) plus the reports already given up on reach ``expected``. Returns
    how many are missing at the end (added to ``stats.tracks_lost``: not waited for again)."""

    def short() -> int:
        return expected - stats.tracks_lost - counts.get(source, 0)

    if short() <= 0:
        return 0
    stats.tracks_waits += 1
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    while short() > 0 and time.monotonic() < deadline:
        time.sleep(_TRACK_POLL_S)
    stats.tracks_wait_s += time.monotonic() - t0
    missing = short()
    if missing > 0:
        stats.tracks_timeouts += 1
        stats.tracks_lost += missing
    return max(0, missing)
