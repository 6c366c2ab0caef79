"""Recording of a MAVLink link as a ``.tlog``: per frame, 8-byte big-endian UNIX microseconds and
the raw frame (the format of pymavlink's ``setup_logfile`` and MAVProxy, read by
``mavutil.mavlink_connection(path)`` and ``mavlogdump.py``).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable


class TlogWriter:
    """Appends frames to a ``.tlog`` (8-byte big-endian UNIX microseconds + raw frame)."""

    def __init__(self, path: str, unix_time: Callable[[], float] = time.time) -> None:
        self._fh = open(path, "ab")  # noqa: SIM115 - kept open for the daemon's lifetime
        self._time = unix_time
        self.frames = 0

    def write(self, frame: bytes | bytearray) -> None:
        self._fh.write(struct.pack(">Q", int(self._time() * 1e6)) + bytes(frame))
        self.frames += 1

    def close(self) -> None:
        try:
            self._fh.flush()
        finally:
            self._fh.close()
