"""The dashboard's picture of a view model (matplotlib, no browser): map and text panel.

The map has east to the right and north up, in metres: every vessel (hull polygon in BODY
coordinates turned by its heading (4.5), history, waypoints, current segment, target), every
track with its 10 s velocity vector and keep-out circle, encounter labels coloured by risk.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from guidance_service.dashboard.view_model import RISK_COLORS
from guidance_service.frames import body_to_ned, rad

#: a vessel colour per ``vessel["color"] % len`` (the same palette as app.js)
VESSEL_COLORS = ("#1c7ed6", "#9c36b5", "#0ca678", "#f08c00", "#c2255c", "#495057")
#: a vessel outline in BODY coordinates (surge, sway), in units of the map's hull size
HULL = ((1.6, 0.0), (-0.9, 0.7), (-0.5, 0.0), (-0.9, -0.7))
#: seconds of motion drawn as a track's velocity arrow
TRACK_ARROW_S = 10.0


def _vessel_color(vessel: dict[str, Any]) -> str:
    if vessel["status"] in ("stale", "lost"):
        return "#9aa0a6"
    return VESSEL_COLORS[int(vessel["color"]) % len(VESSEL_COLORS)]


def _bounds(view: dict[str, Any]) -> tuple[float, float, float, float]:
    ns: list[float] = []
    es: list[float] = []

    def add(n: float, e: float, r: float = 0.0) -> None:
        ns.extend((n - r, n + r))
        es.extend((e - r, e + r))

    for v in view["vessels"]:
        if v["pose"]:
            add(v["pose"]["north_m"], v["pose"]["east_m"], 1.0)
        for p in v["history"]:
            add(p[0], p[1])
        plan = v["plan"]
        if plan:
            for p in plan["waypoints"] + plan["segment"]:
                add(p[0], p[1])
            if plan["target"]:
                add(plan["target"][0], plan["target"][1], 1.0)
    for t in view["tracks"]:
        add(t["north_m"], t["east_m"], t["radius_m"])
    if not ns:
        return -10.0, 10.0, -10.0, 10.0
    n0, n1, e0, e1 = min(ns), max(ns), min(es), max(es)
    span = max(n1 - n0, e1 - e0, 4.0) * 0.55 + 1.0
    nc, ec = (n0 + n1) / 2, (e0 + e1) / 2
    return nc - span, nc + span, ec - span, ec + span


def _arrow(ax: Any, e: float, n: float, de: float, dn: float, color: str, lw: float = 1.3) -> None:
    ax.annotate(
        "",
        xy=(e + de, n + dn),
        xytext=(e, n),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": lw, "shrinkA": 0, "shrinkB": 0},
    )


def render_figure(view: dict[str, Any], title: str = "seaguide dashboard") -> Any:
    """A matplotlib figure of a view model (module docstring)."""
    fig, ax, side = _layout()
    span = _draw_frame(ax, view, title)
    tracks = {t["key"]: t for t in view["tracks"]}
    for t in view["tracks"]:
        _draw_track(ax, t, span)
    for v in sorted(view["vessels"], key=lambda v: v["status"] == "live"):  # live ones on top
        _draw_vessel(ax, v, tracks, span)
    _draw_scale_and_north(ax, span)
    if not view["vessels"] and not view["tracks"]:
        ax.text(0.5, 0.5, "no telemetry received", transform=ax.transAxes, ha="center", color="#888")
    side.text(
        0.0,
        1.0,
        "\n\n".join(_panel_text(v) for v in view["vessels"]) or "no vessels",
        va="top",
        ha="left",
        family="monospace",
        fontsize=8,
        transform=side.transAxes,
    )
    return fig


def _layout() -> tuple[Any, Any, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14.0, 8.0), dpi=100, layout="constrained")
    gs = fig.add_gridspec(1, 2, width_ratios=(1.7, 1.0))
    ax = fig.add_subplot(gs[0, 0])
    side = fig.add_subplot(gs[0, 1])
    side.axis("off")
    return fig, ax, side


def _draw_frame(ax: Any, view: dict[str, Any], title: str) -> float:
    """Axes, limits, grid and title; returns the east span of the map (m)."""
    ax.set_facecolor("#f4f8fb")
    ax.set_aspect("equal")
    n0, n1, e0, e1 = _bounds(view)
    ax.set_xlim(e0, e1)
    ax.set_ylim(n0, n1)
    ax.grid(True, color="#d5dde5", lw=0.7)
    ax.set_axisbelow(True)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    times = [v["t_s"] for v in view["vessels"] if v["t_s"] is not None]
    sub = f"{len(view['vessels'])} vessels, {len(view['tracks'])} tracks"
    if times:
        sub += f", t = {max(times):.1f} s"
    ax.set_title(f"{title}  ({sub})", loc="left", fontsize=11)
    return e1 - e0


def _draw_track(ax: Any, t: dict[str, Any], span: float) -> None:
    """Keep-out circle; for another vessel's track also its marker, velocity arrow and id."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Circle

    own = t["vessel"] is not None
    color = "#adb5bd" if t["status"] == "stale" else "#495057"
    ax.add_patch(
        Circle(
            (t["east_m"], t["north_m"]),
            t["radius_m"],
            facecolor=to_rgba(color, 0.0 if own else 0.08),
            edgecolor=to_rgba(color, 0.5 if own else 0.9),
            ls="--",
            lw=0.9,
        )
    )
    if own:
        return
    ax.plot(t["east_m"], t["north_m"], "s", color=color, ms=4)
    ve, vn = t["velocity_east_mps"] * TRACK_ARROW_S, t["velocity_north_mps"] * TRACK_ARROW_S
    if math.hypot(ve, vn) > span * 0.005:
        _arrow(ax, t["east_m"], t["north_m"], ve, vn, color)
    ax.annotate(
        t["id"],
        (t["east_m"], t["north_m"]),
        xytext=(5, -11),
        textcoords="offset points",
        fontsize=7,
        color=color,
    )


