"""Why a receiver drops a datagram: one reason per datagram, counted once."""

from __future__ import annotations

import enum


class DropReason(enum.Enum):
    """Why a datagram was dropped; every drop is counted once, under the first check it fails."""

    OVERSIZED = "oversized"
    """Longer than ``MAX_DATAGRAM`` or than its type's size."""
    TRUNCATED = "truncated"
    """Shorter than the header + tag or than its type's size."""
    BAD_MAGIC = "bad_magic"
    BAD_VERSION = "bad_version"
    """Another protocol version (a version-1 master among them)."""
    BAD_TYPE = "bad_type"
    """Unknown type, or a type this receiver does not expect (feedback sent to the robot)."""
    UNAUTHENTICATED = "unauthenticated"
    """HMAC tag wrong: wrong key, corrupted or forged packet."""
    MALFORMED = "malformed"
    """Authenticated but a reserved field, padding byte or unknown flag bit is not 0, a
    state/fault code is unknown, the sequence is 0, or the session field breaks its type's rule."""
    NON_FINITE = "non_finite"
    """NaN or infinity in a float field."""
    OUT_OF_RANGE = "out_of_range"
    """A finite value beyond the protocol's bounds (``MAX_POSITION_M``, ``MAX_SPEED_M_S``,
    ``MAX_FORCE_N``; a trocar distance below 0)."""
    UNKNOWN_SESSION = "unknown_session"
    """A session id this receiver did not give, or whose handshake expired."""
    SESSION_BUSY = "session_busy"
    """The first commands of a new session while another master session is still live."""
    SEQUENCE_JUMP = "sequence_jump"
    """A sequence more than ``MAX_SEQUENCE_JUMP`` beyond the newest accepted one."""
    DUPLICATE = "duplicate"
    """A sequence already accepted in this session, within the window (replay or duplication)."""
    OUT_OF_ORDER = "out_of_order"
    """Older than the newest accepted sequence and not a known duplicate."""
    FUTURE = "future"
    """Stamped later than the handshake allows: the sender's clock jumped forward, or a bug."""
    STALE = "stale"
    """Delayed more than ``max_age_ns`` beyond the fastest path seen in the session."""
    BEFORE_READY = "before_ready"
    """Queued on the socket before the robot side was ready; discarded unread."""
    INTERNAL = "internal"
    """An unexpected exception inside the validator (a bug; counted rather than raised)."""


def new_counts() -> dict[DropReason, int]:
    """One zero counter per drop reason."""
    return {r: 0 for r in DropReason}
