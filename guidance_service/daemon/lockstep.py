"""The daemon's main-loop iteration in lockstep with a simulator (``clock.lockstep``).

The simulator (``sil-vessel --lockstep``) stops after each LOCAL_POSITION_NED sample until it
is answered, so the daemon runs on vessel time only (:meth:`VesselClock.wall`) and acts once
per pose sample: the periodic link work, the track reports the vessel counted (NAMED_VALUE_INT
``LS_TRACKS``: the simulator's traffic reports published so far; waited for at most
``clock.lockstep_tracks_timeout_s``, a shortfall counted once in ``lockstep_tracks_lost``), one
loop step, telemetry, then the answer: the setpoint when it was the last message sent and is
stamped with the sample's time, else SYSTEM_TIME with ``time_boot_ms`` = the sample's time.
Between samples the daemon only reads (and, before the vessel is heard, sends the discovery
heartbeats). Same message sequence in, same commands out, at any host load (``docs/lockstep.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from guidance_service.mavlink.dialect import mavlink

if TYPE_CHECKING:
    from guidance_service.daemon.main import Daemon, _Cycle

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


def is_answer(msg: Any, time_boot_ms: int) -> bool:
    """Whether ``msg`` (the last message sent) already answers the sample at ``time_boot_ms``."""
    return (
        msg is not None
        and msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
        and int(msg.time_boot_ms) == time_boot_ms & 0xFFFFFFFF
    )


def iterate(daemon: Daemon, cycle: _Cycle, stats: LockstepStats) -> bool:
    """One lockstep iteration (module docstring); True: exit, the mission is complete."""
    link = daemon.vessel
    clock = link.clock
    notes = link.poll(clock.wall(time.monotonic()))
    daemon._log_notes(notes)
    pose = link.pose
    if not link.new_pose or pose is None:
        if not link.heard:
            daemon._log_notes(link.tick(time.monotonic()))  # discovery heartbeats, on wall time
        link.wait(0.05)
        return False
    wall = clock.wall(0.0)  # the sample's vessel time
    daemon._log_notes(link.tick(wall))
    mission = link.take_mission()
    now = clock.now(wall)
    if mission is not None:
        daemon._adopt_vessel_mission(mission, now)
    stamp = daemon._stamp_now(now)
    sub, table = daemon.subscriber, daemon.table
    if sub is not None and table is not None:
        _await_tracks(daemon, link.lockstep_tracks, stats)
        sub.drain(table, stamp, 1 << 30)
        table.expire(stamp)
    cycle.next_tick = wall  # a step on every sample
    daemon._maybe_step(cycle, wall, now, stamp)
    daemon._publish(daemon.state, now, wall, cycle.due, cycle.periods)
    ms = round(pose.t_s * 1000.0)
    if is_answer(link.last_sent, ms):
        stats.setpoint_answers += 1
    else:
        link.send(answer_message(ms))
    stats.answers += 1
    return daemon._exit_when_complete(cycle, now, wall)


def _await_tracks(daemon: Daemon, expected: int, stats: LockstepStats) -> None:
    """Wait until the counted track source has delivered ``expected`` reports (bounded)."""
    sub = daemon.subscriber
    assert sub is not None
    src = daemon.cfg.clock.lockstep_track_source
    counts = sub.queue.pushed_by_source

    def short() -> int:
        return expected - stats.tracks_lost - counts.get(src, 0)

    if short() <= 0:
        return
    stats.tracks_waits += 1
    t0 = time.monotonic()
    deadline = t0 + daemon.cfg.clock.lockstep_tracks_timeout_s
    while short() > 0 and time.monotonic() < deadline:
        time.sleep(_TRACK_POLL_S)
    stats.tracks_wait_s += time.monotonic() - t0
    missing = short()
    if missing > 0:
        stats.tracks_timeouts += 1
        stats.tracks_lost += missing
        daemon.log.emit(
            "lockstep_tracks_lost", level="warning", missing=missing, expected=expected, source=src
        )
