"""Pseudo-terminal pairs: how ``b2fc --pty`` offers its serial links on a workstation.

:func:`open_pty_pair` opens a real pseudo-terminal pair (``os.openpty``) with the line in
raw mode (``tty.setraw``: no echo, no CR/LF translation, no signals, every byte value passes
unchanged) and a non-blocking master fd. ``b2fc --pty`` serves its links on the master and
prints the slave path (``/dev/pts/N``), which the ground station opens like any serial port
(pyserial takes the path). The pair keeps its slave fd open so the master never reads EIO
while the peer closes and reopens the path. Tests that play a flight computer of their own
on a pty use it too.
"""

from __future__ import annotations

import os
import tty
from dataclasses import dataclass, field
from types import TracebackType


@dataclass
class PtyPair:
    """A pseudo-terminal pair: ``master_fd`` (non-blocking) and the slave's path and fd."""

    master_fd: int
    slave_fd: int
    slave_path: str
    closed: bool = field(default=False, init=False)

    def close(self) -> None:
        """Close both fds once (a second call does nothing: the numbers may be reused)."""
        if self.closed:
            return
        self.closed = True
        os.close(self.master_fd)
        os.close(self.slave_fd)

    def __enter__(self) -> PtyPair:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_pty_pair() -> PtyPair:
    """Open a raw-mode pseudo-terminal pair with a non-blocking master."""
    master, slave = os.openpty()
    try:
        tty.setraw(slave)  # the line discipline is shared: this makes both ends raw
        os.set_blocking(master, False)
        path = os.ttyname(slave)
    except OSError:
        os.close(master)
        os.close(slave)
        raise
    return PtyPair(master_fd=master, slave_fd=slave, slave_path=path)