def _draw_vessel(ax: Any, v: dict[str, Any], tracks: dict[str, dict[str, Any]], span: float) -> None:
    color = _vessel_color(v)
    if v["plan"]:
        _draw_plan(ax, v["plan"], color)
    hist = v["history"]
    if len(hist) > 1:
        ax.plot([p[1] for p in hist], [p[0] for p in hist], "-", color=color, lw=1.6)
    pose = v["pose"]
    if pose:
        _draw_pose(ax, v, pose, color, span)
        for enc in v["encounters"]:
            _draw_encounter(ax, enc, tracks.get(enc["obstacle_id"]), pose)


def _draw_plan(ax: Any, plan: dict[str, Any], color: str) -> None:
    """Waypoints (dotted), the current segment (wide, translucent) and the target."""
    wps = plan["waypoints"]
    if wps:
        ax.plot([p[1] for p in wps], [p[0] for p in wps], "o:", color=color, ms=3.5, lw=0.8, alpha=0.8)
    seg = plan["segment"]
    if seg:
        ax.plot([p[1] for p in seg], [p[0] for p in seg], "-", color=color, lw=3.0, alpha=0.45)
    if plan["target"]:
        ax.plot(plan["target"][1], plan["target"][0], "P", color=color, ms=11, mec="white")


def _draw_pose(ax: Any, v: dict[str, Any], pose: dict[str, Any], color: str, span: float) -> None:
    """The hull turned by the heading (NED = R(psi) BODY, (4.5)), a heading arrow and the label."""
    from matplotlib.patches import Polygon

    n, e, h = pose["north_m"], pose["east_m"], rad(pose["heading_deg"])
    size = span * 0.014
    poly = []
    for fwd, stbd in HULL:
        dn, de = body_to_ned(fwd * size, stbd * size, h)
        poly.append((e + de, n + dn))
    ax.add_patch(Polygon(poly, closed=True, facecolor=color, edgecolor="black", lw=0.6, zorder=5))
    hn, he = body_to_ned(span * 0.06, 0.0, h)
    _arrow(ax, e, n, he, hn, color, lw=1.6)
    status = "" if v["status"] == "live" else f"  {v['status'].upper()} {v['age_s'] or 0.0:.1f} s"
    ax.annotate(
        v["id"] + status,
        (e, n),
        xytext=(9, -14),
        textcoords="offset points",
        fontsize=9,
        color=color,
        weight="bold",
    )


