"""Stream-function stepwise waypoint planner: thesis section 5.2, eqs. (5.8)-(5.27), Algorithm 3.

Frame and complex coordinates
-----------------------------
Points are complex numbers ``z = x + i y`` with x north and y east (NED), so ``arg(z - z0)`` is
the bearing of ``z`` from ``z0``. All formulas of section 5.2 are coordinate formulas and hold
unchanged; only the *picture* is mirrored compared to the math convention (see
:mod:`guidance_service.planners.vortex` for what this means for the vortex sign).

Derivation of the stream function
---------------------------------
*Sink at the target* (5.17): ``f(z) = -C ln(z - z_t)`` with ``C = sink_strength > 0`` (the
thesis writes ``C < 0`` for a sink in (5.17) and ``-C`` with ``C > 0`` in (5.21); we use the
magnitude). Its stream function is ``psi_s = Im f = -C arg(z - z_t)``.

*Circle theorem* (5.19) for an obstacle ``|z - b| = a``:
``w(z) = f(z) + conj(f)(a^2/(z - b) + conj(b))`` with ``conj(f)(zeta) = conj(f(conj(zeta))) =
-C ln(zeta - conj(z_t))``. Let ``eta(z) = b + a^2 (z - b)/|z - b|^2``, the inverse point of ``z``
in the circle; then ``a^2/(z - b) + conj(b) = conj(eta)`` and
``Im[-C ln(conj(eta) - conj(z_t))] = +C arg(eta - z_t)``, so

    psi = -C arg(z - z_t) + C arg(eta(z) - z_t),

which is (5.21) for ``z_t = 0`` (the thesis' ``atan`` of the ratio). Equivalently the image
system is a sink at the inverse point ``z_t* = b + a^2 / conj(z_t - b)`` and a source at ``b``,
``w_c = -C ln(z - z_t*) + C ln(z - b) + const``, used for the flow velocity below. We keep the
*perturbation* ``psi_c,i = C arg((eta - z_t)/(b - z_t))``: the constant ``C arg(b - z_t)`` is
subtracted so the term vanishes far from the obstacle (``eta -> b``), which is what makes the
addition and thresholding of (5.22) nearly continuous. For ``|z - b| >= a`` and ``|b - z_t| > a``
the ratio has a positive real part, so the principal ``arg`` is continuous there (no branch cut).
The theorem needs the target outside the circle: ``a`` is clamped to ``0.9 |b - z_t|``.

*Moving obstacle* (5.23): ``w_d = -v_o (a^2/(z - b) + conj(b))`` with ``v_o = v_north + i v_east``;
dropping the constant ``-v_o conj(b)``, ``psi_d,i = -Im[v_o a^2/(z - b)]`` (a doublet that
vanishes at infinity).

*Vortex* (5.24): ``psi_v,i = C_vi ln(|z - b|^2 / l_i^2)``, the stream function of the point
vortex ``w = 2 i C_vi ln(z - b)`` shifted by a constant so that it is zero at the threshold
``|z - b| = l_i`` (continuous thresholding). Signs and magnitudes: :mod:`.vortex`.

*Addition and thresholding* (5.22)/(5.25):
``psi_v(p) = psi_s(p) + sum_i c_i(p) (psi_c,i + psi_d,i + psi_v,i)``, ``c_i(p) = [|p - p_i| <= l_i]``.
The sink term is not thresholded: it is the flow towards the target in the whole workspace (the
thesis' sum of per-obstacle stream functions would otherwise make the field vanish outside all
ranges).

*Branch cut*: ``psi_s`` is multi-valued (``arg`` jumps by 2 pi across the ray behind the target).
Waypoint choice only needs ``psi_v(p_w) - psi_v(p_c)``; its sink part is computed as
``-C arg((z_w - z_t)/(z_c - z_t))``, the wrapped angle difference, so crossing the cut costs
nothing. All other terms are single valued.

Parameters without thesis values: ``C = sink_speed_mps |p_c - p_t|`` (re-set at every step;
``sink_speed_mps = 0``: the fixed ``sink_strength``), ``a = circle_factor r``, ``l_i =
influence_factor a`` (5.22); obstacles that can affect neither the ring's stream values nor
its exclusion are pruned first. Their tuning: ``docs/planners.md``.

Waypoint choice (5.26)-(5.27)
-----------------------------
If ``max(|x_c - x_t|/d_x, |y_c - y_t|/d_y) < n_r`` the next waypoint is the target (5.27)
(unless the straight segment to it is blocked, see below: then the planner holds and flags
``stuck``). Otherwise the candidates are the ``8 n_r`` grid nodes on the Chebyshev ring of radius
``n_r`` around the current waypoint snapped to the grid, minus

* those outside the workspace;
* those blocked by an obstacle: the candidate lies inside an obstacle's keep-out circle
  (``r + clearance``) at its current position or at its position predicted ``step_dt_s`` ahead;
  or the straight segment to the candidate, sailed at the constant speed
  ``v = n_r min(d_x, d_y) / step_dt_s`` (an orthogonal ring step takes ``step_dt_s``, the time
  the runner expects between waypoints; a diagonal one sqrt(2) times that), comes within the
  keep-out radius of the obstacle moving at constant velocity; or the candidate lies inside
  ``|z - b| < a`` (where the circle-theorem field is not physical) while the current waypoint is
  outside that circle;
* (``downstream_only``, a deviation from the thesis) those *upstream*: with a non-negative
  component along the flow velocity at ``p_c`` required. ``|psi_v(p_w) - psi_v(p_c)|`` cannot
  tell the two directions of a streamline apart and the thesis relies on ``gamma2`` alone;
  with a strong vortex the upstream branch of the streamline (which leads *ahead* of a crossing
  vessel) is often closer to the target, and the rollouts took it. The filter is skipped near a
  stagnation point and when it would leave no candidate.

Additions to the candidate exclusion (off at 0 / False, the thesis): the keep-out radius is
``r + clearance_m`` (default 0.3 m: the Bezier path bulges past the straight legs and the vessel
lags it); with ``turn_rate_rps`` own ship first turns from its course onto the leg, nearly
stopped, for ``|turn| / turn_rate_rps`` seconds (the controller's yaw-rate limit slows sharp
corners almost to a stop), during which the obstacles move past ``p_c``; the straight run then
starts from where they are after the turn.

COLREGs rules on the candidates (``Variant.COLREGS``, additions to the vortices; a rule that
would leave no candidate is skipped and noted): when own ship gives way in a crossing or
overtakes, candidates whose segment crosses the other vessel's course line ahead of its bow are
removed (``give_way_not_ahead``; the vortex bends the flow astern, this keeps a fast crosser from
being cut ahead of anyway); when own ship stands on (Rule 17(a)) it keeps the candidates within
``stand_on_half_angle_deg`` of its course (the circle-theorem flow alone would bend the course;
suspended while own ship gives way to another vessel with a CPA below ``suspend_cpa_m``) until
Rule 17(b) applies (:func:`~guidance_service.planners.vortex.stand_on_acts`, the decision
module's :func:`~guidance_service.planners.colregs_filter.stand_on_acts` with clearance
``stand_on_cpa_factor * a``), then it may not turn to port for a vessel on its port side (Rule
17(c)) and, overtaken, keeps only the candidates out of the other's track
(:func:`~guidance_service.planners.colregs_filter.turn_away`).

The cost is ``|psi_v(p_w) - psi_v(p_c)| + gamma2 ||p_w - p_t||``, plus (an addition; 0 = the
thesis) ``turn_weight |turn(p_w)|``, the angle between own course and the leg to ``p_w``, which
cuts the zig-zag of nearly equal ring cells; ties go to the first ring cell. ``PlannerStep.cost``
includes the penalty.

Stuck flag: the step is ``stuck`` when the chosen waypoint does not reduce the distance to the
target *and* either the flow speed at the current waypoint is below ``stagnation_speed_frac``
times the bare sink speed ``C / |z_c - z_t|`` (a stagnation point) or the step reverses own
ship's course by more than ``reverse_angle_deg`` (oscillation about a stagnation point). With
no admissible candidate the planner holds the current waypoint (``cost = inf``) and flags
``stuck``; the caller applies its fallback.

``Variant.ORIGINAL`` is the thesis' baseline: no vortex terms (all ``C_vi = 0``).

Implementation: the candidate x obstacle math runs in the numba kernels of
:mod:`~guidance_service.planners._sf_kernels` (``docs/planners.md``); the numpy field functions
here (:func:`build_field`, :func:`obstacle_stream`, :func:`stream_grid`, :func:`flow_velocity`)
serve plots and the tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar, NamedTuple

import numpy as np

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.frames import angle_diff, bearing_rad
from guidance_service.params.schema import ParamError, field_spec
from guidance_service.planners import _sf_kernels as _k
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant, encounter_states
from guidance_service.planners.colregs_filter import (
    STAND_ON_RENAMED,
    StandOnParams,
    acted_on,
    altered_from,
    bow_line,
    crosses_ahead,
    no_port_turn,
    stand_on_acts,
    turn_away,
    turn_away_side,
    within_course,
)
from guidance_service.planners.registry import Registration, register
from guidance_service.planners.vortex import choice_list, strength_pairs, vortex_strengths
from guidance_service.world import Obstacle, OwnShip, Workspace
from guidance_service.world.obstacles import ObstacleArrays, ObstacleState, obstacle_values

#: fraction of |b - z_t| to which the circle radius is clamped when the target is near an obstacle
_TARGET_CLAMP = 0.9
_TINY = 1e-18


@dataclass(frozen=True, slots=True)
class StreamFunctionParams:
    """Tuning of the stream-function planner (Table 7.4 defaults where the thesis has them)."""

    RENAMED_KEYS: ClassVar[dict[str, str]] = {**STAND_ON_RENAMED, "stand_on_tcpa_s": "stand_on.act_tcpa_s"}

    vortex: tuple[float, ...] = field_spec(
        (),
        lo=-10.0,
        hi=10.0,
        unit="m^2/s",
        doc="C_vi overrides in obstacle order (Table 7.4); empty = automatic (COLREGs) choice",
    )
    gamma2: float = field_spec(0.2, lo=0.0, unit="m/s", doc="gamma_2, weight of ||p_w - p_t|| in (5.26)")
    n_h: int = field_spec(5, lo=0, hi=10_000, doc="Table 7.4 lists it; unused by the SF equations")
    n_r: int = field_spec(5, lo=1, hi=1000, doc="ring radius in cells of the candidate set (5.26)")
    R: float = field_spec(2.0, lo=0.0, unit="m", doc="Table 7.4 lists it; unused by the SF equations")
    r_i: float = field_spec(
        1.5, lo=0.0, unit="m", doc="Table 7.4 obstacle radius; each Obstacle carries its own radius_m"
    )
    sink_strength: float = field_spec(
        1.0, lo=0.0, lo_open=True, unit="m^2/s", doc="fixed C of the target sink (5.17) if sink_speed_mps = 0"
    )
    sink_speed_mps: float = field_spec(
        0.2, lo=0.0, unit="m/s", doc="if > 0: C = sink_speed_mps * |p_c - p_t|, re-set at every step"
    )
    circle_factor: float = field_spec(
        1.4, lo=1.0, hi=10.0, doc="circle-theorem radius a = circle_factor * radius_m (safety factor)"
    )
    influence_factor: float = field_spec(
        5.0, lo=1.0, hi=100.0, doc="influence range l_i = influence_factor * a of (5.22), (5.25)"
    )
    dynamic_component: bool = field_spec(True, doc="add the moving-obstacle term of (5.23)")
    vortex_gain: float = field_spec(
        0.75, lo=0.0, doc="automatic kappa = gain (1 + |v|/U_b) 2a/(a + cpa) (see vortex.py)"
    )
    vortex_min: float = field_spec(0.5, lo=0.0, doc="lower clip of kappa (multiples of the critical C_v)")
    vortex_max: float = field_spec(3.0, lo=0.0, doc="upper clip of kappa (multiples of the critical C_v)")
    static_speed_mps: float = field_spec(
        1e-3, lo=0.0, unit="m/s", doc="obstacles slower than this are static: no vortex"
    )
    stand_on_cpa_factor: float = field_spec(
        1.0, lo=0.0, doc="Rule 17(b): the stand-on vessel acts when cpa < factor * a ..."
    )
    stand_on: StandOnParams = field_spec(StandOnParams(), doc="Rule 17(b) action (StandOnParams)")
    give_way_not_ahead: bool = field_spec(
        True, doc="Rules 13/15: drop candidates crossing a stand-on vessel's course line ahead of its bow"
    )
    suspend_cpa_m: float = field_spec(
        2.5,
        lo=0.0,
        unit="m",
        doc="a give-way encounter with CPA below this (the verdict's safety distance) suspends the "
        "stand-on keep-course rule",
    )
    stand_on_half_angle_deg: float = field_spec(
        5.0,
        lo=0.0,
        hi=90.0,
        unit="deg",
        doc="Rule 17(a): a stand-on vessel keeps candidates within this of own course (widened to the "
        "best-aligned one if empty; 90 = off); under 17(b) no port turn for a vessel on the port side",
    )
    clearance_m: float = field_spec(
        0.3, lo=0.0, unit="m", doc="extra margin on radius_m when excluding candidates"
    )
    stagnation_speed_frac: float = field_spec(
        0.05, lo=0.0, hi=1.0, doc="stuck if flow speed < frac * C/|p_c - p_t| and no progress"
    )
    reverse_angle_deg: float = field_spec(
        150.0, lo=90.0, hi=180.0, unit="deg", doc="stuck if the step reverses the course by more"
    )
    downstream_only: bool = field_spec(
        True, doc="only candidates with a non-negative component along the flow at p_c"
    )
    prune: bool = field_spec(True, doc="drop obstacles beyond range before evaluating the field")
    turn_rate_rps: float = field_spec(
        0.25,
        lo=0.0,
        hi=10.0,
        unit="rad/s",
        doc="own ship reaches a candidate |turn| / turn_rate later (it slows down in the turn, the "
        "controller's yaw-rate limit); 0 = straight run at the step speed",
    )
    turn_weight: float = field_spec(
        0.1,
        lo=0.0,
        hi=100.0,
        unit="m^2/s/rad",
        doc="heading-change penalty added to (5.26): turn_weight * |turn| (rad) from own course; "
        "0 = the thesis",
    )

    def validate(self) -> None:
        if self.vortex_min > self.vortex_max:
            raise ParamError("vortex_min", f"must be <= vortex_max ({self.vortex_max})")

    def sink_at(self, distance_m: float) -> float:
        """Sink strength ``C`` used at a current waypoint ``distance_m`` from the target."""
        if self.sink_speed_mps > 0.0:
            return max(self.sink_speed_mps * distance_m, 1e-9)
        return self.sink_strength

    def circle_radius(self, radius_m: float) -> float:
        """Circle-theorem radius ``a`` of an obstacle of keep-out radius ``radius_m``."""
        return self.circle_factor * radius_m

    def influence_range(self, radius_m: float) -> float:
        """Threshold range ``l_i`` of (5.22)/(5.25)."""
        return self.influence_factor * self.circle_factor * radius_m


class ObstacleField(NamedTuple):
    """Per-obstacle constants of the field (arrays of length K, one entry per kept obstacle).

    ``b`` centre and ``v`` velocity (complex, north + i east), ``a2`` circle radius squared,
    ``l2`` influence range squared, ``keep2`` keep-out radius (+ clearance) squared, ``cv`` the
    vortex strengths, ``q = a^2 / (b - z_t)`` (circle-theorem term), ``zt_star = b - conj(q)``
    (image of the target), ``pc = conj(v) a^2`` (dynamic term), ``cvl = C_vi ln l_i^2``,
    ``index`` the obstacles' positions in the input tuple; ``moving``/``vortex`` tell whether any
    dynamic/vortex term is non-zero. (An immutable NamedTuple rather than a frozen dataclass: it
    is built on the per-step hot path.)
    """

    b: np.ndarray
    v: np.ndarray
    a2: np.ndarray
    l2: np.ndarray
    keep2: np.ndarray
    cv: np.ndarray
    q: np.ndarray
    zt_star: np.ndarray
    pc: np.ndarray
    cvl: np.ndarray
    index: np.ndarray
    moving: bool
    vortex: bool

    @property
    def size(self) -> int:
        return int(self.b.shape[0])

    def subset(self, k: int) -> ObstacleField:
        """The field of the single obstacle ``k``."""
        arrays = (x[k : k + 1] for x in self[:11])
        return ObstacleField(*arrays, moving=bool(self.pc[k] != 0), vortex=bool(self.cv[k] != 0))


def obstacle_arrays(obstacles: Sequence[Obstacle]) -> np.ndarray:
    """``(N, 5)`` float array of ``north, east, v_north, v_east, radius`` per obstacle
    (:func:`~guidance_service.world.obstacles.obstacle_values`; read-only for an ObstacleArrays).

    ``a[:, :4].view(complex)`` gives the complex positions (column 0) and velocities (column 1).
    """
    return obstacle_values(obstacles)


def build_field(
    obstacles: Sequence[Obstacle],
    target: tuple[float, float],
    strengths: Sequence[float] | np.ndarray,
    params: StreamFunctionParams,
    keep: np.ndarray | None = None,
    arrays: np.ndarray | None = None,
) -> ObstacleField:
    """Field constants of ``obstacles[keep]`` (all when ``keep`` is None).

    ``strengths`` are the ``C_vi`` of the kept obstacles, in the same order; ``arrays`` is
    :func:`obstacle_arrays` of ``obstacles`` if already computed. ``a`` is clamped to
    ``0.9 |b - z_t|`` (the circle theorem needs the target sink outside the circle).
    """
    arr = obstacle_arrays(obstacles) if arrays is None else arrays
    if keep is None:
        index = np.arange(arr.shape[0])
        sub = arr
    else:
        index = np.asarray(keep, dtype=np.intp)
        sub = arr[index]
    n = index.shape[0]
    bv = sub[:, :4].view(complex)
    b = bv[:, 0]
    rad = sub[:, 4]
    v = bv[:, 1]
    moving = params.dynamic_component and np.count_nonzero(v) > 0
    if not moving:
        v = np.zeros(n, dtype=complex)
    bt = b - complex(target[0], target[1])
    dist2 = (bt * bt.conj()).real
    a2, l2 = rad * (_radius_factors(params.circle_factor, params.influence_factor) * rad)
    np.minimum(a2, dist2 * (_TARGET_CLAMP * _TARGET_CLAMP), out=a2)
    keep2 = rad * rad if params.clearance_m == 0.0 else (rad + params.clearance_m) ** 2
    if np.count_nonzero(dist2) < n:  # an obstacle centred on the target: no circle term
        bt = np.where(dist2 > 0.0, bt, 1.0)
    q = a2 / bt  # a^2 / (b - z_t)
    cv = strengths if isinstance(strengths, np.ndarray) else np.array(strengths, dtype=float)
    vortex = np.count_nonzero(cv) > 0
    cvl = cv * np.log(np.maximum(l2, _TINY)) if vortex else cv
    pc = v.conj() * a2
    return ObstacleField(b, v, a2, l2, keep2, cv, q, b - q.conj(), pc, cvl, index, bool(moving), bool(vortex))


@lru_cache(maxsize=16)
def _radius_factors(circle_factor: float, influence_factor: float) -> np.ndarray:
    """``[[cf^2], [(if cf)^2]]``: ``a^2 = r (cf^2 r)`` and ``l^2 = r ((if cf)^2 r)`` in one product."""
    out = np.array([[circle_factor**2], [(influence_factor * circle_factor) ** 2]])
    out.setflags(write=False)
    return out


def _terms(d: np.ndarray, field: ObstacleField, sink: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point and obstacle ``c_i (psi_c,i + psi_d,i + psi_v,i)`` for ``d = z - b``.

    Also returns ``|d|^2`` and ``e = 1 / conj(d)``.
    """
    r2 = (d * d.conj()).real
    np.maximum(r2, _TINY, out=r2)
    e = d / r2  # 1 / conj(d)
    ratio = field.q * e
    ratio += 1.0  # (eta - z_t) / (b - z_t)
    terms = np.arctan2(ratio.imag, ratio.real)
    terms *= sink
    if field.moving:
        terms += (field.pc * e).imag  # -Im(v a^2 / d)
    if field.vortex:
        terms += field.cv * np.log(r2)
        terms -= field.cvl
    terms[r2 > field.l2] = 0.0
    return terms, r2, e


