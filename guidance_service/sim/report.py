"""Reports of scenario runs: ``report.json``, ``report.md`` (Table 7.5), per-run CSV and PNG.

:func:`run_summary` and :func:`markdown_report` are pure; ``write_*`` and :func:`plot_run`
touch the file system (matplotlib, Agg backend, imported lazily).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from guidance_service.evaluation import CheckResult
from guidance_service.params.schema import to_mapping
from guidance_service.planners import registry
from guidance_service.sim.records import CSV_COLUMNS, record_row
from guidance_service.sim.scenario_run import ScenarioRun
from guidance_service.world import Workspace


def _r(x: float, digits: int = 4) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


def _checks(checks: Sequence[CheckResult]) -> dict[str, dict[str, Any]]:
    return {c.name: {"pass": c.passed, "value": _r(c.value), "threshold": _r(c.threshold)} for c in checks}


def _reason(checks: Sequence[CheckResult]) -> str:
    bad = [c for c in checks if not c.passed]
    if not bad:
        return "all checks pass: " + ", ".join(c.name for c in checks)
    return "; ".join(
        f"{c.name} failed ({c.value:.4g} vs {c.threshold:.4g}{': ' + c.note if c.note else ''})" for c in bad
    )


def _opt(x: float | None) -> float | None:
    return None if x is None else _r(x)


def path_deviation(run: ScenarioRun, settle_time_s: float = 10.0, step_m: float = 0.02) -> dict[str, Any]:
    """Distance of each recorded position after ``settle_time_s`` from the planned path (the
    nearest point of its polyline sampled every ``step_m`` or finer): rms and max, m.

    Needs only the records and the path, so it applies to SIL runs too (position mode)."""
    path = run.guidance.path
    pts = [(r.state.north_m, r.state.east_m) for r in run.records if r.t_s >= settle_time_s]
    if path is None or not pts:
        return {"rms_m": None, "max_m": None, "samples": 0}
    n_seg = path.n_segments
    per = max(8, math.ceil(path.length() / max(n_seg, 1) / step_m))
    sig = np.linspace(0.0, path.end_sigma, n_seg * per + 1)
    poly = np.array([(smp.north_m, smp.east_m) for smp in (path.sample(float(x)) for x in sig)])
    p = np.array(pts)
    # nearest polyline vertex (k-d tree), then the projection on its two segments: the distance to
    # the polyline within step_m / 2, in O((N + M) log M) for N positions and M vertices
    _, k = cKDTree(poly).query(p)
    best = np.full(len(p), np.inf)
    for lo in (k - 1, k):
        lo = np.clip(lo, 0, len(poly) - 2)
        a, b = poly[lo], poly[lo + 1]
        ab = b - a
        t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-18), 0.0, 1.0)
        d = p - (a + t[:, None] * ab)
        best = np.minimum(best, np.sqrt((d * d).sum(axis=1)))
    return {
        "rms_m": _r(float(np.sqrt(np.mean(best * best)))),
        "max_m": _r(float(best.max())),
        "samples": len(p),
    }


def tracking_summary(run: ScenarioRun) -> dict[str, Any]:
    """The ``tracking`` object of ``report.json``: path-following errors (m) after the settle time.

    ``rms/max_position_error_m``: ``|p - p_d(s)|`` at every control step (in process only, else
    None); ``rms/max_cross_track_m``: the cross-track distance at every control step (in process)
    or, for a run with no controller records (SIL), the distance to the planned path;
    ``path_deviation``: the recorded positions' distance to the planned path (any run)."""
    dev = path_deviation(run)
    in_process = run.rms_tracking_error_m is not None
    return {
        "rms_position_error_m": _opt(run.rms_tracking_error_m),
        "max_position_error_m": _opt(run.max_tracking_error_m),
        "rms_cross_track_m": _opt(run.rms_cross_track_m) if in_process else dev["rms_m"],
        "max_cross_track_m": _opt(run.max_cross_track_m) if in_process else dev["max_m"],
        "path_deviation": dev,
    }


def conditions_summary(run: ScenarioRun) -> dict[str, Any]:
    """``environment`` (None: still water), ``plant_mismatch`` (None: exact plant) and
    ``disturbance_estimate`` of ``report.json``."""
    return {
        "environment": None if run.environment is None else to_mapping(run.environment),
        "plant_mismatch": None if run.mismatch is None else run.mismatch.summary(),
        "disturbance_estimate": run.disturbance_estimate,
    }


