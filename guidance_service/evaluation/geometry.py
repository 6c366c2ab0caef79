"""Course, bearings, contact angles and CPA over whole recorded series (numpy, radians inside).

Notation of the evaluation spec (Woerner et al. 2019): chi course over ground; beta the bearing
of the target from own ship relative to own course (clockwise, + = starboard); alpha the bearing
of own ship from the target relative to the target's course. All angles wrapped to [-pi, pi).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def wrap(angle_rad: np.ndarray | float) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def trailing_mean(t_s: np.ndarray, window_s: float, *values: np.ndarray) -> list[np.ndarray]:
    """At sample k the mean of each of ``values`` over the samples j..k with t_j >= t_k - window_s
    (trailing, so a manoeuvre never shows before it happens; window 0 = the sample itself)."""
    n = t_s.shape[0]
    idx = np.arange(n)
    start = np.minimum(np.searchsorted(t_s, t_s - window_s - 1e-9, side="left"), idx)
    stop = idx + 1
    count = stop - start
    out = []
    for v in values:
        c = np.concatenate((np.zeros(1), np.cumsum(v)))
        out.append((c[stop] - c[start]) / count)
    return out


class Motion(NamedTuple):
    """Windowed motion: course chi (rad), speed (m/s), velocity (NED m/s), first sample under way."""

    course_rad: np.ndarray
    speed_mps: np.ndarray
    velocity_north_mps: np.ndarray
    velocity_east_mps: np.ndarray
    k_underway: int


def motion(
    t_s: np.ndarray,
    velocity_north_mps: np.ndarray,
    velocity_east_mps: np.ndarray,
    heading_rad: np.ndarray | None,
    window_s: float,
    underway_fraction: float,
) -> Motion:
    """Course over ground = direction of the mean velocity over the trailing window; speed = the
    mean speed over the window. The vessel is under way from the first sample whose windowed
    speed reaches ``underway_fraction`` of its median windowed speed; before it (getting under way
    from rest) its course is its heading (if given), its speed the median speed and its velocity
    that heading at the median speed, as a vessel about to get under way is seen."""
    vn, ve, u = trailing_mean(
        t_s, window_s, velocity_north_mps, velocity_east_mps, np.hypot(velocity_north_mps, velocity_east_mps)
    )
    course = np.arctan2(ve, vn)
    u_med = float(np.median(u))
    k_u = int(np.argmax(u >= underway_fraction * u_med)) if u_med > 0.0 else 0
    if heading_rad is not None and k_u > 0:
        h = np.asarray(heading_rad[:k_u])
        course = course.copy()
        vn, ve, u = vn.copy(), ve.copy(), u.copy()
        course[:k_u] = h
        u[:k_u] = u_med
        vn[:k_u] = u_med * np.cos(h)
        ve[:k_u] = u_med * np.sin(h)
    return Motion(wrap(course), u, vn, ve, k_u)


def relative_bearing(
    from_north: np.ndarray,
    from_east: np.ndarray,
    to_north: np.ndarray,
    to_east: np.ndarray,
    course_rad: np.ndarray,
) -> np.ndarray:
    """Bearing of ``to`` seen from ``from`` relative to ``from``'s course, [-pi, pi), + = starboard."""
    return wrap(np.arctan2(to_east - from_east, to_north - from_north) - course_rad)


def cpa(
    rel_north_m: np.ndarray, rel_east_m: np.ndarray, rel_vn_mps: np.ndarray, rel_ve_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Straight-line CPA distance and time to CPA of a target at relative position p and relative
    velocity v (target minus own): tcpa = -p.v / |v|^2, dcpa = |p + v tcpa| (tcpa = 0 when v = 0)."""
    v2 = rel_vn_mps**2 + rel_ve_mps**2
    dot = rel_north_m * rel_vn_mps + rel_east_m * rel_ve_mps
    with np.errstate(divide="ignore", invalid="ignore"):
        tcpa = np.where(v2 > 1e-18, -dot / np.where(v2 > 1e-18, v2, 1.0), 0.0)
    dcpa = np.hypot(rel_north_m + rel_vn_mps * tcpa, rel_east_m + rel_ve_mps * tcpa)
    return dcpa, tcpa
