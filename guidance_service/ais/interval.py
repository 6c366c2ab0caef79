"""Nominal reporting interval of an AIS station, from its class, speed and navigational status.

ITU-R M.1371-5, Annex 1, Table 1 (Class A shipborne mobile equipment) and Table 2 (Class B
shipborne mobile equipment); long-range broadcast (message 27): Annex 4, every 3 min.
Class A "changing course" is taken as a reported rate of turn other than zero.
"""

from __future__ import annotations

#: Table 1, Class A: anchored or moored, not faster than 3 kn
CLASS_A_MOORED_S = 180.0
#: AIS navigational status codes "at anchor" (1) and "moored" (5)
MOORED_STATUSES = frozenset({1, 5})
CLASS_A_LONG_RANGE_S = 180.0


def class_a_interval_s(sog_kn: float, status: int, changing_course: bool) -> float:
    """Table 1 of ITU-R M.1371-5 (messages 1, 2, 3).

    ============================================  =========
    condition                                     interval
    ============================================  =========
    anchored/moored, SOG <= 3 kn                  3 min
    anchored/moored, SOG > 3 kn                   10 s
    SOG 0-14 kn                                   10 s
    SOG 0-14 kn, changing course                  3 1/3 s
    SOG 14-23 kn                                  6 s
    SOG 14-23 kn, changing course                 2 s
    SOG > 23 kn (changing course or not)          2 s
    ============================================  =========
    """
    if status in MOORED_STATUSES:
        return CLASS_A_MOORED_S if sog_kn <= 3.0 else 10.0
    if sog_kn <= 14.0:
        return 10.0 / 3.0 if changing_course else 10.0
    if sog_kn <= 23.0:
        return 2.0 if changing_course else 6.0
    return 2.0


def class_b_interval_s(sog_kn: float, carrier_sense: bool) -> float:
    """Table 2 of ITU-R M.1371-5 (messages 18, 19).

    Class B "CS" (carrier-sense TDMA, the common kind; message 18 ``cs`` flag set, and every
    message 19): 3 min at SOG <= 2 kn, else 30 s. Class B "SO" (self-organised TDMA):
    3 min at <= 2 kn, 30 s at 2-14 kn, 15 s at 14-23 kn, 5 s above 23 kn.
    """
    if sog_kn <= 2.0:
        return 180.0
    if carrier_sense or sog_kn <= 14.0:
        return 30.0
    if sog_kn <= 23.0:
        return 15.0
    return 5.0


def report_interval_s(
    msg_type: int,
    sog_kn: float,
    status: int = 15,
    *,
    changing_course: bool = False,
    carrier_sense: bool = True,
) -> float:
    """The nominal interval of a position report of AIS message type ``msg_type`` (1, 2, 3, 18, 19,
    27), in seconds. ``ValueError`` for another type."""
    if msg_type in (1, 2, 3):
        return class_a_interval_s(sog_kn, status, changing_course)
    if msg_type == 18:
        return class_b_interval_s(sog_kn, carrier_sense)
    if msg_type == 19:
        return class_b_interval_s(sog_kn, True)
    if msg_type == 27:
        return CLASS_A_LONG_RANGE_S
    raise ValueError(f"AIS message type {msg_type} is not a position report")
