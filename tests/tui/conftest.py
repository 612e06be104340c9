"""Fixtures of the TUI tests: a real ``b2fc`` on a pseudo-terminal, a small reference table,
and a helper that waits on app state (polling with a timeout, never sleep-and-hope)."""

from __future__ import annotations

import asyncio
import functools
import math
import os
import select
import subprocess
import time
from collections.abc import Callable, Coroutine, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ParamSpec

import pytest
from textual.pilot import Pilot

from groundstation.hil.fcproc import default_command
from protocols import b2r

P = ParamSpec("P")


def run_async(fn: Callable[P, Coroutine[Any, Any, None]]) -> Callable[P, None]:
    """Run an ``async def`` test in a fresh event loop (no pytest plugin needed)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> None:
        asyncio.run(fn(*args, **kwargs))

    return wrapper


async def wait_until(
    pilot: Pilot[int], predicate: Callable[[], bool], what: str, timeout: float = 15.0
) -> None:
    """Let the app run until ``predicate()`` holds; fail naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            notes = notifications(pilot)
            app = pilot.app
            keys = vars(app.keys) if hasattr(app, "keys") else None
            where = f"focus {app.focused!r}, screen {app.screen!r}, keys {keys}"
            raise AssertionError(
                f"timed out after {timeout:g} s waiting for {what} ({where}); {notes}"
            )
        await pilot.pause(0.05)


def notifications(pilot: Pilot[int]) -> list[str]:
    """Every notification the app showed so far (``B2App.notices`` keeps expired ones)."""
    return list(pilot.app.notices)  # type: ignore[attr-defined]


@dataclass
class FlightComputerProcess:
    proc: subprocess.Popen[bytes]
    telemetry: str
    flash: Path

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def start_b2fc(flash: Path, timeout: float = 30.0) -> FlightComputerProcess:
    """``b2fc --pty --flash DIR`` (host clock, no HIL link); waits for its ``telemetry:`` line."""
    flash.mkdir(parents=True, exist_ok=True)
    errors = flash.parent / "b2fc.stderr"
    with errors.open("wb") as err:  # a file, never a pipe nobody drains
        proc = subprocess.Popen(
            [*default_command(), "--pty", "--flash", str(flash)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=err,
        )
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    buf = b""
    while b"\n" not in buf:
        remaining = deadline - time.monotonic()
        ready, _, _ = select.select([proc.stdout], [], [], max(remaining, 0))
        if not ready:
            proc.kill()
            raise AssertionError(f"b2fc printed no pty path within {timeout:g} s")
        chunk = os.read(proc.stdout.fileno(), 4096)
        if not chunk:
            raise AssertionError(f"b2fc exited before it was ready: {errors.read_text()}")
        buf += chunk
    key, _, path = buf.split(b"\n")[0].decode().partition(":")
    assert key == "telemetry", buf
    return FlightComputerProcess(proc, path.strip(), flash)


@pytest.fixture
def b2fc(tmp_path: Path) -> Iterator[FlightComputerProcess]:
    fc = start_b2fc(tmp_path / "flash")
    yield fc
    fc.kill()


def reference_bytes(duration_s: float = 0.6) -> bytes:
    """A small launch-shaped reference (pitch, altitude, tail, throttle) at 100 Hz."""
    n = round(duration_s * 100)
    t = [k / 100 for k in range(n)]
    table = b2r.from_columns(
        {
            "time": t,
            "pitch": [0.5 - 0.3 * x / duration_s for x in t],
            "alt": [0.4 * math.sin(math.pi * x / duration_s) for x in t],
            "tail": [0.1 for _ in t],
            "throttle": [1.0 for _ in t],
        },
        10_000,
    )
    return b2r.encode(table)


@pytest.fixture
def plan_dir(tmp_path: Path) -> Path:
    d = tmp_path / "plans"
    d.mkdir()
    (d / "launch.b2r").write_bytes(reference_bytes())
    return d
