"""``sil-fleet``: several seaguide vessels, each a ``sil-vessel`` + ``guidance-service`` pair, meeting.

::

    sil-fleet --scenario FILE --out DIR [--speedup N|max] [--lockstep] [--dashboard]
              [--method nf|sf] [--mode position|thrust] [--require-compliant]

One Zenoh router (:mod:`sil_vessel.harness.hub`, the embedded router mode, on loopback) and, per
vessel of the fleet scenario, one ``guidance-service`` (its vessel id, its mission, MAVLink
``udpout`` to its own vessel) and one ``sil-vessel`` (its start pose; the first vessel's also
publishes the scenario's ordinary traffic), every process a Zenoh client of the router. The
vessels' simulated clocks are kept within 0.1 s of each other by the fleet barrier
(:mod:`sil_vessel.barrier`); with ``--lockstep`` each pair also runs in lockstep
(``docs/lockstep.md``). Each daemon publishes its vessel as a Track and sees the others' as
tracks (its own is never an obstacle). The run ends when every daemon has reported ``arrived``
or at the scenario's ``duration_s`` (simulated), or at the wall-clock limit.

The fleet scenario is the scenario TOML (:mod:`guidance_service.sim.scenario`) with several
``[[vessels]]`` (``id`` and the ``[own]`` keys: ``start_m``, ``heading_deg``, ``target_m``,
``speed_mps``) instead of ``[own]``::

    [[vessels]]
    id = "alpha"
    start_m = [8.0, 0.0]
    heading_deg = 180.0
    target_m = [-8.0, 0.0]
    speed_mps = 0.2

Written to ``--out``: ``report.json`` (one object per vessel: ``vessel_id``, ``reached``,
``collision``, ``min_distance_m``, ``compliant`` and the evaluator's per-target results, the
other seaguide vessels among the targets), ``report.md``, per vessel ``<id>.csv`` (its true
state every 0.1 s), ``<id>.png`` and the logs of every process. Exit status 0 when every vessel
reached its target without collision (``--require-compliant``: and every evaluation is
compliant), 1 otherwise, 2 for bad arguments or a bad scenario. Design notes: ``docs/fleet.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from guidance_service.identifiers import check_chunk
from guidance_service.params.load import read_toml
from guidance_service.params.schema import ParamError
from guidance_service.sim.scenario import Scenario, scenario_from_mapping
from sil_vessel.harness.procs import START_TIMEOUT_S, Proc, executable, free_port
from sil_vessel.harness.recorder import Sample
from sil_vessel.harness.run import REACHED_MARGIN_M, daemon_config, read_trajectory, speedup_arg

os.environ.setdefault("MAVLINK20", "1")

PROG = "sil-fleet"
#: the slowest real-time factor assumed for the wall-clock limit at ``--speedup max``
MIN_MAX_SPEED_FACTOR = 3.0

# --------------------------------------------------------------------------- the scenario


@dataclass(frozen=True, slots=True)
class FleetVessel:
    """One seaguide vessel: its id and its own scenario (own = this vessel, the ordinary traffic)."""

    id: str
    scenario: Scenario


@dataclass(frozen=True, slots=True)
class Fleet:
    """A validated fleet scenario (module docstring)."""

    name: str
    duration_s: float
    vessels: tuple[FleetVessel, ...]
    description: str = ""
    source: str = ""

    @property
    def traffic(self) -> Scenario:
        """The ordinary traffic (every vessel's scenario holds the same)."""
        return self.vessels[0].scenario


def fleet_from_mapping(data: Mapping[str, Any], source: str = "") -> Fleet:
    """Validate a parsed fleet scenario: at least two ``[[vessels]]`` with unique ids, no ``[own]``;
    the rest as :func:`~guidance_service.sim.scenario.scenario_from_mapping` checks it (errors
    name the key, ``vessels[i].start_m``)."""
    raw = data.get("vessels")
    if "own" in data:
        raise ParamError("own", "a fleet scenario has [[vessels]] instead of [own]")
    if not isinstance(raw, list) or len(raw) < 2:
        raise ParamError("vessels", "expected at least two [[vessels]] tables")
    base = {k: v for k, v in data.items() if k != "vessels"}
    name = str(base.get("name", Path(source).stem if source else "fleet"))
    vessels = []
    for i, v in enumerate(raw):
        key = f"vessels[{i}]"
        if not isinstance(v, Mapping):
            raise ParamError(key, "expected a table")
        vid = v.get("id")
        try:
            check_chunk(vid, "vessel id")  # type: ignore[arg-type]
        except (ValueError, TypeError) as exc:
            raise ParamError(f"{key}.id", str(exc)) from None
        own = {k: x for k, x in v.items() if k != "id"}
        try:
            sc = scenario_from_mapping({**base, "own": own, "name": f"{name}-{vid}"}, source)
        except ParamError as err:
            k = err.key.replace("own.", f"{key}.", 1) if err.key.startswith("own") else err.key
            raise ParamError(k, str(err).split(": ", 1)[-1]) from None
        vessels.append(FleetVessel(str(vid), sc))
    ids = [v.id for v in vessels]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ParamError("vessels", f"duplicate vessel id(s): {', '.join(dup)}")
    clash = sorted(set(ids) & {o.id for o in vessels[0].scenario.obstacles})
    if clash:
        raise ParamError("vessels", f"vessel id(s) also used by obstacles: {', '.join(clash)}")
    sc0 = vessels[0].scenario
    return Fleet(name, sc0.duration_s, tuple(vessels), sc0.description, source)


def load_fleet(path: str | Path) -> Fleet:
    """Read and validate a fleet scenario TOML file."""
    return fleet_from_mapping(read_toml(path), str(path))


def _toml_value(x: Any) -> str:
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, list | tuple):
        return "[" + ", ".join(_toml_value(y) for y in x) + "]"
    return repr(float(x)) if isinstance(x, float) else str(x)


