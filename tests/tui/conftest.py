"""Fixtures of the TUI tests: a real ``b2fc`` on a pseudo-terminal (the project's one launcher,
:mod:`groundstation.hil.fcproc`), a small reference table, and a helper that waits on app
state (polling with a timeout, never sleep-and-hope)."""

from __future__ import annotations

import asyncio
import functools
import math
import time
from collections.abc import Callable, Coroutine, Iterator
from pathlib import Path
from typing import Any, ParamSpec

import pytest
from textual.pilot import Pilot

from groundstation.hil.fcproc import FcProcess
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


class FlightComputerProcess(FcProcess):
    """``b2fc --pty --flash DIR`` (host clock, no HIL link), started at once by the project's
    one launcher; ``telemetry`` is its pty path."""

    def __init__(self, flash: Path) -> None:
        super().__init__(flash, ("--pty",), start_timeout_s=30.0, stop_timeout_s=10.0)
        self.flash = flash
        self.start()
        self.telemetry = self.telemetry_path


@pytest.fixture
def b2fc(tmp_path: Path) -> Iterator[FlightComputerProcess]:
    with FlightComputerProcess(tmp_path / "flash") as fc:
        yield fc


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
