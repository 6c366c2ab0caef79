"""Obstacles of the world model: circles moving at constant velocity (thesis section 4.6, 7.1)."""

from __future__ import annotations

import math
import operator
import struct
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import overload

import numpy as np

from guidance_service.frames import course_rad


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A circular obstacle (another vessel or a fixed object) in the local NED frame.

    ``radius_m`` is the radius the planners keep clear of (r_i of eq. (5.2), Tables 7.3-7.4),
    i.e. the obstacle's own size plus the safety margin.
    """

    id: str
    north_m: float
    east_m: float
    velocity_north_mps: float = 0.0
    velocity_east_mps: float = 0.0
    radius_m: float = 1.5

    def __post_init__(self) -> None:
        # one isfinite on the sum: NaN and inf propagate (only a sum overflowing 1e308 is a
        # false alarm, and such magnitudes are invalid anyway)
        total = self.north_m + self.east_m + self.velocity_north_mps + self.velocity_east_mps + self.radius_m
        if not math.isfinite(total):
            raise ValueError(f"obstacle {self.id!r}: non-finite position, velocity or radius")
        if self.radius_m < 0.0:
            raise ValueError(f"obstacle {self.id!r}: radius_m must be >= 0, got {self.radius_m}")

    @property
    def position(self) -> tuple[float, float]:
        return (self.north_m, self.east_m)

    @property
    def velocity(self) -> tuple[float, float]:
        return (self.velocity_north_mps, self.velocity_east_mps)

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.velocity_north_mps, self.velocity_east_mps)

    @property
    def course_rad(self) -> float:
        """Course over ground, clockwise from north; 0 for a stationary obstacle."""
        return course_rad(self.velocity_north_mps, self.velocity_east_mps)

    def predicted(self, dt_s: float) -> Obstacle:
        """The obstacle ``dt_s`` seconds later under constant velocity."""
        vn, ve = self.velocity_north_mps, self.velocity_east_mps
        return Obstacle(self.id, self.north_m + vn * dt_s, self.east_m + ve * dt_s, vn, ve, self.radius_m)


#: ``(north_m, east_m, velocity_north_mps, velocity_east_mps, radius_m)`` of one obstacle, as plain
#: floats (what the hot paths read instead of building an :class:`Obstacle`)
ObstacleState = Sequence[float]


def state_of(o: Obstacle) -> ObstacleState:
    """The :data:`ObstacleState` of ``o``."""
    return (o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps, o.radius_m)


#: up to this many obstacles, plain-float loops beat numpy calls
_FEW = 12

_SLOTS = tuple(Obstacle.__dict__[name].__set__ for name in Obstacle.__slots__)


def _trusted_obstacle(
    oid: str, north_m: float, east_m: float, vn: float, ve: float, radius_m: float
) -> Obstacle:
    """An ``Obstacle`` from values already validated (finite, radius >= 0), without re-checking."""
    o = object.__new__(Obstacle)
    s_id, s_n, s_e, s_vn, s_ve, s_r = _SLOTS
    s_id(o, oid)
    s_n(o, north_m)
    s_e(o, east_m)
    s_vn(o, vn)
    s_ve(o, ve)
    s_r(o, radius_m)
    return o


def _columns(obs: Sequence[Obstacle]) -> np.ndarray:
    """``(5, N)``, writeable: north, east, v_north, v_east, radius. One list per attribute (the
    fastest way to read many slotted objects), packed straight into the array's buffer (cheaper
    than ``np.array`` of the lists; the same doubles)."""
    n = len(obs)
    cols = np.empty((5, n))
    struct.pack_into(
        f"{5 * n}d",
        cols,
        0,
        *[o.north_m for o in obs],
        *[o.east_m for o in obs],
        *[o.velocity_north_mps for o in obs],
        *[o.velocity_east_mps for o in obs],
        *[o.radius_m for o in obs],
    )
    return cols


def obstacle_values(obstacles: Sequence[Obstacle]) -> np.ndarray:
    """The ``(N, 5)`` float table ``north, east, v_north, v_east, radius`` of ``obstacles``: the
    (read-only) :attr:`ObstacleArrays.values` of an ``ObstacleArrays``, else a new array (one
    tuple per obstacle for a few, one list per column for many: the cheaper way each)."""
    if isinstance(obstacles, ObstacleArrays):
        return obstacles.values
    if len(obstacles) <= _FEW:
        rows = [
            (o.north_m, o.east_m, o.velocity_north_mps, o.velocity_east_mps, o.radius_m) for o in obstacles
        ]
        return np.array(rows, dtype=float).reshape(len(rows), 5)
    obs = obstacles if isinstance(obstacles, tuple | list) else tuple(obstacles)
    return _columns(obs).T.copy()


def _checked_values(cols: np.ndarray, obs: Sequence[Obstacle]) -> np.ndarray:
    """The read-only ``(N, 5)`` table of predicted columns; ``ValueError`` naming the first
    obstacle whose position is not finite."""
    pos = cols[:2]
    if not math.isfinite(float(pos.sum())):  # one check; then find the culprit
        bad = np.flatnonzero(~np.isfinite(pos).all(axis=0))
        if bad.size:
            raise ValueError(f"obstacle {obs[int(bad[0])].id!r}: non-finite position, velocity or radius")
    values = cols.T.copy()
    values.flags.writeable = False
    return values


@dataclass(frozen=True, slots=True, eq=False)
class ObstacleArrays(Sequence[Obstacle]):
    """Obstacles of one instant as columns: the form the planners and the assessment compute on.

    An immutable sequence of :class:`Obstacle` (indexing and iteration build the objects on
    demand, equal to the ones it was made of); ``values`` is the read-only ``(N, 5)`` float64
    table ``north_m, east_m, velocity_north_mps, velocity_east_mps, radius_m`` (one row per
    obstacle, in order) and ``ids`` the ids. Build it with :meth:`of`; :meth:`predicted` moves
    every obstacle at once (the same floats as :meth:`Obstacle.predicted`). The constructor
    checks its input like :class:`Obstacle` does (``ValueError``) and keeps a read-only copy of a
    writeable ``values``.
    """

    ids: tuple[str, ...]
    values: np.ndarray
    _index: dict[str, int] | None = field(default=None, repr=False)
    _objects: dict[int, Obstacle] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.values)
        ids = tuple(self.ids)
        if v.dtype != np.float64 or v.shape != (len(ids), 5):
            raise ValueError(
                f"ObstacleArrays: values must be float64 of shape ({len(ids)}, 5), got {v.dtype} {v.shape}"
            )
        if not np.isfinite(v).all():
            raise ValueError("ObstacleArrays: non-finite position, velocity or radius")
        if (v[:, 4] < 0.0).any():
            raise ValueError("ObstacleArrays: radius_m must be >= 0")
        if v.flags.writeable:
            v = v.copy()
            v.flags.writeable = False
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "values", v)

    @staticmethod
    def _trusted(
        ids: tuple[str, ...], values: np.ndarray, index: dict[str, int] | None = None
    ) -> ObstacleArrays:
        """Construct from a read-only table built from validated obstacles (no checks)."""
        a = object.__new__(ObstacleArrays)
        object.__setattr__(a, "ids", ids)
        object.__setattr__(a, "values", values)
        object.__setattr__(a, "_index", index)
        object.__setattr__(a, "_objects", {})
        return a

    @staticmethod
    def of(obstacles: Sequence[Obstacle]) -> ObstacleArrays:
        """The columns of ``obstacles`` (returned as is if it already is an ``ObstacleArrays``)."""
        if isinstance(obstacles, ObstacleArrays):
            return obstacles
        obs = obstacles if isinstance(obstacles, tuple | list) else tuple(obstacles)
        values = obstacle_values(obs)
        values.flags.writeable = False
        return ObstacleArrays._trusted(tuple([o.id for o in obs]), values)

    @staticmethod
    def predicted_from(obstacles: Sequence[Obstacle], dt_s: float) -> ObstacleArrays:
        """``ObstacleArrays.of(obstacles).predicted(dt_s)`` in one pass (plain floats for a few
        obstacles: fewer numpy calls)."""
        if isinstance(obstacles, ObstacleArrays):
            return obstacles.predicted(dt_s)
        if not isinstance(obstacles, tuple | list):
            obstacles = tuple(obstacles)
        if len(obstacles) > _FEW:
            cols = _columns(obstacles)
            pos = cols[:2]
            pos += cols[2:4] * dt_s  # north + v_north * dt, east + v_east * dt, in place
            return ObstacleArrays._trusted(tuple([o.id for o in obstacles]), _checked_values(cols, obstacles))
        rows = [
            (
                o.north_m + o.velocity_north_mps * dt_s,
                o.east_m + o.velocity_east_mps * dt_s,
                o.velocity_north_mps,
                o.velocity_east_mps,
                o.radius_m,
            )
            for o in obstacles
        ]
        for o, row in zip(obstacles, rows, strict=True):
            if not math.isfinite(row[0] + row[1]):
                raise ValueError(f"obstacle {o.id!r}: non-finite position, velocity or radius")
        values = np.array(rows, dtype=float).reshape(len(rows), 5)
        values.flags.writeable = False
        return ObstacleArrays._trusted(tuple([o.id for o in obstacles]), values)

    def predicted(self, dt_s: float) -> ObstacleArrays:
        """Every obstacle ``dt_s`` seconds later under constant velocity (:meth:`Obstacle.predicted`).

        Raises ``ValueError`` naming the first obstacle whose predicted position is not finite."""
        v = self.values
        out = v.copy()
        out[:, 0] += v[:, 2] * dt_s
        out[:, 1] += v[:, 3] * dt_s
        if not math.isfinite(float(out[:, :2].sum())):  # one check; then find the culprit
            bad = np.flatnonzero(~np.isfinite(out[:, :2]).all(axis=1))
            if bad.size:
                oid = self.ids[int(bad[0])]
                raise ValueError(f"obstacle {oid!r}: non-finite position, velocity or radius")
        out.flags.writeable = False
        return ObstacleArrays._trusted(self.ids, out, self._index)

    @property
    def id_index(self) -> Mapping[str, int]:
        """Obstacle id -> position (the last one for a repeated id, like a dict comprehension)."""
        idx = self._index
        if idx is None:
            idx = dict(zip(self.ids, range(len(self.ids)), strict=True))
            object.__setattr__(self, "_index", idx)
        return idx

    def states(self, positions: Sequence[int]) -> list[ObstacleState]:
        """The :data:`ObstacleState` of the obstacles at ``positions`` (one numpy call)."""
        if not positions:
            return []
        return self.values[list(positions)].tolist()

    def by_id(self, ids: Iterable[str]) -> dict[str, Obstacle]:
        """The obstacles with these ids (ids not present are left out)."""
        index = self.id_index
        return {oid: self[index[oid]] for oid in ids if oid in index}

    def __len__(self) -> int:
        return len(self.ids)

    @overload
    def __getitem__(self, k: int) -> Obstacle: ...
    @overload
    def __getitem__(self, k: slice) -> tuple[Obstacle, ...]: ...
    def __getitem__(self, k: int | slice) -> Obstacle | tuple[Obstacle, ...]:
        if isinstance(k, slice):
            return tuple(self[i] for i in range(*k.indices(len(self.ids))))
        o = self._objects.get(k)  # built once, on demand (a cache: the sequence is immutable)
        if o is None:
            n = len(self.ids)
            i = operator.index(k)
            if i < 0:
                i += n
            if not 0 <= i < n:
                raise IndexError("ObstacleArrays index out of range")
            o = self._objects.get(i)
            if o is None:
                o = _trusted_obstacle(self.ids[i], *self.values[i].tolist())
                self._objects[i] = o
        return o

    def __iter__(self) -> Iterator[Obstacle]:
        for oid, row in zip(self.ids, self.values.tolist(), strict=True):
            yield _trusted_obstacle(oid, *row)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ObstacleArrays):
            return self.ids == other.ids and bool(np.array_equal(self.values, other.values))
        if isinstance(other, tuple):
            return len(other) == len(self.ids) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]


def obstacles_by_id(obstacles: Sequence[Obstacle], ids: Iterable[str]) -> dict[str, Obstacle]:
    """``{o.id: o for o in obstacles if o.id in ids}`` (the last one for a repeated id), reading
    only the wanted rows of an :class:`ObstacleArrays`."""
    if isinstance(obstacles, ObstacleArrays):
        return obstacles.by_id(ids)
    wanted = ids if isinstance(ids, set | frozenset | dict) else set(ids)
    return {o.id: o for o in obstacles if o.id in wanted}


@dataclass(frozen=True, slots=True)
class OwnShip:
    """Own-ship kinematics as the planners and the encounter assessment see them (NED)."""

    north_m: float
    east_m: float
    heading_rad: float
    velocity_north_mps: float = 0.0
    velocity_east_mps: float = 0.0

    @property
    def position(self) -> tuple[float, float]:
        return (self.north_m, self.east_m)

    @property
    def velocity(self) -> tuple[float, float]:
        return (self.velocity_north_mps, self.velocity_east_mps)

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.velocity_north_mps, self.velocity_east_mps)

    @property
    def course_rad(self) -> float:
        """Course over ground; the heading when (nearly) stationary."""
        if self.speed_mps < 1e-6:
            return self.heading_rad % (2.0 * math.pi)
        return course_rad(self.velocity_north_mps, self.velocity_east_mps)
