"""Replay a daemon's MCAP recording into the planners offline and compare their decisions.

A decision is one waypoint the daemon added (``Plan`` messages, in log-time order). For each, the
replay calls the same planner step the daemon called, :func:`guidance_service.guidance.stepwise.
plan_next`, with:

* the configuration the daemon ran with (the recording's ``config`` metadata);
* the guidance state rebuilt from the decisions before (a recorded replan, seen as a changed
  waypoint, keeps the waypoints and segments before it, as the daemon's replan drops its future
  leg; a leg towards a new mission target takes the target the ``Plan`` reports);
* ``t_s`` = the ``Plan`` timestamp (the daemon stamps its telemetry with the step's time);
* the obstacles of a :class:`~guidance_service.tracks.table.TrackTable` fed with the recorded
  ``Track`` messages logged before the ``Plan``, predicted to ``t_s`` through the configured origin;
* ``sigma``: for a regular decision the ``Plan``'s segment index (the daemon plans as the vessel
  enters the last planned segment, within one control period of it; the planners look ahead
  from the end of the path); for a replan, which happens anywhere in a segment, the latest
  ``VesselState``'s ``segment_index + path_parameter`` advanced at its rate to ``t_s`` and kept
  within the Plan's segment (as good as the state rate: at a high SIL speedup the wall-clock
  telemetry rate leaves seconds of simulated time between states);
* the own ship of the latest ``VesselState`` (used by the first leg only: its heading).

A decision is reproduced when the replayed waypoint is within ``tolerance_m`` of the recorded
one; after a difference the recorded waypoint is adopted (the segment rebuilt with
:func:`guidance_service.paths.path.plan_segment`), so one difference does not hide the later
decisions. :func:`replay_messages` is pure (messages in, :class:`ReplayResult` out);
:func:`read_recording` reads the file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.track_pb2 import Track


@dataclass(frozen=True, slots=True)
class Decision:
    """One recorded waypoint and its replay."""

    index: int
    t_s: float
    recorded: tuple[float, float]
    replayed: tuple[float, float] | None
    replan: bool

    @property
    def deviation_m(self) -> float:
        return math.inf if self.replayed is None else math.dist(self.recorded, self.replayed)


@dataclass(slots=True)
class ReplayResult:
    """The decisions, the messages read and the tracks the table accepted."""

    decisions: list[Decision] = field(default_factory=list)
    messages: dict[str, int] = field(default_factory=dict)
    tracks_accepted: int = 0
    tracks_rejected: dict[str, int] = field(default_factory=dict)
    tolerance_m: float = 1e-6

    @property
    def reproduced(self) -> int:
        return sum(d.deviation_m <= self.tolerance_m for d in self.decisions)

    @property
    def max_deviation_m(self) -> float:
        return max((d.deviation_m for d in self.decisions), default=0.0)

    def as_dict(self) -> dict[str, Any]:
        return {
            "decisions": len(self.decisions),
            "reproduced": self.reproduced,
            "max_deviation_m": self.max_deviation_m,
            "messages": self.messages,
            "tracks_accepted": self.tracks_accepted,
            "tracks_rejected": self.tracks_rejected,
            "differences": [
                {"index": d.index, "t_s": d.t_s, "recorded": d.recorded, "replayed": d.replayed}
                for d in self.decisions
                if d.deviation_m > self.tolerance_m
            ],
        }


def _pt(p: Any) -> tuple[float, float]:
    return (float(p.north_m), float(p.east_m))


def _adopt(g: Any, nxt: tuple[float, float], params: Any) -> Any:
    """``g`` with the waypoint ``nxt`` appended as the daemon's planner would have (its segment)."""
    from guidance_service.paths.path import Path, plan_segment

    current = g.waypoints[-1] if g.path is None else g.path.end_point
    prev = g.path.segments[-1] if g.path is not None else None
    seg = plan_segment(prev, current, nxt, params.path)
    path = Path((seg.curve,)) if g.path is None else g.path.append(seg)
    return replace(g, waypoints=(*g.waypoints, nxt), path=path, final_planned=math.dist(nxt, g.target) < 1e-9)


def _keep(g: Any, k: int) -> Any:
    """``g`` with only its first ``k >= 1`` waypoints and the ``k - 1`` segments between them."""
    from guidance_service.paths.path import Path

    path = Path(g.path.segments[: k - 1]) if g.path is not None and k > 1 else None
    return replace(g, waypoints=g.waypoints[:k], path=path, final_planned=False)


