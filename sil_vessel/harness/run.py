"""Software-in-the-loop runs: ``sil-vessel`` and ``guidance-service`` as separate processes.

One run (:func:`run_sil_scenario`) on loopback, router-less:

* ``guidance-service`` starts first, as a Zenoh **peer listening** on ``tcp/127.0.0.1:0``
  (multicast and gossip scouting off; it prints ``listening zenoh=tcp/127.0.0.1:<z>``, the
  port it bound), MAVLink ``udpout`` to the vessel, the scenario's target as its mission,
  ``mission.exit_when_complete``, a JSON run summary;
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

:func:`~sil_vessel.harness.procs.start_dashboard` starts a ``guidance-dashboard`` that listens
for Zenoh on another loopback port; a run whose daemon and vessel also connect to it is watched
live on its page.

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
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.mismatch import perturb
from guidance_service.params.profile import VesselProfile
from guidance_service.params.schema import to_mapping
from guidance_service.paths.bezier import BezierCurve
from guidance_service.paths.path import Path as BezierPath
from guidance_service.sim.closed_loop import StepRecord
from guidance_service.sim.scenario import Scenario, load_scenario
from guidance_service.sim.scenario_run import ScenarioRun, evaluate_records, guidance_params_for
from sil_vessel.harness.procs import START_TIMEOUT_S, ZENOH_LISTENING, Proc, executable, free_port
from sil_vessel.harness.recorder import Recorder, Sample

os.environ.setdefault("MAVLINK20", "1")

#: allowance for motion between the arrival and the last recorded sample (m)
REACHED_MARGIN_M = 0.15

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
    if scenario.vessel is not None:  # the scenario's vessel profile (sil-vessel reads it too)
        data["vessel"] = {"profile": scenario.vessel.profile}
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
    # the scenario's current/wind and plant mismatch, as sil-vessel applies them (same seed, same
    # factors); a sil-vessel config's own [environment] / [sim] plant_mismatch are not seen here
    env = scenario.environment if scenario.environment is not None and not scenario.environment.calm else None
    spec = scenario.plant
    mismatch = None
    if spec.mismatch > 0.0:
        profile = scenario.vessel.load() if scenario.vessel is not None else VesselProfile()
        mismatch = perturb(profile.model, spec.mismatch, spec.seed)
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
        environment=env,
        mismatch=mismatch,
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
    lockstep: bool = False,
) -> SilRun:
    """Run one scenario through ``sil-vessel`` + ``guidance-service`` (module docstring).

    ``daemon_overrides`` are dotted config keys for the daemon; ``sil_config`` is the text of a
    ``sil-vessel`` config file (its ``[autopilot]``, ``[traffic]``, ...); ``sil_extra_args`` more
    ``sil-vessel`` flags. With ``router`` (a Zenoh endpoint of a running router) both processes
    are Zenoh clients of it; without, the daemon listens as a peer and the vessel connects.
    ``progress`` receives one line about every ``progress_interval_s`` of simulated time.
    ``during(ctx)``, if given, is called once after the vessel starts (``ctx`` holds the
    processes, the recorder and the ports) - the tests use it to kill or restart things.
    ``lockstep`` runs the pair in lockstep (``docs/lockstep.md``): the same inputs give the same
    trajectory at any host load; ``speedup`` may then be ``inf`` (as fast as the pair can go).
    """
    from guidance_service import planners
    from guidance_service.daemon.config import to_toml

    planners.warm_up()  # fill numba's on-disk cache here, so the daemon starts without compiling
    scenario = load_scenario(scenario_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"{scenario.name}__{method}__{mode}"
    p_daemon, p_monitor = free_port(), free_port()  # MAVLink URLs cannot ask for port 0
    while p_monitor == p_daemon:
        p_monitor = free_port()
    summary_file = out / f"{tag}.summary.json"
    with contextlib.suppress(FileNotFoundError):
        summary_file.unlink()

    d_over = dict(daemon_overrides or {})
    if lockstep:
        d_over["clock.lockstep"] = True

    def config_text(zenoh_listen: str) -> tuple[Any, str]:
        c = daemon_config(
            scenario, method, mode,
            mavlink_url=f"udpout:127.0.0.1:{p_daemon}", zenoh_listen=zenoh_listen,
            summary_file=summary_file, router=router, overrides=d_over,
        )  # fmt: skip
        return c, to_toml(c)

    cfg, text = config_text("tcp/127.0.0.1:0")
    cfg_file = out / f"{tag}.daemon.toml"
    cfg_file.write_text(text, encoding="utf-8")
    if router:
        sil_config = '[zenoh]\nmode = "client"\n' + sil_config
    sil_cfg = out / f"{tag}.sil.toml"
    if sil_config:
        sil_cfg.write_text(sil_config, encoding="utf-8")
    limit = time_limit_s if time_limit_s is not None else default_time_limit_s(scenario, speedup)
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
        p_zenoh = 0
        if not router:
            m = daemon.wait_for(ZENOH_LISTENING, 1.0)
            if m is None:
                raise RuntimeError(f"guidance-service reported no Zenoh port:\n{daemon.text()[-2000:]}")
            p_zenoh = int(m.group(1).rsplit(":", 1)[1])
            # a restarted daemon (the tests' ``during``) listens on the port the vessel connects to
            cfg_file.write_text(config_text(m.group(1))[1], encoding="utf-8")
        sil_args = [
            *executable("sil-vessel"),
            "--mavlink", f"udpin:127.0.0.1:{p_daemon}", "--mavlink", f"udpin:127.0.0.1:{p_monitor}",
            "--scenario", str(scenario_path), "--speedup", speedup_arg(speedup),
            "--zenoh-connect", router or f"tcp/127.0.0.1:{p_zenoh}",
            "--duration", f"{scenario.duration_s * 1.5 + 30.0:g}", *sil_extra_args,
        ]  # fmt: skip
        traj_file = out / f"{tag}.trajectory.csv"
        if lockstep:
            sil_args += ["--lockstep", "--trajectory", str(traj_file)]
        if sil_config:
            sil_args += ["--config", str(sil_cfg)]
        sil = Proc("sil-vessel", sil_args, out / f"{tag}.sil.log")
        recorder = Recorder(f"udpout:127.0.0.1:{p_monitor}")
        recorder.start()
        if sil.wait_for(r"ready:", START_TIMEOUT_S) is None:
            raise RuntimeError(f"sil-vessel did not start:\n{sil.text()[-2000:]}")
        bound = {int(p) for p in re.findall(r"listening mavlink=udpin:127\.0\.0\.1:(\d+)", sil.text())}
        if not {p_daemon, p_monitor} <= bound:
            raise RuntimeError(f"sil-vessel did not bind {p_daemon} and {p_monitor}:\n{sil.text()[-2000:]}")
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
            if lockstep and sil.popen.poll() is not None:
                break  # in lockstep the vessel's --duration ends the run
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
    if lockstep:  # the vessel's own record: exact and on a fixed time grid
        try:
            samples = read_trajectory(out / f"{tag}.trajectory.csv")
        except (OSError, ValueError) as exc:
            error = error or f"no trajectory: {exc}"
    run = None
    try:
        run = scenario_run_from_samples(scenario, method, samples, summary, cfg.control.arrival_radius_m)
    except ValueError as exc:
        error = error or str(exc)
    beats = list(recorder.heartbeats) if recorder is not None else []
    return SilRun(scenario, method, mode, speedup, run, summary, d_status, s_status, time.monotonic() - t0,
                  out, samples, error, beats, daemon.rss_mb)  # fmt: skip


def read_trajectory(path: str | Path) -> list[Sample]:
    """The samples of a ``sil-vessel --trajectory`` CSV."""
    from guidance_service.models.cse1 import VesselState

    lines = Path(path).read_text(encoding="utf-8").splitlines()
    out = []
    for line in lines[1:]:
        t, n, e, psi, u, v, r = (float(x) for x in line.split(","))
        out.append(Sample(t, VesselState(n, e, psi, u, v, r)))
    return out


#: the slowest real-time factor a lockstep pair at ``--speedup max`` is given before the time limit
MIN_MAX_SPEED_FACTOR = 5.0


def speedup_arg(speedup: float) -> str:
    """``--speedup`` of a float (``inf`` -> ``max``)."""
    return "max" if math.isinf(speedup) else f"{speedup:g}"


def default_time_limit_s(scenario: Scenario, speedup: float) -> float:
    """Wall seconds allowed for a run: its simulated limit at ``speedup`` (at ``inf``: at
    :data:`MIN_MAX_SPEED_FACTOR`) plus 20 s of start-up."""
    factor = MIN_MAX_SPEED_FACTOR if math.isinf(speedup) else speedup
    return (scenario.duration_s * 1.5 + 30.0) / factor + 20.0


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
