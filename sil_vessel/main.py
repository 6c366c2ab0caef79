"""``sil-vessel``: the CSE1 software-in-the-loop vessel behind MAVLink 2 endpoints.

::

    sil-vessel [--config FILE] [--mavlink URL]... [--zenoh-listen ENDPOINT]...
               [--zenoh-connect ENDPOINT]... [--speedup FACTOR|max] [--scenario SCENARIO.toml]
               [--duration SIM_SECONDS] [--signing-key-file FILE] [--lockstep]
               [--lockstep-timeout SECONDS] [--trajectory FILE]

Flags override the config file (``deploy/sil-vessel.example.toml`` documents every key):
``--mavlink`` (repeatable) replaces ``mavlink.endpoints``, ``--zenoh-listen``/``--zenoh-connect``
replace ``zenoh.listen``/``zenoh.connect``, ``--speedup`` sets ``sim.speedup``, ``--scenario``
``sim.scenario``, ``--duration`` ``sim.duration_s``, ``--signing-key-file``
``mavlink.signing_key_file``, ``--lockstep`` ``sim.lockstep`` (wait for the controller's answer
to each pose sample, ``docs/lockstep.md``), ``--lockstep-timeout`` ``sim.lockstep_timeout_s`` and
``--trajectory`` ``sim.trajectory_file`` (the true state every 0.1 s, CSV). A bad config or flag
prints one line naming the key and exits with status 2; an endpoint that cannot be opened (port
in use, no such device) exits with 1. SIGTERM/SIGINT stop the vessel cleanly (exit 0); so does
reaching ``--duration``.

The loop, per plant step: wait for the step's wall deadline (:mod:`sil_vessel.clock`), read
every endpoint without blocking (in lockstep: until the pending sample is answered), arrive at
the fleet barrier when there is one, hand the accepted messages to the core (they act at this
step), step the core, publish the traffic that is due on Zenoh, send what the step returned.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import logging
import math
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

from guidance_service.cli.common import (
    OneLineArgumentParser,
    add_link_flags,
    describe_error,
    fail,
    flag_overrides,
    link_flag_keys,
    load_signing_key,
)
from guidance_service.params.schema import ParamError
from sil_vessel.clock import TRACKS_COUNTER, Lockstep, pose_last

PROG = "sil-vessel"
log = logging.getLogger(PROG)

#: flag -> config key it overrides
FLAG_KEYS = {
    **link_flag_keys("mavlink.endpoints"),
    "--speedup": "sim.speedup",
    "--scenario": "sim.scenario",
    "--duration": "sim.duration_s",
    "--signing-key-file": "mavlink.signing_key_file",
    "--lockstep": "sim.lockstep",
    "--lockstep-timeout": "sim.lockstep_timeout_s",
    "--trajectory": "sim.trajectory_file",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (errors are one line, exit status 2)."""
    p = OneLineArgumentParser(
        prog=PROG, description="CSE1 software-in-the-loop vessel (ArduPilot Rover over MAVLink 2)"
    )
    p.add_argument("--config", metavar="FILE", help="TOML config (default: built-in defaults)")
    add_link_flags(p, FLAG_KEYS["--mavlink"], repeatable_mavlink=True)
    p.add_argument("--speedup", metavar="FACTOR", help='real-time factor, or "max" (default 1)')
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (start pose and traffic)")
    p.add_argument("--duration", metavar="SECONDS", type=float, help="stop after this simulated time")
    p.add_argument("--signing-key-file", metavar="FILE", help="enable MAVLink 2 signing with this key file")
    p.add_argument(
        "--lockstep",
        action="store_const",
        const=True,
        default=None,
        help="advance past each pose sample only when the controller has answered it (docs/lockstep.md)",
    )
    p.add_argument("--lockstep-timeout", metavar="SECONDS", type=float, help="lockstep wall-clock timeout")
    p.add_argument("--trajectory", metavar="FILE", help="write the true state every 0.1 s (CSV)")
    p.add_argument("--quiet", action="store_true", help="no start/stop lines on stderr")
    return p


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Dotted config keys set by the flags."""
    return flag_overrides(args, FLAG_KEYS)


@dataclass(slots=True)
class RunStats:
    """What a run did (printed at exit, returned to the benchmark)."""

    steps: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    max_lag_steps: float = 0.0
    max_lag_s: float = 0.0
    late_steps: int = 0
    messages_in: int = 0
    messages_out: int = 0
    lockstep_answered: int = 0
    lockstep_timeouts: int = 0
    lockstep_wait_s: float = 0.0
    send_errors: int = 0
    untrusted_ignored: int = 0
    """Frames accepted unsigned while signing is on (the allow-list): never handled."""

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


_log = logging.getLogger(PROG)


def _send(ep: Any, msg: Any, stats: RunStats | None) -> int:
    """``ep.send(msg)``; a frame that does not pack (a defect: a field out of its wire range) is
    logged and counted in ``stats.send_errors``, never raised into the loop."""
    try:
        ep.send(msg)
    except Exception as exc:
        if stats is not None:
            stats.send_errors += 1
            if stats.send_errors <= 10:
                _log.error("cannot send %s: %s", getattr(msg, "get_type", lambda: "?")(), exc)
        return 0
    return 1


def _route(endpoints: Sequence[Any], out: list[tuple[int | None, Any]], stats: RunStats | None = None) -> int:
    n = 0
    for link, msg in out:
        if link is None:
            for ep in endpoints:
                if ep.has_peer:
                    n += _send(ep, msg, stats)
        elif link >= 0:
            n += _send(endpoints[link], msg, stats)
        else:
            skip = -1 - link
            for ep in endpoints:
                if ep.index != skip and ep.has_peer:
                    n += _send(ep, msg, stats)
    return n


def _route_batched(
    endpoints: Sequence[Any], out: list[tuple[int | None, Any]], stats: RunStats | None = None
) -> int:
    """As :func:`_route`, but each endpoint's messages go in one write of whole frames (in order,
    :meth:`~guidance_service.mavlink.endpoint.MavlinkEndpoint.send_batch`): lockstep sends the held
    messages of a sample so, one datagram per link and sample instead of one per message."""
    per: list[list[Any]] = [[] for _ in endpoints]
    active = [ep.has_peer for ep in endpoints]
    for link, msg in out:
        if link is None:
            for i, ok in enumerate(active):
                if ok:
                    per[i].append(msg)
        elif link >= 0:
            per[link].append(msg)
        else:
            skip = -1 - link
            for i, ok in enumerate(active):
                if ok and endpoints[i].index != skip:
                    per[i].append(msg)
    n = 0
    for ep, msgs in zip(endpoints, per, strict=True):
        if not msgs:
            continue
        failed = ep.send_batch(msgs)
        n += len(msgs) - len(failed)
        for msg, exc in failed:
            if stats is not None:
                stats.send_errors += 1
                if stats.send_errors <= 10:
                    _log.error("cannot send %s: %s", getattr(msg, "get_type", lambda: "?")(), exc)
    return n


class LinkTrust:
    """Which links have a live *controller*: the lockstep start waits for one, and a lockstep
    answer counts only from a trusted frame.

    A link is live when its endpoint has a peer and, with signing on (the endpoint has a
    verifier), a *trusted* (signed) frame arrived on it within the endpoint's ``peer_timeout_s``
    (wall time). A frame accepted unsigned through the allow-list (a HEARTBEAT from a ground
    station that cannot sign, or a forger) neither makes nor keeps a link live, and is never
    handled (``untrusted_ignored``), as the daemon never trusts one (docs/security.md). It may
    still *watch*: telemetry streams to every link with a peer (the allow-list's purpose)."""

    def __init__(self, endpoints: Sequence[Any]) -> None:
        self.endpoints = endpoints
        self.signed = [getattr(ep, "verifier", None) is not None for ep in endpoints]
        self.last_trusted = [-math.inf] * len(endpoints)

    def saw(self, received: Sequence[Any], wall_s: float) -> None:
        """Note the trusted frames of ``received`` (a list of ``Received``)."""
        for r in received:
            if r.trusted:
                self.last_trusted[r.link] = wall_s

    def live(self, wall_s: float) -> list[bool]:
        out = []
        for i, ep in enumerate(self.endpoints):
            ok = ep.has_peer
            if ok and self.signed[i]:
                ok = wall_s - self.last_trusted[i] <= getattr(ep, "peer_timeout_s", math.inf)
            out.append(ok)
        return out


def _fds(endpoints: Sequence[Any]) -> list[int]:
    """The readable file descriptors of the endpoints (for a blocking wait)."""
    out = []
    for ep in endpoints:
        fd = getattr(ep.conn, "fd", None)
        if isinstance(fd, int) and fd >= 0:
            out.append(fd)
    return out


def _wait_readable(fds: Sequence[int], timeout_s: float) -> None:
    if timeout_s <= 0.0:
        return
    if not fds:
        time.sleep(timeout_s)
        return
    try:
        select.select(fds, [], [], timeout_s)
    except (OSError, ValueError):
        time.sleep(timeout_s)


def _await_answer(
    lockstep: Lockstep,
    endpoints: Sequence[Any],
    received: list[Any],
    stop: threading.Event,
    keepalive: Callable[[float], Any] | None = None,
) -> None:
    """Poll every endpoint into ``received`` until the lockstep link answers the pending sample,
    the wall-clock timeout passes (counted) or ``stop`` is set (``keepalive`` fed meanwhile)."""
    monotonic = time.monotonic
    t0 = monotonic()
    deadline = t0 + lockstep.timeout_s
    fds = _fds(endpoints)
    seen = 0
    while True:
        for ep in endpoints:
            ep.poll(received)
        for i in range(seen, len(received)):
            r = received[i]
            if r.trusted and lockstep.offer(r.link, r.msg):
                lockstep.waited(monotonic() - t0, timed_out=False)
                return
        seen = len(received)
        now = monotonic()
        if keepalive is not None:
            keepalive(now)
        if now >= deadline or stop.is_set():
            pending = lockstep.pending
            lockstep.waited(now - t0, timed_out=not stop.is_set())
            if not stop.is_set() and (lockstep.timeouts in (1, 10, 100) or lockstep.timeouts % 1000 == 0):
                log.warning(
                    "lockstep: no answer to t = %s ms within %.3f s wall (%d timeouts so far)",
                    pending,
                    lockstep.timeout_s,
                    lockstep.timeouts,
                )
            return
        _wait_readable(fds, min(deadline - now, 0.05))


def _await_start(
    lockstep: Lockstep,
    endpoints: Sequence[Any],
    traffic: Any,
    received: list[Any],
    stop: threading.Event,
    keepalive: Callable[[float], Any] | None = None,
) -> None:
    """Lockstep: before step 0, wait (no timeout; ``keepalive`` fed) until the lockstep link is
    live (:class:`LinkTrust`), then (with traffic) until the track publisher has a matching
    subscriber, at most ``timeout_s``."""
    fds = _fds(endpoints)
    trust = LinkTrust(endpoints)
    while not stop.is_set() and not trust.live(time.monotonic())[lockstep.link]:
        if keepalive is not None:
            keepalive(time.monotonic())
        for e in endpoints:
            e.poll(received)
        trust.saw(received, time.monotonic())
        if not trust.live(time.monotonic())[lockstep.link]:
            _wait_readable(fds, 0.05)
    if traffic is None or stop.is_set():
        return
    from guidance_service.bus.keys import track_key

    probe = traffic.session.declare_publisher(track_key(traffic.source, "lockstep", traffic.key_prefix))
    try:
        deadline = time.monotonic() + max(lockstep.timeout_s, 5.0)
        while not stop.is_set() and time.monotonic() < deadline and not probe.matching_status.matching:
            time.sleep(0.005)
    finally:
        probe.undeclare()


def run_loop(
    core: Any,
    endpoints: Sequence[Any],
    pacer: Any,
    traffic: Any = None,
    duration_steps: int = 0,
    stop: threading.Event | None = None,
    lockstep: Lockstep | None = None,
    trajectory: TextIO | None = None,
    barrier: Any = None,
    notifier: Any = None,
) -> RunStats:
    """Run the I/O loop until ``stop`` is set or ``duration_steps`` steps (0 = forever).

    With ``lockstep`` the step after a lockstep sample waits for its answer (:class:`Lockstep`)
    and the endpoints are read only then (and every 0.1 s of simulated time); what the steps
    between two samples send is held back and sent with the next sample (at
    most 0.1 s of simulated time later: one wake-up of the controller per sample);
    each step's traffic is published before its telemetry is sent, the pose messages last
    (:func:`~sil_vessel.clock.pose_last`), a sample preceded by the :data:`TRACKS_COUNTER`
    NAMED_VALUE_INT (traffic reports published so far). ``trajectory`` receives
    :data:`TRAJECTORY_HEADER` rows every 0.1 s of simulated time (``repr`` floats: exact).
    ``barrier`` (:class:`~sil_vessel.barrier.FleetBarrier`) is arrived at every 0.1 s of
    simulated time, after the lockstep answer. A fleet in lockstep (a barrier and lockstep) holds
    its track reports until the next barrier step, announces how many it has put in all with its
    arrival there and puts them once the barrier is passed; its lockstep track counter adds the
    other members' announced totals of the last barrier step passed. A daemon then drains
    exactly the fleet's reports put at the barrier steps before its sample, whatever the host:
    they are counted, and the next ones are put only after its vessel has reached the next
    barrier step, i.e. after the daemon has answered (``docs/fleet.md``). ``notifier``
    (:class:`~guidance_service.daemon.systemd.Notifier`) gets ``keepalive`` every iteration
    (systemd's ``WatchdogSec``), and while the lockstep start waits for its controller."""
    from guidance_service.mavlink.endpoint import Received
    from guidance_service.world import OwnShip

    stop = stop or threading.Event()
    stats = RunStats()
    received: list[Received] = []
    publish_own = traffic is not None and getattr(core.cfg.traffic, "publish_own", False)
    origin = core.cfg.origin
    monotonic = time.monotonic
    gc.collect()
    gc.freeze()  # startup objects (numpy, scipy, pymavlink) never need scanning again: shorter GC pauses
    keepalive = notifier.keepalive if notifier is not None else None
    if lockstep is not None:
        _await_start(lockstep, endpoints, traffic, received, stop, keepalive)
    t0 = monotonic()  # after the lockstep start: the factor is the loop's
    every = max(1, core.rate_hz // TRAJECTORY_HZ)
    held: list[tuple[int | None, Any]] = []  # lockstep: sent with the next sample (or 0.1 s)
    # a fleet in lockstep: the track reports are put on Zenoh at the next barrier step
    fleet_lockstep = lockstep is not None and barrier is not None and traffic is not None
    unput: list[Any] = []
    announced = 0  # reports of this vessel put or held so far (its barrier count)
    others = 0  # the other members' reports put at the last barrier step passed (their counts)
    if trajectory is not None:
        trajectory.write(TRAJECTORY_HEADER + "\n")
        _trajectory_row(trajectory, core)
    pacer.start()
    while not stop.is_set() and (duration_steps <= 0 or core.step_index < duration_steps):
        if keepalive is not None:
            keepalive(monotonic())
        pacer.wait_for(core.step_index)
        if lockstep is not None and lockstep.pending is not None:
            _await_answer(lockstep, endpoints, received, stop, keepalive)
        elif lockstep is None or core.step_index % every == 0:
            # lockstep between two samples: the controller sent everything before its answer, so
            # only the other links could have sent since; they are read with the next answer (or
            # every 0.1 s of simulated time, should the lockstep link stream no samples)
            for ep in endpoints:
                ep.poll(received)
        if barrier is not None and core.step_index % every == 0:
            if fleet_lockstep:  # announce the reports held since the last barrier step, then put them
                barrier.arrive(core.step_index, stop, count=announced)
                for track in unput:
                    traffic.publish(track)
                unput.clear()
                others = barrier.others_count(core.step_index)
            else:
                barrier.arrive(core.step_index, stop)
        if received:
            wall = monotonic()
            stats.messages_in += len(received)
            for r in received:
                if not r.trusted:
                    stats.untrusted_ignored += 1
                    continue
                out = core.handle(r.link, r.msg, wall)
                if out:
                    if lockstep is not None:
                        held.extend(out)
                    else:
                        stats.messages_out += _route(endpoints, out, stats)
            sig = bad = unk = 0
            for ep in endpoints:
                c = ep.counters
                sig += c.signature
                bad += c.bad_data
                unk += c.unknown
            core.note_link_rejections(sig, bad, unk)
            received.clear()
        if core.mission.upload is not None:
            out = core.mission.tick(monotonic())
            if lockstep is not None:
                held.extend(out)
            else:
                stats.messages_out += _route(endpoints, out, stats)
        out = core.step([ep.has_peer for ep in endpoints])
        if trajectory is not None and core.step_index % every == 0:
            _trajectory_row(trajectory, core)
        if traffic is not None:
            tracks = traffic.model.due(core.sim_time_s, origin)
            if publish_own:
                s = core.state
                from guidance_service.frames import body_to_ned

                vn, ve = body_to_ned(s.surge_mps, s.sway_mps, s.heading_rad)
                own = OwnShip(s.north_m, s.east_m, s.heading_rad, vn, ve)
                own_track = traffic.model.own_track(
                    core.sim_time_s, own, yaw_rate_rps=s.yaw_rate_rps, origin=origin
                )
                if own_track is not None:
                    tracks.append(own_track)
            if fleet_lockstep:
                unput.extend(tracks)
                announced += len(tracks)
            else:
                for track in tracks:
                    traffic.publish(track)
        if lockstep is not None:
            out = pose_last(out)
            sample = lockstep.sent(out)
            if sample:
                n = (traffic.published if traffic is not None else 0) + others
                counter = named_value_int(core.time_boot_ms, TRACKS_COUNTER, n)
                k = next(i for i, (d, m) in enumerate(out) if d == lockstep.link and _is_pose(m))
                out.insert(k, (lockstep.link, counter))
            held.extend(out)
            if held and (sample or core.step_index % every == 0):
                stats.messages_out += _route_batched(endpoints, held, stats)
                held.clear()
        elif out:
            stats.messages_out += _route(endpoints, out, stats)
    # the link counters of the last polls (even when nothing was accepted)
    core.note_link_rejections(
        sum(ep.counters.signature for ep in endpoints),
        sum(ep.counters.bad_data for ep in endpoints),
        sum(ep.counters.unknown for ep in endpoints),
    )
    stats.steps = core.step_index
    stats.sim_time_s = core.sim_time_s
    stats.wall_time_s = monotonic() - t0
    stats.max_lag_steps = pacer.max_lag_steps
    stats.max_lag_s = pacer.max_lag_s
    stats.late_steps = pacer.late_steps
    if lockstep is not None:
        stats.lockstep_answered = lockstep.answered
        stats.lockstep_timeouts = lockstep.timeouts
        stats.lockstep_wait_s = lockstep.total_wait_s
    return stats


#: rows per simulated second of ``--trajectory``
TRAJECTORY_HZ = 10
TRAJECTORY_HEADER = "t_s,north_m,east_m,heading_rad,surge_mps,sway_mps,yaw_rate_rps"


def _trajectory_row(f: TextIO, core: Any) -> None:
    s = core.state
    f.write(
        f"{core.sim_time_s!r},{s.north_m!r},{s.east_m!r},{s.heading_rad!r},"
        f"{s.surge_mps!r},{s.sway_mps!r},{s.yaw_rate_rps!r}\n"
    )


def _is_pose(msg: Any) -> bool:
    return msg.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")


def named_value_int(time_boot_ms: int, name: str, value: int) -> Any:
    """NAMED_VALUE_INT ``name`` = ``value`` (clamped to int32)."""
    from guidance_service.mavlink.dialect import mavlink

    return mavlink.MAVLink_named_value_int_message(time_boot_ms, name.encode(), min(int(value), 2**31 - 1))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sil-vessel``; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format=f"{PROG}: %(message)s")
    overrides = overrides_from_args(args)
    from guidance_service.sim.scenario import load_scenario
    from sil_vessel.config import load_config

    try:
        cfg = load_config(args.config, overrides)
        scenario = load_scenario(cfg.sim.scenario) if cfg.sim.scenario else None
        key = load_signing_key(cfg.mavlink.signing_key_file)
    except ParamError as err:
        return fail(PROG, describe_error(err, overrides, FLAG_KEYS))

    from guidance_service.mavlink.endpoint import open_endpoints
    from sil_vessel.clock import Pacer
    from sil_vessel.core import SilCore

    m = cfg.mavlink
    try:
        endpoints = open_endpoints(
            m.endpoints,
            m.system_id,
            m.component_id,
            key,
            m.signing_allow_unsigned,
            m.udp_receive_buffer_bytes,
        )
    except (OSError, ValueError) as exc:
        return fail(PROG, f"cannot open MAVLink endpoint: {exc}", 1)
    session = traffic = None
    stop = threading.Event()
    try:
        if cfg.zenoh.listen or cfg.zenoh.connect:
            from guidance_service.bus.session import ZenohOpenError
            from sil_vessel.traffic import TrafficModel, TrafficPublisher

            try:
                session = cfg.zenoh.open()
            except (ZenohOpenError, ValueError) as exc:
                return fail(PROG, str(exc), 1)
            model = TrafficModel.from_params(scenario.obstacles if scenario else (), cfg.traffic)
            traffic = TrafficPublisher(session, model, cfg.traffic.key_prefix, cfg.traffic.source)
        core = SilCore(cfg, scenario, n_links=len(endpoints))
        pacer = Pacer(core.dt_s, cfg.sim.speedup_factor)
        duration_steps = round(cfg.sim.duration_s * cfg.sim.plant_rate_hz)
        lockstep = None
        if cfg.sim.lockstep:
            if cfg.sim.lockstep_link >= len(endpoints):
                n = len(endpoints)
                return fail(PROG, f"sim.lockstep_link: no endpoint {cfg.sim.lockstep_link} ({n} given)")
            lockstep = Lockstep(cfg.sim.lockstep_link, cfg.sim.lockstep_timeout_s)

        def _stop(signum: int, frame: Any) -> None:
            stop.set()

        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
        if not args.quiet:
            _print_listening(endpoints, cfg.zenoh.listen if session is not None else ())
            links = ", ".join(
                f"{ep.url}" + (f" (rcvbuf {ep.rcvbuf_bytes} B)" if ep.kind == "udp" else "")
                for ep in endpoints
            )
            print(
                f"{PROG}: ready: sysid {m.system_id}, mavlink {links}; speedup {cfg.sim.speedup}; "
                f"plant {cfg.sim.plant_rate_hz} Hz; lockstep {'on' if lockstep else 'off'}; "
                f"signing {'on' if key else 'off'}; "
                f"scenario {scenario.name if scenario else 'none'}; vessel {core.profile.name}; "
                f"zenoh {'on' if session is not None else 'off'}",
                file=sys.stderr,
                flush=True,
            )
        from guidance_service.daemon.systemd import Notifier

        notifier = Notifier()  # systemd Type=notify: READY=1 now, WATCHDOG=1 from the loop
        notifier.ready()
        with contextlib.ExitStack() as files:
            traj = None
            if cfg.sim.trajectory_file:
                try:
                    traj = files.enter_context(open(cfg.sim.trajectory_file, "w", encoding="utf-8"))
                except OSError as exc:
                    return fail(PROG, f"sim.trajectory_file: {exc}", 1)
            barrier = None
            if cfg.sim.barrier_members:
                if session is None:
                    return fail(PROG, "sim.barrier_members: the fleet barrier needs Zenoh (zenoh.connect)")
                from sil_vessel.barrier import FleetBarrier

                barrier = FleetBarrier(
                    session, cfg.sim.barrier_id, cfg.sim.barrier_members, timeout_s=cfg.sim.barrier_timeout_s
                )
                files.callback(barrier.close)
            files.callback(notifier.stopping)
            stats = run_loop(
                core, endpoints, pacer, traffic, duration_steps, stop, lockstep, traj, barrier, notifier
            )
        if not args.quiet:
            c = core.counts()
            print(
                f"{PROG}: stopped at t = {stats.sim_time_s:.2f} s sim after {stats.wall_time_s:.2f} s wall "
                f"({stats.realtime_factor:.1f}x), max lag {stats.max_lag_steps:.2f} steps, "
                f"{stats.late_steps} late steps, in {stats.messages_in}, out {stats.messages_out}, "
                f"send errors {stats.send_errors}, internal errors {core.internal_errors}, "
                f"untrusted ignored {stats.untrusted_ignored}, "
                f"rejected {c}"
                + (
                    f"; lockstep answered {stats.lockstep_answered}, timeouts {stats.lockstep_timeouts}, "
                    f"waited {stats.lockstep_wait_s:.2f} s"
                    if lockstep is not None
                    else ""
                ),
                file=sys.stderr,
                flush=True,
            )
        return 0
    finally:
        if traffic is not None:
            traffic.close()
        if session is not None:
            try:
                session.close()
            except Exception as exc:  # closing a broken session must not mask the exit status
                logging.getLogger(__name__).debug("zenoh close failed: %s", exc)
        for ep in endpoints:
            ep.close()


def _print_listening(endpoints: Any, zenoh_listen: Any) -> None:
    """One readiness line per bound MAVLink server socket and Zenoh listen endpoint, with the
    port it bound (``listening mavlink=udpin:127.0.0.1:PORT``, ``listening zenoh=tcp/...:PORT``)."""
    from guidance_service.bound_ports import resolve_listen_endpoints

    ports = []
    for ep in endpoints:
        sock = ep.conn.listen if ep.kind == "tcpin" else ep.conn.port if ep.kind == "udp" else None
        if sock is None or (ep.kind == "udp" and not ep.conn.udp_server):
            continue
        host, port = sock.getsockname()[:2]
        ports.append(port)
        scheme = ep.url.split(":", 1)[0]
        print(f"{PROG}: listening mavlink={scheme}:{host}:{port}", file=sys.stderr, flush=True)
    for loc in resolve_listen_endpoints(tuple(zenoh_listen), ports):
        print(f"{PROG}: listening zenoh={loc}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
