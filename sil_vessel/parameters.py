"""The SIL autopilot's MAVLink parameter protocol: a parameter table and its handlers. Pure.

:class:`ParamTable` holds named parameters (:class:`ParamSpec`: MAVLink name of at most 16
characters, ``MAV_PARAM_TYPE``, range, writable or not) and their values. The handlers take
the table state and a decoded message (pymavlink attribute names, ``get_type()``) and return a
:class:`ParamTransition` (new state, PARAM_VALUEs and STATUSTEXTs to send), in the style of
:mod:`sil_vessel.autopilot`:

* ``PARAM_REQUEST_LIST`` -> every PARAM_VALUE, ``param_index`` 0..count-1, ``param_count``.
* ``PARAM_REQUEST_READ`` -> one PARAM_VALUE; ``param_index = -1`` reads by ``param_id``,
  ``0..count-1`` by index. An unknown name or index gets no reply (as ArduPilot) and is
  counted (``unknown``).
* ``PARAM_SET`` -> the value is applied when the parameter is writable, ``param_type`` is the
  parameter's own type, the value is finite, integral for an integer type, and in range; the
  reply (to every link, as ArduPilot sends it) is the PARAM_VALUE actually in effect. A refused
  set replies the unchanged value, adds a STATUSTEXT ("Param write denied (NAME)" as ArduPilot
  for read-only, "Param out of range (NAME)", "Param type mismatch (NAME)", "Param value
  invalid (NAME)") and is counted (``rejected``). An unknown name: nothing, counted.
* Messages addressed to another system/component are counted (``not_for_us``) and ignored.

Value encoding (``param_value`` is a float32): integer parameters travel as their value
*converted* to float (``7 -> 7.0``), as ArduPilot does (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST),
not byte-wise reinterpreted as PX4 does (PARAM_ENCODE_BYTEWISE). Integers are exact up to 2**24.
A real value that arrives is stored as the shortest decimal that rounds to that float32
(:func:`shortest_decimal`: 0.3, not 0.30000001192), so the config holds what the operator
typed, bounds like 0.01 are reachable, and the reply carries exactly the float32 that was sent.

Departures from ArduPilot: ranges are enforced (ArduPilot stores any value); ``param_type``
must match (ArduPilot ignores it); there is no storage (a restart returns to the config).

Names: ArduPilot's where one has the same role and unit - ``SYSID_THISMAV``, ``SIM_SPEEDUP``,
``SIM_RATE_HZ`` (SITL), ``FS_TIMEOUT`` (Rover's failsafe timeout; here the setpoint failsafe of
:mod:`sil_vessel.autopilot`), ``PSC_POS_P`` / ``PSC_VEL_P`` (position error -> velocity,
velocity error -> acceleration, 1/s) and ``ATC_STR_ANG_P`` (heading error -> yaw rate, 1/s);
the others are ``SIL_*`` in SI units (ArduPilot's ``ATC_STR_RAT_*`` use other units).

:func:`table_from_config` builds the SIL's table from :class:`~sil_vessel.config.SilConfig`
(ranges are those of the config fields); :func:`config_from_table` writes the writable values
back, so the core rebuilds what uses them (failsafe timeout, setpoint limits, station keeping).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sil_vessel.autopilot import MAV_SEVERITY_WARNING, Text
from sil_vessel.config import FS_TIMEOUT_MAX_S, SilConfig

__all__ = ["FS_TIMEOUT_MAX_S"]  # re-exported: the bound of FS_TIMEOUT

# MAV_PARAM_TYPE (common.xml)
MAV_PARAM_TYPE_UINT8 = 1
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_UINT16 = 3
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_UINT32 = 5
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

#: integer MAV_PARAM_TYPEs the table supports -> their value range
INT_TYPE_RANGES: Mapping[int, tuple[int, int]] = {
    MAV_PARAM_TYPE_UINT8: (0, 255),
    MAV_PARAM_TYPE_INT8: (-128, 127),
    MAV_PARAM_TYPE_UINT16: (0, 65535),
    MAV_PARAM_TYPE_INT16: (-32768, 32767),
    MAV_PARAM_TYPE_UINT32: (0, 2**32 - 1),
    MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}
FLT_MAX = 3.4028234663852886e38
MAX_NAME_LEN = 16

PARAM_MESSAGES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})


def to_float32(x: float) -> float:
    """``x`` rounded to the nearest float32 (beyond the float32 range: +-inf)."""
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def shortest_decimal(x32: float) -> float:
    """The shortest decimal (as a float) that rounds to the float32 ``x32`` (``0.30000001192`` -> 0.3).

    Non-finite values are returned unchanged.
    """
    if not math.isfinite(x32):
        return x32
    for digits in range(1, 10):  # 9 significant digits always round-trip a float32
        y = float(f"{x32:.{digits}g}")
        if to_float32(y) == x32:
            return y
    return x32


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: MAVLink name, MAV_PARAM_TYPE, range ``lo..hi`` (``*_open``: strict).

    ``key`` is the dotted :class:`~sil_vessel.config.SilConfig` field it mirrors (``""``: a value
    derived from something else, always read-only).
    """

    name: str
    param_type: int
    lo: float
    hi: float
    writable: bool = False
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    doc: str = ""
    key: str = ""

    def __post_init__(self) -> None:
        if not (1 <= len(self.name) <= MAX_NAME_LEN) or not self.name.isascii() or "\0" in self.name:
            raise ValueError(f"parameter name must be 1..{MAX_NAME_LEN} ASCII characters, got {self.name!r}")
        if self.param_type != MAV_PARAM_TYPE_REAL32 and self.param_type not in INT_TYPE_RANGES:
            raise ValueError(f"{self.name}: unsupported MAV_PARAM_TYPE {self.param_type}")
        if not (self.lo <= self.hi):
            raise ValueError(f"{self.name}: lo must be <= hi, got {self.lo}, {self.hi}")
        if self.writable and not self.key:
            raise ValueError(f"{self.name}: a writable parameter needs a config key")

    @property
    def is_integer(self) -> bool:
        return self.param_type in INT_TYPE_RANGES

    def refusal(self, value: float) -> str | None:
        """Why ``value`` cannot be stored (``"invalid"``, ``"range"``), or None if it can."""
        if not math.isfinite(value):
            return "invalid"
        if self.is_integer:
            if not float(value).is_integer():
                return "invalid"
            tlo, thi = INT_TYPE_RANGES[self.param_type]
            if not tlo <= value <= thi:
                return "range"
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        return "range" if below or above else None


