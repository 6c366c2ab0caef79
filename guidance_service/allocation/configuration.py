"""Extended (rectangular) thrust configuration, thesis section 6.2.1 and Table 6.1.

Each VSP (any-angle thruster) at ``(l_x, l_y)`` is split into two independent force
components ``(f_x, f_y)`` with columns ``[1, 0, -l_y]`` (4.11) and ``[0, 1, l_x]`` (4.12);
a tunnel thruster adds one lateral column ``[0, 1, l_x]`` (4.12) and a fixed propeller one
longitudinal column ``[1, 0, -l_y]`` (4.11) with the force in ``[-F_rev, F_max]``. For CSE1 this is the
3x5 matrix of section 6.2.1,

    B = [[1, 0, 1, 0, 0], [0, 1, 0, 1, 1], [-l1y, l1x, -l2y, l2x, l3x]],
    f = [f1x, f1y, f2x, f2y, f3],  tau = B f = B K u,  K = diag(k1, k1, k2, k2, k3),

with ``k_i = F_i,max``. The columns follow the order of ``layout.thrusters``, so any number
of VSP, tunnel and fixed thrusters is supported. For the Otter (two fixed stern propellers at
``l_y = -+0.395 m``) ``B = [[1, 1], [0, 0], [0.395, -0.395]]``: rank 2, no sway force.

Angle convention (section 6.2): 0 towards the bow, clockwise (towards starboard) positive,
i.e. ``alpha_i = atan2(f_iy, f_ix)`` in BODY with y to starboard; a zero force has angle 0.
A tunnel thruster's angle is its fixed mounting angle ``pi/2`` (Table 6.1) and its sign lives
in ``u_i = f_i / F_i,max`` in [-1, 1]; a VSP has ``u_i = |f_i| / F_i,max`` in [0, 1]; a fixed
propeller has angle 0 and ``u_i = f_i / F_i,max`` in ``[-F_rev / F_max, 1]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from guidance_service.params import CSE1_THRUSTERS, ThrusterLayout

Vec3 = tuple[float, float, float]

TUNNEL_ANGLE_RAD = 0.5 * math.pi
"""Fixed angle reported for a tunnel thruster (Table 6.1); positive ``u`` pushes to starboard."""


@dataclass(frozen=True, slots=True)
class ThrusterConfiguration:
    """B, K and the column bookkeeping of the rectangular formulation (section 6.2.1).

    ``columns[i]`` holds the indices into ``f`` of thruster ``i`` (two for a VSP: x then y,
    one for a tunnel or a fixed propeller). ``B`` is 3 x n_f, ``k`` the diagonal of K (``F_max``
    per column); ``reverse_force_n`` per thruster is the limit against its positive direction
    (``F_max`` but for a fixed propeller with a smaller astern force).
    """

    layout: ThrusterLayout
    B: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    k: tuple[float, ...]
    columns: tuple[tuple[int, ...], ...]
    kinds: tuple[str, ...]
    max_force_n: tuple[float, ...]
    reverse_force_n: tuple[float, ...] = ()

    @property
    def rank(self) -> int:
        """Rank of B: 3 for a fully actuated layout, 2 for the Otter (no sway force)."""
        return int(np.linalg.matrix_rank(self.B_array))

    @property
    def n_forces(self) -> int:
        """Number of rectangular force components (5 for CSE1)."""
        return len(self.k)

    @property
    def n_thrusters(self) -> int:
        """Number of physical thrusters (3 for CSE1)."""
        return len(self.kinds)

    @property
    def B_array(self) -> np.ndarray:
        """B as a fresh 3 x n_f array."""
        return np.array(self.B, dtype=float)

    @property
    def K_array(self) -> np.ndarray:
        """K = diag(k) as a fresh n_f x n_f array."""
        return np.diag(np.array(self.k, dtype=float))

    def tau_from_forces(self, f: Sequence[float]) -> Vec3:
        """``tau = B f`` (section 6.2.1) for rectangular forces ``f`` [N]."""
        if len(f) != len(self.k):
            raise ValueError(f"expected {len(self.k)} forces, got {len(f)}")
        b0, b1, b2 = self.B
        X = Y = N = 0.0
        for j, fj in enumerate(f):
            fj = float(fj)
            X += b0[j] * fj
            Y += b1[j] * fj
            N += b2[j] * fj
        return (X, Y, N)

    def tau_from_u(self, u_rect: Sequence[float]) -> Vec3:
        """``tau = B K u`` for normalised rectangular inputs ``u_rect`` (section 6.2.1)."""
        if len(u_rect) != len(self.k):
            raise ValueError(f"expected {len(self.k)} inputs, got {len(u_rect)}")
        return self.tau_from_forces([kj * float(uj) for kj, uj in zip(self.k, u_rect, strict=True)])

    def setpoints(self, f: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Per-thruster ``(angles_rad, u)`` from rectangular forces, section 6.2.1.

        VSP: ``alpha = atan2(f_y, f_x)``, ``u = |f| / F_max``; tunnel: ``alpha = pi/2``,
        ``u = f / F_max``; fixed: ``alpha = 0``, ``u = f / F_max``. No clipping is done here.
        """
        angles: list[float] = []
        us: list[float] = []
        for cols, kind, fmax in zip(self.columns, self.kinds, self.max_force_n, strict=True):
            if kind == "vsp":
                fx = float(f[cols[0]])
                fy = float(f[cols[1]])
                angles.append(math.atan2(fy, fx))
                us.append(math.hypot(fx, fy) / fmax)
            else:
                angles.append(TUNNEL_ANGLE_RAD if kind == "tunnel" else 0.0)
                us.append(float(f[cols[0]]) / fmax)
        return tuple(angles), tuple(us)

    def clip_forces(self, f: Sequence[float]) -> tuple[tuple[float, ...], bool]:
        """Project forces onto the thruster limits; returns ``(f_clipped, was_clipped)``.

        A VSP force outside its circle ``|f_i| <= F_max`` is scaled back onto it (direction
        kept); a tunnel or fixed force is clamped to ``[-F_rev, F_max]`` (tunnel: ``F_rev = F_max``).
        """
        out = [float(x) for x in f]
        clipped = False
        rev = self.reverse_force_n or self.max_force_n
        for cols, kind, fmax, frev in zip(self.columns, self.kinds, self.max_force_n, rev, strict=True):
            if kind == "vsp":
                i, j = cols
                mag = math.hypot(out[i], out[j])
                if mag > fmax:
                    s = fmax / mag
                    out[i] *= s
                    out[j] *= s
                    clipped = True
            else:
                i = cols[0]
                if out[i] > fmax:
                    out[i] = fmax
                    clipped = True
                elif out[i] < -frev:
                    out[i] = -frev
                    clipped = True
        return tuple(out), clipped