def _params(config_json: str) -> tuple[Any, Any, Any, Any]:
    """Guidance, workspace, track-table parameters and origin of the daemon's effective configuration
    (``to_mapping`` of its ``DaemonConfig``, the recording's ``config`` metadata)."""
    from guidance_service.geodesy import GeodeticOrigin
    from guidance_service.guidance.stepwise import GuidanceParams
    from guidance_service.params.schema import from_mapping
    from guidance_service.tracks.params import TrackTableParams
    from guidance_service.world import Workspace

    d = json.loads(config_json)
    o = d.get("origin", {})
    origin = GeodeticOrigin(
        o.get("latitude_deg", 63.44), o.get("longitude_deg", 10.40), o.get("altitude_m", 0.0)
    )
    return (
        from_mapping(GuidanceParams, d.get("guidance", {}), "guidance"),
        from_mapping(Workspace, d.get("workspace", {}), "workspace"),
        from_mapping(TrackTableParams, d.get("tracks", {}), "tracks"),
        origin,
    )


def replay_messages(
    config_json: str, messages: Iterable[tuple[str, Any]], *, tolerance_m: float = 1e-6
) -> ReplayResult:
    """Replay ``(topic, decoded message)`` pairs in log-time order (module docstring)."""
    from guidance_service.guidance import stepwise
    from guidance_service.tracks.table import TrackTable
    from guidance_service.wire.reports import read_track
    from guidance_service.world import OwnShip

    gp, ws, tp, origin = _params(config_json)
    table = TrackTable(tp)
    res = ReplayResult(tolerance_m=tolerance_m)
    g: Any = None
    own: Any = None
    state_sigma: tuple[float, float, float] | None = None  # (t, sigma, rate)
    latest_t = -math.inf
    for topic, msg in messages:
        kind = type(msg).__name__
        res.messages[kind] = res.messages.get(kind, 0) + 1
        if isinstance(msg, Track):
            table.ingest(read_track(msg), max(latest_t, msg.timestamp_s), key=topic)
            continue
        if isinstance(msg, pb.VesselState):
            latest_t = max(latest_t, msg.timestamp_s)
            h = math.radians(msg.heading_deg)
            own = OwnShip(msg.north_m, msg.east_m, h, 0.0, 0.0)
            state_sigma = (
                msg.timestamp_s,
                msg.segment_index + msg.path_parameter,
                msg.path_parameter_rate_per_s,
            )
            continue
        if not isinstance(msg, pb.Plan) or not msg.waypoints:
            continue
        latest_t = max(latest_t, msg.timestamp_s)
        wps = [_pt(w) for w in msg.waypoints]
        target = _pt(msg.target)
        if g is None:
            g = stepwise.start(wps[0], target)
        if list(g.waypoints) == wps:
            continue
        n_common = 0
        for a, b in zip(g.waypoints, wps, strict=False):
            if math.dist(a, b) > tolerance_m:
                break
            n_common += 1
        replan = len(g.waypoints) > max(n_common, 1)
        if replan:
            g = _keep(g, max(n_common, 1))
        t = msg.timestamp_s
        table.expire(t)
        obstacles = table.obstacles_at(t, origin)
        own_now = own if own is not None else OwnShip(wps[0][0], wps[0][1], 0.0, 0.0, 0.0)
        for j in range(len(g.waypoints), len(wps)):
            if math.dist(g.target, target) > 1e-9:
                g = replace(g, target=target, final_planned=False)
            sigma = float(msg.segment_index) if g.path is not None else 0.0
            if replan and state_sigma is not None:
                ts, s0, rate = state_sigma
                sigma = min(max(s0 + rate * max(0.0, t - ts), sigma), sigma + 1.0 - 1e-9)
            g2 = stepwise.plan_next(g, gp, ws, t, own_now, sigma, obstacles)
            got = g2.waypoints[-1] if len(g2.waypoints) > len(g.waypoints) else None
            res.decisions.append(Decision(j, t, wps[j], got, replan))
            g = g2 if got is not None and math.dist(got, wps[j]) <= tolerance_m else _adopt(g, wps[j], gp)
    res.tracks_accepted = table.accepted
    res.tracks_rejected = {k: v for k, v in table.counts.as_dict().items() if v}
    return res


def read_recording(path: str) -> tuple[str, Iterator[tuple[str, Any]]]:
    """The ``config`` metadata JSON and the decoded messages (topic, message) of an MCAP file in
    log-time order. ``ValueError`` if the file has no ``config`` metadata (not a daemon recording)."""
    from mcap.reader import make_reader

    from guidance_service.recording.mcap_writer import message_class_for_key

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            config = next(
                (m.metadata.get("json", "") for m in reader.iter_metadata() if m.name == "config"), ""
            )
    except OSError:
        raise
    except Exception as exc:  # mcap raises struct.error, McapError, ... on a file that is not MCAP
        raise ValueError(f"{path}: not an MCAP file ({type(exc).__name__}: {exc})") from None
    if not config:
        raise ValueError(f"{path}: no 'config' metadata: not a guidance-service recording")

    def messages() -> Iterator[tuple[str, Any]]:
        with open(path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                cls = message_class_for_key(channel.topic)
                if cls is not None:
                    yield channel.topic, cls.FromString(message.data)

    return config, messages()
