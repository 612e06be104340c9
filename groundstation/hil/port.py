"""Raw byte ports for the links the HIL driver runs itself: a pseudo-terminal opened by path.

The lockstep driver needs exactly two things from the HIL link: write a frame pair, and
wait (with a wall-clock timeout) for the answer. A non-blocking file descriptor with
``select`` does both with no thread and no buffering of its own, so the time between the
flight computer's write and ours seeing it is one system call. ``termios`` raw mode is set
on open (no echo, no line discipline, 8 bits), as pyserial would for a tty.

A peer that has gone away (``b2fc`` exited, its pty master closed) shows as ``EIO`` or an
end of file on read, raised here as :class:`PortClosedError` (a ``LinkError``).
"""

from __future__ import annotations

import errno
import os
import select
import termios
import tty

from groundstation.errors import LinkError


class PortClosedError(LinkError):
    """The other end of the port is gone (process exited, device unplugged)."""


class FdPort:
    """A tty (pty slave, USB serial device) opened by path, raw, non-blocking."""

    def __init__(self, path: str) -> None:
        self.path = path
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"cannot open {path}: {exc.strerror}") from exc
        try:
            if os.isatty(self.fd):
                tty.setraw(self.fd, termios.TCSANOW)
        except termios.error as exc:
            os.close(self.fd)
            raise LinkError(f"cannot set {path} to raw mode: {exc}") from exc
        self._closed = False

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
            except BlockingIOError:
                select.select([], [self.fd], [], 1.0)
                continue
            except OSError as exc:
                raise PortClosedError(f"{self.path}: write failed: {exc.strerror}") from exc
            view = view[n:]

    def read_available(self) -> bytes:
        """Everything readable now (possibly ``b""``); never blocks.

        Reads until the kernel says EAGAIN, never stopping at a short read: a pty delivers a
        write to the reader's side from a work queue, and Linux's ``n_tty_read`` flushes
        that queue only when it finds no data. Reading until EAGAIN therefore returns every
        byte the peer wrote before this call, which is what lets the ground attribute the
        flight computer's telemetry to ticks deterministically (``ground.py``).
        """
        chunks: list[bytes] = []
        while True:
            try:
                data = os.read(self.fd, 65536)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:
                    raise PortClosedError(f"{self.path}: the other end has closed") from exc
                raise PortClosedError(f"{self.path}: read failed: {exc.strerror}") from exc
            if not data:
                if chunks:
                    break
                raise PortClosedError(f"{self.path}: end of file (the other end has closed)")
            chunks.append(data)
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    def wait_readable(self, timeout_s: float) -> bool:
        r, _, _ = select.select([self.fd], [], [], max(0.0, timeout_s))
        return bool(r)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            os.close(self.fd)

    def __enter__(self) -> FdPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