def obstacle_stream(z: np.ndarray, field: ObstacleField, sink_strength: float) -> np.ndarray:
    """``sum_i c_i(z) (psi_c,i + psi_d,i + psi_v,i)`` of (5.25) at the points ``z`` (complex, (M,)).

    Single valued (no branch cut); vectorised over points x obstacles.
    """
    z = np.asarray(z, dtype=complex)
    if field.size == 0:
        return np.zeros(z.shape, dtype=float)
    terms, _, _ = _terms(z[:, None] - field.b, field, sink_strength)
    return terms.sum(axis=1)


def _sink_difference(z: np.ndarray, z_from: complex, zt: complex, sink: float) -> np.ndarray:
    """``psi_s(z) - psi_s(z_from) = -C arg((z - z_t)/(z_from - z_t))``: the wrapped difference."""
    rel = (z - zt) * (z_from - zt).conjugate()
    out = np.arctan2(rel.imag, rel.real)
    out *= -sink
    return out


def stream_difference(
    z_from: complex,
    z: np.ndarray,
    target: tuple[float, float],
    field: ObstacleField,
    sink_strength: float,
) -> np.ndarray:
    """``psi_v(z) - psi_v(z_from)`` of (5.25)/(5.26), free of the sink's branch cut."""
    z = np.asarray(z, dtype=complex)
    zt = complex(target[0], target[1])
    sink = _sink_difference(z, z_from, zt, sink_strength)
    obs = obstacle_stream(np.append(z, z_from), field, sink_strength)
    return sink + (obs[:-1] - obs[-1])


