"""Campaign outputs: ``campaign.json``, ``campaign.csv``, ``campaign.md`` and summary plots.

:func:`pass_rates` and :func:`markdown_summary` are pure; ``write_*`` and the plots touch the
file system (matplotlib, Agg backend, imported lazily).
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

Record = Mapping[str, Any]
CSV_COLUMNS = (
    "scenario",
    "method",
    "reached",
    "collision",
    "min_distance_m",
    "path_length_m",
    "straight_length_m",
    "time_s",
    "target",
    "situation",
    "role",
    "target_min_distance_m",
    "checks_failed",
)
PLOTS = ("min_distance_hist.png", "path_ratio_hist.png", "pass_rate_by_situation.png")
WORST = 10


def pass_rates(records: Sequence[Record], key: str) -> dict[str, dict[str, tuple[int, int]]]:
    """``{group: {check: (passed, total)}}`` over every target check, grouped by ``key``.

    ``key`` is ``"check"`` (one group ``"all"``), ``"situation"`` or ``"method"``; the run checks
    (C8, C9) count in the ``"check"`` and ``"method"`` groupings. A run with an error counts as one
    failed ``run`` check.
    """
    out: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in records:
        group_run = "all" if key == "check" else str(r["method"]) if key == "method" else None
        if r.get("error"):
            c = out[group_run or "error"]["run"]
            c[1] += 1
            continue
        per_group = [
            (group_run if group_run is not None else str(t["situation"]), t["checks"]) for t in r["targets"]
        ]
        if group_run is not None:  # the run checks (C8, C9) count per check and per method
            per_group.append((group_run, r.get("checks", {})))
        for group, checks in per_group:
            for name, chk in checks.items():
                c = out[group][name]
                c[0] += bool(chk["pass"])
                c[1] += 1
    return {g: {n: (v[0], v[1]) for n, v in sorted(d.items())} for g, d in sorted(out.items())}


def _failed(t: Record) -> list[str]:
    return [n for n, c in t.get("checks", {}).items() if not c["pass"]]


def _badness(r: Record) -> tuple:
    """Sort key, worst first: error, collision, not reached, failed checks, smallest distance."""
    n_failed = sum(len(_failed(t)) for t in r["targets"]) + len(_failed(r))
    d = r["min_distance_m"]
    return (
        not r.get("error"),
        not r["collision"],
        r["reached"],
        -n_failed,
        d if d is not None else float("inf"),
    )


def _table(rates: Mapping[str, Mapping[str, tuple[int, int]]], head: str) -> list[str]:
    checks = sorted({c for g in rates.values() for c in g})
    lines = [f"| {head} | " + " | ".join(checks) + " |", "|---|" + "---:|" * len(checks)]
    for g, d in rates.items():
        cells = [
            f"{100 * d[c][0] / d[c][1]:.0f} % ({d[c][0]}/{d[c][1]})" if c in d and d[c][1] else "-"
            for c in checks
        ]
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    return lines


def markdown_summary(
    records: Sequence[Record], meta: Mapping[str, Any] | None = None, plots: bool = True
) -> str:
    """Pass rate per check, per situation type and per method; the worst runs with plot links."""
    n = len(records)
    reached = sum(bool(r["reached"]) for r in records)
    coll = sum(bool(r["collision"]) for r in records)
    lines = ["# Campaign results", ""]
    if meta:
        lines += [", ".join(f"{k}: {v}" for k, v in meta.items()), ""]
    lines += [
        f"{n} runs: reached {reached} ({100 * reached / n:.0f} %), collisions {coll}." if n else "No runs.",
        "",
        "## Pass rate per check",
        "",
        *_table(pass_rates(records, "check"), "Runs"),
        "",
        "## Per situation type",
        "",
        *_table(pass_rates(records, "situation"), "Situation"),
        "",
        "## Per method",
        "",
        *_table(pass_rates(records, "method"), "Method"),
        "",
        f"## Worst {min(WORST, n)} runs",
        "",
        "| Scenario | Method | Reached | Collision | Min distance (m) | Failed checks | Files |",
        "|---|---|:---:|:---:|---:|---|---|",
    ]
    for r in sorted(records, key=_badness)[:WORST]:
        failed = "; ".join(
            [f"{t['id']}: {', '.join(_failed(t))}" for t in r["targets"] if _failed(t)]
            + ([f"run: {', '.join(_failed(r))}"] if _failed(r) else [])
        )
        if r.get("error"):
            failed = f"error: {r['error']}"
        d = r["min_distance_m"]
        stem = f"{r['scenario']}__{r['method']}"
        lines.append(
            f"| {r['scenario']} | {r['method']} | {'Yes' if r['reached'] else '**No**'} | "
            f"{'**Yes**' if r['collision'] else 'No'} | {'-' if d is None else f'{d:.2f}'} | "
            f"{failed or '-'} | "
            f"{f'[png](runs/{stem}.png), ' if plots else ''}[csv](runs/{stem}.csv) |"
        )
    if plots:
        lines += ["", "Plots: " + ", ".join(f"[{p}]({p})" for p in PLOTS)]
    return "\n".join(lines) + "\n"


def write_csv(file: Path, records: Sequence[Record]) -> None:
    """One row per run and target (a run without targets: one row with empty target columns)."""
    with open(file, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in records:
            base = [r[c] for c in CSV_COLUMNS[:8]]
            for t in r["targets"] or [None]:
                if t is None:
                    w.writerow([*base, "", "", "", "", ""])
                else:
                    w.writerow(
                        [*base, t["id"], t["situation"], t["role"], t["min_distance_m"], ";".join(_failed(t))]
                    )


def plot_summary(out: Path, records: Sequence[Record]) -> list[Path]:
    """The three summary plots of :data:`PLOTS`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = [out / p for p in PLOTS]
    ok = [r for r in records if not r.get("error")]
    d = [t["min_distance_m"] for r in ok for t in r["targets"] if t["min_distance_m"] is not None]
    ratio = [
        r["path_length_m"] / r["straight_length_m"]
        for r in ok
        if r["path_length_m"] and r["straight_length_m"]
    ]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    ax.hist(d, bins=30, color="tab:blue")
    ax.set_xlabel("minimum distance to a target [m]")
    ax.set_ylabel("targets")
    ax.set_title("Minimum distance per run and target")
    fig.tight_layout()
    fig.savefig(files[0])
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    ax.hist(ratio, bins=30, color="tab:orange")
    ax.set_xlabel("planned path length / straight-line length")
    ax.set_ylabel("runs")
    ax.set_title("Path length relative to the straight line")
    fig.tight_layout()
    fig.savefig(files[1])
    plt.close(fig)
    rates = pass_rates(records, "situation")
    groups = list(rates)
    allp = [
        sum(v[0] for v in rates[g].values()) / max(1, sum(v[1] for v in rates[g].values())) for g in groups
    ]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    ax.bar(range(len(groups)), [100 * p for p in allp], color="tab:green")
    ax.set_xticks(range(len(groups)), groups, rotation=30, ha="right")
    ax.set_ylabel("checks passed [%]")
    ax.set_ylim(0, 100)
    ax.set_title("Pass rate per situation type (all checks)")
    fig.tight_layout()
    fig.savefig(files[2])
    plt.close(fig)
    return files


def write_campaign(
    out_dir: str | Path, records: Sequence[Record], meta: Mapping[str, Any] | None = None, plots: bool = True
) -> list[Path]:
    """Write ``campaign.json``, ``campaign.csv``, ``campaign.md`` (and the plots) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "campaign.json", out / "campaign.csv", out / "campaign.md"]
    files[0].write_text(json.dumps(list(records), indent=2) + "\n", encoding="utf-8")
    write_csv(files[1], records)
    files[2].write_text(markdown_summary(records, meta, plots), encoding="utf-8")
    if plots:
        files += plot_summary(out, records)
    return files
