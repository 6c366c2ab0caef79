"""Automatic, COLREGs-aware choice of the vortex strengths C_vi of eqs. (5.24)-(5.25).

The thesis hand-tunes one C_vi per obstacle and scenario (Table 7.4, both signs). Here the sign
and magnitude follow from the encounter (:class:`~guidance_service.encounters.types.Encounter`)
so that the streamlines bend the way the COLREGs require.

Sign derivation (NED: x north, y east)
---------------------------------------
The planner uses complex coordinates ``z = x + i y = north + i east``, so ``arg(z)`` is the
*bearing* (clockwise from north, seen from above). The chart view (north up, east right) is a
mirror image of the usual math view (x right, y up): a rotation that is counterclockwise in the
math convention (increasing ``arg``) is *clockwise* on the chart.

The vortex term of eq. (5.24), ``psi_vi = C_vi ln|z - b|^2``, is the imaginary part of
``w = 2 i C_vi ln(z - b)``; its velocity follows from ``dw/dz = v_x - i v_y = 2 i C_vi / (z - b)``.
At the point north of the centre (``z - b = r > 0``) this gives ``v_x = 0``, ``v_y = -2 C_vi / r``:
for ``C_vi > 0`` the fluid north of the obstacle moves *west*, i.e. the circulation runs with
decreasing bearing, **counterclockwise seen from above** (negative yaw sense).

In general, at own ship's side of the obstacle, unit vector ``u = (u_n, u_e)`` from the obstacle
towards own ship, a positive vortex pushes the flow along ``t+ = (u_e, -u_n)`` (``u`` rotated by
-90 deg of bearing). A vessel approaching the obstacle sails roughly along ``-u``, whose starboard
side is ``-u`` rotated by +90 deg of bearing, which is exactly ``t+``. Hence, independent of the
orientation of the scene:

* ``C_vi > 0`` deflects an approaching vessel to **its starboard** (it leaves the obstacle to port);
  ``C_vi < 0`` deflects it to port.
* The streamlines move **behind** a moving obstacle (opposite to its velocity ``v``) when
  ``C_vi t+ . v < 0``, i.e. ``sign(C_vi) = sign(u_n v_e - u_e v_n)``.

Rules applied (the encounter's situation and role come from the assessment):

* Head-on (Rule 14): turn to starboard, pass port to port, i.e. leave the other vessel to port
  -> ``C_vi > 0``, whatever the geometry. (The circulation decides on which side the flow
  passes the obstacle, so the sign that leaves it to port is a constant; the local "starboard
  sign" below is degenerate when the other vessel is abeam and flipped there, making the path
  zig-zag past it.)
* Crossing, give-way (Rules 15/16): pass astern. The stand-on vessel is on own starboard side
  when the give-way role is established (Rule 15) and crosses to port, so passing astern of it
  leaves it to port: ``C_vi > 0`` again, constant (the "behind" sign flips once own ship has
  crossed its wake). Any other risky encounter (situation NONE with risk): the "behind" sign,
  or the starboard sign when that is degenerate.
* Overtaking (Rule 13, own ship overtakes): either side is allowed; keep the side own ship is
  already on (obstacle on the port bow or dead ahead -> pass it to port = starboard sign).
* Stand-on (crossing stand-on, overtaken; Rule 17(a)): no vortex, keep course, unless Rule 17(b)
  applies (:func:`stand_on_acts`: ``cpa < stand_on_cpa_factor * a`` and the TCPA within the time
  the action needs, capped at ``stand_on.act_tcpa_s``): then the sign
  that deflects own ship to starboard (never to port for a vessel on own port side).
* Static obstacles (speed below ``static_speed_mps``), encounters without risk of collision,
  obstacles without an encounter: no vortex (the circle theorem alone keeps the flow out).

Magnitude (the thesis' Table 7.4 values 0.05 ... 0.2 are tied to its unstated sink strength,
so they cannot be reused as such): relative to the *critical* vortex of the local flow. Near the
obstacle the sink flow is roughly uniform with speed ``U = C / |b - z_t|``; a cylinder of radius
``a`` in a uniform stream with circulation ``Gamma = 4 pi C_vi`` has its two stagnation points
merge at ``Gamma = 4 pi U a``, i.e. ``C_v* = C a / |b - z_t|``: above it every streamline coming
from upstream passes on the one side the vortex selects. We use

    |C_vi| = C_v* clip(kappa, vortex_min, vortex_max),
    kappa  = vortex_gain (1 + |v| / U) 2 a / (a + cpa),

growing with the obstacle's speed relative to the flow and as the CPA shrinks (x2 at CPA 0, x1
at CPA = a). Defaults: gain 0.75, clip [0.5, 3].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from guidance_service.encounters.types import Encounter, Role, Situation
from guidance_service.frames import ned_to_body
from guidance_service.planners.colregs_filter import stand_on_acts as _stand_on_acts
from guidance_service.world import Obstacle, OwnShip
from guidance_service.world.obstacles import ObstacleArrays, ObstacleState, state_of

if TYPE_CHECKING:
    from guidance_service.planners.stream_function import StreamFunctionParams

#: |sin| of the angle between the line of sight and the obstacle velocity below which the
#: "behind" sign is considered undetermined (the velocity points along the line of sight).
_DEGENERATE_SIN = 0.1


@dataclass(frozen=True, slots=True)
class VortexChoice:
    """A vortex strength ``C_vi`` (m^2/s, eq. (5.24)) and the short reason it was chosen."""

    strength: float
    reason: str


def starboard_sign(own: OwnShip, obstacle: Obstacle) -> float:
    """Sign of ``C_vi`` that deflects own ship to its starboard (``+1`` for an obstacle ahead).

    ``t+ . s`` with ``t+ = (u_e, -u_n)`` (module docstring) and ``s`` own ship's starboard unit
    vector; a tie (obstacle abeam) gives ``+1``.
    """
    return _starboard_sign(own, obstacle.north_m, obstacle.east_m)


def _starboard_sign(own: OwnShip, north_m: float, east_m: float) -> float:
    un = own.north_m - north_m
    ue = own.east_m - east_m
    # starboard unit vector of own ship in NED is body (0, 1) -> project t+ onto it
    _, t_sway = ned_to_body(ue, -un, own.course_rad)
    return -1.0 if t_sway < 0.0 else 1.0


def astern_sign(own: OwnShip, obstacle: Obstacle) -> float | None:
    """Sign of ``C_vi`` that moves the streamlines behind ``obstacle`` (opposite its velocity).

    ``None`` when the obstacle is static or moves (nearly) along the line of sight.
    """
    vn, ve = obstacle.velocity
    return _astern_sign(own, obstacle.north_m, obstacle.east_m, vn, ve)


def _astern_sign(own: OwnShip, north_m: float, east_m: float, vn: float, ve: float) -> float | None:
    un = own.north_m - north_m
    ue = own.east_m - east_m
    cross = un * ve - ue * vn
    norm = math.hypot(un, ue) * math.hypot(vn, ve)
    if norm <= 0.0 or abs(cross) < _DEGENERATE_SIN * norm:
        return None
    return 1.0 if cross > 0.0 else -1.0


def stand_on_acts(
    obstacle: Obstacle, encounter: Encounter, params: StreamFunctionParams, own_speed_mps: float
) -> bool:
    """Rule 17(b) for the stand-on vessel (:func:`~guidance_service.planners.colregs_filter.stand_on_acts`)
    with clearance ``stand_on_cpa_factor * a`` (the give-way vessel is evidently not acting)."""
    return stand_on_acts_radius(obstacle.radius_m, encounter, params, own_speed_mps)


def stand_on_acts_radius(
    radius_m: float,
    encounter: Encounter,
    params: StreamFunctionParams,
    own_speed_mps: float,
    lead_s: float = 0.0,
) -> bool:
    """:func:`stand_on_acts` for an obstacle of radius ``radius_m``; ``lead_s`` the planner step
    time (``PlannerInput.step_dt_s``)."""
    return _stand_on_acts(
        encounter.cpa_m,
        encounter.tcpa_s,
        params.stand_on_cpa_factor * params.circle_radius(radius_m),
        own_speed_mps,
        math.radians(params.stand_on.turn_deg),
        math.radians(params.stand_on.turn_rate_deg_s),
        params.stand_on.act_margin,
        params.stand_on.act_tcpa_s,
        lead_s,
        encounter.distance_m,
        params.stand_on.hold_range_factor * radius_m,
    )


def vortex_magnitude(
    obstacle: Obstacle,
    encounter: Encounter,
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
) -> float:
    """``|C_vi| = kappa C a / |b - z_t|``, ``kappa`` from the encounter (module docstring)."""
    return _magnitude(state_of(obstacle), obstacle.speed_mps, encounter, params, target, sink)


def _magnitude(
    state: ObstacleState,
    speed: float,
    encounter: Encounter,
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
) -> float:
    a = params.circle_radius(state[4])
    dist = max(math.hypot(state[0] - target[0], state[1] - target[1]), a)
    critical = sink * a / dist  # circulation 4 pi C_v = 4 pi U a with U = C / |b - z_t|
    cpa = encounter.cpa_m if math.isfinite(encounter.cpa_m) else math.inf
    kappa = params.vortex_gain * (1.0 + speed * dist / sink) * (2.0 * a / (a + max(cpa, 0.0)))
    return critical * min(max(kappa, params.vortex_min), params.vortex_max)


def choose_vortex(
    own: OwnShip,
    obstacle: Obstacle,
    encounter: Encounter | None,
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
) -> VortexChoice:
    """The automatic ``C_vi`` for one obstacle (rules in the module docstring)."""
    return _choose(own, state_of(obstacle), encounter, params, target, sink)


def _choose(
    own: OwnShip,
    state: ObstacleState,
    encounter: Encounter | None,
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
) -> VortexChoice:
    """:func:`choose_vortex` for an obstacle given as its state."""
    return VortexChoice(*_choice(own, state, encounter, params, target, sink))


def _choice(
    own: OwnShip,
    state: ObstacleState,
    encounter: Encounter | None,
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
    lead_s: float = 0.0,
) -> tuple[float, str]:
    """:func:`_choose` as a plain ``(strength, reason)`` pair (no dataclass on the hot path)."""
    speed = math.hypot(state[2], state[3])  # Obstacle.speed_mps
    if speed < params.static_speed_mps:
        return 0.0, "static"
    if encounter is None:
        return 0.0, "no encounter"
    role = encounter.role
    if not encounter.risk and role == Role.NONE:
        # an established encounter keeps its role (sticky) after the manoeuvre removed the
        # risk: keep avoiding until the assessment releases it as past and clear
        return 0.0, "no risk"
    sit = encounter.situation
    if role == Role.STAND_ON or sit == Situation.OVERTAKEN:
        if not stand_on_acts_radius(state[4], encounter, params, own.speed_mps, lead_s):
            return 0.0, "Rule 17(a): stand on"
        # the starboard push is never a turn to port, whatever side the other vessel is on
        sign = _starboard_sign(own, state[0], state[1])
        return sign * _magnitude(state, speed, encounter, params, target, sink), "Rule 17(b): starboard"
    mag = _magnitude(state, speed, encounter, params, target, sink)
    if sit == Situation.HEAD_ON:
        return mag, "Rule 14: leave it to port"
    if sit == Situation.OVERTAKING:
        port_bow = encounter.relative_bearing_rad <= 0.0
        return (mag if port_bow else -mag), "Rule 13: keep own side"
    if sit == Situation.CROSSING:
        # give way: the stand-on vessel is on own starboard side (Rule 15), passing astern of it
        # leaves it to port
        return mag, "Rule 15: astern, leave it to port"
    sign = _astern_sign(own, state[0], state[1], state[2], state[3])  # any other risky encounter
    if sign is None:
        return _starboard_sign(own, state[0], state[1]) * mag, "starboard (degenerate)"
    return sign * mag, "astern"


def choice_list(
    own: OwnShip,
    course: float,
    states: Sequence[ObstacleState],
    speeds: Sequence[float],
    encounters: Sequence[Encounter | None],
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
    lead_s: float = 0.0,
) -> list[tuple[float, str]]:
    """:func:`_choice` for many obstacles at once: the same operations on plain floats, the
    parameters read once (``course`` = ``own.course_rad``, ``speeds[k]`` = the speed of
    ``states[k]``, ``hypot(v_north, v_east)``); ``tests/test_stream_function.py`` holds it to
    :func:`_choice` bit for bit."""
    static = params.static_speed_mps
    cf = params.circle_factor
    so_cpa, so_tcpa = params.stand_on_cpa_factor, params.stand_on.act_tcpa_s
    own_speed = own.speed_mps
    turn = math.radians(params.stand_on.turn_deg)
    turn_rate = math.radians(params.stand_on.turn_rate_deg_s)
    margin = params.stand_on.act_margin
    hold = params.stand_on.hold_range_factor
    gain, vmin, vmax = params.vortex_gain, params.vortex_min, params.vortex_max
    tn, te = target
    on, oe = own.north_m, own.east_m
    hypot, isfinite, inf = math.hypot, math.isfinite, math.inf
    role_none, stand_on, overtaken = Role.NONE, Role.STAND_ON, Situation.OVERTAKEN
    head_on, overtaking, crossing = Situation.HEAD_ON, Situation.OVERTAKING, Situation.CROSSING
    cos_s = sin_s = 0.0
    have_cs = False
    out: list[tuple[float, str]] = []
    for state, speed, enc in zip(states, speeds, encounters, strict=True):
        if speed < static:
            out.append((0.0, "static"))
            continue
        if enc is None:
            out.append((0.0, "no encounter"))
            continue
        role = enc.role
        if not enc.risk and role == role_none:
            out.append((0.0, "no risk"))
            continue
        sit = enc.situation
        n, e, r = state[0], state[1], state[4]
        a = cf * r  # params.circle_radius
        cpa = enc.cpa_m
        is_stand_on = role == stand_on or sit == overtaken
        if is_stand_on and not _stand_on_acts(
            cpa,
            enc.tcpa_s,
            so_cpa * a,
            own_speed,
            turn,
            turn_rate,
            margin,
            so_tcpa,
            lead_s,
            enc.distance_m,
            hold * r,
        ):  # stand_on_acts_radius
            out.append((0.0, "Rule 17(a): stand on"))
            continue
        # _magnitude
        h = hypot(n - tn, e - te)
        dist = a if a > h else h  # max(h, a)
        critical = sink * a / dist
        if not isfinite(cpa):
            cpa = inf
        cpa0 = 0.0 if cpa < 0.0 else cpa  # max(cpa, 0.0)
        kappa = gain * (1.0 + speed * dist / sink) * (2.0 * a / (a + cpa0))
        kappa = vmin if vmin > kappa else kappa  # max(kappa, vmin)
        mag = critical * (vmax if vmax < kappa else kappa)  # min(., vmax)
        sign = 0.0
        if is_stand_on:
            why = "Rule 17(b): starboard"
        elif sit == head_on:
            out.append((mag, "Rule 14: leave it to port"))
            continue
        elif sit == overtaking:
            out.append(((mag if enc.relative_bearing_rad <= 0.0 else -mag), "Rule 13: keep own side"))
            continue
        elif sit == crossing:
            out.append((mag, "Rule 15: astern, leave it to port"))
            continue
        else:  # _astern_sign
            un = on - n
            ue = oe - e
            cross = un * state[3] - ue * state[2]
            norm = hypot(un, ue) * hypot(state[2], state[3])
            if norm <= 0.0 or abs(cross) < _DEGENERATE_SIN * norm:
                why = "starboard (degenerate)"
            else:
                sign = 1.0 if cross > 0.0 else -1.0
                why = "astern"
        if sign == 0.0:  # _starboard_sign: ned_to_body(ue, -un, course)[1]
            if not have_cs:
                cos_s, sin_s = math.cos(course), math.sin(course)
                have_cs = True
            un = on - n
            ue = oe - e
            t_sway = -sin_s * ue + cos_s * -un
            sign = -1.0 if t_sway < 0.0 else 1.0
        out.append((sign * mag, why))
    return out


def vortex_strengths(
    own: OwnShip,
    obstacles: Sequence[Obstacle],
    encounters: dict[str, Encounter] | Sequence[Encounter],
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
    indices: Sequence[int] | None = None,
) -> tuple[VortexChoice, ...]:
    """``C_vi`` for ``obstacles[k]``, ``k in indices`` (default all), in that order.

    ``params.vortex[k]`` (Table 7.4 override, obstacle order) replaces the automatic choice of
    obstacle ``k`` when present; obstacles beyond the override list are chosen automatically.
    """
    return tuple(
        VortexChoice(c, why)
        for c, why in strength_pairs(own, obstacles, encounters, params, target, sink, indices)
    )


def strength_pairs(
    own: OwnShip,
    obstacles: Sequence[Obstacle],
    encounters: dict[str, Encounter] | Sequence[Encounter],
    params: StreamFunctionParams,
    target: tuple[float, float],
    sink: float,
    indices: Sequence[int] | None = None,
    lead_s: float = 0.0,
) -> list[tuple[float, str]]:
    """:func:`vortex_strengths` as plain ``(strength, reason)`` pairs."""
    by_id = encounters if isinstance(encounters, dict) else {e.obstacle_id: e for e in encounters}
    override = params.vortex
    n_over = len(override)
    ks = list(range(len(obstacles)) if indices is None else indices)
    auto = [k for k in ks if k >= n_over] if n_over else ks
    if isinstance(obstacles, ObstacleArrays):  # read the columns: no Obstacle objects
        ids = obstacles.ids
        pairs = zip([ids[k] for k in auto], obstacles.states(auto), strict=True)
    else:
        pairs = zip([obstacles[k].id for k in auto], [state_of(obstacles[k]) for k in auto], strict=True)
    get = by_id.get
    states: list[ObstacleState] = []
    encs: list[Encounter | None] = []
    for oid, state in pairs:
        states.append(state)
        encs.append(get(oid))
    speeds = [math.hypot(s[2], s[3]) for s in states]
    chosen = choice_list(own, own.course_rad, states, speeds, encs, params, target, sink, lead_s)
    if not n_over:
        return chosen
    it = iter(chosen)
    return [(float(override[k]), "override") if k < n_over else next(it) for k in ks]