def build_configuration(layout: ThrusterLayout = CSE1_THRUSTERS) -> ThrusterConfiguration:
    """Build B (section 6.2.1, columns (4.11)/(4.12)) and K from a thruster layout (Table 6.1)."""
    layout.validate()
    row_x: list[float] = []
    row_y: list[float] = []
    row_n: list[float] = []
    k: list[float] = []
    columns: list[tuple[int, ...]] = []
    kinds: list[str] = []
    fmax: list[float] = []
    frev: list[float] = []
    for t in layout.thrusters:
        if not (math.isfinite(t.max_force_n) and t.max_force_n > 0.0):
            raise ValueError(f"thruster {t.name!r}: max_force_n must be positive, got {t.max_force_n!r}")
        if not (math.isfinite(t.x_m) and math.isfinite(t.y_m)):
            raise ValueError(f"thruster {t.name!r}: position must be finite")
        start = len(k)
        if t.kind == "vsp":
            # f_x column (4.11) and f_y column (4.12)
            row_x += [1.0, 0.0]
            row_y += [0.0, 1.0]
            row_n += [-t.y_m, t.x_m]
            k += [t.max_force_n, t.max_force_n]
            columns.append((start, start + 1))
        elif t.kind == "tunnel":
            row_x.append(0.0)
            row_y.append(1.0)
            row_n.append(t.x_m)
            k.append(t.max_force_n)
            columns.append((start,))
        elif t.kind == "fixed":  # force along BODY x: column (4.11)
            row_x.append(1.0)
            row_y.append(0.0)
            row_n.append(-t.y_m)
            k.append(t.max_force_n)
            columns.append((start,))
        else:
            raise ValueError(f"thruster {t.name!r}: unknown kind {t.kind!r} (vsp, tunnel or fixed)")
        if not (math.isfinite(t.reverse_force_n) and t.reverse_force_n >= 0.0):
            raise ValueError(f"thruster {t.name!r}: reverse force must be >= 0, got {t.reverse_force_n!r}")
        kinds.append(t.kind)
        fmax.append(t.max_force_n)
        frev.append(t.reverse_force_n)
    return ThrusterConfiguration(
        layout=layout,
        B=(tuple(row_x), tuple(row_y), tuple(row_n)),
        k=tuple(k),
        columns=tuple(columns),
        kinds=tuple(kinds),
        max_force_n=tuple(fmax),
        reverse_force_n=tuple(frev),
    )


def tau_from_forces(f: Sequence[float], layout: ThrusterLayout = CSE1_THRUSTERS) -> Vec3:
    """``tau = B f`` for ``layout`` (convenience; build the configuration once on hot paths)."""
    return build_configuration(layout).tau_from_forces(f)