def _flow(
    zc: complex, zt: complex, field: ObstacleField, sink: float, inv: np.ndarray, r2c: np.ndarray
) -> complex:
    """``conj(dw/dz)`` at ``zc`` given ``inv = 1/(zc - b)`` and ``r2c = |zc - b|^2`` (flow_velocity)."""
    dz = zc - zt
    dw = -sink / dz if dz != 0 else complex(math.inf, 0.0)
    if field.size == 0:
        return dw.conjugate()
    active = (r2c <= field.l2) & (r2c > _TINY)
    if field.size <= 4:  # plain complex arithmetic is cheaper than numpy for a few obstacles
        for k in np.flatnonzero(active).tolist():
            i = complex(inv[k])
            # image sink at the inverse point of the target and source at b
            dw += sink * i - sink / (zc - complex(field.zt_star[k]))
            dw += complex(field.pc[k]).conjugate() * i * i + 2j * float(field.cv[k]) * i
        return dw.conjugate()
    s = sink * inv
    s -= sink / (zc - field.zt_star)
    if field.moving:
        s += field.pc.conj() * inv * inv  # d/dz of -v a^2/(z - b)
    if field.vortex:
        s += 2j * field.cv * inv
    dw += complex(s[active].sum())
    return dw.conjugate()


def flow_velocity(
    z: complex, target: tuple[float, float], field: ObstacleField, sink_strength: float
) -> complex:
    """Flow velocity ``v_north + i v_east = conj(dw/dz)`` at ``z``, thresholded like (5.25).

    ``dw/dz = -C/(z - z_t) + sum_i c_i [C/(z - b) - C/(z - z_t*) + v a^2/(z - b)^2 + 2 i C_vi/(z - b)]``.
    """
    dc = z - field.b
    r2c = (dc * dc.conj()).real
    inv = dc.conj() / np.maximum(r2c, _TINY)
    return _flow(z, complex(target[0], target[1]), field, sink_strength, inv, r2c)


