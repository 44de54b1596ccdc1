"""``Codec``: one datagram to one packet and back: framing, the HMAC tag, the field checks."""

from __future__ import annotations

import struct

from trocar.errors import ProtocolError
from trocar.teleop.protocol.auth import Authenticator
from trocar.teleop.protocol.drops import DropReason
from trocar.teleop.protocol.packets import Packet
from trocar.teleop.protocol.packing import pack, unpack
from trocar.teleop.protocol.wire import (
    DEFAULT_TAG_SIZE,
    HEADER,
    MAGIC,
    MAX_DATAGRAM,
    PAYLOADS,
    VERSION,
    PacketType,
)


class Codec:
    """Encodes packets and checks their framing, tag and field bounds. Stateless apart from the key.

    ``key``: the pre-shared key (≥ 16 bytes). ``tag_size``: HMAC bytes kept on the wire [16, 32];
    both sides must agree (it is not carried in the packet).
    """

    def __init__(self, key: bytes, tag_size: int = DEFAULT_TAG_SIZE) -> None:
        self._auth = Authenticator(key, tag_size)
        self.tag_size = self._auth.tag_size

    def size(self, packet_type: PacketType) -> int:
        """Datagram length of a packet of this type [bytes]."""
        return HEADER.size + PAYLOADS[packet_type].size + self.tag_size

    def tag(self, body: bytes) -> bytes:
        """The HMAC tag of ``body`` (``header ‖ payload``), ``tag_size`` bytes."""
        return self._auth.tag(body)

    # -- encoding (the sender side: bad values are programming errors, so they raise) ---------
    def encode(self, packet: Packet) -> bytes:
        """The datagram for ``packet``; raises ``ProtocolError`` for a field the receiver would
        refuse (non-finite, beyond the bounds, sequence 0, a bad session)."""
        try:
            header, payload = pack(packet)
        except struct.error as exc:
            raise ProtocolError(f"cannot encode {packet!r}: {exc}") from exc
        body = header + payload
        return body + self.tag(body)

    # -- decoding (the receiving side: never raises, returns a reason) -------------------------
    def decode(
        self, datagram: bytes, expected: PacketType | frozenset | None = None
    ) -> Packet | DropReason:
        """The packet in ``datagram``, or the ``DropReason`` it fails on. Never raises.

        Checks, in this order: length bounds, magic, version, type (one of ``expected``), exact
        length for the type, the HMAC tag, reserved fields / padding / flags / sequence 0 / session
        rule, finiteness, bounds. Session, sequence window and age are checked by the stateful
        receivers, which hold the state they need.
        """
        try:
            return self._decode(datagram, expected)
        except Exception:  # noqa: BLE001 — the receive loop must never see an exception
            return DropReason.INTERNAL

    def _decode(
        self, datagram: bytes, expected: PacketType | frozenset | None
    ) -> Packet | DropReason:
        n = len(datagram)
        if n > MAX_DATAGRAM:
            return DropReason.OVERSIZED
        if n < HEADER.size + self.tag_size:
            return DropReason.TRUNCATED
        magic, version, ptype, reserved, session, sequence, time_ns = HEADER.unpack_from(
            datagram, 0
        )
        if magic != MAGIC:
            return DropReason.BAD_MAGIC
        if version != VERSION:
            return DropReason.BAD_VERSION
        if isinstance(expected, PacketType):
            expected = frozenset((expected,))
        if ptype not in PAYLOADS or (expected is not None and ptype not in expected):
            return DropReason.BAD_TYPE
        ptype = PacketType(ptype)
        size = self.size(ptype)
        if n < size:
            return DropReason.TRUNCATED
        if n > size:
            return DropReason.OVERSIZED
        body = datagram[: size - self.tag_size]
        if not self._auth.verify(body, datagram[size - self.tag_size :]):
            return DropReason.UNAUTHENTICATED
        if reserved != 0 or sequence == 0 or (session == 0) != (ptype is PacketType.HELLO):
            return DropReason.MALFORMED
        values = PAYLOADS[ptype].unpack_from(datagram, HEADER.size)
        return unpack(ptype, session, sequence, time_ns, values)
