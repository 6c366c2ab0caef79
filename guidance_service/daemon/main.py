"""``guidance-service``: the guidance daemon's command line, main loop, signals and logs.

::

    guidance-service --config FILE [--mavlink URL] [--zenoh-listen ENDPOINT]...
                     [--zenoh-connect ENDPOINT]... [--set KEY=VALUE]...
    guidance-service --check-config FILE [same overrides]

Flags override the config file: ``--mavlink`` sets ``mavlink.url``, ``--zenoh-listen`` /
``--zenoh-connect`` (repeatable) replace ``zenoh.listen`` / ``zenoh.connect``, ``--set KEY=VALUE``
sets any dotted key (VALUE is a TOML value; e.g. ``--set mission.state_file='"run.json"'``, or a
bare string). ``--check-config`` validates and prints the effective configuration as TOML (the
derived values filled in) and exits 0. A bad configuration prints one line naming the key and
exits with status 2; a link that cannot be opened exits with 1.

Lifecycle: SIGTERM or SIGINT -> HOLD is commanded (when the daemon was commanding the vessel),
the vessel is disarmed if ``control.disarm_on_exit``, the links are closed, exit status 0, all
within ``timeouts.shutdown_s`` + the time to close the Zenoh session (under 2 s). With
``mission.exit_when_complete`` the daemon also exits 0 once the last target is reached, after the
same HOLD/disarm. Under systemd (``Type=notify``) it reports ``READY=1`` once the links are open,
``WATCHDOG=1`` from the main loop and ``STOPPING=1`` (:mod:`.systemd`).

Logs: one line per event on stderr, always carrying the vessel id: ``logfmt``
(``ts=... level=info vessel=cse1 event=plan k=3 wp_n=5.0 ...``) or ``json``.

:class:`Daemon` is the I/O shell around the pure loop (:func:`guidance_service.daemon.loop.step`);
its main loop is described in ``docs/daemon.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, TextIO

from guidance_service import planners
from guidance_service.autopilot.modes import MODE_HOLD
from guidance_service.autopilot.records import MissionPlan, Target
from guidance_service.cli.common import (
    OneLineArgumentParser,
    add_link_flags,
    describe_error,
    fail,
    flag_overrides,
    link_flag_keys,
    load_signing_key,
)
from guidance_service.params.schema import ParamError, to_mapping

if TYPE_CHECKING:
    import zenoh

    from guidance_service.bus.publishers import TelemetryPublisher
    from guidance_service.bus.subscribers import TrackSubscriber
    from guidance_service.daemon.config import DaemonConfig
    from guidance_service.daemon.lockstep import LockstepStats
    from guidance_service.daemon.loop_state import Event, LoopParams, LoopState, StepOutput
    from guidance_service.mavlink.vessel_link import VesselLink
    from guidance_service.tracks.table import TrackTable
    from guidance_service.wire.telemetry_pb2 import Health, Status
    from guidance_service.world import Obstacle

PROG = "guidance-service"
VERSION = "0.1.0"
#: flag -> config key it overrides (``--set KEY=VALUE`` sets any key)
FLAG_KEYS = {**link_flag_keys("mavlink.url"), "--record-mcap": "logging.mcap_file"}
LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}
#: events logged at a level other than info
EVENT_LEVELS = {
    "plan": "debug",
    "streams_requested": "debug",
    "origin": "debug",
    "telemetry_stale": "warning",
    "link_lost": "warning",
    "operator_override": "warning",
    "vessel_failsafe": "warning",
    "mission_download_failed": "warning",
    "mission_item_skipped": "warning",
    "command_rejected": "warning",
    "plan_none": "warning",
    "leg_restart": "warning",
    "vessel_reboot": "warning",
    "mavlink_rejected": "warning",
    "error": "error",
}
_PHASE_MODES = {
    "idle": "idle",
    "engaging": "following",
    "following": "following",
    "stale": "failsafe",
    "overridden": "manual",
    "arrived": "arrived",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (errors are one line, exit status 2)."""
    p = OneLineArgumentParser(
        prog=PROG, description="COLREGs-aware guidance daemon (MAVLink vessel link, Zenoh tracks)"
    )
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument(
        "--config", metavar="FILE", help="TOML configuration (deploy/guidance-service.example.toml)"
    )
    g.add_argument("--check-config", metavar="FILE", help="validate FILE, print the effective configuration")
    add_link_flags(p, FLAG_KEYS["--mavlink"], repeatable_mavlink=False)
    p.add_argument("--record-mcap", metavar="PATH", help="record the Zenoh traffic (logging.mcap_file)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], help="override any dotted key")
    p.add_argument("--version", action="version", version=f"{PROG} {VERSION}")
    return p


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Dotted config keys set by the flags (``ValueError`` for a bad ``--set``)."""
    from guidance_service.daemon.config import parse_override

    out: dict[str, Any] = {}
    for text in args.set:
        k, v = parse_override(text)
        out[k] = v
    out.update(flag_overrides(args, FLAG_KEYS))  # the link flags win over --set
    return out


# --------------------------------------------------------------------------- logging


def _fmt_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(round(v, 6)) if math.isfinite(v) else str(v)
    s = str(v)
    if not s or any(c.isspace() or c in '="' for c in s):
        return json.dumps(s)
    return s


class EventLog:
    """One line per event (logfmt or JSON), always with the vessel id."""

    def __init__(
        self,
        vessel_id: str,
        level: str = "info",
        fmt: str = "logfmt",
        stream: TextIO | None = None,
        unix_time: Callable[[], float] = time.time,
    ) -> None:
        self.vessel_id = vessel_id
        self.threshold = LEVELS[level]
        self.fmt = fmt
        self.stream = stream if stream is not None else sys.stderr
        self._time = unix_time
        self.counts: dict[str, int] = {}
        self._lock = threading.Lock()

    def emit(self, event: str, level: str | None = None, **fields: Any) -> None:
        self.counts[event] = self.counts.get(event, 0) + 1
        lvl = level or EVENT_LEVELS.get(event, "info")
        if LEVELS[lvl] < self.threshold:
            return
        ts = (
            time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(self._time()))
            + f".{int(self._time() % 1 * 1000):03d}Z"
        )
        if self.fmt == "json":
            obj = {"ts": ts, "level": lvl, "vessel": self.vessel_id, "event": event}
            obj.update({k: v for k, v in fields.items() if v is not None})
            line = json.dumps(obj, default=str, allow_nan=False)
        else:
            parts = [f"ts={ts}", f"level={lvl}", f"vessel={_fmt_value(self.vessel_id)}", f"event={event}"]
            parts += [f"{k}={_fmt_value(v)}" for k, v in fields.items() if v is not None]
            line = " ".join(parts)
        with self._lock:
            try:
                self.stream.write(line + "\n")
                self.stream.flush()
            except (OSError, ValueError):
                pass


# --------------------------------------------------------------------------- the daemon


class StepTimes:
    """Wall-clock duration of loop steps (a bounded reservoir) and missed control cycles."""

    def __init__(self, rate_hz: float, keep: int = 20000) -> None:
        self.period_s = 1.0 / rate_hz
        self.keep = keep
        self.us: list[float] = []
        self.count = 0
        self.missed = 0
        self._last_pose_t: float | None = None

    def add(self, us: float, pose_t: float | None) -> None:
        self.count += 1
        self.us.append(us)
        if len(self.us) > self.keep:
            del self.us[: len(self.us) - self.keep]
        if pose_t is not None:
            if self._last_pose_t is not None and pose_t - self._last_pose_t > 1.5 * self.period_s:
                self.missed += int((pose_t - self._last_pose_t) / self.period_s + 0.5) - 1
            self._last_pose_t = pose_t

    def reset_cycle(self) -> None:
        self._last_pose_t = None

    def percentile(self, q: float) -> float:
        if not self.us:
            return 0.0
        xs = sorted(self.us)
        return xs[min(len(xs) - 1, max(0, math.ceil(q * len(xs)) - 1))]


@dataclass
class _Cycle:
    """What the I/O loop carries from one iteration to the next."""

    params: LoopParams
    next_tick: float = -math.inf
    """Wall (monotonic) time of the next step when no new pose arrives."""
    last_step_pose_t: float | None = None
    """Pose time of the last step run on a new pose."""
    arrived_logged: bool = False
    due: dict[str, float] = field(default_factory=dict)
    """Telemetry topic -> wall time it is due next."""
    periods: dict[str, float] = field(default_factory=dict)
    """Telemetry topic -> publication rate (Hz; 0 = off)."""


class Daemon:
    """The running service (module docstring). ``run(stop)`` returns the exit status."""

    def __init__(self, cfg: DaemonConfig, log: EventLog) -> None:
        from guidance_service.daemon.loop_state import initial_state

        self.cfg = cfg
        self.log = log
        self.link: VesselLink | None = None
        self.session: zenoh.Session | None = None
        self.subscriber: TrackSubscriber | None = None
        self.table: TrackTable | None = None
        self.telemetry: TelemetryPublisher | None = None
        self.times: StepTimes | None = None
        self.state: LoopState = initial_state()
        """The loop's state after the last step (the error path holds with it)."""
        self.store_path = cfg.mission.state_file or None
        self.mission_signature = ""
        self._last_health: Health | None = None
        self._phase = "idle"
        self._config_json = ""
        self._last_plan_key: tuple[int, int] | None = None
        self.ais_out: Any = None
        """The AIS_VESSEL forwarder (:mod:`guidance_service.mavlink.ais_out`), with a bus only."""
        self.recorder: Any = None
        """The MCAP recording of the bus (:mod:`guidance_service.recording`), when configured."""
        self.lockstep: LockstepStats | None = None
        if cfg.clock.lockstep:
            from guidance_service.daemon.lockstep import LockstepStats

            self.lockstep = LockstepStats()
        from guidance_service.daemon.systemd import Notifier

        self.notifier = Notifier()

    @property
    def vessel(self) -> VesselLink:
        """The open vessel link (``run`` opens it first)."""
        link = self.link
        if link is None:
            raise RuntimeError("the vessel link is not open")
        return link

    # ---- setup ------------------------------------------------------------------------
    def _open_bus(self) -> None:
        z = self.cfg.zenoh
        if not (z.listen or z.connect):
            return
        from guidance_service.bus.publishers import TelemetryPublisher
        from guidance_service.bus.subscribers import IngestQueue, TrackSubscriber
        from guidance_service.tracks.table import TrackTable

        self.session = z.open()
        t = self.cfg.tracks
        self.table = TrackTable(t)
        self.subscriber = TrackSubscriber(
            self.session, prefix=t.key_prefix, table_queue=IngestQueue(t.queue_capacity, t.queue_max_bytes)
        )
        tel = self.cfg.telemetry
        self.telemetry = TelemetryPublisher(
            self.session,
            self.cfg.vessel_id,
            tel.key_prefix,
            tracks_prefix=t.key_prefix,
            own_source=tel.own_track_source,
            status_provider=self._status,
        )
        if self.cfg.logging.mcap_file:
            from guidance_service.recording.mcap_writer import record_daemon

            self.recorder = record_daemon(self.session, self.cfg, self._config_json, VERSION)

    def _status(self) -> Status:  # runs on a Zenoh thread: reads only attributes replaced atomically
        from guidance_service.wire.telemetry import status_message

        return status_message(
            self.cfg.vessel_id,
            time.time(),
            config=self._config_json,
            guidance_mode=_PHASE_MODES.get(self._phase, "idle"),
            health=self._last_health,
            time_base="unix_utc",
            software_version=VERSION,
        )

    def _config_mission(self) -> MissionPlan:
        from guidance_service.daemon.mission_store import targets_signature

        pts = self.cfg.mission.waypoints_m
        targets = tuple(Target(i + 1, n, e) for i, (n, e) in enumerate(pts))
        self.mission_signature = targets_signature(pts)
        start = self._resume("config", len(targets), None)
        return MissionPlan(targets, start, "config", 1)

    def _resume(self, source: str, n_targets: int, vessel_index: int | None) -> int:
        from guidance_service.daemon.mission_store import load_progress, resume_index

        if self.store_path is not None:
            prog, why = load_progress(self.store_path)
            idx = resume_index(prog, self.cfg.vessel_id, source, self.mission_signature, n_targets)
            if idx is not None:
                self.log.emit("mission_resume", index=idx, source=source, state_file=self.store_path)
                return idx
            self.log.emit("mission_fresh", reason=why or "state file is for another mission", source=source)
        if vessel_index is not None:
            return vessel_index
        return 0

    def _save(self, index: int, n_targets: int, source: str) -> None:
        from guidance_service.daemon.mission_store import Progress, save_progress

        if self.store_path is None:
            return
        try:
            save_progress(
                self.store_path,
                Progress(self.cfg.vessel_id, source, self.mission_signature, index, n_targets, time.time()),
            )
        except OSError as exc:
            self.log.emit("state_file_error", level="error", error=str(exc), path=self.store_path)

    # ---- the loop ---------------------------------------------------------------------
    def run(self, stop: threading.Event) -> int:
        from guidance_service.daemon import loop
        from guidance_service.mavlink.vessel_link import VesselLink

        cfg = self.cfg
        self._warm_up()
        try:
            self.link = VesselLink(cfg)
        except (OSError, ValueError) as exc:
            self.log.emit("error", error=f"cannot open MAVLink {cfg.mavlink.url}: {exc}")
            return 1
        try:
            self._open_bus()
        except Exception as exc:  # ZenohOpenError, ValueError
            self.log.emit("error", error=f"cannot open the Zenoh bus: {exc}")
            self.link.close()
            return 1
        if cfg.ais_out.enabled and self.table is not None:
            from guidance_service.mavlink.ais_out import AisForwarder

            self.ais_out = AisForwarder(cfg.ais_out)
        self._log_start()
        cycle = self._first_cycle(loop.LoopParams.from_config(cfg))
        gc.collect()
        gc.freeze()  # the startup objects (numpy, scipy, zenoh, pymavlink) need no more scanning
        self.notifier.ready()
        try:
            stopped = self._serve(stop, cycle)
            self.notifier.stopping()
            self._shutdown(self.state, reason="signal" if stopped else "mission complete")
        except Exception as exc:
            self.log.emit("error", error=f"{type(exc).__name__}: {exc}")
            try:  # an internal error stops the vessel on purpose, not by the setpoint timeout
                self._shutdown(self.state, reason="error")
            except Exception as hold_exc:
                self.log.emit("error", error=f"HOLD after the error failed: {hold_exc}")
            raise
        finally:
            self._write_summary(self.state)
            self._close()
        return 0

    def _warm_up(self) -> None:
        """Serialise the effective configuration for the status replies (redacted:
        :func:`guidance_service.bus.security.redact`) and compile the planners."""
        from guidance_service.bus.security import redact

        self._config_json = json.dumps(  # paths and secrets redacted: any bus peer may read it
            redact(to_mapping(self.cfg)), sort_keys=True, separators=(",", ":"), default=str
        )
        t0 = time.perf_counter()
        planners.warm_up()  # compile or load the planner kernels before any link is open
        self.log.emit("planners_ready", duration_s=round(time.perf_counter() - t0, 3))

    def _log_start(self) -> None:
        cfg = self.cfg
        from guidance_service.bound_ports import resolve_listen_endpoints

        for loc in resolve_listen_endpoints(cfg.zenoh.listen if self.session is not None else ()):
            print(f"{PROG}: listening zenoh={loc}", file=sys.stderr, flush=True)  # the port it bound
        self.log.emit(
            "start",
            version=VERSION,
            mavlink=cfg.mavlink.url,
            mode=cfg.control.setpoint_mode,
            planner=cfg.guidance.method,
            mission=cfg.mission.source,
            zenoh=",".join([*cfg.zenoh.listen, *cfg.zenoh.connect]) or "off",
            signing=self.vessel.signing,
            clock=cfg.clock.source,
        )
        if self.vessel.key_file_warning:
            self.log.emit("signing_key_permissions", level="warning", detail=self.vessel.key_file_warning)

    def _first_cycle(self, params: LoopParams) -> _Cycle:
        """The loop state before the first step (the config mission adopted) and the schedule."""
        from guidance_service.daemon import loop

        cfg = self.cfg
        self.state = loop.initial_state()
        if cfg.mission.source == "config":
            self.state, evs = loop.set_mission(self.state, self._config_mission(), 0.0)
            self._log_events(evs)
        self.times = StepTimes(cfg.control.rate_hz)
        tel = cfg.telemetry
        periods = {
            "state": tel.state_hz,
            "plan": tel.plan_hz,
            "encounters": tel.encounters_hz,
            "health": tel.health_hz,
            "own_track": tel.own_track_hz if tel.own_track_hz > 0 else 0.0,
        }
        return _Cycle(params, due=dict.fromkeys(periods, -math.inf), periods=periods)

    def _serve(self, stop: threading.Event, cycle: _Cycle) -> bool:
        """Iterate until ``stop`` (True) or the mission completes with
        ``mission.exit_when_complete`` (False); the systemd watchdog is fed every iteration."""
        while not stop.is_set():
            self.notifier.keepalive(time.monotonic())
            if self._iterate(cycle):
                return False
        return True

    def _iterate(self, cycle: _Cycle) -> bool:
        """One iteration of the main loop (module docstring); True: exit, the mission is complete."""
        if self.lockstep is not None:
            return self._iterate_lockstep(cycle, self.lockstep)
        link = self.vessel
        wall = time.monotonic()
        self._read_link(wall)
        mission = link.take_mission()
        now = link.clock.now(wall)
        if mission is not None:
            self._adopt_vessel_mission(mission, now)
        stamp = self._stamp_now(now)
        if self.subscriber is not None and self.table is not None:
            self._tell_table_own_ship()
            self.subscriber.drain(self.table, stamp, self.cfg.tracks.drain_max_items, time_budget_s=0.002)
            self.table.expire(stamp)
        self._maybe_step(cycle, wall, now, stamp)
        self._publish(self.state, now, wall, cycle.due, cycle.periods)
        if self.ais_out is not None:
            self.ais_out.tick(link, self.table, stamp, wall)
        if self._exit_when_complete(cycle, now, wall):
            return True
        link.wait(min(cycle.next_tick - time.monotonic(), 0.05))
        return False

    def _iterate_lockstep(self, cycle: _Cycle, stats: LockstepStats) -> bool:
        """One iteration in lockstep (:mod:`guidance_service.daemon.lockstep`, ``docs/lockstep.md``):
        on vessel time only, once per pose sample, answered; between samples only reads."""
        from guidance_service.daemon.lockstep import answer_message, await_tracks, is_answer

        link = self.vessel
        clock = link.clock
        self._log_notes(link.poll(clock.wall(time.monotonic())))
        pose = link.pose
        if not link.new_pose or pose is None:
            if not link.heard:
                self._log_notes(link.tick(time.monotonic()))  # discovery heartbeats, on wall time
            link.wait(0.05)
            return False
        wall = clock.wall(0.0)  # the sample's vessel time
        self._log_notes(link.tick(wall))
        mission = link.take_mission()
        now = clock.now(wall)
        if mission is not None:
            self._adopt_vessel_mission(mission, now)
        stamp = self._stamp_now(now)
        if self.subscriber is not None and self.table is not None:
            c = self.cfg.clock
            counts = self.subscriber.queue.pushed_by_source
            missing = await_tracks(
                counts, c.lockstep_track_source, link.lockstep_tracks, c.lockstep_tracks_timeout_s, stats
            )
            if missing:
                self.log.emit("lockstep_tracks_lost", level="warning", missing=missing,
                              expected=link.lockstep_tracks, source=c.lockstep_track_source)  # fmt: skip
            self._tell_table_own_ship()
            self.subscriber.drain(self.table, stamp, 1 << 30)
            self.table.expire(stamp)
        if self.ais_out is not None:  # before the step: the setpoint stays the last message sent
            self.ais_out.tick(link, self.table, stamp, wall)
        cycle.next_tick = wall  # a step on every sample
        self._maybe_step(cycle, wall, now, stamp)
        self._publish(self.state, now, wall, cycle.due, cycle.periods)
        ms = round(pose.t_s * 1000.0)
        if is_answer(link.last_sent, ms):
            stats.setpoint_answers += 1
        else:
            link.send(answer_message(ms))
        stats.answers += 1
        return self._exit_when_complete(cycle, now, wall)

    def _tell_table_own_ship(self) -> None:
        """Own position, velocity and origin for the table's capacity ranking and jump check."""
        from guidance_service.frames import body_to_ned

        link = self.vessel
        pose = link.pose
        if self.table is None:
            return
        if pose is None:  # the origin alone (non-finite values keep the last own state)
            self.table.set_own(math.nan, math.nan, origin=link.origin)
            return
        s = pose.state
        vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
        self.table.set_own(s.north_m, s.east_m, vn, ve, link.origin)

    def _read_link(self, wall: float) -> None:
        """Read everything, send the heartbeat and requests; log the link's notes."""
        link = self.vessel
        notes = link.poll(wall)
        notes += link.tick(wall)
        self._log_notes(notes)

    def _log_notes(self, notes: Sequence[Any]) -> None:
        """Log the link's notes (a reboot clears the tracks, a lost link restarts the cycle count)."""
        for n in notes:
            self.log.emit(n.name, **n.fields)
            if n.name == "vessel_reboot" and self.table is not None:
                self.table.clear()
            if n.name in ("link_lost", "vessel_reboot") and self.times is not None:
                self.times.reset_cycle()

    def _adopt_vessel_mission(self, mission: MissionPlan, now: float) -> None:
        """A mission downloaded from the vessel: resume where the store or the vessel says."""
        from guidance_service.daemon import loop

        link = self.vessel
        self.mission_signature = link.mission_signature
        vidx = None
        if link.vessel_current_seq is not None:
            vidx = next((i for i, t in enumerate(mission.targets) if t.seq >= link.vessel_current_seq), None)
        start = self._resume("vessel", len(mission.targets), vidx)
        self.state, evs = loop.set_mission(self.state, replace(mission, start_index=start), now)
        self._log_events(evs)
        self._save(start, len(mission.targets), "vessel")

    def _maybe_step(self, cycle: _Cycle, wall: float, now: float, stamp: float) -> None:
        """One loop step for a new pose sample (at most the control rate) or on the slow tick."""
        from guidance_service.daemon import loop

        link = self.vessel
        pose = link.pose
        new = link.new_pose and pose is not None
        last = cycle.last_step_pose_t
        if new and last is not None and pose.t_s - last < 0.9 / self.cfg.control.rate_hz:  # type: ignore[union-attr]
            new = False  # the vessel streams faster than the control rate
        if not (new or wall >= cycle.next_tick):
            return
        perf = time.perf_counter
        t0 = perf()
        obstacles_at = self._obstacles_at(stamp - now)
        st, out = loop.step(self.state, cycle.params, now, pose, link.status_at(wall), obstacles_at, perf)
        self.state = st
        self._apply(st, out, now)
        pose_t = pose.t_s if new and pose is not None else None
        if self.times is not None:
            self.times.add((perf() - t0) * 1e6, pose_t)
        if pose_t is not None:
            cycle.last_step_pose_t = pose_t
        self._phase = str(st.phase)
        tick_s = 0.1 / link.clock.rate if self.cfg.clock.source == "vessel" else 0.1
        cycle.next_tick = wall + min(max(tick_s, 0.002), 0.1)

    def _obstacles_at(self, offset_s: float) -> Callable[[float], Sequence[Obstacle]]:
        """The tracks predicted to a daemon-clock time (``offset_s``: stamp time minus daemon time)."""
        table = self.table
        origin = self.vessel.origin
        if table is None:
            return lambda _t: ()
        return lambda t: table.obstacles_at(t + offset_s, origin)

    def _exit_when_complete(self, cycle: _Cycle, now: float, wall: float) -> bool:
        """On the first ARRIVED: with ``mission.exit_when_complete``, publish everything and exit."""
        from guidance_service.daemon.phases import Phase

        if self.state.phase is not Phase.ARRIVED or cycle.arrived_logged:
            return False
        cycle.arrived_logged = True
        if not self.cfg.mission.exit_when_complete:
            return False
        self._publish(self.state, now, wall, dict.fromkeys(cycle.due, -math.inf), cycle.periods)
        self.log.emit("exit", reason="mission complete")
        return True

    def _stamp_now(self, now: float) -> float:
        """Time on ``clock.time_base``: the vessel's (simulated) time, or UNIX time."""
        if self.cfg.clock.time_base == "unix_utc":
            return time.time()
        return now if self.cfg.clock.source == "vessel" else self.vessel.clock.vessel_now(time.monotonic())

    def _log_events(self, events: Sequence[Event]) -> None:
        for e in events:
            self.log.emit(e.name, **dict(e.fields))

    def _apply(self, st: LoopState, out: StepOutput, now: float) -> None:
        """Send what the step returned, report and persist the progress, log its events."""
        link = self.vessel
        cfg = self.cfg
        if out.mode is not None:
            link.send_mode(out.mode)
            self.log.emit("command", level="debug", mode=out.mode)
        if out.arm is not None and (cfg.control.arm or not out.arm):
            link.send_arm(out.arm)
            self.log.emit("command", level="debug", arm=out.arm)
        if out.setpoint is not None:
            link.send_setpoint(out.setpoint, now)
        if out.thrust is not None:
            link.send_thrust(out.thrust)
        m = st.mission
        if m is not None:
            if out.reached and m.source == "vessel" and cfg.mission.report_progress:
                seqs = [t.seq for t in m.targets]
                for seq in out.reached:
                    i = seqs.index(seq)
                    link.report_reached(seq, seqs[i + 1] if i + 1 < len(seqs) else None)
            if out.progress_index is not None:
                self._save(out.progress_index, len(m.targets), m.source)
        if self.recorder is not None:
            for call in out.planner_calls:
                self.recorder.record_planner_call(call)
        self._log_events(out.events)

    # ---- telemetry --------------------------------------------------------------------
    def _publish(
        self, st: LoopState, now: float, wall: float, due: dict[str, float], rates: dict[str, float]
    ) -> None:
        """Publish every telemetry topic that is due (``rates`` Hz, ``due`` wall time); a builder
        that refuses a value (NaN) is logged as ``telemetry_error``, never raised."""
        if self.telemetry is None:
            return
        stamp = self._stamp_now(now)

        def ready(topic: str) -> bool:
            r = rates[topic]
            if r <= 0 or wall < due[topic]:
                return False
            due[topic] = wall + 1.0 / r
            return True

        try:
            if self.vessel.pose is not None and ready("state"):
                self._publish_state(st, stamp)
            self._publish_plan(st, stamp, ready)
            if ready("encounters"):
                self._publish_encounters(st, stamp)
            if ready("health"):
                health = self._health(st, stamp, wall)
                self._last_health = health
                self.telemetry.publish_health(health)
            if self.vessel.pose is not None and ready("own_track"):
                self._publish_own_track(stamp, rates["own_track"])
        except ValueError as exc:  # a builder refused a value (NaN): report, never crash
            self.log.emit("telemetry_error", level="warning", error=str(exc))

    def _publish_state(self, st: LoopState, stamp: float) -> None:
        from guidance_service.wire import telemetry as tm

        link = self.vessel
        pose = link.pose
        assert self.telemetry is not None and pose is not None
        sp = None
        mode = "none"
        tk = st.tracking
        if tk.setpoint is not None:
            s = tk.setpoint
            sp = tm.SetpointValues(
                s.north_m, s.east_m, s.heading_rad, s.velocity_north_mps, s.velocity_east_mps, s.yaw_rate_rps
            )
            mode = "position_velocity"
        elif tk.thrust is not None:
            x, y, n = tk.thrust.tau
            sp = tm.SetpointValues(surge_force_n=x, sway_force_n=y, yaw_moment_nm=n)
            mode = "thrust"
        self.telemetry.publish_state(
            tm.state_message(
                self.cfg.vessel_id, stamp, pose.state, time_base=self.cfg.clock.time_base,
                origin=link.origin, path_parameter=st.path_parameter,
                path_parameter_rate_per_s=tk.sigma_dot, segment_index=st.segment_index,
                guidance_mode=_PHASE_MODES[str(st.phase)], autopilot_custom_mode=link.custom_mode,
                armed=link.armed, setpoint_mode=mode, setpoint=sp,
            )
        )  # fmt: skip

    def _publish_plan(self, st: LoopState, stamp: float, ready: Callable[[str], bool]) -> None:
        """The plan when its waypoints or segment changed, else at its rate."""
        from guidance_service.wire import telemetry as tm

        g = st.tracking.guidance
        if g is None or self.telemetry is None:
            return
        key = (len(g.waypoints), st.segment_index)
        if key != self._last_plan_key or ready("plan"):
            self._last_plan_key = key
            self.telemetry.publish_plan(
                tm.plan_message(
                    self.cfg.vessel_id, stamp, g, planner=self.cfg.guidance.method, sigma=st.tracking.sigma,
                    target_reached=str(st.phase) == "arrived", time_base=self.cfg.clock.time_base,
                )
            )  # fmt: skip

    def _publish_encounters(self, st: LoopState, stamp: float) -> None:
        from guidance_service.wire import telemetry as tm

        assert self.telemetry is not None
        self.telemetry.publish_encounters(
            tm.encounters_message(
                self.cfg.vessel_id, stamp, st.replanning.encounters, time_base=self.cfg.clock.time_base
            )
        )

    def _publish_own_track(self, stamp: float, rate_hz: float) -> None:
        from guidance_service.wire import telemetry as tm

        link = self.vessel
        pose = link.pose
        tel = self.cfg.telemetry
        assert self.telemetry is not None and pose is not None
        self.telemetry.publish_own_track(
            tm.own_track_message(
                self.cfg.vessel_id, stamp, pose.state, time_base=self.cfg.clock.time_base,
                origin=link.origin, source=tel.own_track_source, radius_m=tel.own_radius_m,
                report_interval_s=1.0 / rate_hz if rate_hz > 0 else 0.0,
            )
        )  # fmt: skip

    def _health(self, st: LoopState, stamp: float, wall: float) -> Health:
        from guidance_service.wire import telemetry as tm

        link = self.vessel
        links = {
            "mavlink": tm.LinkStatus(
                link.link_up, link.last_message_age_s(wall), link.frames_in, link.rejected_frames
            )
        }
        tracks: dict[str, int] = {}
        if self.table is not None and self.subscriber is not None:
            age = self.subscriber.last_sample_age_s()
            links["tracks"] = tm.LinkStatus(
                age is not None and age < 10.0,
                None if age is None else link.clock.age(wall - age, wall),
                self.table.received,
                self.table.rejected,
            )
            tracks = self.table.counts.as_dict()
        g = st.tracking.guidance
        return tm.health_message(
            self.cfg.vessel_id,
            stamp,
            time_base=self.cfg.clock.time_base,
            links=links,
            rejected_tracks_by_reason=tracks,
            rejected_mavlink_frames_by_reason=link.rejected_by_reason(),
            planner_step_ms=[u / 1000.0 for u in st.stats.planner.recent_us],
            planner_step_count=st.stats.planner.count,
            qp_fallbacks=0 if g is None else g.qp_fallbacks,
            bus_up=self.telemetry.bus_up if self.telemetry is not None else False,
            bus_publish_failures=self.telemetry.publish_failures if self.telemetry is not None else 0,
            stuck_fallbacks=0 if g is None else g.stuck_fallbacks,
            planner_steps=0 if g is None else g.planner_steps,
        )

    # ---- shutdown ---------------------------------------------------------------------
    def _shutdown(self, st: LoopState, reason: str = "signal") -> None:
        """HOLD (and disarm if configured) when commanding, waiting boundedly for the vessel."""
        from guidance_service.daemon.lockstep import answer_sample
        from guidance_service.daemon.phases import Phase

        link = self.vessel
        cfg = self.cfg
        commanding = st.phase in (Phase.ENGAGING, Phase.FOLLOWING, Phase.STALE) or (
            reason == "mission complete" and st.phase is Phase.ARRIVED
        )
        if not link.heard:
            self.log.emit("stop", reason=reason, hold=False)
            return
        if commanding:
            link.send_hold()
        if cfg.control.disarm_on_exit:
            link.send_arm(False)
        # wait (bounded) for the vessel to report HOLD / disarmed, repeating once
        t_end = time.monotonic() + min(cfg.timeouts.shutdown_s, 1.5)
        resent = False
        while time.monotonic() < t_end:
            link.wait(0.02)
            link.poll(time.monotonic())
            if self.lockstep is not None:  # the vessel stops at each sample: let it run to the HOLD
                answer_sample(link)
            held = link.custom_mode == MODE_HOLD or not commanding
            disarmed = not link.armed or not cfg.control.disarm_on_exit
            if held and disarmed:
                break
            if not resent and time.monotonic() > t_end - 0.5 * cfg.timeouts.shutdown_s:
                resent = True
                if commanding:
                    link.send_hold()
                if cfg.control.disarm_on_exit:
                    link.send_arm(False)
        self.log.emit("stop", reason=reason, hold=commanding, vessel_mode=link.custom_mode, armed=link.armed)

    def _close(self) -> None:
        for obj in (self.subscriber, self.telemetry, self.recorder):
            if obj is not None:
                try:
                    obj.close()
                except Exception as exc:
                    self.log.emit("close_error", level="debug", error=str(exc))
        if self.session is not None:
            try:
                self.session.close()
            except Exception as exc:
                self.log.emit("close_error", level="debug", error=str(exc))
        if self.link is not None:
            self.link.close()

    def _write_summary(self, st: LoopState) -> None:
        path = self.cfg.logging.summary_file
        if not path:
            return
        from guidance_service.daemon.mission_store import write_atomically

        try:
            write_atomically(path, json.dumps(run_summary(self, st), indent=1) + "\n")
        except (OSError, ValueError, TypeError) as exc:
            self.log.emit("summary_error", level="error", error=str(exc))


def run_summary(daemon: Daemon, st: LoopState) -> dict[str, Any]:
    """The JSON run summary (``logging.summary_file``)."""
    g = st.tracking.guidance
    path = g.path if g is not None else None
    link = daemon.link
    times = daemon.times
    stats = st.stats
    out: dict[str, Any] = {
        "vessel_id": daemon.cfg.vessel_id,
        "phase": str(st.phase),
        "arrived": str(st.phase) == "arrived",
        "arrived_t_s": st.progress.arrived_t,
        "engaged_t_s": st.engagement.engaged_t,
        "index": st.progress.index,
        "targets": [] if st.mission is None else [[t.seq, t.north_m, t.east_m] for t in st.mission.targets],
        "waypoints": [] if g is None else [list(w) for w in g.waypoints],
        "segments": [] if path is None else [[list(p) for p in seg.points] for seg in path.segments],
        "path_length_m": 0.0 if path is None else path.length(),
        "planner_steps": 0 if g is None else g.planner_steps,
        "planner_calls": stats.planner.count,
        "planner_step_mean_us": stats.planner.mean_us,
        "planner_step_max_us": stats.planner.max_us,
        "stuck_fallbacks": 0 if g is None else g.stuck_fallbacks,
        "no_progress_steps": 0 if g is None else g.no_progress_steps,
        "no_progress_fallbacks": 0 if g is None else g.no_progress_fallbacks,
        "qp_fallbacks": 0 if g is None else g.qp_fallbacks,
        "replans": stats.replans,
        "stale_events": stats.stale_events,
        "overrides": stats.overrides,
        "leg_restarts": stats.restarts,
        "events": dict(daemon.log.counts),
    }
    if link is not None:
        out["mavlink"] = {
            "frames_in": link.frames_in,
            "frames_out": link.frames_out,
            "rejected": link.rejected_by_reason(),
            "epochs": link.epoch,
            "clock_rate": link.clock.rate,
        }
    if daemon.table is not None:
        out["tracks"] = {
            "received": daemon.table.received,
            "accepted": daemon.table.accepted,
            "rejected": daemon.table.counts.as_dict(),
        }
    if daemon.ais_out is not None:
        out["ais_out"] = {"sent": daemon.ais_out.sent, "errors": daemon.ais_out.errors}
    if daemon.lockstep is not None:
        out["lockstep"] = dataclasses.asdict(daemon.lockstep)
    if times is not None:
        out["loop"] = {
            "steps": times.count,
            "missed_cycles": times.missed,
            "step_p50_us": times.percentile(0.5),
            "step_p99_us": times.percentile(0.99),
            "step_max_us": max(times.us) if times.us else 0.0,
        }
    return out


# --------------------------------------------------------------------------- entry point


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``guidance-service``; returns the exit status."""
    args = build_parser().parse_args(argv)
    from guidance_service.daemon.config import load_config, resolve, to_toml

    try:
        overrides = overrides_from_args(args)
    except ValueError as exc:
        return fail(PROG, str(exc))
    path = args.check_config or args.config
    try:
        cfg = resolve(load_config(path, overrides))
        load_signing_key(cfg.mavlink.signing_key_file)  # a bad key file is a config error (exit 2)
    except ParamError as err:
        return fail(PROG, describe_error(err, overrides, FLAG_KEYS, fallback_flag="--set"))
    if args.check_config:
        sys.stdout.write(to_toml(cfg))
        return 0
    log = EventLog(cfg.vessel_id, cfg.logging.level, cfg.logging.format)
    stop = threading.Event()

    def _on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    return Daemon(cfg, log).run(stop)


if __name__ == "__main__":
    raise SystemExit(main())
