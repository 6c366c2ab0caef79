"""MAVLink 2 message signing: the key file and the incoming-signature policy (pure, no I/O
except reading the key file).

Key file (``mavlink.signing_key_file`` of both programs, :func:`read_signing_key`): the file's
text, stripped of surrounding whitespace, is either exactly 64 hexadecimal characters (the
32-byte secret itself) or any other non-empty text, a passphrase whose SHA-256 digest is the
secret (what MAVProxy's ``signing setup PASSPHRASE`` uses).

Signature: the first 6 bytes of ``SHA-256(key + frame without its 6 HMAC bytes)``; timestamp in
10 us units since 2015-01-01T00:00:00Z. With signing on, a received frame is accepted iff it
carries a valid signature and a timestamp newer than the last one accepted on its stream
``(link_id, sysid, compid)`` (a new stream may be at most one minute behind our timestamp), or it
is unsigned and its type is in the allow-list (such a frame is accepted *untrusted*: it never sets
state, :mod:`.vessel_link`). The HMAC is verified before any replay state is
touched, so a forged far-future timestamp cannot lock out later legitimate frames.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from guidance_service.mavlink.dialect import mavlink

SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13: link id, 6-byte timestamp, 6-byte HMAC
_IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_MARKER_V2 = mavlink.PROTOCOL_MARKER_V2
_NEW_STREAM_WINDOW = 6_000_000  # one minute in 10 us units
_SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z


def read_signing_key(path: str | Path) -> bytes:
    """The 32-byte secret from a key file (64 hex chars, or a passphrase -> SHA-256)."""
    try:
        text = Path(path).read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        raise ValueError(f"signing key file {str(path)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read signing key file {str(path)!r}: {exc}") from None
    if not text:
        raise ValueError(f"signing key file {str(path)!r} is empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def key_file_problem(path: str | Path) -> str | None:
    """A warning when the key file is readable or writable by group or others (mode & 0o077), or None."""
    try:
        mode = Path(path).stat().st_mode
    except OSError:
        return None
    if mode & 0o077:
        return (
            f"signing key file {str(path)!r} has mode {mode & 0o777:04o}: readable by group/others "
            "(chmod 600, or pass it with systemd LoadCredential=)"
        )
    return None


def signing_timestamp_now(unix_time_s: float) -> int:
    """MAVLink signing timestamp (10 us units since 2015-01-01) of a UNIX time."""
    return int(max(unix_time_s - _SIGNING_EPOCH_UNIX_S, 0.0) * 100_000)


def frame_signature(key: bytes, frame: bytes | bytearray) -> bytes:
    """The 6-byte MAVLink 2 signature of a signed frame (SHA-256 over key + frame minus HMAC)."""
    return hashlib.sha256(bytes(key) + bytes(frame[:-6])).digest()[:6]


def is_signed_frame(frame: bytes | bytearray) -> bool:
    """True for a MAVLink 2 frame with the signed incompat flag."""
    return len(frame) > SIGNATURE_LEN and frame[0] == _MARKER_V2 and bool(frame[2] & _IFLAG_SIGNED)


class SignatureVerifier:
    """Incoming-signature policy (see the module docstring). Holds the replay state; no I/O."""

    __slots__ = ("allow_unsigned_ids", "key", "stream_timestamps", "timestamp")

    ACCEPT = "ok"
    ACCEPT_UNSIGNED = "unsigned-allowed"
    REJECT_UNSIGNED = "unsigned"
    REJECT_BAD_SIGNATURE = "bad-signature"
    REJECT_REPLAY = "replay"
    REJECT_STALE = "stale-stream"

    def __init__(self, key: bytes, allow_unsigned_ids: frozenset[int], initial_timestamp: int = 0) -> None:
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
        self.key = bytes(key)
        self.allow_unsigned_ids = frozenset(allow_unsigned_ids)
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self.timestamp = int(initial_timestamp)

    def check(
        self, frame: bytes | bytearray, msg_id: int, src_system: int, src_component: int, now_ts: int = 0
    ) -> str:
        """Verdict for one raw frame: ``ok``/``unsigned-allowed`` accept, anything else rejects.

        The HMAC is verified first; only a correctly signed frame can move the stream's
        replay timestamp (or our own timestamp ``max(self.timestamp, now_ts)``).
        """
        if not is_signed_frame(frame):
            return self.ACCEPT_UNSIGNED if msg_id in self.allow_unsigned_ids else self.REJECT_UNSIGNED
        if frame_signature(self.key, frame) != bytes(frame[-6:]):
            return self.REJECT_BAD_SIGNATURE
        link_id = frame[-13]
        ts = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, src_system, src_component)
        last = self.stream_timestamps.get(stream)
        ours = max(self.timestamp, now_ts)
        if last is not None:
            if ts <= last:
                return self.REJECT_REPLAY
        elif ts + _NEW_STREAM_WINDOW < ours:
            return self.REJECT_STALE
        self.stream_timestamps[stream] = ts
        self.timestamp = max(ours, ts)
        return self.ACCEPT
