"""The result of one thrust allocation (section 6.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class AllocationResult:
    """Allocated thruster commands for one commanded ``tau = (X, Y, N)``.

    * ``tau_commanded``: the requested generalised force (4.4) [N, N, N m].
    * ``tau_achieved``: ``B f`` of the returned forces, i.e. what the thrusters deliver.
    * ``forces_n``: the rectangular forces ``f`` of section 6.2.1 (5 for CSE1: f1x, f1y, f2x,
      f2y, f3).
    * ``angles_rad``: per thruster; VSP ``atan2(f_y, f_x)`` (0 to the bow, clockwise
      positive), tunnel fixed at ``pi/2`` (Table 6.1, sign carried by ``u``), fixed propeller 0.
    * ``u``: per thruster normalised command; VSP in [0, 1], tunnel in [-1, 1], fixed
      propeller in ``[-F_rev / F_max, 1]``.
    * ``saturated``: the commanded tau could not be produced within the thruster limits.
    * ``solver``: which method produced the forces (``"pinv"``, ``"qp:daqp"``,
      ``"qp:daqp+slack"``, ``"pinv-fallback"``).
    * ``fallback``: the QP solver failed and the clipped pseudo-inverse was returned.
    """

    tau_commanded: Vec3
    tau_achieved: Vec3
    forces_n: tuple[float, ...]
    angles_rad: tuple[float, ...]
    u: tuple[float, ...]
    saturated: bool
    solver: str
    fallback: bool = False

    @property
    def tau_error(self) -> Vec3:
        """``tau_commanded - tau_achieved``."""
        c = self.tau_commanded
        a = self.tau_achieved
        return (c[0] - a[0], c[1] - a[1], c[2] - a[2])

    @property
    def tau_error_norm(self) -> float:
        """Euclidean norm of :attr:`tau_error` (mixed units; for diagnostics)."""
        return math.hypot(*self.tau_error)