def vessel_scenario_toml(sc: Scenario, with_traffic: bool) -> str:
    """The ordinary scenario TOML of one vessel for its ``sil-vessel`` (start pose; the traffic
    only for the vessel that publishes it)."""
    w, o = sc.workspace, sc.own
    lines = [
        f"name = {_toml_value(sc.name)}",
        f"duration_s = {sc.duration_s!r}",
        "[workspace]",
        f"size_m = {_toml_value(list(w.size_m))}",
        f"cells = {_toml_value(list(w.cells))}",
        "[own]",
        f"start_m = {_toml_value(list(o.start_m))}",
        f"heading_deg = {o.heading_deg!r}",
        f"target_m = {_toml_value(list(o.target_m))}",
        f"speed_mps = {o.speed_mps!r}",
    ]
    for ob in sc.obstacles if with_traffic else ():
        lines += [
            "[[obstacles]]",
            f"id = {_toml_value(ob.id)}",
            f"position_m = {_toml_value(list(ob.position_m))}",
            f"velocity_mps = {_toml_value(list(ob.velocity_mps))}",
            f"radius_m = {ob.radius_m!r}",
        ]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- judging


@dataclass(slots=True)
class VesselResult:
    """One vessel's outcome (``report.json`` holds :meth:`as_dict`)."""

    vessel_id: str
    reached: bool
    collision: bool
    min_distance_m: float
    compliant: bool
    arrived_t_s: float | None
    evaluation: Any
    samples: list[Sample] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        ev = self.evaluation

        def checks(cs: Sequence[Any]) -> list[dict[str, Any]]:
            return [
                {"name": c.name, "passed": bool(c.passed), "value": _f(c.value), "threshold": _f(c.threshold),
                 "note": c.note}
                for c in cs
            ]  # fmt: skip

        return {
            "vessel_id": self.vessel_id,
            "reached": self.reached,
            "collision": self.collision,
            "min_distance_m": _f(self.min_distance_m),
            "compliant": self.compliant,
            "arrived_t_s": self.arrived_t_s,
            "targets": [
                {
                    "id": t.id, "situation": t.situation, "role": t.role, "onset_t_s": _f(t.onset_t_s),
                    "cpa_t_s": _f(t.cpa_t_s), "min_distance_m": _f(t.min_distance_m), "passed": t.passed,
                    "failed": [c.name for c in t.failures], "checks": checks(t.checks),
                }
                for t in ev.targets
            ],
            "run_checks": checks(ev.run_checks),
        }  # fmt: skip


def _f(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 4)


def _arrays(samples: Sequence[Sample], n: int) -> tuple[np.ndarray, ...]:
    s = samples[:n]
    t = np.array([x.t_s for x in s])
    north = np.array([x.state.north_m for x in s])
    east = np.array([x.state.east_m for x in s])
    psi = np.array([x.state.heading_rad for x in s])
    u = np.array([x.state.surge_mps for x in s])
    v = np.array([x.state.sway_mps for x in s])
    return t, north, east, psi, np.cos(psi) * u - np.sin(psi) * v, np.sin(psi) * u + np.cos(psi) * v