@dataclass(frozen=True, slots=True)
class ParamCounters:
    """Parameter messages ignored or refused, by reason."""

    unknown: int = 0
    rejected: int = 0
    not_for_us: int = 0


@dataclass(frozen=True, slots=True)
class ParamTable:
    """Parameters (declaration order = ``param_index``) and their current values."""

    specs: tuple[ParamSpec, ...]
    values: tuple[float, ...]
    counters: ParamCounters = ParamCounters()
    _index: Mapping[str, int] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.specs) != len(self.values):
            raise ValueError(f"{len(self.specs)} specs but {len(self.values)} values")
        if len(self.specs) > 65535:
            raise ValueError("at most 65535 parameters (param_count is a uint16)")
        index = {s.name: i for i, s in enumerate(self.specs)}
        if len(index) != len(self.specs):
            raise ValueError("parameter names must be unique")
        for s, v in zip(self.specs, self.values, strict=True):
            if s.is_integer and not (math.isfinite(v) and float(v).is_integer()):
                raise ValueError(f"{s.name}: integer parameter with value {v!r}")
        object.__setattr__(self, "_index", index)

    @property
    def count(self) -> int:
        return len(self.specs)

    def index_of(self, name: str) -> int | None:
        """``param_index`` of ``name`` (None: unknown)."""
        return self._index.get(name)

    def value(self, name: str) -> float:
        """The current value of ``name`` (KeyError if unknown)."""
        return self.values[self._index[name]]

    def with_value(self, index: int, value: float) -> ParamTable:
        """A copy with parameter ``index`` set to ``value`` (no checks: see :func:`on_param_set`)."""
        values = list(self.values)
        values[index] = int(value) if self.specs[index].is_integer else float(value)
        return dataclasses.replace(self, values=tuple(values))

    def counted(self, reason: str) -> ParamTable:
        c = self.counters
        return dataclasses.replace(self, counters=dataclasses.replace(c, **{reason: getattr(c, reason) + 1}))

    def param_value(self, index: int) -> ParamValue:
        """The PARAM_VALUE of parameter ``index``."""
        s = self.specs[index]
        return ParamValue(s.name, to_float32(float(self.values[index])), s.param_type, self.count, index)


@dataclass(frozen=True, slots=True)
class ParamValue:
    """A PARAM_VALUE to send (``value`` is the float32 carried in ``param_value``)."""

    name: str
    value: float
    param_type: int
    count: int
    index: int