@lru_cache(maxsize=64)
def ring_offsets(n_r: int) -> tuple[np.ndarray, np.ndarray]:
    """Index offsets ``(di, dj)`` of the ``8 n_r`` cells with ``max(|di|, |dj|) == n_r``."""
    k = np.arange(-n_r, n_r + 1)
    di = np.concatenate([np.full(2 * n_r + 1, n_r), np.full(2 * n_r + 1, -n_r), k[1:-1], k[1:-1]])
    dj = np.concatenate([k, k, np.full(2 * n_r - 1, n_r), np.full(2 * n_r - 1, -n_r)])
    di.setflags(write=False)
    dj.setflags(write=False)
    return di, dj


@lru_cache(maxsize=64)
def _ring_geometry(n_r: int, d_x: float, d_y: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(di, dj, offsets)``, ``offsets = di d_x + i dj d_y`` and a trailing 0 (read-only)."""
    di, dj = ring_offsets(n_r)
    off = np.append(di * d_x + 1j * (dj * d_y), 0.0)  # last slot: the current waypoint
    off.setflags(write=False)
    return di, dj, off


def stream_grid(
    workspace: Workspace,
    target: tuple[float, float],
    obstacles: Sequence[Obstacle],
    params: StreamFunctionParams,
    strengths: Sequence[float] | None = None,
    reference_bearing_rad: float | None = None,
    sink_strength: float | None = None,
) -> np.ndarray:
    """``psi_v`` of (5.25) at every grid node, shape ``(N_x + 1, N_y + 1)``, for contour plots.

    ``strengths`` are the ``C_vi`` (default: none); ``sink_strength`` the ``C`` (default:
    :attr:`StreamFunctionParams.sink_strength`; with ``sink_speed_mps > 0`` the planner uses
    ``params.sink_at(distance)``, pass that to reproduce one step). The sink term is
    ``-C arg((z - z_t) e^{-i ref})``: its branch cut is the ray from the target at bearing
    ``ref + pi``; ``ref`` defaults to the bearing from the target to the workspace centre (so the
    cut points out of the workspace). Inside the circles ``|z - b| < a`` the values are those of
    the image flow and have no physical meaning. Memory is O(grid): one obstacle at a time.
    """
    c = params.sink_strength if sink_strength is None else sink_strength
    nx, ny = workspace.cells
    north = workspace.north_min_m + np.arange(nx + 1) * workspace.d_x
    east = workspace.east_min_m + np.arange(ny + 1) * workspace.d_y
    z = (north[:, None] + 1j * east[None, :]).ravel()
    zt = complex(target[0], target[1])
    if reference_bearing_rad is None:
        cx, cy = workspace.center_m
        ref = 0.0 if (cx, cy) == tuple(target) else bearing_rad(target[0], target[1], cx, cy)
    else:
        ref = reference_bearing_rad
    rel = (z - zt) * complex(math.cos(ref), -math.sin(ref))
    psi = -c * np.arctan2(rel.imag, rel.real)
    cv = np.zeros(len(obstacles)) if strengths is None else np.asarray(strengths, dtype=float)
    field = build_field(obstacles, target, cv, params)
    for k in range(field.size):
        psi += obstacle_stream(z, field.subset(k), c)
    return psi.reshape(nx + 1, ny + 1)


def _encounter_pass(
    inp: PlannerInput,
    params: StreamFunctionParams,
    keep: np.ndarray,
    sink: float,
    course: float,
    vortex: bool,
    rules: bool,
) -> tuple[np.ndarray, tuple[str, ...], list[tuple[Encounter, ObstacleState, float]], list[str]]:
    """One pass over the encounters (``inp.obstacles`` an ObstacleArrays, ``encounter_index``
    parallel to ``encounters``, no ``params.vortex`` overrides) for both the vortex choice and
    the COLREGs rules: ``(cv, notes)`` of :func:`_strengths_for` (with ``vortex``, else zeros)
    and ``(active, giving_way)`` of :func:`_active_encounters` (with ``rules``, else empty).

    Only encounters with a role or a risk can act. The vortex of a kept obstacle is chosen from
    its last encounter (the by-id look-up of :func:`strength_pairs`; ids are unique in valid
    input), in obstacle order, by :func:`~guidance_service.planners.vortex.choice_list`; a
    note per non-zero strength.
    """
    encounters = inp.encounters
    index = inp.encounter_index
    obstacles = inp.obstacles
    n_keep = keep.shape[0]
    cv = np.zeros(n_keep)
    none_role = Role.NONE
    chosen: list[Encounter] = []
    ks: list[int] = []
    for e, k in zip(encounters, index, strict=True):
        if e.role is not none_role or e.risk:
            chosen.append(e)
            ks.append(k)
    if not chosen:
        return cv, (), [], []
    states = obstacles.values.take(ks, axis=0).tolist()  # ObstacleArrays.states
    vortex = vortex and n_keep > 0
    last = None
    pos = None
    if vortex:
        if len(set(index)) < len(index):  # an obstacle with two encounters: the last one counts
            last = dict(zip(index, encounters, strict=True))
        if n_keep < len(obstacles):
            pos = dict(zip(keep.tolist(), range(n_keep), strict=True))
    none_sit, give_way = Situation.NONE, Role.GIVE_WAY
    head_on, overtaking, crossing = Situation.HEAD_ON, Situation.OVERTAKING, Situation.CROSSING
    static, suspend = params.static_speed_mps, params.suspend_cpa_m
    hypot = math.hypot
    items = []
    active = []
    giving_way = []
    for e, k, st in zip(chosen, ks, states, strict=True):
        speed = hypot(st[2], st[3])  # Obstacle.speed_mps
        if rules:
            sit = e.situation
            if sit is not none_sit and speed >= static:
                active.append((e, st, speed))
                if (
                    sit is head_on or sit is overtaking or (sit is crossing and e.role is give_way)
                ) and e.cpa_m < suspend:
                    giving_way.append(e.obstacle_id)
        if vortex:
            j = k if pos is None else pos.get(k, -1)
            if 0 <= j < n_keep and (last is None or last[k] is e):
                items.append((k, j, e, st, speed))
    if not items:
        return cv, (), active, giving_way
    if len(items) > 1:
        items.sort(key=_first)
        if last is not None and len({it[0] for it in items}) < len(items):  # one object listed twice
            items = [it for j, it in enumerate(items) if not j or it[0] != items[j - 1][0]]
    choices = choice_list(
        inp.own, course, [it[3] for it in items], [it[4] for it in items], [it[2] for it in items],
        params, inp.target, sink, inp.step_dt_s,
    )  # fmt: skip
    ids = obstacles.ids
    notes = []
    for it, (c, why) in zip(items, choices, strict=True):
        cv[it[1]] = c
        if c != 0.0:
            notes.append(f"vortex {ids[it[0]]}={c:+.3f} ({why})")
    return cv, tuple(notes), active, giving_way


def _first(item: tuple) -> int:
    return item[0]


def _strengths_for(
    inp: PlannerInput, params: StreamFunctionParams, variant: Variant, keep: np.ndarray, sink: float
) -> tuple[np.ndarray, tuple[str, ...]]:
    if variant == Variant.ORIGINAL or keep.size == 0:
        return np.zeros(keep.size), ()
    idx = keep.tolist()
    obstacles = inp.obstacles
    encounters = inp.encounters
    index = inp.encounter_index
    if not params.vortex and len(index) == len(encounters) and isinstance(obstacles, ObstacleArrays):
        # through encounter_index (the by-id look-up of strength_pairs, ids being unique in
        # valid input): only obstacles with an encounter with a role or risk can have C_vi != 0
        return _encounter_pass(inp, params, keep, sink, inp.own.course_rad, True, False)[:2]
    choices = strength_pairs(inp.own, obstacles, inp.encounters, params, inp.target, sink, idx, inp.step_dt_s)
    cv = np.array([c for c, _ in choices], dtype=float)
    ids = obstacles.ids if isinstance(obstacles, ObstacleArrays) else None
    notes = tuple(
        f"vortex {obstacles[k].id if ids is None else ids[k]}={c:+.3f} ({why})"
        for k, (c, why) in zip(idx, choices, strict=True)
        if c != 0.0
    )
    return cv, notes


def _colregs_rules(
    inp: PlannerInput,
    params: StreamFunctionParams,
    step_vec: np.ndarray,
    admissible: np.ndarray,
    course: float | None = None,
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Candidate rules on top of the vortices (``Variant.COLREGS``), per encounter with a role
    (or risk); a rule that would leave nothing is skipped (:func:`narrow_mask`):

    * give way in a crossing (Rule 15) or overtaking (Rule 13), with ``give_way_not_ahead``:
      no candidate whose segment crosses the other vessel's course line ahead of its bow
      (:func:`~guidance_service.planners.colregs_filter.not_ahead_of_bow`, own ship reaching the
      candidate after ``step_dt_s``). The vortex bends the flow astern of the other vessel; this
      rule makes sure the chosen waypoint does not cut ahead of a fast crosser anyway.
    * stand on (crossing stand-on, being overtaken; Rule 17): keep course (candidates within
      ``stand_on_half_angle_deg`` of own course) until Rule 17(b) applies
      (:func:`~guidance_service.planners.vortex.stand_on_acts`), then no turn to port for a
      vessel on the port side and, overtaken, out of the other's track (``turn_away``). The
      vortex of such an encounter is zero until 17(b) (vortex.py), but the circle-theorem flow
      alone would bend the course.

    The candidates are narrowed as a Python list of flags; the not-ahead-of-bow rule evaluates
    the course-line test and the along-track distance (plain floats, the same operations) only
    at the still allowed candidates, the distance only where the segment crosses the line.
    """
    active, giving_way = _active_encounters(inp, params.static_speed_mps, params.suspend_cpa_m)
    if course is None:  # own course (the caller may pass inp.own.course_rad)
        course = inp.own.course_rad
    return _apply_rules(active, giving_way, inp, params, step_vec, admissible, course)


def _apply_rules(
    active: list[tuple[Encounter, ObstacleState, float]],
    giving_way: list[str],
    inp: PlannerInput,
    params: StreamFunctionParams,
    step_vec: np.ndarray,
    admissible: np.ndarray,
    course: float,
    step_len: np.ndarray | None = None,
) -> tuple[np.ndarray, tuple[str, ...]]:
    """:func:`_colregs_rules` given the acted-on encounters and the give-way ids
    (:func:`_active_encounters`); the parameters are read once, Rule 17(b)
    (:func:`~guidance_service.planners.colregs_filter.stand_on_acts`) is called with the same
    arguments as :func:`~guidance_service.planners.vortex.stand_on_acts_radius`.
    ``step_len``: ``|step_vec|`` if known (the kernels' lengths equal numpy's ``abs``)."""
    if not active:
        return admissible, ()
    suspended = ""
    dn, de = step_vec.real, step_vec.imag
    reach = -1.0
    origin_n, origin_e = inp.current_waypoint
    bow_ok = params.give_way_not_ahead
    cf = params.circle_factor
    so_cpa, so_tcpa = params.stand_on_cpa_factor, params.stand_on.act_tcpa_s
    own_speed = inp.own.speed_mps
    turn = math.radians(params.stand_on.turn_deg)
    turn_rate = math.radians(params.stand_on.turn_rate_deg_s)
    margin = params.stand_on.act_margin
    sin_turn = math.sin(turn)
    overtaken, crossing, overtaking, stand_on = (
        Situation.OVERTAKEN,
        Situation.CROSSING,
        Situation.OVERTAKING,
        Role.STAND_ON,
    )
    notes: list[str] = []
    nar = _Narrowing(admissible, notes)
    dn_l: list[float] = []
    de_l: list[float] = []
    duty_arrays: dict[tuple[float, float], np.ndarray] = {}
    duty_seen: dict[tuple[float, float], tuple[int, bool]] = {}
    onset_of = (
        {e.obstacle_id: c for e, c in zip(inp.encounters, inp.onset_courses, strict=True) if c == c}
        if inp.onset_courses
        else {}
    )
    alt_of = (
        {e.obstacle_id: x for e, x in zip(inp.encounters, inp.alterations, strict=True) if x != 0.0}
        if inp.alterations and onset_of
        else {}
    )
    for enc, state, speed in active:
        sit = enc.situation
        # own course at the onset of the encounter's duty: the reference of the no-port rules and
        # the keep-course cone (own present course without a duty)
        ref = onset_of.get(enc.obstacle_id, course) if onset_of else course
        cone_ref = params.stand_on.keep_course_ref(course, ref) if onset_of else course
        if onset_of and enc.obstacle_id in onset_of and not (sit is overtaken or enc.role is stand_on):
            # a duty rule depends on (ref, alt) only: encounters whose duties began together share it
            # (memoised per call; re-applying it to an unchanged set removes nothing again)
            duty_rules: list[tuple[tuple[float, float], str, np.ndarray]] = []
            if sit is not overtaking:  # head-on, crossing give-way: no return towards the route
                key = (ref, math.nan)
                rule = duty_arrays.get(key)
                if rule is None:
                    rule = duty_arrays[key] = no_port_turn(ref, dn, de)
                duty_rules.append((key, "Rule 8(d) no port of the onset course until past and clear", rule))
            alt = alt_of.get(enc.obstacle_id, 0.0) if alt_of else 0.0
            if alt != 0.0:
                key = (ref, alt)
                rule = duty_arrays.get(key)
                if rule is None:
                    rule = duty_arrays[key] = altered_from(ref, alt, dn, de)
                duty_rules.append((key, "Rule 8(b) substantial alteration from the onset course", rule))
            for key, name, rule in duty_rules:
                seen = duty_seen.get(key)
                if seen is not None and seen[0] == nar.version:  # the same rule on the same set again
                    if seen[1]:
                        notes.append(f"{enc.obstacle_id}: {name} would remove all candidates, skipped")
                    continue
                skipped = not nar.apply(enc.obstacle_id, name, nar.rejected_by(rule))
                duty_seen[key] = (nar.version, skipped)
        if sit is overtaken or (sit is crossing and enc.role is stand_on):
            if stand_on_acts(
                enc.cpa_m,
                enc.tcpa_s,
                so_cpa * (cf * state[4]),
                own_speed,
                turn,
                turn_rate,
                margin,
                so_tcpa,
                inp.step_dt_s,
                enc.distance_m,
                params.stand_on.hold_range_factor * state[4],
            ):
                # Rule 17(b): no turn to port for a vessel on the port side (17(c)), then, when
                # overtaken, out of the other's track (colregs_filter.turn_away); each rule is
                # skipped if it would empty the set
                acts: list[tuple[str, np.ndarray]] = []
                if enc.relative_bearing_rad < 0.0:
                    acts.append(("Rule 17(c) no port turn", no_port_turn(course, dn, de)))
                if sit is overtaken and speed > 0.0:  # out of the overtaking vessel's track
                    side = turn_away_side(origin_n, origin_e, state, speed)
                    away = turn_away(state[2] / speed, state[3] / speed, side, sin_turn, dn, de)
                    acts.append(("Rule 17(b) turn away from its track", away))
                elif sit is crossing and params.stand_on.crossing_turn:  # starboard of the onset course
                    stbd = turn_away(math.cos(ref), math.sin(ref), 1.0, sin_turn, dn, de)
                    acts.append(("Rule 17(b) substantial starboard alteration", stbd))
                for name, rule in acts:
                    nar.apply(enc.obstacle_id, name, nar.rejected_by(rule))
                continue
            elif giving_way:
                if not suspended:
                    suspended = f"Rule 17(a) suspended, giving way to {', '.join(giving_way)}"
                notes.append(f"{enc.obstacle_id}: {suspended}")
                continue
            elif params.stand_on_half_angle_deg < 90.0:
                name = "Rule 17(a) keep course"
                half = math.radians(params.stand_on_half_angle_deg)
                rule = within_course(cone_ref, half, dn, de, nar.result())
            else:
                continue
            removed = nar.rejected_by(rule)
        elif bow_ok and (sit is crossing or sit is overtaking):
            allowed = nar.flags()
            # colregs_filter.bow_line / crosses_ahead (the one not-ahead-of-bow rule), evaluated
            # only at the still allowed candidates
            if reach < 0.0:
                if not step_vec.size:
                    reach = 0.0
                else:
                    reach = float((np.abs(step_vec) if step_len is None else step_len).max())
            line = bow_line(origin_n, origin_e, state, speed, reach)
            if line is None:  # keeps every candidate
                if not nar.kept:
                    notes.append(f"{enc.obstacle_id}: {_bow_rule(sit)} would remove all candidates, skipped")
                continue
            name = _bow_rule(sit)
            if not dn_l:
                dn_l, de_l = dn.tolist(), de.tolist()
            dt_s = inp.step_dt_s
            removed = [
                j for j, ok in enumerate(allowed) if ok and crosses_ahead(line, dn_l[j], de_l[j], dt_s)
            ]
        else:
            continue
        nar.apply(enc.obstacle_id, name, removed)
    return nar.result(), tuple(notes)


class _Narrowing:
    """The candidate flags of :func:`_apply_rules` as its rules narrow them, as a Python list
    (made on first use): a rule that would leave no candidate is skipped and noted
    (:func:`narrow_mask`); ``version`` counts the changes."""

    __slots__ = ("admissible", "allowed", "changed", "kept", "notes", "version")

    def __init__(self, admissible: np.ndarray, notes: list[str]) -> None:
        self.admissible = admissible
        self.notes = notes
        self.allowed: list[bool] = []
        self.kept = -1
        self.changed = False
        self.version = 0

    def flags(self) -> list[bool]:
        """The allowed flags (the admissible ones until a rule removes some)."""
        if self.kept < 0:
            self.allowed = self.admissible.tolist()
            self.kept = self.allowed.count(True)
        return self.allowed

    def rejected_by(self, rule: np.ndarray) -> list[int]:
        """The indices, ascending, of the allowed candidates ``rule`` (a boolean array) rejects."""
        allowed = self.flags()
        return [j for j in np.flatnonzero(~rule).tolist() if allowed[j]]

    def apply(self, who: str, name: str, removed: list[int]) -> bool:
        """Remove the allowed candidates ``removed`` for rule ``name`` of encounter ``who``, with a
        note; False (and a note) when that would remove all, the set kept."""
        k = self.kept - len(removed)
        if not k:
            self.notes.append(f"{who}: {name} would remove all candidates, skipped")
            return False
        if removed:
            self.notes.append(f"{who}: {name} removed {len(removed)}")
            for j in removed:
                self.allowed[j] = False
            self.kept = k
            self.changed = True
            self.version += 1
        return True

    def result(self) -> np.ndarray:
        """The allowed candidates as a boolean array (``admissible`` itself when unchanged)."""
        return np.array(self.allowed, dtype=bool) if self.changed else self.admissible


def _bow_rule(sit: Situation) -> str:
    """The note name of the not-ahead-of-bow rule of a crossing (Rule 15) or overtaking (Rule 13)."""
    return "Rule 15 not ahead of bow" if sit is Situation.CROSSING else "Rule 13 not ahead of bow"


def _active_encounters(
    inp: PlannerInput, static_speed_mps: float, suspend_cpa_m: float
) -> tuple[list[tuple[Encounter, ObstacleState, float]], list[str]]:
    """The acted-on encounters (:func:`~guidance_service.planners.colregs_filter.acted_on`) whose
    obstacle exists and is not static, with its state and speed (:func:`encounter_states`), and
    the ids of those in which own ship gives way
    (:func:`~guidance_service.planners.colregs_filter.gives_way`) with a CPA below
    ``suspend_cpa_m``."""
    encounters = inp.encounters
    index = inp.encounter_index
    obstacles = inp.obstacles
    none_sit, none_role = Situation.NONE, Role.NONE
    if len(index) == len(encounters) and isinstance(obstacles, ObstacleArrays):
        picked = [
            (e, k)
            for e, k in zip(encounters, index, strict=True)
            if e.situation is not none_sit and (e.role is not none_role or e.risk)
        ]
        states = obstacles.states([k for _, k in picked])
        chosen = [e for e, _ in picked]
    else:
        chosen, states = encounter_states(inp, acted_on)
    out = []
    giving_way = []
    head_on, overtaking, crossing, give_way = (
        Situation.HEAD_ON,
        Situation.OVERTAKING,
        Situation.CROSSING,
        Role.GIVE_WAY,
    )
    hypot = math.hypot
    for enc, state in zip(chosen, states, strict=True):
        if state is not None:
            speed = hypot(state[2], state[3])  # Obstacle.speed_mps
            if speed >= static_speed_mps:
                out.append((enc, state, speed))
                sit = enc.situation
                if (
                    sit is head_on or sit is overtaking or (sit is crossing and enc.role is give_way)
                ) and enc.cpa_m < suspend_cpa_m:
                    giving_way.append(enc.obstacle_id)
    return out, giving_way


def _stuck_check(
    inp: PlannerInput,
    params: StreamFunctionParams,
    nxt: tuple[float, float],
    dist_next_m: float,
    dist_now_m: float,
    course: float,
    low_flow: bool,
    notes: tuple[str, ...],
) -> tuple[bool, tuple[str, ...]]:
    """``stuck`` of the step (no progress towards the target at a stagnation point or with a
    course reversal) and the notes with its reason added."""
    if dist_next_m < dist_now_m - 1e-9:
        return False, notes
    reversal = False
    if inp.own.speed_mps > 1e-6:
        xc, yc = inp.current_waypoint
        turn = angle_diff(bearing_rad(xc, yc, nxt[0], nxt[1]), course)
        reversal = abs(turn) > math.radians(params.reverse_angle_deg)
    if low_flow or reversal:
        return True, (*notes, "stagnation point" if low_flow else "course reversal")
    return False, notes


def _check_input(inp: PlannerInput) -> None:
    vals = (*inp.current_waypoint, *inp.target, inp.step_dt_s)
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"stream function: non-finite waypoint, target or step_dt_s: {vals}")
    if inp.step_dt_s < 0.0:
        raise ValueError(f"stream function: step_dt_s must be >= 0, got {inp.step_dt_s}")


