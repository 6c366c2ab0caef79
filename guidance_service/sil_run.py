"""Software-in-the-loop runs: ``sil-vessel`` and ``guidance-service`` as separate processes.

One run (:func:`run_sil_scenario`) on free loopback ports, router-less:

* ``guidance-service`` starts first, as a Zenoh **peer listening** on ``tcp/127.0.0.1:<z>``
  (multicast and gossip scouting off), MAVLink ``udpout`` to the vessel, the scenario's target
  as its mission, ``mission.exit_when_complete``, a JSON run summary;
* when the daemon reports ``event=start``, ``sil-vessel`` starts with the scenario (its
  obstacles are the traffic, published on Zenoh by connecting as a peer to the daemon), two
  MAVLink ``udpin`` endpoints (the daemon's and a monitor's) and the speedup. Starting the vessel
  second means the scenario clock (t = 0 when the vessel starts) and the guidance start
  together, as in the in-process run;
* a :class:`Recorder` (a ground-station link in this process) records LOCAL_POSITION_NED and
  ATTITUDE at 10 Hz of simulated time (stamped with ``time_boot_ms``: simulated time) and the
  HEARTBEATs, and can upload missions;
* the run ends when the daemon exits (target reached) or at the time limit; then the vessel is
  stopped with SIGTERM.

:func:`start_dashboard` starts a ``guidance-dashboard`` that listens for Zenoh on another free
loopback port; a run whose daemon and vessel also connect to it is watched live on its page.

The outcome is judged from the **recorded trajectory** only, like the in-process runner: reached
(the daemon reported arrival and the last recorded position is within the arrival radius of the
target, plus a small margin for the motion during the last telemetry interval), collision and
minimum clearance against the scenario's obstacles at the recorded times (the traffic the SIL
publishes is exactly :meth:`~guidance_service.sim.scenario.Scenario.obstacles_at`), and the
COLREGs evaluation of :func:`~guidance_service.sim.scenario_run.evaluate_records`. The result is a
:class:`~guidance_service.sim.scenario_run.ScenarioRun`, so the reports of
:mod:`guidance_service.sim.report` (Table 7.5 markdown, JSON, CSV, plot) apply unchanged; its
``guidance`` holds the daemon's waypoints and Bézier path from the run summary (path length =
the planned path, as in the thesis).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from guidance_service.frames import ned_to_body, wrap_pi
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.params.schema import to_mapping
from guidance_service.paths.bezier import BezierCurve
from guidance_service.paths.path import Path as BezierPath
from guidance_service.sim.closed_loop import StepRecord
from guidance_service.sim.scenario import Scenario, load_scenario
from guidance_service.sim.scenario_run import ScenarioRun, evaluate_records, guidance_params_for

os.environ.setdefault("MAVLINK20", "1")

#: seconds of wall time allowed for a process to start (imports, sockets)
START_TIMEOUT_S = 30.0
#: the monitor's telemetry rate (simulated Hz)
RECORD_HZ = 10.0
#: allowance for motion between the arrival and the last recorded sample (m)
REACHED_MARGIN_M = 0.15
#: the dashboard's HTTP port when it is free (its own default)
DASHBOARD_PORT = 8080


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A free loopback port (UDP by default) chosen by the kernel."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def tcp_port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether a TCP server could listen on ``host:port`` now (nobody listens there).

    The probe binds with SO_REUSEADDR, as HTTP servers do, so the TIME_WAIT connections of a
    server that stopped a moment ago on that port do not count.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


#: console script -> module, for environments without the scripts installed
MODULES = {
    "sil-vessel": "sil_vessel.main",
    "guidance-service": "guidance_service.daemon.main",
    "guidance-dashboard": "guidance_service.dashboard.server",
}


def executable(name: str) -> list[str]:
    """The console script ``name`` of this environment, or ``python -m`` of its module."""
    candidate = Path(sys.executable).parent / name
    if candidate.exists():
        return [str(candidate)]
    return [sys.executable, "-m", MODULES[name]]


# --------------------------------------------------------------------------- processes


class Proc:
    """A child process whose stderr goes to a file; :meth:`wait_for` greps that file."""

    def __init__(self, name: str, argv: Sequence[str], log_path: Path, cwd: Path | None = None) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.popen = subprocess.Popen(
            self.argv, stdout=self._log, stderr=subprocess.STDOUT, cwd=cwd, start_new_session=True
        )
        self.rss_mb: float | None = None

    @property
    def pid(self) -> int:
        return self.popen.pid

    def text(self) -> str:
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match[str] | None:
        """The first match of ``pattern`` in the log, waiting up to ``timeout_s``; None if the
        process exits or the time runs out first."""
        rx = re.compile(pattern)
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            m = rx.search(self.text())
            if m is not None:
                return m
            if self.popen.poll() is not None:
                return rx.search(self.text())
            time.sleep(0.02)
        return None

    def peak_rss_mb(self) -> float | None:
        """The process's peak resident set size (``VmHWM`` of /proc), while it runs."""
        try:
            for line in Path(f"/proc/{self.popen.pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
        except (OSError, ValueError, IndexError):
            return None
        return None

    def signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.popen.pid, sig)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit status (the peak RSS seen
        last is kept in :attr:`rss_mb`)."""
        if self.popen.poll() is None:
            self.rss_mb = self.peak_rss_mb()
            self.signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(5.0)
        with contextlib.suppress(OSError):
            self._log.close()
        return self.popen.returncode


# --------------------------------------------------------------------------- dashboard


@dataclass(slots=True)
class Dashboard:
    """A running ``guidance-dashboard`` (:func:`start_dashboard`): its process, page and Zenoh endpoint."""

    proc: Proc
    url: str
    zenoh_endpoint: str

    def stop(self) -> int | None:
        """SIGTERM (SIGKILL after 5 s) to this process only; its exit status."""
        return self.proc.stop()


def start_dashboard(
    log_path: Path, http_port: int | None = None, timeout_s: float = START_TIMEOUT_S
) -> Dashboard:
    """Start ``guidance-dashboard`` on loopback, listening for Zenoh on a free port.

    The page is served on ``127.0.0.1:http_port``; ``None`` picks :data:`DASHBOARD_PORT` if it is
    free, else any free port (0 asks the dashboard to pick one). Pass
    ``daemon_overrides={"zenoh.connect": [d.zenoh_endpoint]}`` and ``sil_extra_args=
    ("--zenoh-connect", d.zenoh_endpoint)`` to :func:`run_sil_scenario`: the dashboard is then a
    direct neighbour of both processes and sees the daemon's telemetry and the vessel's tracks.
    ``RuntimeError`` (with the end of its log) when it does not report ``serving`` in time; the
    process is stopped then.
    """
    ports = [http_port] if http_port is not None else [DASHBOARD_PORT, 0]
    if http_port is None and not tcp_port_is_free(DASHBOARD_PORT):
        ports = [0]
    text = ""
    for port in ports:  # 8080 may be taken between the probe and the dashboard's bind: then any port
        endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        argv = [*executable("guidance-dashboard"), "--zenoh-listen", endpoint, "--http", f"127.0.0.1:{port}"]
        proc = Proc("guidance-dashboard", argv, log_path)
        try:
            m = proc.wait_for(r"serving (http://\S+/)", timeout_s)
        except BaseException:  # interrupted while it starts: stop it too
            proc.stop()
            raise
        if m is not None:
            return Dashboard(proc, m.group(1), endpoint)
        proc.stop()
        text = " ".join(proc.text().split())
    raise RuntimeError(f"guidance-dashboard did not start: {text[-500:]}")


# --------------------------------------------------------------------------- recorder


@dataclass(slots=True)
class Sample:
    """One recorded pose: simulated time and the state (BODY velocities from NED ones)."""

    t_s: float
    state: VesselState


class Recorder(threading.Thread):
    """A ground-station link to the vessel's monitor endpoint, recording in a thread.

    Requests LOCAL_POSITION_NED, ATTITUDE and HEARTBEAT at ``rate_hz`` (simulated) on its own
    link. Thread-safe accessors: :meth:`samples`, :attr:`heartbeats` (``(t_sim, custom_mode,
    armed, system_status)`` at the time of the latest pose), :attr:`texts`.
    """

    def __init__(
        self, url: str, rate_hz: float = RECORD_HZ, system_id: int = 255, component_id: int = 190
    ) -> None:
        super().__init__(daemon=True, name="sil-recorder")
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(
            url, source_system=system_id, source_component=component_id, dialect="ardupilotmega"
        )
        self.rate_hz = rate_hz
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._local: dict[int, tuple[float, float, float, float]] = {}
        self._att: dict[int, tuple[float, float]] = {}
        self.heartbeats: list[tuple[float, int, bool, int]] = []
        self.texts: list[tuple[float, str]] = []
        self.mission_current: tuple[int, int] | None = None
        self.last_time_s = 0.0
        self.last_wall = 0.0
        self.messages = 0
        self._inbox: list[Any] = []
        self._want_inbox = False
        self.error = ""

    # ---- thread -------------------------------------------------------------------------
    def run(self) -> None:
        mav = self.conn.mav
        next_hb = 0.0
        next_req = 0.0
        requests = 0
        try:
            while not self._halt.is_set():
                w = time.monotonic()
                if w >= next_hb:
                    mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS, invalid autopilot, active
                    next_hb = w + 0.25
                if w >= next_req and requests < 20:
                    for msg_id in (30, 32, 0):  # ATTITUDE, LOCAL_POSITION_NED, HEARTBEAT
                        mav.command_long_send(1, 1, 511, 0, msg_id, 1e6 / self.rate_hz, 0, 0, 0, 0, 0)
                    requests += 1
                    next_req = w + (1.0 if self.messages == 0 else 5.0)
                m = self.conn.recv_match(blocking=True, timeout=0.02)
                while m is not None:
                    self._on(m, time.monotonic())
                    m = self.conn.recv_match(blocking=False)
        except Exception as exc:  # never kill the test process from a thread
            self.error = f"{type(exc).__name__}: {exc}"

    def _on(self, m: Any, wall: float) -> None:
        t = m.get_type()
        if m.get_srcSystem() != 1:
            return
        self.messages += 1
        with self._lock:
            if self._want_inbox and (t.startswith("MISSION") or t == "COMMAND_ACK"):
                self._inbox.append(m)
            if t == "LOCAL_POSITION_NED":
                ts = m.time_boot_ms / 1000.0
                self._local[m.time_boot_ms] = (m.x, m.y, m.vx, m.vy)
                self.last_time_s, self.last_wall = ts, wall
            elif t == "ATTITUDE":
                self._att[m.time_boot_ms] = (m.yaw, m.yawspeed)
            elif t == "HEARTBEAT":
                self.heartbeats.append(
                    (self.last_time_s, int(m.custom_mode), bool(m.base_mode & 128), int(m.system_status))
                )
            elif t == "STATUSTEXT":
                self.texts.append((self.last_time_s, str(m.text)))
            elif t == "MISSION_CURRENT":
                self.mission_current = (int(m.seq), int(getattr(m, "total", 0)))

    def stop(self) -> None:
        self._halt.set()
        if self.is_alive():
            self.join(2.0)
        with contextlib.suppress(OSError):
            self.conn.close()

    # ---- data ---------------------------------------------------------------------------
    def samples(self) -> list[Sample]:
        """Poses at the times where both LOCAL_POSITION_NED and ATTITUDE were recorded (ATTITUDE
        up to 0.1 s older is extrapolated with its yaw rate), in time order."""
        with self._lock:
            local = dict(self._local)
            att = dict(self._att)
        att_times = sorted(att)
        out: list[Sample] = []
        j = 0
        for tb in sorted(local):
            while j + 1 < len(att_times) and att_times[j + 1] <= tb:
                j += 1
            if not att_times or att_times[j] > tb or tb - att_times[j] > 100:
                continue
            yaw, r = att[att_times[j]]
            heading = wrap_pi(yaw + r * (tb - att_times[j]) / 1000.0)
            x, y, vx, vy = local[tb]
            u, v = ned_to_body(vx, vy, heading)
            out.append(Sample(tb / 1000.0, VesselState(x, y, heading, u, v, r)))
        return out

    # ---- ground-station actions -----------------------------------------------------------
    def upload_mission(
        self,
        points_ned: Sequence[tuple[float, float]],
        timeout_s: float = 10.0,
        origin: tuple[float, float, float] | None = None,
    ) -> bool:
        """Upload NAV_WAYPOINTs as a ground station does (item 0: a home placeholder); True when
        the vessel acknowledged it. Without ``origin`` the items are MAV_FRAME_LOCAL_NED; with
        the geodetic ``origin`` (lat, lon, alt) of the vessel's local frame they are
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT at the points' latitude/longitude (what QGroundControl
        and Mission Planner upload)."""
        if origin is not None:
            from guidance_service.wire.geo import GeodeticOrigin, ned_to_geodetic

            o = GeodeticOrigin(*origin)
            points = [ned_to_geodetic(o, n, e) for n, e in points_ned]
        else:
            points = list(points_ned)
        items = [(0.0, 0.0), *points]
        mav = self.conn.mav
        with self._lock:
            self._inbox.clear()
            self._want_inbox = True
        try:
            mav.mission_count_send(1, 1, len(items), 0)
            t_end = time.monotonic() + timeout_s
            while time.monotonic() < t_end:
                with self._lock:
                    box, self._inbox = self._inbox, []
                for m in box:
                    t = m.get_type()
                    if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                        seq = int(m.seq)
                        a, b = items[seq]
                        if seq == 0:
                            frame, x, y = 0, round(63.44 * 1e7), round(10.40 * 1e7)
                        elif origin is not None:
                            frame, x, y = 6, round(a * 1e7), round(b * 1e7)
                        else:
                            frame, x, y = 1, round(a * 1e4), round(b * 1e4)
                        mav.mission_item_int_send(1, 1, seq, frame, 16, 0, 1, 0, 0, 0, 0, x, y, 0.0, 0)
                    elif t == "MISSION_ACK":
                        return int(m.type) == 0
                time.sleep(0.005)
            return False
        finally:
            with self._lock:
                self._want_inbox = False


# --------------------------------------------------------------------------- configuration


def daemon_config(
    scenario: Scenario,
    method: str,
    mode: str,
    *,
    mavlink_url: str,
    zenoh_listen: str,
    summary_file: Path,
    vessel_id: str = "cse1",
    router: str | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Any:
    """The daemon's configuration for a scenario: its workspace, start/target, path speed and
    planner overrides (as the in-process runner uses them), plus the run's links. With a
    ``router`` endpoint the daemon is a Zenoh client of it instead of a listening peer."""
    from guidance_service.daemon.config import config_from_mapping, merge_overrides, resolve

    gp = guidance_params_for(scenario, method)
    data: dict[str, Any] = {
        "vessel_id": vessel_id,
        "mavlink": {"url": mavlink_url},
        "control": {"setpoint_mode": mode},
        "guidance": to_mapping(gp),
        "workspace": to_mapping(scenario.workspace),
        "mission": {
            "source": "config",
            "waypoints_m": [list(scenario.own.target_m)],
            "exit_when_complete": True,
        },
        "zenoh": {"mode": "client", "connect": [router]}
        if router
        else {"mode": "peer", "listen": [zenoh_listen]},
        "tracks": {"time_base": "simulation"},
        "logging": {"summary_file": str(summary_file), "progress_interval_s": 20.0},
    }
    return resolve(config_from_mapping(merge_overrides(data, dict(overrides or {}))))


# --------------------------------------------------------------------------- one run


@dataclass(slots=True)
class SilRun:
    """Outcome of one SIL run (see the module docstring)."""

    scenario: Scenario
    method: str
    mode: str
    speedup: float
    run: ScenarioRun | None
    summary: dict[str, Any]
    daemon_status: int | None
    sil_status: int | None
    wall_s: float
    out_dir: Path
    samples: list[Sample] = field(default_factory=list)
    error: str = ""
    heartbeats: list[tuple[float, int, bool, int]] = field(default_factory=list)
    """The vessel's HEARTBEATs on the monitor link: (simulated time, custom_mode, armed, status)."""
    daemon_rss_mb: float | None = None
    """The daemon's peak RSS as last seen while it ran."""

    @property
    def ok(self) -> bool:
        """Reached, no collision, COLREGs compliant."""
        r = self.run
        return r is not None and r.reached and not r.collision and r.evaluation.compliant


