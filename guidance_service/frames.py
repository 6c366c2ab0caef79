"""Frames, rotations and angle wrapping: the one module that owns them.

Conventions (thesis section 4.2, Fossen 2011):

* NED: x north, y east, heading psi clockwise from north, radians internally.
* BODY: x forward (surge), y starboard (sway), r yaw rate (positive clockwise seen from above).
* ``R(psi)`` of eq. (4.5) maps BODY velocities to NED: ``eta_dot = R(psi) nu``.

Degrees appear only at the edges (CLI, config, wire), through :func:`deg` and :func:`rad`.
Everything here is plain-float and allocation-free so it can sit on hot paths.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi): ``wrap_2pi(angle_rad + pi) - pi``, written out (a hot path)."""
    a = math.fmod(angle_rad + math.pi, TWO_PI)
    if a < 0.0:
        a += TWO_PI
        if a >= TWO_PI:  # -tiny + 2*pi rounds to 2*pi
            a = 0.0
    return a - math.pi


def wrap_2pi(angle_rad: float) -> float:
    """Wrap an angle to [0, 2*pi)."""
    a = math.fmod(angle_rad, TWO_PI)
    if a < 0.0:
        a += TWO_PI
        if a >= TWO_PI:  # -tiny + 2*pi rounds to 2*pi
            a = 0.0
    return a


def angle_diff(a_rad: float, b_rad: float) -> float:
    """Smallest signed difference ``a - b`` in [-pi, pi)."""
    return wrap_pi(a_rad - b_rad)


def deg(angle_rad: float) -> float:
    """Radians to degrees (edges only)."""
    return math.degrees(angle_rad)


def rad(angle_deg: float) -> float:
    """Degrees to radians (edges only)."""
    return math.radians(angle_deg)


def body_to_ned(u: float, v: float, heading_rad: float) -> tuple[float, float]:
    """Rotate a BODY-frame planar vector (surge, sway) into NED (north, east), eq. (4.5)."""
    c = math.cos(heading_rad)
    s = math.sin(heading_rad)
    return c * u - s * v, s * u + c * v


def ned_to_body(north: float, east: float, heading_rad: float) -> tuple[float, float]:
    """Rotate a NED planar vector into BODY (surge, sway): ``R(psi)^T`` of eq. (4.5)."""
    c = math.cos(heading_rad)
    s = math.sin(heading_rad)
    return c * north + s * east, -s * north + c * east


def bearing_rad(from_north: float, from_east: float, to_north: float, to_east: float) -> float:
    """True bearing (clockwise from north, [0, 2*pi)) from one NED point to another."""
    return wrap_2pi(math.atan2(to_east - from_east, to_north - from_north))


def course_rad(velocity_north: float, velocity_east: float) -> float:
    """Course over ground (clockwise from north, [0, 2*pi)) of a NED velocity."""
    return wrap_2pi(math.atan2(velocity_east, velocity_north))