#: below this many obstacles the pruning check costs more than it saves
_PRUNE_MIN = 8


def step(inp: PlannerInput, params: StreamFunctionParams, variant: Variant = Variant.COLREGS) -> PlannerStep:
    """Choose the next waypoint by Algorithm 3 ((5.26)-(5.27)); see the module docstring. The
    candidate x obstacle math runs in the kernels of :mod:`~guidance_service.planners._sf_kernels`."""
    xc, yc = inp.current_waypoint
    xt, yt = inp.target
    dt_s = inp.step_dt_s
    isfinite = math.isfinite
    if not (isfinite(xc) and isfinite(yc) and isfinite(xt) and isfinite(yt) and isfinite(dt_s)) or dt_s < 0.0:
        _check_input(inp)  # raises
    ws = inp.workspace
    n_r = params.n_r
    (size_x, size_y), (cells_x, cells_y) = ws.size_m, ws.cells
    dx, dy = size_x / cells_x, size_y / cells_y  # Workspace.d_x, d_y

    v_impl = n_r * min(dx, dy) / dt_s if dt_s > 0.0 else math.inf
    obstacles = inp.obstacles
    n_obs = len(obstacles)
    arr = _k.readonly(obstacle_arrays(obstacles)) if n_obs else _NO_OBSTACLES

    # (5.27): the target is within the ring; taken unless the segment to it is blocked
    if max(abs(xc - xt) / dx, abs(yc - yt) / dy) < n_r:  # Workspace.chebyshev_cells
        if n_obs and _k.segment_blocked(
            arr, float(xc), float(yc), float(xt - xc), float(yt - yc), float(v_impl),
            float(params.clearance_m), bool(params.dynamic_component),
        ):  # fmt: skip
            return PlannerStep(inp.current_waypoint, False, math.inf, 0, True, ("(5.27): target blocked",))
        return PlannerStep((xt, yt), True, 0.0, 1, False, ("(5.27): target within n_r",))

    zc = complex(xc, yc)
    zt = complex(xt, yt)

    # candidate ring around the snapped current waypoint (5.26)
    ic, jc, node_n, node_e = ws.snap(xc, yc)
    off = _ring_points(n_r, dx, dy)
    notes: tuple[str, ...] = ()
    if ic < n_r or jc < n_r or ic + n_r > cells_x or jc + n_r > cells_y:
        di, dj = ring_offsets(n_r)
        ii = di + ic
        jj = dj + jc
        ok = (ii >= 0) & (ii <= cells_x) & (jj >= 0) & (jj <= cells_y)
        notes += (f"{int(ok.size - np.count_nonzero(ok))} candidates outside the workspace",)
        off = _k.readonly(off[ok])
        if off.shape[0] == 0:  # a grid smaller than the ring
            return PlannerStep(inp.current_waypoint, False, math.inf, 0, True, (*notes, "no candidate"))
    m = off.shape[0]
    zw_f = np.empty((m, 2))
    sv_f = np.empty((m, 2))
    aux = np.zeros((4, m))
    course = inp.own.course_rad
    turn_rate = params.turn_rate_rps
    turn_on = turn_rate > 0.0 or params.turn_weight > 0.0
    prune = bool(params.prune) and n_obs > _PRUNE_MIN
    lim_m = (n_r * math.hypot(dx, dy) + abs(zc - complex(node_n, node_e))) + params.clearance_m
    xc, yc, xt, yt, dt_s = float(xc), float(yc), float(xt), float(yt), float(dt_s)  # one kernel signature
    keep = _k.prepare(
        off, arr, zw_f, sv_f, aux, float(node_n), float(node_e), xc, yc, math.cos(course),
        math.sin(course), float(v_impl), turn_on, float(turn_rate), dt_s, prune,
        float(params.influence_factor * params.circle_factor), float(lim_m),
    )  # fmt: skip
    sink = params.sink_at(abs(zc - zt))
    encounters = inp.encounters
    rules = variant == Variant.COLREGS and bool(encounters)
    one_pass = (
        rules
        and not params.vortex
        and len(inp.encounter_index) == len(encounters)
        and isinstance(obstacles, ObstacleArrays)
    )
    if one_pass:
        cv, vnotes, active, giving_way = _encounter_pass(inp, params, keep, sink, course, True, True)
    else:
        cv, vnotes = _strengths_for(inp, params, variant, keep, sink)
    notes = vnotes + notes

    dz = zc - zt
    dw = -sink / dz if dz != 0 else complex(math.inf, 0.0)
    cost = np.empty(m)
    admissible = np.empty(m, dtype=bool)
    dist_t = np.empty(m)
    cf2, lf2 = _radius_squares(params.circle_factor, params.influence_factor)
    n_blocked, low_flow = _k.evaluate(
        arr, keep, cv, zw_f, sv_f, aux, cost, admissible, dist_t, xc, yc, xt, yt, float(sink), dw.real,
        dw.imag, cf2, lf2, float(params.clearance_m), bool(params.dynamic_component),
        turn_on and params.turn_weight > 0.0, turn_rate > 0.0, dt_s, float(params.gamma2),
        float(params.turn_weight), float(params.stagnation_speed_frac), bool(params.downstream_only),
    )  # fmt: skip
    if n_blocked:
        notes += (f"{n_blocked} candidates blocked by obstacles",)
    if rules:
        step_vec = sv_f.view(complex)[:, 0]
        if one_pass:
            admissible, snotes = _apply_rules(
                active, giving_way, inp, params, step_vec, admissible, course, aux[0]
            )
        else:
            admissible, snotes = _colregs_rules(inp, params, step_vec, admissible, course)
        notes += snotes
    k, n_adm = _k.choose(cost, admissible)
    if n_adm == 0:
        return PlannerStep(
            inp.current_waypoint, False, math.inf, 0, True, (*notes, "no admissible candidate")
        )
    nxt = (float(zw_f[k, 0]), float(zw_f[k, 1]))

    stuck, notes = _stuck_check(inp, params, nxt, float(dist_t[k]), abs(zc - zt), course, low_flow, notes)
    return PlannerStep(nxt, False, float(cost[k]), n_adm, stuck, notes)