def scenario_run_from_samples(
    scenario: Scenario,
    method: str,
    samples: Sequence[Sample],
    summary: Mapping[str, Any],
    arrival_radius_m: float,
) -> ScenarioRun:
    """A :class:`ScenarioRun` judged from a recorded trajectory (module docstring)."""
    ts: list[float] = []
    recs: list[StepRecord] = []
    for s in samples:
        if ts and s.t_s <= ts[-1]:
            continue
        ts.append(s.t_s)
        st = s.state
        recs.append(
            StepRecord(
                s.t_s,
                st,
                0.0,
                st.north_m,
                st.east_m,
                st.heading_rad,
                (0.0, 0.0, 0.0),
                (0.0, 0.0, 0.0),
                0.0,
                0.0,
                0.0,
                0.0,
                False,
                "sil",
                False,
            )
        )
    if len(recs) < 2:
        raise ValueError(f"{scenario.name}: fewer than two recorded samples")
    n = np.array([r.state.north_m for r in recs])
    e = np.array([r.state.east_m for r in recs])
    obstacles0 = scenario.obstacles_at(0.0)
    on = np.array([[o.north_m + o.velocity_north_mps * t for o in obstacles0] for t in ts]).reshape(
        len(ts), -1
    )
    oe = np.array([[o.east_m + o.velocity_east_mps * t for o in obstacles0] for t in ts]).reshape(len(ts), -1)
    radii = np.array([o.radius_m for o in obstacles0])
    if obstacles0:
        clear = np.hypot(n[:, None] - on, e[:, None] - oe) - radii[None, :]
        min_clear = float(clear.min())
        collision = bool(min_clear < 0.0)
    else:
        min_clear, collision = math.inf, False
    evaluation = evaluate_records(scenario, recs, arrival_radius_m + REACHED_MARGIN_M)
    tn, te = scenario.own.target_m
    final = math.hypot(n[-1] - tn, e[-1] - te)
    reached = bool(summary.get("arrived")) and final <= arrival_radius_m + REACHED_MARGIN_M
    segs = summary.get("segments") or []
    path = BezierPath(tuple(BezierCurve(tuple(tuple(p) for p in seg)) for seg in segs)) if segs else None
    wps = tuple(tuple(w) for w in summary.get("waypoints") or [scenario.own.start_m])
    guidance = GuidanceState(
        target=(tn, te),
        waypoints=wps,  # type: ignore[arg-type]
        path=path,
        final_planned=bool(summary.get("arrived")),
        planner_steps=int(summary.get("planner_steps", 0)),
        qp_fallbacks=int(summary.get("qp_fallbacks", 0)),
        stuck_fallbacks=int(summary.get("stuck_fallbacks", 0)),
    )
    travelled = float(np.sum(np.hypot(np.diff(n), np.diff(e))))
    mean_us = float(summary.get("planner_step_mean_us", 0.0))
    return ScenarioRun(
        scenario=scenario,
        method=method,
        records=tuple(recs),
        obstacle_north_m=on,
        obstacle_east_m=oe,
        guidance=guidance,
        reached=reached,
        collision=collision,
        time_s=float(summary.get("arrived_t_s") or ts[-1]),
        min_clearance_m=min_clear,
        travelled_m=travelled,
        evaluation=evaluation,
        planner_step_us=(mean_us,) if mean_us else (),
    )


