"""Test plumbing for the b2fc integration tests: a fault-injecting relay between two ptys and
a b2fc child process
(:mod:`groundstation.hil.fcproc`).

::

    ground  <-> pty A (slave: Connection) | relay | pty B (slave: b2fc --port) <-> b2fc
                               A master  ->  LinkModel(faults_up)   ->  B master
                               A master  <-  LinkModel(faults_down) <-  B master

The relay's virtual clock follows the host clock (integer microseconds since it started),
so the LinkModels pace and damage bytes in real time. ``cut_up()`` stops forwarding the
ground's bytes (a cable pulled mid-upload); ``restore_up()`` reconnects them.
"""

from __future__ import annotations

import os
import select
import threading
import time
from pathlib import Path

from firmware_emulator.board.pty import open_pty_pair
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.line import FaultConfig, LinkModel, VirtualClock


class Relay:
    def __init__(
        self,
        *,
        baud: int = 115200,
        faults_up: FaultConfig | None = None,
        faults_down: FaultConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.ground = open_pty_pair()  # the ground station opens ground.slave_path
        self.fc = open_pty_pair()  # b2fc opens fc.slave_path
        self.clock = VirtualClock()
        self.up = LinkModel(baud, self.clock, faults_up, seed=f"{seed}:up")
        self.down = LinkModel(baud, self.clock, faults_down, seed=f"{seed}:down")
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._cut = threading.Event()
        self.up_bytes = 0
        self._thread = threading.Thread(target=self._run, name="relay", daemon=True)
        self._thread.start()

    def _now_us(self) -> int:
        return int((time.monotonic() - self._t0) * 1e6)

    def _run(self) -> None:
        a, b = self.ground.master_fd, self.fc.master_fd
        while not self._stop.is_set():
            try:
                readable, _, _ = select.select([a, b], [], [], 0.002)
            except (OSError, ValueError):
                return  # a pty closed under us (a test unplugging it, or shutdown)
            self.clock.advance_to(self._now_us())
            for fd in readable:
                try:
                    data = os.read(fd, 4096)
                except BlockingIOError:
                    continue
                except OSError:
                    return  # closed under us at shutdown
                if fd == a:
                    self.up_bytes += len(data)
                    if not self._cut.is_set():
                        self.up.write(data)
                else:
                    self.down.write(data)
            for model, fd in ((self.up, b), (self.down, a)):
                out = model.read()
                if out:
                    try:
                        _write_all(fd, out)
                    except OSError:
                        return  # a pty closed under us (a test unplugging it, or shutdown)

    def cut_up(self) -> None:
        self._cut.set()

    def restore_up(self) -> None:
        self._cut.clear()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.ground.close()
        self.fc.close()

    def __enter__(self) -> Relay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    deadline = time.monotonic() + 2.0
    while view and time.monotonic() < deadline:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            select.select([], [fd], [], 0.01)
            continue
        view = view[n:]


class B2fc:
    """A ``b2fc --port PATH --flash DIR`` child (the project's one launcher);
    ``restart()`` replaces it on the same port."""

    def __init__(self, port: str, flash: Path, *extra: str) -> None:
        self.port = port
        self.flash = flash
        self.extra = extra
        self.fc = self._start()

    def _start(self) -> FcProcess:
        return FcProcess(
            self.flash, ("--port", self.port, *self.extra), stop_timeout_s=10.0
        ).start()

    def stop(self) -> None:
        self.fc.stop()

    def restart(self) -> None:
        self.stop()
        self.fc = self._start()

    def __enter__(self) -> B2fc:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
