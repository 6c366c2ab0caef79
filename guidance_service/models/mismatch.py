"""Plant mismatch: a simulated plant whose coefficients differ from the controller's design model.

:func:`perturb` multiplies each rigid-body mass term (``mass_kg``, ``inertia_z_kgm2``), each
added-mass term (``X_udot``, ``Y_vdot``, ``Y_rdot``, ``N_rdot``) and each linear damping term
(``X_u``, ``Y_v``, ``Y_r``, ``N_v``, ``N_r``) of :class:`~guidance_service.params.VesselParams` by
its own factor drawn uniformly from ``[1 - F, 1 + F]`` with a :class:`random.Random` seeded with
``seed`` (drawn in the order of :data:`PERTURBED`, so a seed always gives the same factors). The
wind coefficients, ``x_g`` and ``N_vdot`` (unused by (4.6)) are kept. ``F = 0`` returns the
parameters unchanged and factors of exactly 1.
"""

from __future__ import annotations

import dataclasses
import random
from dataclasses import dataclass

from guidance_service.params import VesselParams

PERTURBED: tuple[str, ...] = (
    "mass_kg",
    "inertia_z_kgm2",
    "X_udot",
    "Y_vdot",
    "Y_rdot",
    "N_rdot",
    "X_u",
    "Y_v",
    "Y_r",
    "N_v",
    "N_r",
)
"""The coefficients :func:`perturb` scales, in the order their factors are drawn."""

MAX_FRACTION = 0.5
"""Largest mismatch fraction accepted (keeps every mass term positive)."""


@dataclass(frozen=True, slots=True)
class Mismatch:
    """A perturbed plant: the fraction, the seed, each coefficient's factor and the new params."""

    fraction: float
    seed: int
    factors: tuple[tuple[str, float], ...]
    params: VesselParams

    def summary(self) -> dict[str, object]:
        """Plain-dict view for the run's report (factors rounded to 6 digits)."""
        return {
            "fraction": self.fraction,
            "seed": self.seed,
            "factors": {k: round(f, 6) for k, f in self.factors},
        }


def perturb(params: VesselParams, fraction: float, seed: int) -> Mismatch:
    """Scale the coefficients of :data:`PERTURBED` by seeded factors in ``[1 - F, 1 + F]``.

    Raises ``ValueError`` for ``fraction`` outside ``[0, MAX_FRACTION]`` or a negative seed.
    """
    f = float(fraction)
    if not 0.0 <= f <= MAX_FRACTION:
        raise ValueError(f"plant mismatch fraction must be in [0, {MAX_FRACTION}], got {fraction!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"plant mismatch seed must be a non-negative integer, got {seed!r}")
    rng = random.Random(seed)
    factors = tuple((name, 1.0 + f * (2.0 * rng.random() - 1.0) if f > 0.0 else 1.0) for name in PERTURBED)
    new = dataclasses.replace(params, **{k: getattr(params, k) * x for k, x in factors})
    return Mismatch(f, seed, factors, new)
