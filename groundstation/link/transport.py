"""Byte transports chosen by URL (pyserial ``serial_for_url``).

``/dev/ttyACM0``, ``/dev/pts/7``, a symlink to either, ``socket://host:port``, ``loop://``:
bench hardware, the emulator's pseudo-terminals and tests share one code path. A transport
is opened *by path* each time, so a symlink that is re-pointed (a restarted ``b2fc``
writing its pty at a stable link) is followed on reconnect.

Every failure of the port is raised as :class:`groundstation.errors.LinkError` (an
``OSError``) with the port and what to try; reads time out with ``b""``.
"""

from __future__ import annotations

import os
from typing import Any, Protocol

import serial

from groundstation.errors import LinkError


class Transport(Protocol):
    """What the connection needs from a port."""

    description: str

    def read(self, size: int) -> bytes:
        """Up to ``size`` bytes; ``b""`` after the read timeout. Raises LinkError when gone."""
        ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


def _is_url(port: str) -> bool:
    return "://" in port


class SerialTransport:
    """A pyserial port opened by URL or device path."""

    def __init__(
        self,
        port: str,
        baud: int,
        *,
        read_timeout: float = 0.02,
        write_timeout: float = 2.0,
    ) -> None:
        self.port = port
        self.baud = baud
        self.description = f"{port} at {baud} baud"
        if not _is_url(port) and not os.path.exists(port):
            raise LinkError(
                f"serial port {port} does not exist: check the path (is the flight computer "
                f"plugged in, or b2fc running?)"
            )
        try:
            self._ser: Any = serial.serial_for_url(
                port,
                baudrate=baud,
                timeout=read_timeout,
                write_timeout=write_timeout,
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"cannot open {self.description}: {exc}") from exc

    def read(self, size: int) -> bytes:
        try:
            waiting = self._ser.in_waiting
            data = self._ser.read(max(1, min(size, waiting)) if waiting else 1)
            if data and self._ser.in_waiting:
                data += self._ser.read(min(size - len(data), self._ser.in_waiting))
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.description} failed while reading: {exc}") from exc
        return bytes(data)

    def write(self, data: bytes) -> None:
        try:
            self._ser.write(data)
        except serial.SerialTimeoutException as exc:
            raise LinkError(
                f"{self.description}: write timed out (nothing is draining the port)"
            ) from exc
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.description} failed while writing: {exc}") from exc

    def close(self) -> None:
        try:
            self._ser.close()
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.description}: error on close: {exc}") from exc


def open_serial(port: str, baud: int) -> SerialTransport:
    """Open ``port`` (URL or path) at ``baud``; raises LinkError with what to try."""
    return SerialTransport(port, baud)
