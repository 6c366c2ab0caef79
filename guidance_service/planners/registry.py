"""The waypoint planners by name: every planner registers itself here, the guidance chooses here.

A registration (:class:`Registration`, a :class:`~guidance_service.planners.base.Planner`) says
which :class:`~guidance_service.guidance.stepwise.GuidanceParams` field holds its parameters
(``params_key``), which planners are asked when it is stuck (``default_fallback``, overridden by
``guidance.fallback``) and whether it is a method of its own (``guidance.method``,
``guidance-sim run --method``) or only a fallback. The thesis planners register in their
modules: ``nf`` / ``nf-original`` (:mod:`.navigation_function`), ``sf`` / ``sf-original``
(:mod:`.stream_function`), and the fallback ``straight`` (:mod:`.straight`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from guidance_service.params.schema import ParamError
from guidance_service.planners.base import PlannerInput, PlannerStep


@dataclass(frozen=True, slots=True)
class Registration:
    """One registered planner.

    ``label``: its name in the guidance's notes (the planner family, e.g. ``nf`` for
    ``nf-original``); ``params_key``: the GuidanceParams field with its parameters, ``None`` for a
    fallback-only planner, which gets the parameters of the planner that is stuck;
    ``method``: selectable as ``guidance.method`` (and run by ``--method all``);
    ``amends``: a fallback whose step only replaces the stuck step's waypoint (the decision
    record keeps the stuck planner's cost, candidates and notes); ``column``: its column in the
    report's Table 7.5 (empty: none); ``order``: its place in the listings (``--method all``
    runs the methods in this order)."""

    name: str
    label: str
    params_type: type
    params_key: str | None
    run: Callable[[PlannerInput, Any], PlannerStep]
    default_fallback: tuple[str, ...] = ()
    method: bool = True
    amends: bool = False
    column: str = ""
    order: int = 0

    def step(self, inp: PlannerInput, params: Any) -> PlannerStep:
        return self.run(inp, params)

    def params_of(self, guidance: Any) -> Any:
        """This planner's parameters in ``guidance`` (a GuidanceParams)."""
        if self.params_key is None:
            raise ParamError("guidance.method", f"{self.name!r} is a fallback only, it has no parameters")
        return getattr(guidance, self.params_key)


_REGISTRY: dict[str, Registration] = {}


def register(entry: Registration) -> Registration:
    """Add ``entry`` (a name registered twice is an error, unless it is the same entry)."""
    old = _REGISTRY.get(entry.name)
    if old is not None and old != entry:
        raise ValueError(f"planner {entry.name!r} registered twice")
    _REGISTRY[entry.name] = entry
    return entry


_LOADED: list[bool] = []


def _builtins() -> None:
    """Import the product's planner modules (each registers its planners on import), once."""
    if _LOADED:
        return
    from guidance_service.planners import navigation_function, straight, stream_function  # noqa: F401

    _LOADED.append(True)


def _sorted() -> list[Registration]:
    return sorted(_REGISTRY.values(), key=_order)


def _order(e: Registration) -> int:
    return e.order


def get(name: str, key: str = "guidance.method") -> Registration:
    """The planner registered as ``name``; :class:`ParamError` naming ``key`` and the choices if none."""
    _builtins()
    entry = _REGISTRY.get(name)
    if entry is None:
        raise ParamError(key, f"unknown planner {name!r}; choices: {', '.join(names())}")
    return entry


def names() -> tuple[str, ...]:
    """Every registered planner, in ``order``."""
    _builtins()
    return tuple(e.name for e in _sorted())


def methods() -> tuple[str, ...]:
    """The planners selectable as ``guidance.method`` (the thesis methods: ``--method all``)."""
    _builtins()
    return tuple(e.name for e in _sorted() if e.method)


def table_columns() -> tuple[tuple[str, str], ...]:
    """``(name, column label)`` of the planners with a column in the report's Table 7.5."""
    _builtins()
    return tuple((e.name, e.column) for e in _sorted() if e.column)


def params_keys() -> tuple[str, ...]:
    """The GuidanceParams fields that hold planner parameters (one per planner family)."""
    _builtins()
    return tuple(dict.fromkeys(e.params_key for e in _sorted() if e.params_key is not None))


def params_types() -> dict[str, type]:
    """``{params_key: params_type}`` of the planner families (the ``[planner.*]`` tables of a scenario)."""
    _builtins()
    return {e.params_key: e.params_type for e in _sorted() if e.params_key is not None}


def check_chain(chain: tuple[str, ...], key: str = "guidance.fallback") -> None:
    """:class:`ParamError` naming ``key[i]`` for a name in ``chain`` that is not registered."""
    for i, name in enumerate(chain):
        get(name, f"{key}[{i}]")