def judge(
    fleet: Fleet,
    trajectories: Mapping[str, Sequence[Sample]],
    arrived: Mapping[str, float | None],
    arrival_radius_m: float,
    vessel_radius_m: float,
) -> list[VesselResult]:
    """Each vessel judged on the common time span of all trajectories: the ordinary traffic at
    constant velocity and the other seaguide vessels as recorded are its targets (keep-out radius
    ``vessel_radius_m``); the COLREGs evaluation of :mod:`guidance_service.evaluation` as is."""
    from guidance_service.evaluation.evaluate import evaluate
    from guidance_service.evaluation.tracks import Mission, OwnTrajectory, TargetTrajectory
    from guidance_service.sim.scenario_run import evaluation_params_for

    n = min(len(trajectories[v.id]) for v in fleet.vessels)
    if n < 2:
        raise ValueError("fewer than two common trajectory samples")
    arr = {v.id: _arrays(trajectories[v.id], n) for v in fleet.vessels}
    out = []
    for v in fleet.vessels:
        sc = v.scenario
        t, north, east, psi, vn, ve = arr[v.id]
        own = OwnTrajectory(t, north, east, psi, vn, ve)
        targets = [
            TargetTrajectory.constant_velocity(
                o.id, t, o.position_m[0], o.position_m[1], o.velocity_mps[0], o.velocity_mps[1], o.radius_m
            )
            for o in sc.obstacles
        ]
        for w in fleet.vessels:
            if w.id != v.id:
                _, n2, e2, _, vn2, ve2 = arr[w.id]
                targets.append(TargetTrajectory(w.id, t, n2, e2, vn2, ve2, vessel_radius_m))
        radius = arrival_radius_m + REACHED_MARGIN_M
        mission = Mission(sc.own.start_m, sc.own.target_m, sc.own.speed_mps, radius)
        ev = evaluate(own, targets, mission, evaluation_params_for(sc))
        dist = [np.hypot(north - tg.north_m, east - tg.east_m) for tg in targets]
        min_d = float(min(d.min() for d in dist)) if dist else math.inf
        collision = any(bool((d < tg.radius_m).any()) for d, tg in zip(dist, targets, strict=True))
        final = trajectories[v.id][-1].state
        tn, te = sc.own.target_m
        off_m = math.hypot(final.north_m - tn, final.east_m - te)
        reached = arrived.get(v.id) is not None and off_m <= radius
        out.append(
            VesselResult(v.id, reached, collision, min_d, ev.compliant, arrived.get(v.id), ev,
                         list(trajectories[v.id]))
        )  # fmt: skip
    return out


