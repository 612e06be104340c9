"""Injectable clocks: the link's timeouts and the recorder's timestamps never read
``time`` directly, so tests and the benchmark can run on virtual time.

A clock has ``monotonic()`` (seconds, for timeouts and rates) and ``time_us()`` (Unix
time in microseconds, for .tlog timestamps and signing). The HIL driver passes a clock
driven by the lockstep ``time_usec`` so two runs with the same seed log identical bytes.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def time_us(self) -> int: ...


class SystemClock:
    """The host's clocks."""

    def monotonic(self) -> float:
        return time.monotonic()

    def time_us(self) -> int:
        return time.time_ns() // 1000


class ManualClock:
    """A clock that moves only when told to (thread-safe); starts at ``start_us``."""

    def __init__(self, start_us: int = 0) -> None:
        self._us = start_us
        self._lock = threading.Lock()

    def monotonic(self) -> float:
        with self._lock:
            return self._us / 1e6

    def time_us(self) -> int:
        with self._lock:
            return self._us

    def advance(self, seconds: float) -> None:
        with self._lock:
            self._us += round(seconds * 1e6)


SYSTEM_CLOCK = SystemClock()