@dataclass(frozen=True, slots=True)
class ParamTransition:
    """Result of one handler. ``broadcast``: send ``values`` to every link, else to the sender.

    ``changed`` is True when a value was written (the owner must apply the new table).
    """

    state: ParamTable
    values: tuple[ParamValue, ...] = ()
    texts: tuple[Text, ...] = ()
    broadcast: bool = False
    changed: bool = False
    handled: bool = True


def _for_us(ids: tuple[int, int], msg: Any) -> bool:
    sysid, compid = ids
    return msg.target_system in (0, sysid) and msg.target_component in (0, compid)


def _name(msg: Any) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).split(b"\0", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\0", 1)[0]


def on_request_list(ids: tuple[int, int], table: ParamTable, msg: Any) -> ParamTransition:
    """PARAM_REQUEST_LIST: every parameter, in index order, to the sender."""
    if not _for_us(ids, msg):
        return ParamTransition(table.counted("not_for_us"))
    return ParamTransition(table, tuple(table.param_value(i) for i in range(table.count)))


def on_request_read(ids: tuple[int, int], table: ParamTable, msg: Any) -> ParamTransition:
    """PARAM_REQUEST_READ by name (``param_index = -1``) or by index; unknown: no reply, counted."""
    if not _for_us(ids, msg):
        return ParamTransition(table.counted("not_for_us"))
    idx = msg.param_index
    index = table.index_of(_name(msg)) if idx == -1 else (idx if 0 <= idx < table.count else None)
    if index is None:
        return ParamTransition(table.counted("unknown"))
    return ParamTransition(table, (table.param_value(index),))


_REFUSAL_TEXT = {
    "read_only": "Param write denied ({})",
    "type": "Param type mismatch ({})",
    "invalid": "Param value invalid ({})",
    "range": "Param out of range ({})",
}


def on_param_set(ids: tuple[int, int], table: ParamTable, msg: Any) -> ParamTransition:
    """PARAM_SET: validate, apply, reply the value in effect to every link (see the module doc)."""
    if not _for_us(ids, msg):
        return ParamTransition(table.counted("not_for_us"))
    index = table.index_of(_name(msg))
    if index is None:
        return ParamTransition(table.counted("unknown"))
    spec = table.specs[index]
    value = msg.param_value
    reason: str | None
    if not spec.writable:
        reason = "read_only"
    elif msg.param_type != spec.param_type:
        reason = "type"
    elif not isinstance(value, int | float):
        reason = "invalid"
    else:
        value = shortest_decimal(to_float32(float(value)))
        reason = spec.refusal(value)
    if reason is not None:
        text = Text(MAV_SEVERITY_WARNING, _REFUSAL_TEXT[reason].format(spec.name))
        t = table.counted("rejected")
        return ParamTransition(t, (t.param_value(index),), (text,), broadcast=True)
    new = table.with_value(index, float(value))
    return ParamTransition(new, (new.param_value(index),), broadcast=True, changed=True)


_HANDLERS = {
    "PARAM_REQUEST_LIST": on_request_list,
    "PARAM_REQUEST_READ": on_request_read,
    "PARAM_SET": on_param_set,
}


def handle(ids: tuple[int, int], table: ParamTable, msg: Any) -> ParamTransition:
    """Dispatch one message for our ``ids = (system_id, component_id)``; others: ``handled=False``."""
    fn = _HANDLERS.get(msg.get_type())
    if fn is None:
        return ParamTransition(table, handled=False)
    return fn(ids, table, msg)


# ---- the SIL's parameters -----------------------------------------------------------------


def _config_field(cfg: SilConfig, key: str) -> tuple[Any, dataclasses.Field[Any]]:
    section_name, _, name = key.partition(".")
    section = getattr(cfg, section_name)
    fld = next(f for f in dataclasses.fields(section) if f.name == name)
    return getattr(section, name), fld


def _mirror(cfg: SilConfig, name: str, key: str, param_type: int, writable: bool) -> tuple[ParamSpec, float]:
    """A parameter mirroring config field ``key``, with that field's range, unit and doc."""
    value, fld = _config_field(cfg, key)
    meta = fld.metadata
    lo = meta.get("lo")
    hi = meta.get("hi")
    if param_type in INT_TYPE_RANGES:
        tlo, thi = INT_TYPE_RANGES[param_type]
        lo = tlo if lo is None else max(lo, tlo)
        hi = thi if hi is None else min(hi, thi)
    spec = ParamSpec(
        name,
        param_type,
        -FLT_MAX if lo is None else float(lo),
        FLT_MAX if hi is None else float(hi),
        writable=writable,
        lo_open=bool(meta.get("lo_open")),
        hi_open=bool(meta.get("hi_open")),
        unit=str(meta.get("unit", "")),
        doc=str(meta.get("doc", "")),
        key=key,
    )
    return spec, value


#: (name, config key, MAV_PARAM_TYPE, writable) of the parameters mirroring config fields
MIRRORED: tuple[tuple[str, str, int, bool], ...] = (
    ("SYSID_THISMAV", "mavlink.system_id", MAV_PARAM_TYPE_INT16, False),
    ("SIM_RATE_HZ", "sim.plant_rate_hz", MAV_PARAM_TYPE_INT16, False),
    ("FS_TIMEOUT", "autopilot.setpoint_timeout_s", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SP_DIST_MAX", "autopilot.max_setpoint_distance_m", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SP_SPD_MAX", "autopilot.max_setpoint_speed_mps", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SP_YRATE_MAX", "autopilot.max_setpoint_yaw_rate_rps", MAV_PARAM_TYPE_REAL32, True),
    ("PSC_POS_P", "station_keeping.position_gain_1ps", MAV_PARAM_TYPE_REAL32, True),
    ("PSC_VEL_P", "station_keeping.velocity_gain_1ps", MAV_PARAM_TYPE_REAL32, True),
    ("ATC_STR_ANG_P", "station_keeping.heading_gain_1ps", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SK_RATE_P", "station_keeping.yaw_rate_gain_1ps", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SK_SPD_MAX", "station_keeping.max_speed_mps", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_SK_YRATE_MAX", "station_keeping.max_yaw_rate_rps", MAV_PARAM_TYPE_REAL32, True),
    ("WP_RADIUS", "autopilot.waypoint_radius_m", MAV_PARAM_TYPE_REAL32, True),
    ("SIL_BATT_CAP_WH", "battery.capacity_wh", MAV_PARAM_TYPE_REAL32, False),
)
#: the largest SIL_MAN_*_MAX a parameter reports (a force bound, far beyond any model vessel)
MAX_FORCE_PARAM = 1e6


def table_from_config(cfg: SilConfig, tau_max: Sequence[float]) -> ParamTable:
    """The SIL's parameter table for ``cfg`` and the MANUAL_CONTROL force scale ``tau_max``.

    Read-only besides the mirrored ones: ``SIM_SPEEDUP`` (``sim.speedup``; 0 = ``"max"``) and
    ``SIL_MAN_X_MAX``/``Y``/``N`` (the forces MANUAL_CONTROL +-1000 maps to, from the
    thruster layout).
    """
    specs: list[ParamSpec] = []
    values: list[float] = []
    for name, key, ptype, writable in MIRRORED:
        spec, value = _mirror(cfg, name, key, ptype, writable)
        specs.append(spec)
        values.append(value)
    speedup = cfg.sim.speedup_factor
    specs.insert(2, ParamSpec("SIM_SPEEDUP", MAV_PARAM_TYPE_REAL32, 0.0, 1e6, doc="0 = max"))
    values.insert(2, 0.0 if math.isinf(speedup) else speedup)
    if len(tau_max) != 3:
        raise ValueError(f"tau_max must have three components, got {tau_max!r}")
    for axis, unit, t in zip("XYN", ("N", "N", "N m"), tau_max, strict=True):
        specs.append(
            ParamSpec(
                f"SIL_MAN_{axis}_MAX",
                MAV_PARAM_TYPE_REAL32,
                0.0,
                MAX_FORCE_PARAM,
                unit=unit,
                doc=f"MANUAL_CONTROL {axis} = +-1000 is +-this generalised force",
            )
        )
        values.append(float(t))
    return ParamTable(tuple(specs), tuple(values))


def config_from_table(cfg: SilConfig, table: ParamTable) -> SilConfig:
    """``cfg`` with every writable parameter's value written to its config field."""
    updates: dict[str, dict[str, Any]] = {}
    for spec, value in zip(table.specs, table.values, strict=True):
        if not spec.writable:
            continue
        section, _, name = spec.key.partition(".")
        updates.setdefault(section, {})[name] = int(value) if spec.is_integer else float(value)
    sections = {s: dataclasses.replace(getattr(cfg, s), **kw) for s, kw in updates.items()}
    return dataclasses.replace(cfg, **sections)
