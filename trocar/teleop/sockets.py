"""The robot side's UDP socket: resolve and check the address, bind (loopback unless allowed),
empty the queue."""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Protocol

from trocar.errors import ConfigurationError

DEFAULT_PORT = 47000
"""The UDP port ``trocar serve`` listens on unless told otherwise."""


class DatagramSocket(Protocol):
    """What the robot side uses of its UDP socket: a ``socket.socket``, or what stands in for
    one (a test's, the fuzzer's ``trocar.teleop.hostile.FuzzSocket``)."""

    def recvfrom(self, bufsize: int, /) -> tuple[bytes, Any]: ...

    def sendto(self, data: bytes, address: Any, /) -> int: ...

    def getsockname(self) -> Any: ...

    def close(self) -> None: ...


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) resolves to a loopback address."""
    try:
        return ipaddress.ip_address(resolve_host(host)).is_loopback
    except ConfigurationError:
        return False


def resolve_host(host: str) -> str:
    """The IPv4 address of ``host``; ``ConfigurationError`` naming ``--host`` when it has none."""
    try:
        return str(socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0])
    except (socket.gaierror, UnicodeError, IndexError) as exc:
        raise ConfigurationError(
            f"--host {host!r}: cannot resolve this name to an IPv4 address ({exc}); give an "
            "address such as 127.0.0.1"
        ) from None


def check_port(port: object, flag: str = "--port") -> int:
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise ConfigurationError(
            f"{flag} {port!r}: a UDP port is an integer in [0, 65535] (0: any free port)"
        )
    return port


def open_socket(
    host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, allow_remote: bool = False
) -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port``. A non-loopback ``host`` needs
    ``allow_remote=True`` (``trocar serve --allow-remote``: the robot then listens to the network;
    use a strong key)."""
    check_port(port)
    address = resolve_host(host)
    if not ipaddress.ip_address(address).is_loopback and not allow_remote:
        raise ConfigurationError(
            f"--host {host!r} ({address}) is not a loopback address: add --allow-remote to "
            "listen on the network (with a strong key)"
        )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((address, port))
    except OSError as exc:
        sock.close()
        raise ConfigurationError(
            f"--host {host} --port {port}: cannot bind UDP ({exc.strerror or exc}); choose "
            "another port, or stop what holds it"
        ) from None
    sock.setblocking(False)
    return sock


def drain(sock: DatagramSocket, limit: int = 1_000_000) -> int:
    """Read and discard every datagram queued on ``sock``; returns how many."""
    n = 0
    while n < limit:
        try:
            sock.recvfrom(2048)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:
            break
        n += 1
    return n


@contextmanager
def bound_socket(
    sock: DatagramSocket | None, host: str, port: int, *, allow_remote: bool = False
) -> Iterator[DatagramSocket]:
    """``sock`` itself when given (the caller closes it), else a socket bound to ``host:port``
    (``open_socket``), closed on the way out."""
    if sock is not None:
        yield sock
        return
    own = open_socket(host, port, allow_remote=allow_remote)
    try:
        yield own
    finally:
        own.close()
