"""The one way to run ``b2fc`` as a child process: HIL, the tests and the benches all use it.

``FcProcess(flash_dir, args)`` starts ``b2fc ARGS --flash DIR --stdin-watchdog`` in its own
process group with a pipe on its stdin, waits for the pty paths it prints when it is ready
(``telemetry: PATH`` for ``--pty``, ``hil: PATH`` for ``--hil-pty``; none with ``--port``),
or for it to die, which is reported with the tail of its stderr, and stops it on exit:
close the pipe (b2fc exits cleanly), SIGTERM to its group after a grace period, then
SIGKILL, always reaped.

No ``b2fc`` outlives the process that started it, however that process ends: the kernel
closes the parent's end of the stdin pipe when the parent dies (SIGKILL included) and
``--stdin-watchdog`` makes ``b2fc`` exit at that end of file. (``PR_SET_PDEATHSIG`` would
fire when the *thread* that forked exits, which in a Dask worker's thread pool is not the
worker's death; a process group only helps whoever is left to signal it.) The write end is
close-on-exec and never inherited by the other children this process starts.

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
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from groundstation.errors import HilError

#: A HIL flight's flight computer: both links on ptys, the board clock on the plant's.
HIL_ARGS = ("--pty", "--hil-pty", "--lockstep")
#: The ready line each link option makes b2fc print, ``label: PATH``.
_BANNER = {"--pty": "telemetry", "--hil-pty": "hil"}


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
    """A running ``b2fc`` with the pty paths it printed; a context manager that always cleans
    up. ``args`` are b2fc's options other than ``--flash`` (default: :data:`HIL_ARGS`)."""

    def __init__(
        self,
        flash_dir: str | Path,
        args: Sequence[str] = HIL_ARGS,
        *,
        command: Sequence[str] | None = None,
        start_timeout_s: float = 60.0,
        stop_timeout_s: float = 5.0,
    ) -> None:
        self.flash_dir = Path(flash_dir)
        self.args = tuple(args)
        self.command = [*(command or default_command()), *self.args,
                        "--flash", str(self.flash_dir), "--stdin-watchdog"]  # fmt: skip
        self.expected = tuple(label for opt, label in _BANNER.items() if opt in self.args)
        self.start_timeout_s = start_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.proc: subprocess.Popen[bytes] | None = None
        self.paths: dict[str, str] = {}
        self.stdout_lines: list[str] = []
        self._stderr: IO[bytes] | None = None
        self._stderr_text: str | None = None
        self._drain: threading.Thread | None = None

    @property
    def telemetry_path(self) -> str:
        return self.paths.get("telemetry", "")

    @property
    def hil_path(self) -> str:
        return self.paths.get("hil", "")

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def start(self) -> FcProcess:
        if self.proc is not None:
            raise RuntimeError("this b2fc was started already; make a new FcProcess")
        self.flash_dir.mkdir(parents=True, exist_ok=True)
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 (closed in stop())
        try:
            self.proc = subprocess.Popen(
                self.command,
                stdin=subprocess.PIPE,  # the watchdog: its other end closes with us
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
        while any(label not in self.paths for label in self.expected):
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
            *lines, buf = buf.split(b"\n")
            for raw in lines:
                line = raw.decode("utf-8", "replace").strip()
                self.stdout_lines.append(line)
                key, _, value = line.partition(":")
                if key.strip() in self.expected:
                    self.paths[key.strip()] = value.strip()
        # keep reading its stdout so a chatty b2fc never blocks on a full pipe
        self._drain = threading.Thread(target=self._drain_stdout, args=(out,), daemon=True)
        self._drain.start()

    def _drain_stdout(self, out: IO[bytes]) -> None:
        for raw in iter(out.readline, b""):
            self.stdout_lines.append(raw.decode("utf-8", "replace").rstrip())

    def _died(self) -> None:
        assert self.proc is not None
        code = self.proc.poll()
        tail = self.stderr_tail()
        raise HilError(
            f"the flight computer exited (code {code}) before it was ready: "
            f"{tail or '(no error output)'}"
        )

    def stderr_text(self) -> str:
        """Everything b2fc wrote on stderr so far (kept after :meth:`stop`)."""
        if self._stderr is None:
            return self._stderr_text or ""
        self._stderr.flush()
        self._stderr.seek(0)
        return self._stderr.read().decode("utf-8", "replace")

    def stderr_tail(self, n: int = 8) -> str:
        return "\n".join(self.stderr_text().strip().splitlines()[-n:])

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def exit_code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def kill(self, sig: int = signal.SIGKILL) -> int:
        """End b2fc with ``sig`` sent to it alone (a crash, for tests), then clean up as
        :meth:`stop` does; returns its exit code (``-sig`` when the signal ended it)."""
        assert self.proc is not None
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
        code = self.proc.wait(timeout=max(self.stop_timeout_s, 20.0))
        self.stop()
        return code

    def stop(self) -> int | None:
        """End of stdin (b2fc exits cleanly), then SIGTERM to its group, then SIGKILL, each
        after ``stop_timeout_s``; always reaped. Returns the exit code (None: never started)."""
        proc, code = self.proc, None
        if proc is not None:
            if proc.stdin is not None and not proc.stdin.closed:
                with contextlib.suppress(BrokenPipeError):
                    proc.stdin.close()
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    proc.wait(timeout=self.stop_timeout_s)
                    break
                except subprocess.TimeoutExpired:
                    self._signal(proc, sig)
            code = proc.wait()
            if self._drain is not None:
                self._drain.join(timeout=1.0)  # the pipe is at EOF once b2fc is gone
            if proc.stdout is not None:
                proc.stdout.close()
        if self._stderr is not None:
            self._stderr_text = self.stderr_text()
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
