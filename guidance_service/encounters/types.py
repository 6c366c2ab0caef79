"""Encounter vocabulary shared by the assessment and the planners."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Situation(StrEnum):
    """COLREGs situation between own ship and one other vessel."""

    NONE = "none"
    HEAD_ON = "head_on"  # Rule 14
    CROSSING = "crossing"  # Rules 15 / 17
    OVERTAKING = "overtaking"  # own ship overtakes the other (Rule 13, give way)
    OVERTAKEN = "overtaken"  # the other overtakes own ship (Rule 13 / 17, stand on)


class Role(StrEnum):
    """Own ship's duty in an encounter."""

    NONE = "none"
    GIVE_WAY = "give_way"
    STAND_ON = "stand_on"


class Side(StrEnum):
    """On which side of own ship the other vessel is (relative bearing sign)."""

    AHEAD = "ahead"
    PORT = "port"
    STARBOARD = "starboard"
    ASTERN = "astern"


@dataclass(frozen=True, slots=True)
class Encounter:
    """Assessment of one obstacle relative to own ship at one instant.

    ``relative_bearing_rad`` is the bearing of the other vessel from own bow, in [-pi, pi)
    (positive to starboard); ``aspect_rad`` is own ship's bearing from the other's bow.
    ``cpa_m``/``tcpa_s`` are the closest point of approach under constant velocities
    (``tcpa_s`` < 0 when the closest approach is past; ``cpa_m`` is then the current distance).
    ``rule`` names the COLREGs rule applied ("Rule 14", "Rule 15", "Rule 17", "Rule 13", "").
    """

    obstacle_id: str
    situation: Situation
    role: Role
    rule: str
    side: Side
    distance_m: float
    relative_bearing_rad: float
    aspect_rad: float
    course_difference_rad: float
    cpa_m: float
    tcpa_s: float
    risk: bool