#: the obstacle array of a scene without obstacles (read-only, the kernels' type)
_NO_OBSTACLES = _k.readonly(np.zeros((0, 5)))


@lru_cache(maxsize=64)
def _ring_points(n_r: int, d_x: float, d_y: float) -> np.ndarray:
    """The ring offsets of :func:`_ring_geometry` as a read-only ``(8 n_r, 2)`` float array."""
    off = _ring_geometry(n_r, d_x, d_y)[2][:-1]
    return _k.readonly(np.ascontiguousarray(off.view(float).reshape(-1, 2)))


@lru_cache(maxsize=16)
def _radius_squares(circle_factor: float, influence_factor: float) -> tuple[float, float]:
    """``(cf^2, (if cf)^2)`` as in :func:`_radius_factors`."""
    f = _radius_factors(circle_factor, influence_factor)
    return float(f[0, 0]), float(f[1, 0])


def strengths(
    own: OwnShip,
    obstacles: Sequence[Obstacle],
    encounters: Sequence[Encounter],
    target: tuple[float, float],
    params: StreamFunctionParams,
    variant: Variant = Variant.COLREGS,
) -> tuple[float, ...]:
    """The ``C_vi`` the planner would use for every obstacle with own ship at its position
    (for plots with :func:`stream_grid`)."""
    if variant == Variant.ORIGINAL:
        return (0.0,) * len(obstacles)
    sink = params.sink_at(math.hypot(own.north_m - target[0], own.east_m - target[1]))
    return tuple(c.strength for c in vortex_strengths(own, obstacles, encounters, params, target, sink))


def _step_original(inp: PlannerInput, params: StreamFunctionParams) -> PlannerStep:
    return step(inp, params, Variant.ORIGINAL)


def _step_colregs(inp: PlannerInput, params: StreamFunctionParams) -> PlannerStep:
    return step(inp, params, Variant.COLREGS)


register(
    Registration(
        "sf", "sf", StreamFunctionParams, "sf", _step_colregs, ("nf", "straight"), column="SF", order=1
    )
)
register(
    Registration(
        "sf-original", "sf", StreamFunctionParams, "sf", _step_original, ("nf-original", "straight"), order=3
    )
)
