"""The host side of a UART: what the emulated RX pin receives and the TX pin drives.

A port is anything with non-blocking ``read() -> bytes`` and ``write(bytes)``. Pacing is not
the port's business: the board's :class:`~firmware_emulator.board.uart.Uart` paces bytes on
the board clock. :class:`FdPort` is a pty master or a serial device; :class:`MemoryPort`
pairs are in-process links for tests and benchmarks; :class:`NullPort` is an unconnected pin.
"""

from __future__ import annotations

import errno
import os
from collections import deque
from typing import Protocol


class HostPort(Protocol):
    def read(self, limit: int | None = None) -> bytes: ...
    def write(self, data: bytes) -> None: ...


class FdPort:
    """A non-blocking file descriptor (pty master, tty device).

    What the kernel does not take at once waits in a host-side backlog of ``backlog`` bytes
    (a USB-serial bridge's buffer) and is retried on every ``write`` (``write(b"")`` just
    retries); when the peer reads nothing for long, the oldest bytes are dropped, so a late
    reader sees recent data. :attr:`lost_bytes` counts the drops. The UART has already paced
    the bytes: this buffer only absorbs a reader's scheduling delays. A pty whose slave is
    closed reads as empty (EIO) rather than failing.
    """

    def __init__(self, fd: int, backlog: int = 4096) -> None:
        os.set_blocking(fd, False)
        self.fd = fd
        self.backlog = backlog
        self.lost_bytes = 0
        self._pending = bytearray()

    def fileno(self) -> int:
        return self.fd

    def read(self, limit: int | None = None) -> bytes:
        """What the kernel holds now (at most ``limit`` bytes; the rest stays there)."""
        parts = []
        left = limit if limit is not None else -1
        while left:
            try:
                chunk = os.read(self.fd, 65536 if left < 0 else min(left, 65536))
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:  # pty slave side closed: no data
                    break
                raise
            if not chunk:
                break
            parts.append(chunk)
            if left > 0:
                left -= len(chunk)
        return b"".join(parts)

    def write(self, data: bytes) -> None:
        pending = self._pending
        if data:
            pending += data
        while pending:
            try:
                n = os.write(self.fd, pending)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno != errno.EIO:  # EIO: pty without a reader, keep the backlog
                    raise
                break
            del pending[:n]
        excess = len(pending) - self.backlog
        if excess > 0:
            del pending[:excess]
            self.lost_bytes += excess

    def pending(self) -> int:
        """Bytes waiting for the kernel to take them."""
        return len(self._pending)


class MemoryPort:
    """One end of an in-memory byte pipe pair (see :func:`memory_pair`)."""

    def __init__(self, rx: deque[bytes], tx: deque[bytes]) -> None:
        self._rx = rx
        self._tx = tx

    def read(self, limit: int | None = None) -> bytes:
        rx = self._rx
        if not rx:
            return b""
        if len(rx) == 1:
            data = rx.popleft()
        else:
            data = b"".join(rx)
            rx.clear()
        if limit is not None and len(data) > limit:
            rx.appendleft(data[limit:])  # the rest waits, as in a kernel buffer
            data = data[:limit]
        return data

    def write(self, data: bytes) -> None:
        if data:
            self._tx.append(bytes(data))


def memory_pair() -> tuple[MemoryPort, MemoryPort]:
    """Two connected ends: what one writes, the other reads (unpaced)."""
    a_to_b: deque[bytes] = deque()
    b_to_a: deque[bytes] = deque()
    return MemoryPort(b_to_a, a_to_b), MemoryPort(a_to_b, b_to_a)


class NullPort:
    """An unconnected UART: reads nothing, writes go nowhere."""

    def read(self, limit: int | None = None) -> bytes:
        return b""

    def write(self, data: bytes) -> None:
        return None
