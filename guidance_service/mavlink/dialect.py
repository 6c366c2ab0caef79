"""The MAVLink 2 dialect (pymavlink ardupilotmega) and validators of message names.

Importing this module loads only the ardupilotmega dialect (about 0.1 s), so configuration code
can use the validators; ``MAVLINK20=1`` is set on import (MAVLink 2 framing for mavutil).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from guidance_service.params.schema import ParamError

__all__ = ["check_message_name", "check_message_names", "known_message_names", "mavlink", "message_id"]


@functools.cache
def known_message_names() -> frozenset[str]:
    """Names of all messages of the ardupilotmega dialect."""
    return frozenset(cls.msgname for cls in mavlink.mavlink_map.values())


def check_message_name(name: str) -> str:
    """``name`` if it is a message of the ardupilotmega dialect, else ``ValueError``."""
    if name not in known_message_names():
        raise ValueError(f"unknown MAVLink message {name!r}")
    return name


def check_message_names(names: Sequence[str], key: str) -> None:
    """:func:`check_message_name` of each name; ``ParamError`` naming ``key[i]`` for the first bad one."""
    for i, name in enumerate(names):
        try:
            check_message_name(name)
        except ValueError as exc:
            raise ParamError(f"{key}[{i}]", str(exc)) from None


def message_id(name: str) -> int:
    """Message id of a dialect message name; ``KeyError`` when unknown."""
    for mid, cls in mavlink.mavlink_map.items():
        if cls.msgname == name:
            return mid
    raise KeyError(name)