def run_sil_scenario(
    scenario_path: str | Path,
    method: str = "sf",
    mode: str = "position",
    *,
    speedup: float = 20.0,
    out_dir: str | Path = "out/sil",
    daemon_overrides: Mapping[str, Any] | None = None,
    sil_config: str = "",
    progress: Callable[[str], None] | None = None,
    progress_interval_s: float = 10.0,
    time_limit_s: float | None = None,
    during: Callable[[dict[str, Any]], None] | None = None,
    router: str | None = None,
    sil_extra_args: Sequence[str] = (),
) -> SilRun:
    """Run one scenario through ``sil-vessel`` + ``guidance-service`` (module docstring).

    ``daemon_overrides`` are dotted config keys for the daemon; ``sil_config`` is the text of a
    ``sil-vessel`` config file (its ``[autopilot]``, ``[traffic]``, ...); ``sil_extra_args`` more
    ``sil-vessel`` flags. With ``router`` (a Zenoh endpoint of a running router) both processes
    are Zenoh clients of it; without, the daemon listens as a peer and the vessel connects.
    ``progress`` receives one line about every ``progress_interval_s`` of simulated time.
    ``during(ctx)``, if given, is called once after the vessel starts (``ctx`` holds the
    processes, the recorder and the ports) - the tests use it to kill or restart things.
    """
    from guidance_service import planners
    from guidance_service.daemon.config import to_toml

    planners.warm_up()  # fill numba's on-disk cache here, so the daemon starts without compiling
    scenario = load_scenario(scenario_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"{scenario.name}__{method}__{mode}"
    p_daemon, p_monitor, p_zenoh = free_port(), free_port(), free_port(socket.SOCK_STREAM)
    while p_monitor == p_daemon:
        p_monitor = free_port()
    summary_file = out / f"{tag}.summary.json"
    with contextlib.suppress(FileNotFoundError):
        summary_file.unlink()
    cfg = daemon_config(
        scenario, method, mode,
        mavlink_url=f"udpout:127.0.0.1:{p_daemon}", zenoh_listen=f"tcp/127.0.0.1:{p_zenoh}",
        summary_file=summary_file, router=router, overrides=daemon_overrides,
    )  # fmt: skip
    cfg_file = out / f"{tag}.daemon.toml"
    cfg_file.write_text(to_toml(cfg), encoding="utf-8")
    sil_args = [
        *executable("sil-vessel"),
        "--mavlink", f"udpin:127.0.0.1:{p_daemon}", "--mavlink", f"udpin:127.0.0.1:{p_monitor}",
        "--scenario", str(scenario_path), "--speedup", f"{speedup:g}",
        "--zenoh-connect", router or f"tcp/127.0.0.1:{p_zenoh}",
        "--duration", f"{scenario.duration_s * 1.5 + 30.0:g}", *sil_extra_args,
    ]  # fmt: skip
    if router:
        sil_config = '[zenoh]\nmode = "client"\n' + sil_config
    if sil_config:
        sil_cfg = out / f"{tag}.sil.toml"
        sil_cfg.write_text(sil_config, encoding="utf-8")
        sil_args += ["--config", str(sil_cfg)]
    limit = time_limit_s if time_limit_s is not None else (scenario.duration_s * 1.5 + 30.0) / speedup + 20.0
    t0 = time.monotonic()
    daemon = Proc(
        "guidance-service",
        [*executable("guidance-service"), "--config", str(cfg_file)],
        out / f"{tag}.daemon.log",
    )
    sil: Proc | None = None
    recorder: Recorder | None = None
    error = ""
    d_status: int | None = None
    s_status: int | None = None
    try:
        if daemon.wait_for(r"event=start ", START_TIMEOUT_S) is None:
            raise RuntimeError(f"guidance-service did not start:\n{daemon.text()[-2000:]}")
        sil = Proc("sil-vessel", sil_args, out / f"{tag}.sil.log")
        recorder = Recorder(f"udpout:127.0.0.1:{p_monitor}")
        recorder.start()
        if sil.wait_for(r"ready:", START_TIMEOUT_S) is None:
            raise RuntimeError(f"sil-vessel did not start:\n{sil.text()[-2000:]}")
        ctx = {
            "daemon": daemon, "sil": sil, "recorder": recorder, "cfg_file": cfg_file, "sil_args": sil_args,
            "ports": {"daemon": p_daemon, "monitor": p_monitor, "zenoh": p_zenoh}, "out": out, "tag": tag,
        }  # fmt: skip
        if during is not None:
            during(ctx)
            daemon = ctx["daemon"]
            sil = ctx["sil"]
        next_progress = 0.0
        while time.monotonic() - t0 < limit:
            if daemon.popen.poll() is not None:
                break
            daemon.rss_mb = daemon.peak_rss_mb() or daemon.rss_mb
            if progress is not None and recorder.last_time_s >= next_progress:
                smp = recorder.samples()
                if smp:
                    progress(_progress_line(scenario, smp[-1]))
                next_progress = recorder.last_time_s + progress_interval_s
            time.sleep(0.05)
        else:
            error = f"time limit of {limit:.0f} s (wall) reached"
    except RuntimeError as exc:
        error = str(exc)
    finally:
        d_status = daemon.stop()
        if sil is not None:
            s_status = sil.stop()
        if recorder is not None:
            recorder.stop()
    summary: dict[str, Any] = {}
    try:
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        error = error or f"no run summary: {exc}"
    samples = recorder.samples() if recorder is not None else []
    run = None
    try:
        run = scenario_run_from_samples(scenario, method, samples, summary, cfg.control.arrival_radius_m)
    except ValueError as exc:
        error = error or str(exc)
    beats = list(recorder.heartbeats) if recorder is not None else []
    return SilRun(scenario, method, mode, speedup, run, summary, d_status, s_status, time.monotonic() - t0,
                  out, samples, error, beats, daemon.rss_mb)  # fmt: skip


def _progress_line(scenario: Scenario, s: Sample) -> str:
    st = s.state
    obs = scenario.obstacles_at(s.t_s)
    near = min(
        ((math.hypot(st.north_m - o.north_m, st.east_m - o.east_m) - o.radius_m, o.id) for o in obs),
        default=None,
    )
    tn, te = scenario.own.target_m
    speed = math.hypot(st.surge_mps, st.sway_mps)
    text = (
        f"t = {s.t_s:6.1f} s  at ({st.north_m:6.2f}, {st.east_m:6.2f}) m"
        f"  heading {math.degrees(st.heading_rad) % 360:5.1f} deg  {speed:4.2f} m/s"
        f"  to target {math.hypot(st.north_m - tn, st.east_m - te):5.2f} m"
    )
    if near is not None:
        text += f"  clearance to {near[1]} {near[0]:5.2f} m"
    return text
