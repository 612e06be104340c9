"""The real ``b2fc`` as a child process for the campaigns: start, pty paths, RSS, signals.

Started by the ground station's launcher (:mod:`groundstation.hil.fcproc`: the console
script beside this interpreter, its own process group, stdin watchdog); :meth:`FcChild.stop`
always reaps it. The ground end of a pty is opened raw and non-blocking (:func:`open_raw`);
:class:`PtyReader` reads it in a thread into an :class:`~bench.reliability.rig.OutputTally`
timed on the host's monotonic clock, and wakes waiters when a probe's answer arrives.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from pathlib import Path

from bench.reliability.rig import OutputTally
from groundstation.hil.fcproc import FcProcess


class FcChild(FcProcess):
    """``b2fc ARGS --flash DIR``, started at once by the project's one launcher; ``paths``
    holds the pty paths it printed."""

    def __init__(self, flash: Path, *args: str) -> None:
        super().__init__(flash, args, stop_timeout_s=10.0)
        self.start()

    def stderr(self) -> str:
        """What b2fc wrote on stderr (the last 2000 characters)."""
        return self.stderr_text().strip()[-2000:]


def open_raw(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


def write_all(fd: int, data: bytes, timeout: float = 30.0) -> None:
    view = memoryview(data)
    deadline = time.monotonic() + timeout
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise TimeoutError("the pty did not take our bytes") from None
            select.select([], [fd], [], 0.05)
            continue
        view = view[n:]


class PtyReader:
    """Reads a pty in a thread into an OutputTally (times: host monotonic microseconds)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.tally = OutputTally()
        self.bytes = 0
        self.error: BaseException | None = None
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="pty-reader", daemon=True)
        self._thread.start()

    def now_us(self) -> int:
        return int((time.monotonic() - self._t0) * 1e6)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                if not select.select([self.fd], [], [], 0.05)[0]:
                    continue
                try:
                    data = os.read(self.fd, 65536)
                except BlockingIOError:
                    continue
                except OSError:
                    return  # the other end went away (b2fc killed)
                if not data:
                    return
                self.bytes += len(data)
                with self._cond:
                    self.tally.feed(data, self.now_us())
                    self._cond.notify_all()
        except BaseException as exc:
            self.error = exc
            raise

    def wait_for(self, pred: object, timeout: float) -> bool:
        """Wait until ``pred(tally)`` is true (checked after every read)."""
        assert callable(pred)
        with self._cond:
            return self._cond.wait_for(lambda: pred(self.tally), timeout)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
