"""The flight computer as a child process: ``b2fc --pty --hil-pty --lockstep --flash DIR``.

``b2fc`` prints ``telemetry: PATH`` and ``hil: PATH`` (its pseudo-terminals) on stdout when it
is ready. :class:`FcProcess` starts it in its own process group, waits for both lines (or
for it to die, which is reported with the tail of its stderr), and on exit stops it: SIGTERM,
a grace period, then SIGKILL, always reaped, so no ``b2fc`` outlives ``b2gs`` even when the
flight raised or the user pressed Ctrl-C.

The ground station never imports the flight computer: ``b2fc`` is found as the console script
beside the running interpreter (or on PATH), and ``$B2GS_B2FC`` overrides the command
(split like a shell would).
"""

from __future__ import annotations

import contextlib
import os
import select
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO

from groundstation.errors import HilError


def default_command() -> list[str]:
    env = os.environ.get("B2GS_B2FC")
    if env:
        return shlex.split(env)
    beside = Path(sys.executable).with_name("b2fc")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("b2fc")
    if found:
        return [found]
    return [sys.executable, "-m", "firmware_emulator.cli"]


class FcProcess:
    """A running ``b2fc`` with its two pty paths; a context manager that always cleans up."""

    def __init__(
        self,
        flash_dir: str | Path,
        *,
        command: list[str] | None = None,
        extra_args: tuple[str, ...] = (),
        start_timeout_s: float = 60.0,
        stop_timeout_s: float = 5.0,
    ) -> None:
        self.flash_dir = Path(flash_dir)
        self.command = [*(command or default_command()),
                        "--pty", "--hil-pty", "--lockstep", "--flash", str(self.flash_dir),
                        *extra_args]  # fmt: skip
        self.start_timeout_s = start_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.proc: subprocess.Popen[bytes] | None = None
        self.telemetry_path = ""
        self.hil_path = ""
        self._stderr: IO[bytes] | None = None
        self._stdout_lines: list[str] = []
        self._drain: threading.Thread | None = None

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def stderr_tail(self, n: int = 8) -> str:
        if self._stderr is None:
            return ""
        self._stderr.flush()
        self._stderr.seek(0)
        lines = self._stderr.read().decode("utf-8", "replace").strip().splitlines()
        return "\n".join(lines[-n:])

    def start(self) -> FcProcess:
        self.flash_dir.mkdir(parents=True, exist_ok=True)
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 (closed in stop())
        try:
            self.proc = subprocess.Popen(
                self.command,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                start_new_session=True,  # own process group: signals reach its children too
            )
        except OSError as exc:
            self._stderr.close()
            self._stderr = None
            raise HilError(f"cannot start the flight computer {self.command[0]!r}: {exc}") from exc
        try:
            self._await_ready()
        except BaseException:
            self.stop()
            raise
        return self

    def _await_ready(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        out = self.proc.stdout
        deadline = time.monotonic() + self.start_timeout_s
        buf = b""
        while not (self.telemetry_path and self.hil_path):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise HilError(
                    f"the flight computer did not print its pty paths within "
                    f"{self.start_timeout_s:g} s ({' '.join(self.command)})"
                )
            r, _, _ = select.select([out], [], [], min(remaining, 0.5))
            if not r:
                if self.proc.poll() is not None:
                    self._died()
                continue
            chunk = os.read(out.fileno(), 4096)
            if not chunk:
                self.proc.wait(timeout=self.stop_timeout_s)
                self._died()
            buf += chunk
            *lines, rest = buf.split(b"\n")
            buf = rest
            for raw in lines:
                line = raw.decode("utf-8", "replace").strip()
                self._stdout_lines.append(line)
                key, _, value = line.partition(":")
                if key.strip() == "telemetry":
                    self.telemetry_path = value.strip()
                elif key.strip() == "hil":
                    self.hil_path = value.strip()
        # keep reading its stdout so a chatty b2fc never blocks on a full pipe
        self._drain = threading.Thread(target=self._drain_stdout, args=(out,), daemon=True)
        self._drain.start()

    def _drain_stdout(self, out: IO[bytes]) -> None:
        for raw in iter(out.readline, b""):
            self._stdout_lines.append(raw.decode("utf-8", "replace").rstrip())

    def _died(self) -> None:
        assert self.proc is not None
        code = self.proc.poll()
        tail = self.stderr_tail()
        raise HilError(
            f"the flight computer exited (code {code}) before it was ready: "
            f"{tail or '(no error output)'}"
        )

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def exit_code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def stop(self) -> int | None:
        """SIGTERM, wait, SIGKILL on timeout; reaped. Returns the exit code (None if none)."""
        proc, code = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                self._signal(proc, signal.SIGTERM)
                try:
                    proc.wait(timeout=self.stop_timeout_s)
                except subprocess.TimeoutExpired:
                    self._signal(proc, signal.SIGKILL)
                    proc.wait(timeout=self.stop_timeout_s)
            code = proc.returncode
            if self._drain is not None:
                self._drain.join(timeout=1.0)  # the pipe is at EOF once b2fc is gone
            if proc.stdout is not None:
                proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None
        return code

    @staticmethod
    def _signal(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
        # the group: b2fc and anything it started; it may be gone since poll()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)

    def __enter__(self) -> FcProcess:
        if self.proc is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
