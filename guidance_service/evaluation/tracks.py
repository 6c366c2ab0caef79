"""Recorded-trajectory inputs of the evaluator: own ship, targets, mission (NED, metres, seconds).

Arrays are converted to read-only float64 arrays and validated at construction (finite, one
dimension, equal lengths, strictly increasing times); a bad input raises ``ValueError`` naming
the field. Velocities not given are finite differences of the positions (``numpy.gradient``):
the evaluator judges course and speed over ground.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _array(name: str, value: object, n: int | None) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: {a.shape[0]} samples, expected {n}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    a.setflags(write=False)
    return a


def _times(name: str, value: object) -> np.ndarray:
    t = _array(name, value, None)
    if t.shape[0] < 2:
        raise ValueError(f"{name}: need at least 2 samples")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError(f"{name}: times must be strictly increasing")
    return t


def _velocities(
    who: str, t: np.ndarray, n_m: np.ndarray, e_m: np.ndarray, vn: object, ve: object
) -> tuple[np.ndarray, np.ndarray]:
    if (vn is None) != (ve is None):
        raise ValueError(f"{who}: give both velocity_north_mps and velocity_east_mps or neither")
    if vn is None:
        a, b = np.gradient(n_m, t), np.gradient(e_m, t)
        a.setflags(write=False)
        b.setflags(write=False)
        return a, b
    return _array(f"{who} velocity_north_mps", vn, t.shape[0]), _array(
        f"{who} velocity_east_mps", ve, t.shape[0]
    )


@dataclass(frozen=True, slots=True, eq=False)
class OwnTrajectory:
    """Own ship: times, NED position, heading (rad), velocity over ground (NED, m/s)."""

    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    heading_rad: np.ndarray
    velocity_north_mps: np.ndarray | None = None
    velocity_east_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        t = _times("own t_s", self.t_s)
        n = t.shape[0]
        put(self, "t_s", t)
        for name in ("north_m", "east_m", "heading_rad"):
            put(self, name, _array(f"own {name}", getattr(self, name), n))
        vn, ve = _velocities(
            "own", t, self.north_m, self.east_m, self.velocity_north_mps, self.velocity_east_mps
        )
        put(self, "velocity_north_mps", vn)
        put(self, "velocity_east_mps", ve)

    @property
    def speed_mps(self) -> np.ndarray:
        """Speed over ground."""
        return np.hypot(self.velocity_north_mps, self.velocity_east_mps)  # type: ignore[arg-type]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True, slots=True, eq=False)
class TargetTrajectory:
    """A target ship: id, times, NED position, velocity, keep-out radius r_i (hull overlap below it)."""

    id: str
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    velocity_north_mps: np.ndarray | None = None
    velocity_east_mps: np.ndarray | None = None
    radius_m: float = 0.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        who = f"target {self.id!r}"
        t = _times(f"{who} t_s", self.t_s)
        put(self, "t_s", t)
        for name in ("north_m", "east_m"):
            put(self, name, _array(f"{who} {name}", getattr(self, name), t.shape[0]))
        vn, ve = _velocities(
            who, t, self.north_m, self.east_m, self.velocity_north_mps, self.velocity_east_mps
        )
        put(self, "velocity_north_mps", vn)
        put(self, "velocity_east_mps", ve)
        r = float(self.radius_m)
        if not (math.isfinite(r) and r >= 0.0):
            raise ValueError(f"{who}: radius_m must be finite and >= 0, got {self.radius_m!r}")
        put(self, "radius_m", r)

    @classmethod
    def constant_velocity(
        cls,
        id: str,
        t_s: Sequence[float] | np.ndarray,
        north_m: float,
        east_m: float,
        velocity_north_mps: float,
        velocity_east_mps: float,
        radius_m: float = 0.0,
    ) -> TargetTrajectory:
        """A target holding course and speed from ``(north_m, east_m)`` at ``t = 0``."""
        t = np.asarray(t_s, dtype=float)
        return cls(
            id,
            t,
            north_m + velocity_north_mps * t,
            east_m + velocity_east_mps * t,
            np.full_like(t, velocity_north_mps),
            np.full_like(t, velocity_east_mps),
            radius_m,
        )

    def at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position and velocity linearly interpolated at ``t_s`` (which must lie in the recorded span)."""
        if t_s[0] < self.t_s[0] - 1e-9 or t_s[-1] > self.t_s[-1] + 1e-9:
            raise ValueError(
                f"target {self.id!r}: recorded over [{self.t_s[0]}, {self.t_s[-1]}] s, "
                f"own ship over [{t_s[0]}, {t_s[-1]}] s"
            )
        if t_s.shape == self.t_s.shape and np.array_equal(t_s, self.t_s):
            return self.north_m, self.east_m, self.velocity_north_mps, self.velocity_east_mps  # type: ignore[return-value]
        return tuple(  # type: ignore[return-value]
            np.interp(t_s, self.t_s, a)
            for a in (self.north_m, self.east_m, self.velocity_north_mps, self.velocity_east_mps)
        )


@dataclass(frozen=True, slots=True)
class Mission:
    """Start and goal (NED, m), the planned speed (m/s) and the arrival radius (m) of the run."""

    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    speed_mps: float
    arrival_radius_m: float = 0.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in ("start_m", "goal_m"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 2 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"mission {name}: expected two finite numbers (north, east)")
            put(self, name, v)
        if not (math.isfinite(self.speed_mps) and self.speed_mps > 0.0):
            raise ValueError(f"mission speed_mps must be finite and > 0, got {self.speed_mps!r}")
        if not (math.isfinite(self.arrival_radius_m) and self.arrival_radius_m >= 0.0):
            raise ValueError(
                f"mission arrival_radius_m must be finite and >= 0, got {self.arrival_radius_m!r}"
            )

    @property
    def straight_length_m(self) -> float:
        return math.hypot(self.goal_m[0] - self.start_m[0], self.goal_m[1] - self.start_m[1])

    @property
    def straight_time_s(self) -> float:
        """Straight-line transit time at the planned speed."""
        return self.straight_length_m / self.speed_mps
