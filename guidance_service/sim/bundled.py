"""The scenario files shipped with the package, read through :mod:`importlib.resources`.

They live in ``guidance_service/scenarios/<set>/<name>.toml`` (the top-level ``scenarios`` of
the source tree is a symlink to that folder, see docs/packaging.md), so a source tree, an
editable install and an installed wheel find the same files. A bundled scenario is named
``bundled:<set>/<name>.toml`` wherever a scenario file path is accepted
(:func:`guidance_service.sim.scenario.load_scenario`).
"""

from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

#: prefix of a bundled scenario's name, e.g. ``bundled:thesis/02_head_on.toml``
PREFIX = "bundled:"

_files = contextlib.ExitStack()
atexit.register(_files.close)


def _root() -> Traversable:
    return resources.files("guidance_service") / "scenarios"


def scenario_sets() -> tuple[str, ...]:
    """The names of the bundled sets (``challenge``, ``thesis``, ...), sorted."""
    dirs = (d for d in _root().iterdir() if d.is_dir() and not d.name.startswith((".", "_")))
    return tuple(sorted(d.name for d in dirs))


def set_members(set_name: str) -> tuple[str, ...]:
    """``bundled:<set>/<name>.toml`` of every scenario of ``set_name``, sorted by file name;
    ``ValueError`` naming the known sets for an unknown one."""
    sets = scenario_sets()
    if set_name not in sets:
        raise ValueError(f"no bundled scenario set {set_name!r}; known: {', '.join(sets)}")
    d = _root() / set_name
    names = sorted(f.name for f in d.iterdir() if f.name.endswith(".toml"))
    return tuple(f"{PREFIX}{set_name}/{n}" for n in names)


def is_bundled(name: str | Path) -> bool:
    """Whether ``name`` is a ``bundled:`` scenario name (not a file path)."""
    return str(name).startswith(PREFIX)


def bundled_path(name: str) -> Path:
    """The file of the bundled scenario ``bundled:<set>/<name>.toml`` (or ``<set>/<name>.toml``),
    as a path on disk (extracted for the process's lifetime if the package is zipped);
    ``ValueError`` naming the known scenarios of the set when there is no such file."""
    rel = name[len(PREFIX) :] if is_bundled(name) else name
    parts = rel.split("/")
    if len(parts) != 2 or not all(parts) or ".." in parts:
        raise ValueError(f"bundled scenario {name!r}: expected {PREFIX}SET/NAME.toml")
    members = set_members(parts[0])
    if f"{PREFIX}{rel}" not in members:
        known = ", ".join(m.rsplit("/", 1)[1] for m in members)
        raise ValueError(f"no bundled scenario {rel!r}; {parts[0]} has: {known}")
    return Path(_files.enter_context(resources.as_file(_root() / parts[0] / parts[1])))
