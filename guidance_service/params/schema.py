"""Typed, validated parameter objects built from plain mappings (parsed TOML).

A parameter object is a frozen dataclass whose fields are declared with :func:`field_spec`
(default, allowed range, unit, one-line doc). :func:`from_mapping` builds one from a mapping,
rejecting unknown keys and bad values with a :class:`ParamError` whose message names the full
key (``planner.nf.kappa``) and the allowed range. Nested parameter objects are sub-tables.

This module is pure: reading a TOML file is :func:`guidance_service.params.load.load_toml`.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


class ParamError(ValueError):
    """A parameter failed validation. ``str(err)`` is one line naming the key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)


def field_spec(
    default: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    choices: tuple[Any, ...] | None = None,
    length: int | None = None,
    unit: str = "",
    doc: str = "",
) -> Any:
    """Declare a parameter field with its default, range and documentation.

    ``lo``/``hi`` bound numbers (and every element of a numeric tuple); ``*_open`` makes the
    bound strict. ``choices`` restricts a value to a set; ``length`` fixes a tuple's length.
    Mutable defaults are not allowed: use tuples.
    """
    meta = {
        "lo": lo,
        "hi": hi,
        "lo_open": lo_open,
        "hi_open": hi_open,
        "choices": choices,
        "length": length,
        "unit": unit,
        "doc": doc,
    }
    if dataclasses.is_dataclass(default) and not isinstance(default, type):
        return dataclasses.field(default_factory=lambda d=default: d, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _range_text(meta: Mapping[str, Any]) -> str:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        left = "(" if meta.get("lo_open") else "["
        right = ")" if meta.get("hi_open") else "]"
        return f"in {left}{lo}, {hi}{right}"
    if lo is not None:
        return f"{'>' if meta.get('lo_open') else '>='} {lo}"
    if hi is not None:
        return f"{'<' if meta.get('hi_open') else '<='} {hi}"
    return ""


def _check_number(key: str, value: Any, meta: Mapping[str, Any], want_int: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(key, f"expected a {'integer' if want_int else 'number'}, got {value!r}")
    if want_int and not isinstance(value, int):
        if not float(value).is_integer():
            raise ParamError(key, f"expected an integer, got {value!r}")
        value = int(value)
    if not math.isfinite(value):
        raise ParamError(key, f"must be finite, got {value!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    bad = False
    if lo is not None:
        bad |= value <= lo if meta.get("lo_open") else value < lo
    if hi is not None:
        bad |= value >= hi if meta.get("hi_open") else value > hi
    if bad:
        raise ParamError(key, f"must be {_range_text(meta)}, got {value!r}")
    return value if want_int else float(value)


def _convert(key: str, tp: Any, value: Any, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return None
        return _convert(key, args[0], value, meta)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ParamError(key, f"expected a table, got {value!r}")
        return from_mapping(tp, value, key)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ParamError(key, f"expected a list, got {value!r}")
        args = typing.get_args(tp)
        n = meta.get("length")
        if n is not None and len(value) != n:
            raise ParamError(key, f"expected {n} values, got {len(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            elem_types = [args[0]] * len(value)
        else:
            if len(args) != len(value):
                raise ParamError(key, f"expected {len(args)} values, got {len(value)}")
            elem_types = list(args)
        return tuple(
            _convert(f"{key}[{i}]", et, v, meta)
            for i, (et, v) in enumerate(zip(elem_types, value, strict=True))
        )
    if tp is float or tp is int:
        return _check_number(key, value, meta, tp is int)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamError(key, f"expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParamError(key, f"expected a string, got {value!r}")
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            raise ParamError(key, f"must be one of {', '.join(map(str, choices))}; got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], data: Mapping[str, Any], prefix: str = "") -> T:
    """Build parameter object ``cls`` from ``data``; unspecified fields keep their defaults.

    Raises :class:`ParamError` naming ``prefix.key`` for unknown keys and bad values.
    """
    if not isinstance(data, Mapping):
        raise ParamError(prefix, f"expected a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if name not in fields:
            renamed = getattr(cls, "RENAMED_KEYS", {}).get(name)
            if renamed is not None:
                new = f"{prefix}.{renamed}" if prefix else renamed
                raise ParamError(key, f"renamed: use {new}")
            allowed = ", ".join(sorted(fields))
            raise ParamError(key, f"unknown key (allowed: {allowed})")
        kwargs[name] = _convert(key, hints[name], value, fields[name].metadata)
    try:
        obj = cls(**kwargs)
    except ParamError:
        raise
    except (TypeError, ValueError) as exc:
        raise ParamError(prefix, str(exc)) from exc
    validate = getattr(obj, "validate", None)
    if callable(validate):
        try:
            validate()
        except ParamError as exc:
            key = f"{prefix}.{exc.key}" if prefix and exc.key else (exc.key or prefix)
            raise ParamError(key, str(exc).split(": ", 1)[-1]) from None
    return obj


def to_mapping(obj: Any) -> dict[str, Any]:
    """Plain-dict view of a parameter object (tuples become lists), e.g. to print or publish."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_mapping(v)
        elif isinstance(v, tuple):
            out[f.name] = [to_mapping(x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            out[f.name] = v
    return out


def describe(cls: type, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows ``(key, default, range/unit, doc)`` documenting a parameter class (for the README)."""
    rows: list[tuple[str, str, str, str]] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}" if prefix else f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(describe(tp, key))
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        meta = f.metadata
        rng = _range_text(meta)
        if meta.get("choices"):
            rng = "one of " + ", ".join(map(str, meta["choices"]))
        unit = meta.get("unit", "")
        rows.append((key, repr(default), " ".join(x for x in (rng, unit) if x), meta.get("doc", "")))
    return rows
