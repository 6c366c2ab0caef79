"""The grid workspace of thesis section 4.6 and Table 7.2.

The workspace is ``L_x`` (north) by ``L_y`` (east) metres centred on ``center_m``, with grid
spacing ``d_x = L_x / N_x`` and ``d_y = L_y / N_y`` (Table 7.2 prints 0.02 m, which contradicts
``d = L / N`` = 0.2 m for L = 20 m, N = 100; we follow the formula). Grid nodes sit at
``center - L/2 + i d`` for ``i = 0..N`` (N + 1 nodes per axis, both edges and the centre
included), so a 20 m basin has nodes at -10.0, -9.8, ..., 10.0 and the thesis' start and target
points (e.g. (8, 0), (-8, 0)) are nodes.

``mode = "fixed"`` (the default) plans every step on this grid. ``mode = "follow"`` makes the
table a rule instead: every planning step gets its own grid around the current waypoint and the
target, placed by :func:`guidance_service.world.placement.follow_workspace` with the
:class:`FollowRule` below (``docs/open_water.md``); ``size_m``, ``cells`` and ``center_m`` are then
unused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guidance_service.params.schema import ParamError, field_spec

WORKSPACE_MODES = ("fixed", "follow")


@dataclass(frozen=True, slots=True)
class FollowRule:
    """How a following workspace is sized (``[workspace.follow]``; 0 = the derived value)."""

    leg_time_s: float = field_spec(
        5.0,
        lo=0.0,
        lo_open=True,
        hi=600.0,
        unit="s",
        doc="time of an n_r-cell step at the path speed: cell d = U leg_time_s / n_r "
        "(thesis: 0.2 m/s, 5 cells of 0.2 m = 5 s)",
    )
    cell_m: float = field_spec(
        0.0, lo=0.0, hi=10_000.0, unit="m", doc="grid spacing d; 0 = U leg_time_s / n_r rounded to 1/64 m"
    )
    margin_m: float = field_spec(
        0.0,
        lo=0.0,
        hi=1e6,
        unit="m",
        doc="grid beyond the current waypoint and the target on every side; "
        "0 = max(encounter assessment range, 2 n_r d)",
    )


@dataclass(frozen=True, slots=True)
class Workspace:
    """Rectangular grid workspace (Table 7.2)."""

    size_m: tuple[float, float] = field_spec(
        (20.0, 20.0), lo=0.0, lo_open=True, length=2, unit="m", doc="L_x (north), L_y (east)"
    )
    cells: tuple[int, int] = field_spec((100, 100), lo=2, hi=100_000, length=2, doc="N_x, N_y")
    center_m: tuple[float, float] = field_spec(
        (0.0, 0.0), length=2, unit="m", doc="centre of the workspace, north and east"
    )
    mode: str = field_spec(
        "fixed",
        choices=WORKSPACE_MODES,
        doc="fixed: plan on this grid; follow: a grid placed around the current waypoint and the "
        "target at every planning step (size_m, cells, center_m unused; rule: [workspace.follow])",
    )
    follow: FollowRule = field_spec(FollowRule(), doc="sizing rule of mode = follow")

    def validate(self) -> None:
        if any(v <= 0 for v in self.size_m):
            raise ParamError("size_m", "both sizes must be > 0")
        if self.mode not in WORKSPACE_MODES:
            raise ParamError("mode", f"must be one of {', '.join(WORKSPACE_MODES)}; got {self.mode!r}")

    @property
    def follows(self) -> bool:
        """Whether the grid is placed per planning step (``mode = "follow"``)."""
        return self.mode == "follow"

    @property
    def d_x(self) -> float:
        return self.size_m[0] / self.cells[0]

    @property
    def d_y(self) -> float:
        return self.size_m[1] / self.cells[1]

    @property
    def north_min_m(self) -> float:
        return self.center_m[0] - 0.5 * self.size_m[0]

    @property
    def east_min_m(self) -> float:
        return self.center_m[1] - 0.5 * self.size_m[1]

    @property
    def circumradius_m(self) -> float:
        """Radius of the circle through the workspace corners."""
        return 0.5 * math.hypot(self.size_m[0], self.size_m[1])

    def node(self, i: int, j: int) -> tuple[float, float]:
        """NED position of grid node ``(i, j)`` (i along north, j along east)."""
        return (self.north_min_m + i * self.d_x, self.east_min_m + j * self.d_y)

    def snap(self, north_m: float, east_m: float) -> tuple[int, int, float, float]:
        """:meth:`nearest_node` and its :meth:`node` position in one call (the same floats; the
        planners call it once per step): ``(i, j, north_m, east_m)``."""
        (size_n, size_e), (cells_n, cells_e) = self.size_m, self.cells
        d_n, d_e = size_n / cells_n, size_e / cells_e
        north_min = self.center_m[0] - 0.5 * size_n
        east_min = self.center_m[1] - 0.5 * size_e
        i = min(max(round((north_m - north_min) / d_n), 0), cells_n)
        j = min(max(round((east_m - east_min) / d_e), 0), cells_e)
        return i, j, north_min + i * d_n, east_min + j * d_e

    def nearest_node(self, north_m: float, east_m: float) -> tuple[int, int]:
        """Index of the grid node nearest to a point, clamped to the grid."""
        i = round((north_m - self.north_min_m) / self.d_x)
        j = round((east_m - self.east_min_m) / self.d_y)
        return (min(max(i, 0), self.cells[0]), min(max(j, 0), self.cells[1]))

    def contains(self, north_m: float, east_m: float) -> bool:
        """Whether a point lies inside the workspace rectangle (edges included)."""
        return (
            self.north_min_m - 1e-9 <= north_m <= self.north_min_m + self.size_m[0] + 1e-9
            and self.east_min_m - 1e-9 <= east_m <= self.east_min_m + self.size_m[1] + 1e-9
        )

    def in_grid(self, i: int, j: int) -> bool:
        return 0 <= i <= self.cells[0] and 0 <= j <= self.cells[1]

    def chebyshev_cells(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """``max(|x_a - x_b| / d_x, |y_a - y_b| / d_y)``: the grid distance of eqs. (5.6), (5.26)-(5.27)."""
        return max(abs(a[0] - b[0]) / self.d_x, abs(a[1] - b[1]) / self.d_y)