def run_summary(run: ScenarioRun) -> dict[str, Any]:
    """The ``report.json`` object of one run: ``colregs_compliant`` = the evaluation's verdict,
    ``encounters`` (per obstacle, with a one-line reason), ``targets`` (per target the checks
    ``{name: {pass, value, threshold}}``), ``run_checks`` (C8, C9), ``evaluation_scale``,
    ``tracking`` (:func:`tracking_summary`) and the conditions (:func:`conditions_summary`)."""
    ev = run.evaluation
    return {
        "scenario": run.scenario.name,
        "method": run.method,
        "reached": run.reached,
        "collision": run.collision,
        "path_length_m": _r(run.path_length_m),
        "travelled_m": _r(run.travelled_m),
        "time_s": _r(run.time_s, 2),
        "min_clearance_m": _r(run.min_clearance_m),
        "colregs_compliant": ev.compliant,
        "encounters": [
            {
                "obstacle": t.id,
                "situation": t.situation,
                "role": t.role,
                "compliant": t.passed,
                "reason": _reason(t.checks),
                "min_distance_m": _r(t.min_distance_m),
            }
            for t in ev.targets
        ],
        "targets": [
            {
                "id": t.id,
                "situation": t.situation,
                "role": t.role,
                "onset_t_s": None if t.onset_t_s is None else _r(t.onset_t_s, 2),
                "cpa_t_s": _r(t.cpa_t_s, 2),
                "min_distance_m": _r(t.min_distance_m),
                "min_distance_own_lengths": _r(t.min_distance_m / ev.own_length_m),
                "checks": _checks(t.checks),
            }
            for t in ev.targets
        ],
        "run_checks": _checks(ev.run_checks),
        "evaluation_scale": {"k_L": ev.length_scale, "k_T": ev.time_scale, "own_length_m": ev.own_length_m},
        "planner_steps": run.guidance.planner_steps,
        "planner_step_median_us": _r(run.planner_step_median_us, 1),
        "qp_fallbacks": run.guidance.qp_fallbacks,
        "stuck_fallbacks": run.guidance.stuck_fallbacks,
        "no_progress_steps": run.guidance.no_progress_steps,
        "no_progress_fallbacks": run.guidance.no_progress_fallbacks,
        "waypoints": len(run.guidance.waypoints),
        "tracking": tracking_summary(run),
        **conditions_summary(run),
    }


def _yes(v: bool) -> str:
    return "Yes" if v else "**No**"