def _draw_encounter(ax: Any, enc: dict[str, Any], track: dict[str, Any] | None, pose: dict[str, Any]) -> None:
    """The label of a non-clear encounter at its track; a dashed line to it at risk or danger."""
    if track is None or enc["level"] == "clear":
        return
    color = RISK_COLORS[enc["level"]]
    if enc["level"] in ("risk", "danger"):
        ax.plot(
            [pose["east_m"], track["east_m"]], [pose["north_m"], track["north_m"]], "--", color=color, lw=1.0
        )
    ax.annotate(
        enc["label"].replace(" | ", "\n"),
        (track["east_m"], track["north_m"]),
        xytext=(12, 12),
        textcoords="offset points",
        fontsize=7.5,
        color="white",
        bbox={"boxstyle": "round,pad=0.3", "fc": color, "ec": "none"},
        zorder=6,
    )


def _draw_scale_and_north(ax: Any, span: float) -> None:
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    scale = _nice(span / 5.0)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            scale,
            f"{scale:g} m",
            "lower left",
            pad=0.6,
            frameon=False,
            size_vertical=span * 0.003,
        )
    )
    ax.annotate(
        "N",
        xy=(0.96, 0.97),
        xytext=(0.96, 0.88),
        xycoords="axes fraction",
        ha="center",
        arrowprops={"arrowstyle": "-|>", "color": "#333"},
        fontsize=10,
    )


def _nice(x: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``x`` (> 0)."""
    k = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**k <= x:
            return m * 10.0**k
    return 10.0**k


def _fmt(x: Any, fmt: str, unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def _panel_text(v: dict[str, Any]) -> str:
    p = v["panel"]
    status = v["status"].upper() + ("" if v["age_s"] is None else f" ({v['age_s']:.1f} s)")
    steps = p["planner_step_ms"] or {}
    links = ", ".join(f"{k['name']} {_fmt(k['age_s'], '.1f', ' s')}" for k in p["links"]) or "-"
    rt = p["rejected_tracks"]["total"] if p["rejected_tracks"] else None
    rf = p["rejected_frames"]["total"] if p["rejected_frames"] else None
    rows = [
        f"{v['id']}  {status}",
        f"  mode {p['mode'] or '-'}   autopilot {p['autopilot'] or '-'}",
        f"  setpoint {p['setpoint_mode'] or '-'}   planner {p['planner'] or '-'}",
        f"  speed {_fmt(p['speed_mps'], '.2f', ' m/s')}"
        f"   to target {_fmt(p['distance_to_target_m'], '.2f', ' m')}",
        f"  links {links}",
        f"  rejected tracks {_fmt(rt, 'd')}   frames {_fmt(rf, 'd')}",
        f"  planner step {_fmt(steps.get('last'), '.1f', ' ms')}"
        f" (p95 {_fmt(steps.get('p95'), '.1f', ' ms')})",
        f"  stuck planner {_fmt(p.get('stuck_fallbacks'), 'd')} of {_fmt(p.get('planner_steps'), 'd')} steps",
    ]
    for enc in v["encounters"]:
        what, cpa = enc["label"].split(" | ")
        rows.append(f"  [{enc['level']}] {enc['obstacle_id']}: {what}")
        rows.append(f"      {cpa}")
    return "\n".join(rows)


def render_png_bytes(view: dict[str, Any]) -> bytes:
    """:func:`render_figure` as PNG bytes."""
    import io

    buf = io.BytesIO()
    render_figure(view).savefig(buf, format="png")
    return buf.getvalue()


def render_png(view: dict[str, Any], path: str | Path) -> Path:
    """Write :func:`render_figure` of ``view`` to ``path`` (PNG); returns the path."""
    out = Path(path)
    out.write_bytes(render_png_bytes(view))
    return out
