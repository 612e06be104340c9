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
    def read(self) -> bytes: ...
    def write(self, data: bytes) -> None: ...


class FdPort:
    """A non-blocking file descriptor (pty master, tty device).

    Bytes the peer is not reading are lost once the kernel buffer is full (a UART's TX pin
    does not wait for anyone); :attr:`lost_bytes` counts them. A pty whose slave is closed
    reads as empty (EIO) rather than failing.
    """

    def __init__(self, fd: int) -> None:
        os.set_blocking(fd, False)
        self.fd = fd
        self.lost_bytes = 0

    def fileno(self) -> int:
        return self.fd

    def read(self) -> bytes:
        parts = []
        while True:
            try:
                chunk = os.read(self.fd, 65536)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:  # pty slave side closed: no data
                    break
                raise
            if not chunk:
                break
            parts.append(chunk)
        return b"".join(parts)

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
            except BlockingIOError:
                self.lost_bytes += len(view)
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    self.lost_bytes += len(view)
                    return
                raise
            view = view[n:]


class MemoryPort:
    """One end of an in-memory byte pipe pair (see :func:`memory_pair`)."""

    def __init__(self, rx: deque[bytes], tx: deque[bytes]) -> None:
        self._rx = rx
        self._tx = tx

    def read(self) -> bytes:
        rx = self._rx
        if not rx:
            return b""
        if len(rx) == 1:
            return rx.popleft()
        data = b"".join(rx)
        rx.clear()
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

    def read(self) -> bytes:
        return b""

    def write(self, data: bytes) -> None:
        return None
