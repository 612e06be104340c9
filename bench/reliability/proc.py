"""The real ``b2fc`` as a child process for the campaigns: start, pty paths, RSS, signals.

Started as the console script beside this interpreter (``python -m firmware_emulator.cli``
when it is missing), in its own session; :meth:`FcChild.stop` always reaps it. The ground
end of a pty is opened raw and non-blocking (:func:`open_raw`); :class:`PtyReader` reads
it in a thread into an :class:`~bench.reliability.rig.OutputTally` timed on the host's
monotonic clock, and wakes waiters when a probe's answer arrives.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

from bench.reliability.rig import OutputTally


def b2fc_command() -> list[str]:
    beside = Path(sys.executable).with_name("b2fc")
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "firmware_emulator.cli"]


class FcChild:
    """``b2fc ARGS`` with ``--flash DIR``; ``paths`` holds the printed pty paths."""

    def __init__(self, flash: Path, *args: str, wait_paths: int = 1) -> None:
        self.flash = flash
        self.args = args
        self.proc = subprocess.Popen(
            [*b2fc_command(), *args, "--flash", str(flash)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        self.paths: dict[str, str] = {}
        self._err: str | None = None
        if wait_paths:
            self._read_paths(wait_paths)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _read_paths(self, n: int, timeout: float = 60.0) -> None:
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        buf = b""
        deadline = time.monotonic() + timeout
        while buf.count(b"\n") < n:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError("b2fc did not print its pty paths")
            chunk = os.read(fd, 4096)
            if not chunk:
                raise RuntimeError(f"b2fc exited early: {self.stderr()}")
            buf += chunk
        for line in buf.decode().splitlines():
            key, _, value = line.partition(": ")
            self.paths[key] = value

    def stderr(self) -> str:
        """What b2fc wrote on stderr (once it has exited; else "")."""
        if self.proc.poll() is None:
            return ""
        if self._err is None:
            f = self.proc.stderr
            self._err = f.read().decode("utf-8", "replace") if f and not f.closed else ""
        return self._err.strip()[-2000:]

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self, sig: int = signal.SIGKILL) -> int:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
        return self.proc.wait(timeout=20)

    def stop(self) -> int:
        """SIGTERM (clean exit 0), SIGKILL after 10 s; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.stderr()  # keep it: the pipes are closed next
        for f in (self.proc.stdout, self.proc.stderr):
            if f is not None:
                f.close()
        return self.proc.returncode

    def __enter__(self) -> FcChild:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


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