def markdown_report(summaries: Sequence[Mapping[str, Any]]) -> str:
    """Table 7.5 (path length and COLREGs compliance per scenario and method) and a full table."""
    scenarios = list(dict.fromkeys(s["scenario"] for s in summaries))
    methods = list(dict.fromkeys(s["method"] for s in summaries))
    by = {(s["scenario"], s["method"]): s for s in summaries}
    lines = ["# Scenario results", ""]
    columns = [(name, label) for name, label in registry.table_columns() if name in methods]
    if len(columns) == 2:
        (na, ca), (nb, cb) = columns
        lines += [
            "Shaped like Table 7.5 of the thesis (path length = length of the planned Bézier path).",
            "",
            f"| Scenario | Path length {ca} (m) | Path length {cb} (m) | {cb} / {ca} "
            f"| COLREGs {ca} | COLREGs {cb} |",
            "|---|---:|---:|---:|:---:|:---:|",
        ]
        for sc in scenarios:
            a, b = by.get((sc, na)), by.get((sc, nb))
            if a is None or b is None:
                continue
            la, lb = a["path_length_m"] or 0.0, b["path_length_m"] or 0.0
            ratio = f"{lb / la:.3f}" if la else "-"
            lines.append(
                f"| {sc} | {la:.4f} | {lb:.4f} | {ratio} | "
                f"{_yes(a['colregs_compliant'])} | {_yes(b['colregs_compliant'])} |"
            )
        lines.append("")
    lines += [
        "All runs:",
        "",
        "| Scenario | Method | Reached | Collision | Path length (m) | Time (s) | Min clearance (m) "
        "| COLREGs | Planner steps | Step median (us) |",
        "|---|---|:---:|:---:|---:|---:|---:|:---:|---:|---:|",
    ]
    for s in summaries:
        clear = s["min_clearance_m"]
        lines.append(
            f"| {s['scenario']} | {s['method']} | {_yes(s['reached'])} | "
            f"{'**Yes**' if s['collision'] else 'No'} | {s['path_length_m']:.3f} | {s['time_s']:.1f} | "
            f"{'-' if clear is None else f'{clear:.2f}'} | {_yes(s['colregs_compliant'])} | "
            f"{s['planner_steps']} | {s['planner_step_median_us']:.0f} |"
        )
    tracked = [s for s in summaries if "tracking" in s]
    if tracked:
        lines += [
            "",
            "Path following (after the settle time; m):",
            "",
            "| Scenario | Method | rms p - p_d(s) | max | rms cross-track | max cross-track |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for s in tracked:
            t = s["tracking"]
            cells = [
                "-" if t[k] is None else f"{t[k]:.3f}"
                for k in (
                    "rms_position_error_m",
                    "max_position_error_m",
                    "rms_cross_track_m",
                    "max_cross_track_m",
                )
            ]
            lines.append(f"| {s['scenario']} | {s['method']} | " + " | ".join(cells) + " |")
    failures = [
        (s["scenario"], s["method"], e) for s in summaries for e in s["encounters"] if not e["compliant"]
    ]
    if failures:
        lines += ["", "Non-compliant encounters:", ""]
        lines += [f"- {sc} / {m}: {e['obstacle']} ({e['situation']}): {e['reason']}" for sc, m, e in failures]
    run_failures = [
        (s["scenario"], s["method"], name, c)
        for s in summaries
        for name, c in s.get("run_checks", {}).items()
        if not c["pass"]
    ]
    if run_failures:
        lines += ["", "Failed run checks:", ""]
        lines += [f"- {sc} / {m}: {n} ({c['value']} vs {c['threshold']})" for sc, m, n, c in run_failures]
    return "\n".join(lines) + "\n"


def run_csv_columns(run: ScenarioRun) -> tuple[str, ...]:
    ids = [o.id for o in run.scenario.obstacles]
    return CSV_COLUMNS + tuple(c for i in ids for c in (f"{i}_north_m", f"{i}_east_m"))


def write_run_csv(file: FsPath | str, run: ScenarioRun) -> int:
    """The trajectory with the follow columns plus every obstacle's position."""
    with open(file, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(run_csv_columns(run))
        for k, rec in enumerate(run.records):
            row = [f"{v:.6f}" if isinstance(v, float) else str(v) for v in record_row(rec)]
            for j in range(run.obstacle_north_m.shape[1] if run.obstacle_north_m.size else 0):
                row += [f"{run.obstacle_north_m[k, j]:.6f}", f"{run.obstacle_east_m[k, j]:.6f}"]
            w.writerow(row)
    return len(run.records)


def write_reports(out_dir: FsPath | str, runs: Sequence[ScenarioRun], plots: bool = True) -> list[FsPath]:
    """Write ``report.json``, ``report.md`` and ``runs/*.csv`` (+ ``*.png``) into ``out_dir``."""
    out = FsPath(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    summaries = [run_summary(r) for r in runs]
    files = [out / "report.json", out / "report.md"]
    files[0].write_text(json.dumps(summaries, indent=2) + "\n", encoding="utf-8")
    files[1].write_text(markdown_report(summaries), encoding="utf-8")
    for r in runs:
        stem = out / "runs" / f"{r.scenario.name}__{r.method}"
        write_run_csv(stem.with_suffix(".csv"), r)
        files.append(stem.with_suffix(".csv"))
        if plots:
            plot_run(stem.with_suffix(".png"), r)
            files.append(stem.with_suffix(".png"))
    return files


def plot_workspace(run: ScenarioRun, cells: int = 160) -> Workspace:
    """The plotted area: the scenario's grid (``fixed``), or a square of ``cells`` x ``cells``
    around the track, the start and the target, 10 % larger (``follow``)."""
    sc = run.scenario
    if not sc.workspace.follows:
        return sc.workspace
    north = [r.state.north_m for r in run.records] + [sc.own.start_m[0], sc.own.target_m[0]]
    east = [r.state.east_m for r in run.records] + [sc.own.start_m[1], sc.own.target_m[1]]
    span = 1.1 * max(max(north) - min(north), max(east) - min(east), 1.0)
    center = (0.5 * (max(north) + min(north)), 0.5 * (max(east) + min(east)))
    return Workspace(size_m=(span, span), cells=(cells, cells), center_m=center)


def _field_at(run: ScenarioRun, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Grid and the potential (NF) or stream function (SF) with the obstacles at ``t_s``."""
    from guidance_service.planners import navigation_function as nf
    from guidance_service.planners import stream_function as sf
    from guidance_service.sim.scenario_run import guidance_params_for

    ws = plot_workspace(run)
    gp = guidance_params_for(run.scenario, run.method)
    north = ws.north_min_m + np.arange(ws.cells[0] + 1) * ws.d_x
    east = ws.east_min_m + np.arange(ws.cells[1] + 1) * ws.d_y
    obstacles = run.scenario.obstacles_at(t_s)
    target = run.scenario.own.target_m
    own = gp.planner_params
    if isinstance(own, nf.NavigationFunctionParams):
        u = nf.potential_grid(north[:, None], east[None, :], target, obstacles, ws, own)
        return north, east, np.broadcast_to(u, (north.size, east.size)), "potential U (5.1)"
    psi = sf.stream_grid(ws, target, obstacles, own)
    return north, east, psi, "stream function (5.21), no vortices"


def plot_run(file: FsPath | str, run: ScenarioRun, marks: int = 6) -> None:
    """Track, waypoints, obstacle tracks with positions marked at equal times, field contours."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=110)
    try:
        recs = run.records
        t_mid = 0.0
        north, east, field, label = _field_at(run, t_mid)
        levels = np.linspace(np.nanmin(field), np.nanmax(field), 30) if np.isfinite(field).any() else 10
        ax.contour(east, north, field, levels=levels, cmap="Greys", linewidths=0.5, alpha=0.6)
        n_e = [(r.state.north_m, r.state.east_m) for r in recs]
        ax.plot([p[1] for p in n_e], [p[0] for p in n_e], "-", color="tab:blue", lw=1.6, label="own track")
        wps = run.guidance.waypoints
        ax.plot([w[1] for w in wps], [w[0] for w in wps], ".", color="tab:orange", ms=5, label="waypoints")
        tn, te = run.scenario.own.target_m
        ax.plot([te], [tn], "*", color="tab:red", ms=14, label="target")
        idx = np.linspace(0, len(recs) - 1, marks).round().astype(int) if recs else []
        colors = plt.cm.viridis(np.linspace(0.0, 0.9, marks))
        for j, o in enumerate(run.scenario.obstacles):
            on, oe = run.obstacle_north_m[:, j], run.obstacle_east_m[:, j]
            ax.plot(
                oe, on, "--", color="tab:red", lw=0.8, alpha=0.7, label="obstacle tracks" if j == 0 else None
            )
            ax.annotate(o.id, (oe[0], on[0]), fontsize=8, color="tab:red")
            for c, k in zip(colors, idx, strict=False):
                ax.add_patch(plt.Circle((oe[k], on[k]), o.radius_m, fill=False, color=c, lw=0.9))
        for c, k in zip(colors, idx, strict=False):
            s = recs[k].state
            ax.plot([s.east_m], [s.north_m], "o", color=c, ms=6, mec="k", mew=0.5)
            ax.annotate(
                f"{recs[k].t_s:.0f}s",
                (s.east_m, s.north_m),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
        ws = plot_workspace(run)
        ax.set_xlim(ws.east_min_m, ws.east_min_m + ws.size_m[1])
        ax.set_ylim(ws.north_min_m, ws.north_min_m + ws.size_m[0])
        ax.set_aspect("equal")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.grid(True, alpha=0.25)
        verdict = "COLREGs compliant" if run.evaluation.compliant else "COLREGs NOT compliant"
        ax.set_title(
            f"{run.scenario.name} / {run.method}: {'reached' if run.reached else 'NOT reached'}, "
            f"{'COLLISION, ' if run.collision else ''}{verdict}\n"
            f"path {run.path_length_m:.2f} m, min clearance {run.min_clearance_m:.2f} m; "
            f"contours: {label} at t = 0; circles/dots at equal times",
            fontsize=9,
        )
        ax.legend(loc="lower left", fontsize=8)
        fig.tight_layout()
        fig.savefig(file)
    finally:
        plt.close(fig)
