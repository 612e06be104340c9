"""No key is lost, whatever its rate: 50 keystrokes written at once as raw bytes into the
terminal of a real ``b2gs tui`` (a subprocess on a pseudo-terminal, so Textual's own input
driver and escape-sequence parser read them, unlike Pilot's ``press``), while a real ``b2fc``
streams B2_CONTROL at 100 Hz.

The burst crosses the places where keys used to go missing: a tab switch (F3) and the focus
move after it (Tab), eight characters and eight Backspaces, then a path and ctrl+u. The only
way the flight computer ends with the table the path names active is that every one of the
50 keys arrived, in order, at the right widget: a dropped or doubled digit names a decoy
table (or no file), a key delivered before the focus landed types nowhere. The evidence is
read from the app's own ``.tlog`` (crash-safe, readable while it grows): B2_FC_STATUS from
the flight computer reporting the table's identity, and B2_CONTROL arriving at 100 Hz around
the burst.
"""

from __future__ import annotations

import fcntl
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import time
from collections.abc import Callable
from pathlib import Path

import pyte
import pytest

from groundstation.link.b2_messages import B2Control, B2FcStatus
from groundstation.telemetry.tlog import read_frames
from protocols import b2r
from tests.tui.conftest import FlightComputerProcess, reference_bytes

F3 = b"\x1bOR"  # xterm
TAB = b"\t"
BACKSPACE = b"\x7f"
CTRL_U = b"\x15"
CTRL_Q = b"\x11"
DIGITS = "314159265358979"  # 15: the typed path is 31 characters
TIMEOUT_S = 60.0


def table_with(duration_s: float) -> bytes:
    return reference_bytes(duration_s)


def frames(log: Path) -> list[object]:
    return [frame.message for _rec, frame in read_frames(log)]


class Terminal:
    """The app's pseudo-terminal: read (the app blocks when nobody does), written to."""

    def __init__(self, master: int, proc: subprocess.Popen[bytes]) -> None:
        self.master = master
        self.proc = proc
        self.screen = pyte.Screen(120, 40)  # what a person would see, for the failure message
        self.stream = pyte.ByteStream(self.screen)

    def text(self) -> str:
        return "\n".join(line.rstrip() for line in self.screen.display)

    def wait_for(self, what: str, predicate: Callable[[], bool]) -> None:
        """Read the app's output until ``predicate()`` holds: the app redraws its connection
        bar at 20 Hz while telemetry flows, so each wake-up is its own output, not a sleep."""
        deadline = time.monotonic() + TIMEOUT_S
        while not predicate():
            if self.proc.poll() is not None:
                raise AssertionError(f"b2gs tui exited ({self.proc.returncode}) before {what}")
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"timed out after {TIMEOUT_S:g} s waiting for {what}; the screen:\n"
                    f"{self.text()}"
                )
            ready, _, _ = select.select([self.master], [], [], 0.5)
            if ready:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:  # EIO: the app closed its terminal
                    chunk = b""
                if not chunk:
                    self.proc.wait(timeout=30)
                self.stream.feed(chunk)


@pytest.mark.timeout(240)
def test_a_burst_of_50_keys_all_arrive(b2fc: FlightComputerProcess, tmp_path: Path) -> None:
    plans = tmp_path / "plans"
    plans.mkdir()
    typed = f"plans/burst-{DIGITS}.b2r"
    assert len(typed) == 31
    target = table_with(0.50)
    (tmp_path / typed).write_bytes(target)
    # decoys a lost or repeated digit would name instead
    (plans / f"burst-{DIGITS[:-1]}.b2r").write_bytes(table_with(0.40))
    (plans / f"burst-{DIGITS}3.b2r").write_bytes(table_with(0.45))
    (plans / f"burst-{DIGITS[1:]}.b2r").write_bytes(table_with(0.55))
    identity = b2r.identity(target)
    logs = tmp_path / "logs"

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    env = {**os.environ, "TERM": "xterm-256color", "XDG_STATE_HOME": str(tmp_path / "state")}
    proc = subprocess.Popen(
        [str(Path(sys.executable).with_name("b2gs")), "tui", "--port", b2fc.telemetry,
         "--plans", str(plans), "--logs", str(logs), "--record"],
        stdin=slave, stdout=slave, stderr=slave, cwd=tmp_path, env=env, start_new_session=True,
    )  # fmt: skip
    os.close(slave)
    term = Terminal(master, proc)
    try:
        term.wait_for("the recorder", lambda: any(logs.glob("*.tlog")))
        log = next(logs.glob("*.tlog"))
        term.wait_for(
            "telemetry in the log", lambda: sum(isinstance(m, B2Control) for m in frames(log)) > 200
        )
        burst = F3 + TAB + b"x" * 8 + BACKSPACE * 8 + typed.encode() + CTRL_U
        keys = 1 + 1 + 8 + 8 + len(typed) + 1
        assert keys == 50
        sent_at = len(frames(log))
        os.write(master, burst)  # one write: the driver reads them in one chunk

        def active() -> bool:
            return any(
                isinstance(m, B2FcStatus) and m.ref_id == identity for m in frames(log)[sent_at:]
            )

        term.wait_for(f"table {identity:08x} active on the flight computer", active)
        messages = frames(log)
        statuses = [m for m in messages if isinstance(m, B2FcStatus)]
        assert statuses[-1].ref_id == identity
        decoys = {b2r.identity(p.read_bytes()) for p in plans.glob("burst-*.b2r")} - {identity}
        assert not any(s.ref_id in decoys for s in statuses)
        # telemetry ran at 100 Hz across the burst (board time, the flight computer's own)
        control = [m for m in messages[sent_at:] if isinstance(m, B2Control)]
        span_s = (control[-1].time_boot_ms - control[0].time_boot_ms) / 1000.0
        assert span_s > 0.5 and (len(control) - 1) / span_s > 90.0

        os.write(master, CTRL_Q)
        term.wait_for("the app to quit", lambda: proc.poll() is not None)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        os.close(master)
