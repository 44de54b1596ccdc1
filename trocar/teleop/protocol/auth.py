"""Authentication: the pre-shared key (loading and checking it) and the HMAC-SHA256 tag.

Every packet is ``header ‖ payload ‖ tag``, with ``tag`` the HMAC-SHA256 of ``header ‖ payload``
under the pre-shared key, truncated to ``tag_size`` bytes (16 by default, as HMAC-SHA-256-128 of
RFC 4868).
"""

from __future__ import annotations

import hashlib
import hmac
import os

from trocar.errors import ConfigurationError
from trocar.teleop.protocol.wire import DEFAULT_TAG_SIZE, MAX_TAG_SIZE, MIN_KEY_SIZE, MIN_TAG_SIZE


def _is_text_key(data: bytes) -> bool:
    """Printable ASCII (a base64 or hex key, a passphrase) with one trailing newline."""
    body = data[:-2] if data.endswith(b"\r\n") else data[:-1] if data.endswith(b"\n") else None
    return body is not None and all(0x20 <= b < 0x7F for b in body)


def load_key(*, key_file: str | None = None, env_var: str | None = "TROCAR_TELEOP_KEY") -> bytes:
    """The pre-shared key from ``key_file`` or ``env_var``.

    A key file that is printable ASCII text ending in one newline (``base64 > key.txt``) loses that
    newline; any other file (raw random bytes) is used byte for byte, so a binary key ending in
    0x0A keeps it. The variable's value is used as UTF-8 bytes. Raises ``ConfigurationError``
    when neither gives a key of at least ``MIN_KEY_SIZE`` bytes.
    """
    key: bytes | None = None
    if key_file:
        try:
            with open(key_file, "rb") as fh:
                key = fh.read()
        except OSError as exc:
            raise ConfigurationError(f"cannot read the key file {key_file!r}: {exc}") from exc
        if _is_text_key(key):
            key = key.rstrip(b"\r\n")
    elif env_var and os.environ.get(env_var):
        key = os.environ[env_var].encode()
    if key is None:
        raise ConfigurationError(
            f"no teleoperation key: give --key-file FILE or set ${env_var} "
            f"(for example: head -c 32 /dev/urandom | base64 > key.txt)"
        )
    return check_key(key)


def check_key(key: bytes) -> bytes:
    if not isinstance(key, bytes | bytearray) or len(key) < MIN_KEY_SIZE:
        raise ConfigurationError(
            f"the teleoperation key must be at least {MIN_KEY_SIZE} bytes "
            f"(got {len(key) if isinstance(key, bytes | bytearray) else type(key).__name__})"
        )
    return bytes(key)


class Authenticator:
    """The HMAC-SHA256 tag of a packet body under the pre-shared key, truncated to ``tag_size``.

    ``key``: the pre-shared key (≥ ``MIN_KEY_SIZE`` bytes). ``tag_size``: HMAC bytes kept on the
    wire [16, 32]; both sides must agree (it is not carried in the packet).
    """

    def __init__(self, key: bytes, tag_size: int = DEFAULT_TAG_SIZE) -> None:
        key = check_key(key)
        if not MIN_TAG_SIZE <= int(tag_size) <= MAX_TAG_SIZE:
            raise ConfigurationError(
                f"tag_size must be in [{MIN_TAG_SIZE}, {MAX_TAG_SIZE}] bytes, got {tag_size}"
            )
        self.tag_size = int(tag_size)
        self._mac = hmac.new(key, digestmod=hashlib.sha256)

    def tag(self, body: bytes) -> bytes:
        """The ``tag_size`` bytes that authenticate ``body``."""
        mac = self._mac.copy()
        mac.update(body)
        return mac.digest()[: self.tag_size]

    def verify(self, body: bytes, tag: bytes) -> bool:
        """Whether ``tag`` authenticates ``body`` (compared in constant time)."""
        return hmac.compare_digest(self.tag(body), tag)
