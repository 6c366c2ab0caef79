"""Replay a daemon's MCAP recording into the planners offline and compare their decisions.

A decision is one planner call of the daemon loop, recorded with every input it took and its
outcome (:mod:`guidance_service.recording.planner_calls`): the calls that added a waypoint (a
``Plan``), and those that added none (``plan_none``, retried later; a replan that keeps its leg),
which still update the planners' memory (``GuidanceState.encounters``, ``duties``). The replay
calls :func:`guidance_service.guidance.stepwise.plan_next` for every recorded call, in order, with
the configuration the daemon ran with (the recording's ``config`` metadata), the recorded time,
path variable, own ship and obstacles, and a guidance state carried from call to call as the loop
carries it:

* the state the call was given is rebuilt from the one carried: a replan's input has fewer
  waypoints (the loop dropped the future leg: the carried state keeps that many), a new target
  replaces the target (the loop moved on to the next mission target), a state whose waypoints
  are not those of the carried one (a new leg: the mission or the restart rule) starts afresh;
* after the call the loop keeps the planner's new state, except for a replan that added no
  waypoint: the loop then keeps the leg (and the memory) it had before the replan.

A decision is reproduced when its outcome is the recorded one: no waypoint for none, else a
waypoint within ``tolerance_m``. After a difference the recorded outcome is adopted (its segment
rebuilt with :func:`guidance_service.paths.path.plan_segment`), so one difference does not hide
the later decisions. The recorded Tracks and telemetry are counted, not used: the obstacles the
planner saw are in the calls. :func:`replay_messages` is pure (messages in,
:class:`ReplayResult` out); :func:`read_recording` reads the file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

from guidance_service.guidance.calls import PlannerCall

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Decision:
    """One recorded waypoint and its replay."""

    index: int
    t_s: float
    recorded: Point | None
    """The waypoint the call added; None when it added none."""
    replayed: Point | None
    replan: bool

    @property
    def deviation_m(self) -> float:
        """0 when neither added a waypoint, inf when only one did, else their distance."""
        if self.recorded is None or self.replayed is None:
            return 0.0 if self.recorded is self.replayed else math.inf
        return math.dist(self.recorded, self.replayed)


@dataclass(slots=True)
class ReplayResult:
    """The decisions and the messages read (by type)."""

    decisions: list[Decision] = field(default_factory=list)
    messages: dict[str, int] = field(default_factory=dict)
    fresh_starts: int = 0
    """Calls whose guidance state started afresh (a new leg), not carried from the call before."""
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
            "waypoints_added": sum(d.recorded is not None for d in self.decisions),
            "replans": sum(d.replan for d in self.decisions),
            "fresh_starts": self.fresh_starts,
            "messages": self.messages,
            "differences": [
                {"index": d.index, "t_s": d.t_s, "recorded": d.recorded, "replayed": d.replayed}
                for d in self.decisions
                if d.deviation_m > self.tolerance_m
            ],
        }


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


def _params(config_json: str) -> tuple[Any, Any]:
    """Guidance and workspace parameters of the daemon's effective configuration (``to_mapping``
    of its ``DaemonConfig``, the recording's ``config`` metadata)."""
    from guidance_service.guidance.stepwise import GuidanceParams
    from guidance_service.params.schema import from_mapping
    from guidance_service.world import Workspace

    d = json.loads(config_json)
    return (
        from_mapping(GuidanceParams, d.get("guidance", {}), "guidance"),
        from_mapping(Workspace, d.get("workspace", {}), "workspace"),
    )


def _same(a: tuple[Point, ...], b: tuple[Point, ...], tol: float) -> bool:
    return len(a) == len(b) and all(math.dist(p, q) <= tol for p, q in zip(a, b, strict=True))


def _given(g: Any, call: PlannerCall, params: Any, tol: float) -> tuple[Any, bool]:
    """The guidance state ``call`` was given, rebuilt from the carried ``g`` (module docstring),
    and whether ``g``'s memory carried over (False: a fresh start)."""
    from guidance_service.guidance import stepwise

    wps = call.waypoints
    n = len(wps)
    carried = g is not None and len(g.waypoints) >= n and _same(tuple(g.waypoints[:n]), wps, tol)
    if carried:
        g = _keep(g, n) if len(g.waypoints) > n else g
    else:  # a new leg: its waypoints so far, no memory
        g = stepwise.start(wps[0], call.target)
        for w in wps[1:]:
            g = _adopt(g, w, params)
    if g.target != call.target:
        g = replace(g, target=call.target, final_planned=False)
    return g, carried


def replay_messages(
    config_json: str, messages: Iterable[tuple[str, Any]], *, tolerance_m: float = 1e-6
) -> ReplayResult:
    """Replay ``(topic, decoded message)`` pairs in log-time order (module docstring)."""
    from guidance_service.guidance import stepwise

    gp, ws = _params(config_json)
    res = ReplayResult(tolerance_m=tolerance_m)
    g: Any = None
    for _topic, msg in messages:
        kind = type(msg).__name__
        res.messages[kind] = res.messages.get(kind, 0) + 1
        if not isinstance(msg, PlannerCall):
            continue
        before = g
        g_in, carried = _given(g, msg, gp, tolerance_m)
        res.fresh_starts += not carried
        g2 = stepwise.plan_next(g_in, gp, ws, msg.t_s, msg.own, msg.sigma, msg.obstacles)
        got = g2.waypoints[-1] if len(g2.waypoints) > len(g_in.waypoints) else None
        d = Decision(len(res.decisions), msg.t_s, msg.next_waypoint, got, msg.replan is not None)
        res.decisions.append(d)
        if d.deviation_m > tolerance_m:  # adopt the recorded outcome
            g2 = g_in if msg.next_waypoint is None else _adopt(g_in, msg.next_waypoint, gp)
        kept = msg.replan is not None and msg.next_waypoint is None  # the loop keeps the leg it had
        g = (before if carried else g_in) if kept else g2
    return res


def read_recording(path: str) -> tuple[str, Iterator[tuple[str, Any]]]:
    """The ``config`` metadata JSON and the decoded messages (topic, message) of an MCAP file in
    log-time order. ``ValueError`` if the file has no ``config`` metadata (not a daemon recording)."""
    from mcap.reader import make_reader

    from guidance_service.recording import planner_calls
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
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                if schema is not None and schema.name == planner_calls.SCHEMA_NAME:
                    yield channel.topic, planner_calls.from_json(message.data)
                    continue
                cls = message_class_for_key(channel.topic)
                if cls is not None:
                    yield channel.topic, cls.FromString(message.data)

    return config, messages()
