"""The daemon loop's phases and its transition table: ``(phase, cause) -> phase``, as data.

:data:`TRANSITIONS` is the only place that says which phase follows which; the loop's handlers
(:mod:`guidance_service.daemon.loop`) detect a cause and look the next phase up here (a pair not in
the table is a bug: ``KeyError``). A cause's value is also the name of the event the loop emits
when it fires. :func:`markdown_table` renders the table for ``docs/daemon.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType


class Phase(StrEnum):
    """What the loop is doing (``docs/daemon.md``)."""

    IDLE = "idle"
    ENGAGING = "engaging"
    FOLLOWING = "following"
    STALE = "stale"
    OVERRIDDEN = "overridden"
    ARRIVED = "arrived"


class Cause(StrEnum):
    """Why the phase changes; the value is the event's name."""

    MISSION = "mission"
    MISSION_NONE = "mission_none"
    MISSION_COMPLETE = "mission_complete"
    RECONNECTED = "reconnected"
    TELEMETRY_STALE = "telemetry_stale"
    TELEMETRY_FRESH = "telemetry_fresh"
    ENGAGED = "engaged"
    VESSEL_FAILSAFE = "vessel_failsafe"
    REENGAGE = "reengage"
    OPERATOR_OVERRIDE = "operator_override"
    OVERRIDE_END = "override_end"
    ARRIVED = "arrived"


#: when each cause fires
CAUSES: Mapping[Cause, str] = MappingProxyType(
    {
        Cause.MISSION: "a mission with targets left is adopted (`set_mission`)",
        Cause.MISSION_NONE: "the mission is cleared, or has no targets (`set_mission`)",
        Cause.MISSION_COMPLETE: "the adopted mission resumes past its last target (`set_mission`)",
        Cause.RECONNECTED: "the link reports a new epoch (re-established, or the vessel rebooted)",
        Cause.TELEMETRY_STALE: "no pose, the link down, or the pose older than `telemetry_timeout_s`",
        Cause.TELEMETRY_FRESH: "a fresh pose with the link up",
        Cause.ENGAGED: "the vessel reports the engaged mode and armed, in a heartbeat after the command",
        Cause.VESSEL_FAILSAFE: "the vessel left the mode with `system_status = CRITICAL`",
        Cause.REENGAGE: "the vessel reports the HOLD the loop itself sent within `3 command_retry_s`",
        Cause.OPERATOR_OVERRIDE: "the vessel left the mode (or disarmed) without failsafe",
        Cause.OVERRIDE_END: "the vessel reports the engaged mode and armed again",
        Cause.ARRIVED: "the last target is reached (final leg planned, path end, within `arrival_radius_m`)",
    }
)

_ACTIVE = (Phase.ENGAGING, Phase.FOLLOWING, Phase.STALE, Phase.OVERRIDDEN)

#: ``(phase, cause) -> next phase``: every phase change the loop makes
TRANSITIONS: Mapping[tuple[Phase, Cause], Phase] = MappingProxyType(
    {
        **{(ph, Cause.MISSION): Phase.ENGAGING for ph in Phase},
        **{(ph, Cause.MISSION_NONE): Phase.IDLE for ph in Phase},
        **{(ph, Cause.MISSION_COMPLETE): Phase.ARRIVED for ph in Phase},
        **{(ph, Cause.RECONNECTED): Phase.ENGAGING for ph in _ACTIVE},
        (Phase.ENGAGING, Cause.TELEMETRY_STALE): Phase.STALE,
        (Phase.FOLLOWING, Cause.TELEMETRY_STALE): Phase.STALE,
        (Phase.OVERRIDDEN, Cause.TELEMETRY_STALE): Phase.STALE,
        (Phase.STALE, Cause.TELEMETRY_FRESH): Phase.ENGAGING,
        (Phase.ENGAGING, Cause.ENGAGED): Phase.FOLLOWING,
        (Phase.FOLLOWING, Cause.VESSEL_FAILSAFE): Phase.ENGAGING,
        (Phase.FOLLOWING, Cause.REENGAGE): Phase.ENGAGING,
        (Phase.FOLLOWING, Cause.OPERATOR_OVERRIDE): Phase.OVERRIDDEN,
        (Phase.OVERRIDDEN, Cause.OVERRIDE_END): Phase.FOLLOWING,
        (Phase.FOLLOWING, Cause.ARRIVED): Phase.ARRIVED,
    }
)


@dataclass(frozen=True, slots=True)
class Transition:
    """One phase change the loop made: ``TRANSITIONS[(src, cause)] == dst``."""

    src: Phase
    cause: Cause
    dst: Phase


def transition(src: Phase, cause: Cause) -> Transition:
    """The transition from ``src`` on ``cause`` (``KeyError`` when the table has none)."""
    return Transition(src, cause, TRANSITIONS[(src, cause)])


def reachable(start: Phase = Phase.IDLE) -> frozenset[Phase]:
    """The phases the table can reach from ``start`` (``start`` included)."""
    seen = {start}
    todo = [start]
    while todo:
        ph = todo.pop()
        for (src, _), dst in TRANSITIONS.items():
            if src is ph and dst not in seen:
                seen.add(dst)
                todo.append(dst)
    return frozenset(seen)


def _sources(phases: Iterable[Phase]) -> str:
    ps = tuple(phases)
    return "any" if set(ps) == set(Phase) else ", ".join(str(p) for p in ps)


def markdown_table() -> str:
    """The transition table as Markdown: one row per (cause, next phase), the sources listed."""
    rows: dict[tuple[Cause, Phase], list[Phase]] = {}
    for (src, cause), dst in TRANSITIONS.items():
        rows.setdefault((cause, dst), []).append(src)
    lines = ["| from | cause (event) | to | when |", "| --- | --- | --- | --- |"]
    for (cause, dst), srcs in rows.items():
        lines.append(f"| {_sources(srcs)} | `{cause}` | {dst} | {CAUSES[cause]} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table())
