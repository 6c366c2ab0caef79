"""Scenario sets of ``guidance-sim campaign``: named sets, the random set and scenario files.

:func:`scenario_files` is the one place that knows where a named set's files live
(the bundled sets of :mod:`guidance_service.sim.bundled`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from guidance_service.params.schema import ParamError
from guidance_service.sim import bundled
from guidance_service.sim.scenario import Scenario, load_scenario

FILE_SETS = ("standard", "thesis", "challenge")  # bundled sets a campaign may name
RANDOM = "random"
SETS = (*FILE_SETS, RANDOM)


def scenario_files(name: str) -> list[Path]:
    """The scenario files of the named set ``standard``, ``thesis`` or ``challenge``, sorted."""
    if name not in FILE_SETS:
        raise ParamError("set", f"unknown scenario set {name!r} (allowed: {', '.join(FILE_SETS)})")
    return [bundled.bundled_path(m) for m in bundled.set_members(name)]


def resolve(items: Sequence[str], seed: int = 0, count: int = 50) -> tuple[Scenario, ...]:
    """Scenarios of ``items`` (set names or ``.toml`` files) in order; ``random`` draws ``(seed, count)``.

    Raises :class:`ParamError` naming the item for an unknown set, a missing or bad file, or two
    scenarios with the same name (their output files would collide).
    """
    from guidance_service.sim.campaign.random_set import random_set

    out: list[Scenario] = []
    for item in items:
        if item == RANDOM:
            out += random_set(seed, count)
        elif item in FILE_SETS:
            out += [load_scenario(f) for f in scenario_files(item)]
        elif item.endswith(".toml"):
            if not Path(item).is_file():
                raise ParamError(item, "no such scenario file")
            try:
                out.append(load_scenario(item))
            except ParamError as exc:
                raise ParamError(item, str(exc)) from None
            except (OSError, ValueError) as exc:
                raise ParamError(item, f"cannot read scenario: {exc}") from None
        else:
            raise ParamError(item, f"unknown scenario set (allowed: {', '.join(SETS)} or .toml files)")
    names = [s.name for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParamError("scenarios", f"duplicate scenario name(s): {', '.join(dup)}")
    return tuple(out)
