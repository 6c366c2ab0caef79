"""NMEA 0183 AIS sentences -> decoded AIS messages (pyais), checksums enforced.

:class:`Assembler` takes one line at a time and returns a :class:`Decoded` message, a
:class:`Rejected` with its reason, or None (a fragment kept until its message is complete).
Every line that does not become a message is counted under exactly one reason:

====================  ========================================================================
reason                condition
====================  ========================================================================
too_long              more than :data:`MAX_LINE_BYTES` bytes
not_ascii             a byte outside ASCII
malformed             not ``!xxVDM,count,number,seq,channel,payload,fill*hh`` (pyais refuses it)
not_ais               another NMEA sentence (``$GPGGA``, ...) or a line of text
bad_checksum          the sentence's (or its tag block's) checksum is wrong
empty_payload         no payload (``!AIVDM,1,1,,B,,0*25``, sent by some receivers)
fragment_orphan       a fragment whose group was not started, or out of order
too_short             fewer payload bits than the message type has
decode_error          pyais could not decode the payload
====================  ========================================================================

and, counted by the assembler itself (:attr:`Assembler.dropped`) when a pending group is dropped:
``fragment_timeout`` (not completed within ``timeout_s``) and ``fragment_overflow`` (the oldest
group dropped to keep at most ``max_pending``). Message types other than :data:`WANTED_TYPES`
are not decoded (:attr:`Decoded.msg` is None; :attr:`Decoded.msg_type` says which).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, NamedTuple

from pyais.exceptions import InvalidNMEAMessageException, UnknownMessageException
from pyais.messages import AISSentence, NMEASentenceFactory

#: a line longer than this is refused (an NMEA sentence is at most 82 characters; tag blocks add)
MAX_LINE_BYTES = 1024
#: position reports (1, 2, 3, 18, 19, 27) and static data (5, 24)
POSITION_TYPES = frozenset({1, 2, 3, 18, 19, 27})
STATIC_TYPES = frozenset({5, 24})
WANTED_TYPES = POSITION_TYPES | STATIC_TYPES
#: fewest payload bits of each wanted type (ITU-R M.1371-5 Annex 8; 420 for the type 5 senders
#: that drop the 2 fill bits, 160 for type 24 part A)
MIN_BITS = {1: 168, 2: 168, 3: 168, 5: 420, 18: 168, 19: 312, 24: 160, 27: 96}
SENTENCE_REASONS = (
    "too_long",
    "not_ascii",
    "malformed",
    "not_ais",
    "bad_checksum",
    "empty_payload",
    "fragment_orphan",
    "too_short",
    "decode_error",
)
ASSEMBLY_REASONS = ("fragment_timeout", "fragment_overflow")


class Decoded(NamedTuple):
    """One complete AIS message. ``own`` for ``VDO`` (the receiver's own vessel)."""

    msg_type: int
    msg: Any
    """The pyais payload object (``MessageType1``, ...), None for a type not in WANTED_TYPES."""
    own: bool
    channel: str


class Rejected(NamedTuple):
    """A line or message that was not used; ``reason`` is one of the documented reasons."""

    reason: str
    detail: str = ""


class _Group:
    __slots__ = ("count", "parts", "t0")

    def __init__(self, first: AISSentence, t0: float) -> None:
        self.count = first.frag_cnt
        self.parts = [first]
        self.t0 = t0


def _detail(line: bytes) -> str:
    return line[:90].decode("ascii", "backslashreplace")


class Assembler:
    """Sentences -> messages, with a bounded buffer of incomplete multi-sentence groups.

    A group is keyed by talker + type, channel, sequential message id and fragment count; its
    fragments must arrive in order (1, 2, ...). ``now_s`` is any monotonic clock in seconds.
    """

    def __init__(self, *, max_pending: int = 64, timeout_s: float = 2.0) -> None:
        if max_pending < 1 or not timeout_s > 0.0:
            raise ValueError("max_pending must be >= 1 and timeout_s > 0")
        self.max_pending = max_pending
        self.timeout_s = timeout_s
        self._pending: OrderedDict[tuple[Any, ...], _Group] = OrderedDict()
        self.dropped = dict.fromkeys(ASSEMBLY_REASONS, 0)

    @property
    def pending(self) -> int:
        """Incomplete groups held."""
        return len(self._pending)

    def expire(self, now_s: float) -> int:
        """Drop the groups older than ``timeout_s`` (counted ``fragment_timeout``); how many."""
        n = 0
        limit = now_s - self.timeout_s
        while self._pending:
            key, group = next(iter(self._pending.items()))
            if group.t0 >= limit:
                break
            del self._pending[key]
            n += 1
        self.dropped["fragment_timeout"] += n
        return n

    def feed(self, line: bytes, now_s: float) -> Decoded | Rejected | None:
        """One line (with or without CR/LF). Never raises."""
        try:
            return self._feed(line, now_s)
        except Exception as exc:  # defensive: pyais raising something undocumented
            return Rejected("malformed", f"{type(exc).__name__}: {str(exc)[:80]}")

    def _feed(self, line: bytes, now_s: float) -> Decoded | Rejected | None:
        if len(line) > MAX_LINE_BYTES:
            return Rejected("too_long", f"{len(line)} bytes")
        if not line.isascii():
            return Rejected("not_ascii", _detail(line))
        try:
            s = NMEASentenceFactory.produce(line)
        except UnknownMessageException:
            return Rejected("not_ais", _detail(line))
        except (InvalidNMEAMessageException, ValueError, IndexError, TypeError) as exc:
            return Rejected("malformed", f"{_detail(line)}: {str(exc)[:60]}")
        if not isinstance(s, AISSentence):
            return Rejected("not_ais", _detail(line))
        if not s.is_valid:
            return Rejected("bad_checksum", _detail(line))
        tb = s.tag_block
        if tb is not None:
            tb.init()
            if not tb.is_valid:
                return Rejected("bad_checksum", f"tag block: {_detail(line)}")
        if not s.payload:
            return Rejected("empty_payload", _detail(line))
        if s.frag_cnt == 1:
            return self._decode(s)
        key = (s.talker_id, s.type, s.channel, s.seq_id, s.frag_cnt)
        group = self._pending.get(key)
        if s.frag_num == 1:
            if group is not None:  # a new group replaces an unfinished one with the same key
                self.dropped["fragment_timeout"] += 1
                del self._pending[key]
            if len(self._pending) >= self.max_pending:
                self._pending.popitem(last=False)
                self.dropped["fragment_overflow"] += 1
            self._pending[key] = _Group(s, now_s)
            return None
        if group is None or s.frag_num != len(group.parts) + 1:
            if group is not None:
                del self._pending[key]
            return Rejected("fragment_orphan", _detail(line))
        group.parts.append(s)
        if len(group.parts) < group.count:
            return None
        del self._pending[key]
        return self._decode(AISSentence.assemble_from_iterable(group.parts))

    @staticmethod
    def _decode(s: AISSentence) -> Decoded | Rejected:
        own = s.type == "VDO"
        t = s.ais_id
        if t not in WANTED_TYPES:
            return Decoded(t, None, own, s.channel)
        bits = 6 * len(s.payload) - s.fill_bits
        if bits < MIN_BITS[t]:
            return Rejected("too_short", f"type {t}: {bits} bits < {MIN_BITS[t]}")
        try:
            msg = s.decode()
        except Exception as exc:
            return Rejected("decode_error", f"type {t}: {type(exc).__name__}: {str(exc)[:60]}")
        return Decoded(t, msg, own, s.channel)
