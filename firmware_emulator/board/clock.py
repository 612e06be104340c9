"""The board's time base: integer microseconds, injected, never slept on.

On the part this is TIM2 (32-bit, PSC = 89 on the 90 MHz APB1 timer clock: 1 MHz) read as
``micros()``; here it is an unbounded Python int that only moves forward.

Two ways it moves (chosen at boot, see ``docs/firmware.md`` "Lockstep"):

* **real time**: it follows the host's monotonic clock (:class:`HostClock`) from boot;
* **lockstep**: while a HIL session is active it follows the HIL link's ``time_usec``
  (:class:`HilTimebase`: ``board = offset + time_usec``, the offset fixed when the session
  starts so board time is continuous), and between two HIL pairs it only advances to the
  completion of bytes on the HIL wire (the CPU waits for its UART, time passes while it
  waits). With no active session (before the plant's first frame, or after
  :data:`LOCKSTEP_IDLE_US` of wall time without one) it free-runs on the host clock, so
  heartbeats, FTP and commands work on the bench before and after a HIL flight.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from protocols.vlink import VirtualClock

#: Wall time without a HIL frame after which a lockstep session is over (host us).
LOCKSTEP_IDLE_US = 1_000_000


class BoardClock(VirtualClock):
    """Monotonic integer microseconds (``now_us``); ``advance_to`` never goes back.

    A :class:`protocols.vlink.VirtualClock`, so a ``LinkModel`` can run on board time.
    """


def monotonic_us() -> int:
    """The host's monotonic clock in integer microseconds."""
    return time.monotonic_ns() // 1000


class HostClock:
    """Host monotonic microseconds since this object was made (injectable for tests)."""

    __slots__ = ("_source", "_t0")

    def __init__(self, source: Callable[[], int] = monotonic_us) -> None:
        self._source = source
        self._t0 = source()

    def now_us(self) -> int:
        return self._source() - self._t0


class HilTimebase:
    """Maps the plant's ``time_usec`` onto board time in lockstep.

    A session starts at the first HIL pair (or the first after :data:`LOCKSTEP_IDLE_US` of
    silence): ``offset = board_now - time_usec``. Within a session board time is
    ``offset + time_usec``. If that would be earlier than board time (the plant's clock went
    back, or the link was too slow to carry a pair within one step), the session is rebased
    on the current board time and :attr:`rebases` counts it.
    """

    __slots__ = ("active", "last_host_us", "offset", "rebases", "sessions")

    def __init__(self) -> None:
        self.offset = 0
        self.active = False
        self.last_host_us = 0
        self.sessions = 0
        self.rebases = 0

    def on_pair(self, time_usec: int, board_now: int, host_now: int) -> int:
        """Board time for a HIL pair stamped ``time_usec`` (received at ``host_now``)."""
        self.last_host_us = host_now
        if not self.active:
            self.active = True
            self.sessions += 1
            self.offset = board_now - time_usec
            return board_now
        t = self.offset + time_usec
        if t < board_now:
            self.rebases += 1
            self.offset = board_now - time_usec
            return board_now
        return t

    def expired(self, host_now: int) -> bool:
        """True (and the session ends) when the plant has been silent too long."""
        if self.active and host_now - self.last_host_us > LOCKSTEP_IDLE_US:
            self.active = False
            return True
        return False