def markdown(fleet: Fleet, results: Sequence[VesselResult], header: str = "") -> str:
    """``report.md``: one row per vessel, then its per-target results and failing checks."""
    lines = [f"# Fleet run: {fleet.name}", ""]
    if header:
        lines += [header, ""]
    lines += [
        "| vessel | reached | collision | min distance [m] | arrived [s] | COLREGs compliant |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        arr = "-" if r.arrived_t_s is None else f"{r.arrived_t_s:.1f}"
        lines.append(
            f"| {r.vessel_id} | {'yes' if r.reached else 'no'} | {'YES' if r.collision else 'no'} "
            f"| {r.min_distance_m:.2f} | {arr} | {'yes' if r.compliant else 'no'} |"
        )
    for r in results:
        lines += ["", f"## {r.vessel_id}", ""]
        lines += ["| target | situation | role | min distance [m] | failed checks |", "|---|---|---|---|---|"]
        for t in r.evaluation.targets:
            failed = ", ".join(f"{c.name} ({c.note or f'{c.value:.3g} vs {c.threshold:.3g}'})"
                               for c in t.failures)  # fmt: skip
            lines.append(f"| {t.id} | {t.situation} | {t.role} | {t.min_distance_m:.2f} | {failed or '-'} |")
        bad = [c for c in r.evaluation.run_checks if not c.passed]
        if bad:
            lines.append("")
            lines.append("Run checks failed: " + ", ".join(f"{c.name} ({c.note})" for c in bad))
    return "\n".join(lines) + "\n"


def write_csv(path: Path, samples: Sequence[Sample]) -> None:
    with path.open("w", encoding="utf-8") as f:
        f.write("t_s,north_m,east_m,heading_rad,surge_mps,sway_mps,yaw_rate_rps\n")
        for s in samples:
            x = s.state
            f.write(
                f"{s.t_s!r},{x.north_m!r},{x.east_m!r},{x.heading_rad!r},{x.surge_mps!r},"
                f"{x.sway_mps!r},{x.yaw_rate_rps!r}\n"
            )


def plot_vessel(path: Path, fleet: Fleet, results: Sequence[VesselResult], vessel_id: str) -> None:
    """The fleet's tracks in the NED plane (east right, north up), ``vessel_id`` drawn bold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    t_end = min(r.samples[-1].t_s for r in results)
    for r in results:
        e = [s.state.east_m for s in r.samples]
        n = [s.state.north_m for s in r.samples]
        own = r.vessel_id == vessel_id
        ax.plot(e, n, lw=2.5 if own else 1.0, label=r.vessel_id + (" (own)" if own else ""))
        sc = next(v.scenario for v in fleet.vessels if v.id == r.vessel_id)
        ax.plot(sc.own.target_m[1], sc.own.target_m[0], "x", color=ax.lines[-1].get_color())
    for o in fleet.traffic.obstacles:
        n0, e0 = o.position_m
        vn, ve = o.velocity_mps
        ax.plot([e0, e0 + ve * t_end], [n0, n0 + vn * t_end], "k--", lw=0.8)
        ax.text(e0, n0, o.id, fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(f"{fleet.name}: {vessel_id}")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- the run


@dataclass(slots=True)
class FleetRun:
    """What :func:`run_fleet` did."""

    fleet: Fleet
    results: list[VesselResult]
    out_dir: Path
    wall_s: float
    error: str = ""
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    dashboard_url: str = ""

    @property
    def ok(self) -> bool:
        """Every vessel reached, no collision (and a result for every vessel)."""
        return (
            not self.error
            and len(self.results) == len(self.fleet.vessels)
            and all(r.reached and not r.collision for r in self.results)
        )

    @property
    def compliant(self) -> bool:
        return self.ok and all(r.compliant for r in self.results)


def run_fleet(
    scenario_path: str | Path,
    out_dir: str | Path,
    *,
    method: str = "sf",
    mode: str = "position",
    speedup: float = math.inf,
    lockstep: bool = True,
    dashboard: bool = False,
    progress: Callable[[str], None] | None = None,
    time_limit_s: float | None = None,
    daemon_overrides: Mapping[str, Any] | None = None,
) -> FleetRun:
    """Run a fleet scenario (module docstring); the reports are written to ``out_dir``."""
    from guidance_service import planners
    from guidance_service.daemon.config import to_toml

    fleet = load_fleet(scenario_path)
    planners.warm_up()  # numba's on-disk cache filled once, before the daemons start
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    factor = MIN_MAX_SPEED_FACTOR if math.isinf(speedup) else speedup
    limit = time_limit_s if time_limit_s is not None else fleet.duration_s / factor + 60.0
    t0 = time.monotonic()
    procs: list[Proc] = []
    daemons: dict[str, Proc] = {}
    sils: dict[str, Proc] = {}
    error = ""
    dash_url = ""
    cfg: Any = None
    n = len(fleet.vessels)
    try:
        hub = Proc("zenoh-router", [sys.executable, "-m", "sil_vessel.harness.hub", "--listen",
                                    "tcp/127.0.0.1:0"], out / "router.log")  # fmt: skip
        procs.append(hub)
        m = hub.wait_for(r"READY (tcp/[0-9.]+:\d+)", START_TIMEOUT_S)
        if m is None:
            raise RuntimeError(f"the Zenoh router did not start:\n{hub.text()[-2000:]}")
        router = m.group(1)
        if dashboard:
            argv = [*executable("guidance-dashboard"), "--zenoh-mode", "client", "--zenoh-connect", router,
                    "--http", "127.0.0.1:0"]  # fmt: skip
            dash = Proc("guidance-dashboard", argv, out / "dashboard.log")
            procs.append(dash)
            dm = dash.wait_for(r"serving (http://\S+/)", START_TIMEOUT_S)
            if dm is None:
                raise RuntimeError(f"the dashboard did not start:\n{dash.text()[-2000:]}")
            dash_url = dm.group(1)
            if progress is not None:
                progress(f"dashboard: {dash_url}")
        ports: dict[str, int] = {}
        for v in fleet.vessels:
            p = free_port()
            while p in ports.values():
                p = free_port()
            ports[v.id] = p
            over: dict[str, Any] = {
                "mission.exit_when_complete": False,
                "mission.settle_s": 0.3,
                "clock.lockstep": lockstep,
                "logging.level": "info",
                # lockstep: each vessel's sil-vessel reports it (counted, deterministic), not its daemon
                **({"telemetry.own_track_hz": 0.0} if lockstep else {}),
                **dict(daemon_overrides or {}),
            }
            cfg = daemon_config(
                v.scenario, method, mode, mavlink_url=f"udpout:127.0.0.1:{p}", zenoh_listen="",
                summary_file=out / f"{v.id}.summary.json", vessel_id=v.id, router=router, overrides=over,
            )  # fmt: skip
            cfg_file = out / f"{v.id}.daemon.toml"
            cfg_file.write_text(to_toml(cfg), encoding="utf-8")
            d = Proc("guidance-service", [*executable("guidance-service"), "--config", str(cfg_file)],
                     out / f"{v.id}.daemon.log")  # fmt: skip
            procs.append(d)
            daemons[v.id] = d
        for vid, d in daemons.items():
            if d.wait_for(r"event=start ", START_TIMEOUT_S) is None:
                raise RuntimeError(f"guidance-service {vid} did not start:\n{d.text()[-2000:]}")
        for i, v in enumerate(fleet.vessels):
            sc_file = out / f"{v.id}.scenario.toml"
            sc_file.write_text(vessel_scenario_toml(v.scenario, with_traffic=i == 0), encoding="utf-8")
            sil_cfg = out / f"{v.id}.sil.toml"
            own = ""
            if lockstep:
                radius = cfg.telemetry.own_radius_m
                own = f'publish_own = true\nown_track_id = "{v.id}"\nown_radius_m = {radius!r}\n'
            sil_cfg.write_text(
                f'[zenoh]\nmode = "client"\n[traffic]\nstagger = false\n{own}'
                f'[sim]\nbarrier_members = {n}\nbarrier_id = "{v.id}"\n',
                encoding="utf-8",
            )
            args = [
                *executable("sil-vessel"), "--config", str(sil_cfg),
                "--mavlink", f"udpin:127.0.0.1:{ports[v.id]}", "--scenario", str(sc_file),
                "--speedup", speedup_arg(speedup), "--zenoh-connect", router,
                "--duration", f"{fleet.duration_s:g}", "--trajectory", str(out / f"{v.id}.trajectory.csv"),
            ]  # fmt: skip
            if lockstep:
                args.append("--lockstep")
            s = Proc("sil-vessel", args, out / f"{v.id}.sil.log")
            procs.append(s)
            sils[v.id] = s
        for vid, s in sils.items():
            if s.wait_for(r"ready:", START_TIMEOUT_S) is None:
                raise RuntimeError(f"sil-vessel {vid} did not start:\n{s.text()[-2000:]}")
        if progress is not None:
            progress(f"{n} vessels started ({'lockstep' if lockstep else 'free running'}, "
                     f"speedup {speedup_arg(speedup)}); router {router}")  # fmt: skip
        done: set[str] = set()
        while time.monotonic() - t0 < limit:
            for vid, d in daemons.items():
                if vid not in done and "event=arrived " in d.text():
                    done.add(vid)
                    if progress is not None:
                        progress(f"{vid} arrived")
            if len(done) == n:
                break
            if all(s.popen.poll() is not None for s in sils.values()):
                break  # the simulated duration ended
            dead = [vid for vid, d in daemons.items() if d.popen.poll() is not None]
            if dead:
                raise RuntimeError(f"guidance-service {', '.join(dead)} exited early")
            time.sleep(0.1)
        else:
            error = f"time limit of {limit:.0f} s (wall) reached"
    except RuntimeError as exc:
        error = str(exc)
    finally:
        for p in (*sils.values(), *daemons.values()):  # all at once: a vessel alone waits at the barrier
            p.signal(signal.SIGTERM)
        for p in (*daemons.values(), *sils.values()):
            p.stop()
        for p in reversed(procs):
            if p not in daemons.values() and p not in sils.values():
                p.stop()
    return _finish(fleet, out, cfg, time.monotonic() - t0, error, dash_url, lockstep)


def _finish(
    fleet: Fleet, out: Path, cfg: Any, wall_s: float, error: str, dash_url: str, lockstep: bool = False
) -> FleetRun:
    summaries: dict[str, dict[str, Any]] = {}
    trajectories: dict[str, list[Sample]] = {}
    for v in fleet.vessels:
        try:
            summaries[v.id] = json.loads((out / f"{v.id}.summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            error = error or f"{v.id}: no run summary: {exc}"
            summaries[v.id] = {}
        try:
            trajectories[v.id] = read_trajectory(out / f"{v.id}.trajectory.csv")
        except (OSError, ValueError) as exc:
            error = error or f"{v.id}: no trajectory: {exc}"
    run = FleetRun(fleet, [], out, wall_s, error, summaries, dash_url)
    if len(trajectories) < len(fleet.vessels) or cfg is None:
        return run
    arrived = {vid: s.get("arrived_t_s") if s.get("arrived") else None for vid, s in summaries.items()}
    if lockstep and arrived and all(a is not None for a in arrived.values()):
        # the processes are stopped some wall time after the last arrival: the run ends there
        t_end = max(float(a) for a in arrived.values() if a is not None)
        trajectories = {vid: [s for s in tr if s.t_s <= t_end + 1e-9] for vid, tr in trajectories.items()}
    try:
        radius = cfg.control.arrival_radius_m
        results = judge(fleet, trajectories, arrived, radius, cfg.telemetry.own_radius_m)
    except ValueError as exc:
        return replace(run, error=error or str(exc))
    run.results = results
    for r in results:
        write_csv(out / f"{r.vessel_id}.csv", r.samples)
        plot_vessel(out / f"{r.vessel_id}.png", fleet, results, r.vessel_id)
    doc = {
        "scenario": fleet.name,
        "source": fleet.source,
        "wall_s": round(wall_s, 2),
        "error": error,
        "vessels": [r.as_dict() for r in results],
        "lockstep": {vid: s.get("lockstep") for vid, s in summaries.items()},
    }
    (out / "report.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    head = f"Source `{fleet.source}`; wall time {wall_s:.1f} s" + (f"; error: {error}" if error else "")
    (out / "report.md").write_text(markdown(fleet, results, head), encoding="utf-8")
    return run


# --------------------------------------------------------------------------- command line


def build_parser() -> argparse.ArgumentParser:
    from guidance_service.cli.common import OneLineArgumentParser

    p = OneLineArgumentParser(prog=PROG, description="several seaguide vessels meeting (SIL fleet)")
    p.add_argument("--scenario", required=True, metavar="FILE", help="fleet scenario TOML ([[vessels]])")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--speedup", default="max", metavar="N|max", help='real-time factor or "max" (default)')
    p.add_argument("--lockstep", action="store_true", help="each vessel in lockstep with its daemon")
    p.add_argument("--dashboard", action="store_true", help="start guidance-dashboard on the router")
    p.add_argument("--method", default="sf", help="planner (default sf)")
    p.add_argument("--mode", default="position", choices=("position", "thrust"), help="setpoint mode")
    p.add_argument("--require-compliant", action="store_true", help="exit 1 unless every vessel is compliant")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sil-fleet``; returns the exit status."""
    from guidance_service.cli.common import fail
    from sil_vessel.config import parse_speedup

    args = build_parser().parse_args(argv)
    try:
        speedup = parse_speedup(args.speedup)
        load_fleet(args.scenario)
    except (ValueError, OSError) as exc:
        return fail(PROG, str(exc))

    def say(line: str) -> None:
        print(f"{PROG}: {line}", file=sys.stderr, flush=True)

    run = run_fleet(
        args.scenario, args.out, method=args.method, mode=args.mode, speedup=speedup,
        lockstep=args.lockstep, dashboard=args.dashboard, progress=say,
    )  # fmt: skip
    for r in run.results:
        failed = sorted({c.name for t in r.evaluation.targets for c in t.failures})
        failed += [c.name for c in r.evaluation.run_checks if not c.passed]
        say(
            f"{r.vessel_id}: reached {'yes' if r.reached else 'no'}, "
            f"collision {'YES' if r.collision else 'no'}, "
            f"min distance {r.min_distance_m:.2f} m, COLREGs {'compliant' if r.compliant else 'failed: '}"
            + ("" if r.compliant else ", ".join(failed))
        )
    if run.error:
        say(f"error: {run.error}")
    say(f"report: {run.out_dir / 'report.md'} ({run.wall_s:.1f} s wall)")
    if not run.ok:
        return 1
    return 1 if args.require_compliant and not run.compliant else 0


if __name__ == "__main__":
    raise SystemExit(main())
