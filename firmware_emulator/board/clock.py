"""The board's time base: integer microseconds, injected, never slept on.

On the part this is TIM2 (32-bit, PSC = 89 on the 90 MHz APB1 timer clock: 1 MHz) read as
``micros()``; here it is an unbounded Python int that only moves forward.

Two ways it moves (chosen at boot, see ``docs/firmware.md`` "Clock and lockstep"):

* **real time**: it follows the host's monotonic clock (:class:`HostClock`) from boot;
* **lockstep**: it follows the HIL link's ``time_usec`` and nothing else. It does not move
  at all until the plant's first HIL pair; from then on board time is ``time_usec`` (plus an
  offset that is 0 unless the plant's clock went back, see :class:`HilTimebase`), and
  between two HIL pairs it only advances to the completion of bytes on the HIL wire (the CPU
  waits for its UART, time passes while it waits). The host's clock is never read, so the
  same bytes from the plant and the ground give the same board, byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class BoardClock:
    """TIM2 as ``micros()``: integer microseconds from 0 at power-on, never going back."""

    __slots__ = ("now_us",)

    def __init__(self) -> None:
        self.now_us = 0

    def advance_to(self, t_us: int) -> int:
        """Move to ``t_us`` if it is later than now; returns now."""
        self.now_us = max(self.now_us, t_us)
        return self.now_us

    def advance(self, us: int) -> int:
        """Let ``us`` >= 0 microseconds pass (tests: a loop that stalled)."""
        if us < 0:
            raise ValueError(f"board time cannot go back ({us} us)")
        return self.advance_to(self.now_us + us)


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

    Board time is ``offset + time_usec``, with ``offset`` 0 from the first HIL pair on (the
    board clock has not moved before it, so board time *is* the plant's time and every
    ``time_boot_ms`` is a function of the HIL stream alone). If that would be earlier than
    board time (a first pair stamped before the bytes that carried it were received, the
    plant's clock going back for a new run, or a link too slow to carry a pair within one
    step), the offset is raised so the pair lands on the current board time: board time
    never goes back, and :attr:`rebases` counts the raises after the first pair.
    """

    __slots__ = ("active", "offset", "rebases")

    def __init__(self) -> None:
        self.offset = 0
        self.active = False  # a pair has been received
        self.rebases = 0

    def on_pair(self, time_usec: int, board_now: int) -> int:
        """Board time for a HIL pair stamped ``time_usec``, completed at ``board_now``."""
        t = self.offset + time_usec
        if t >= board_now:
            self.active = True
            return t
        if self.active:
            self.rebases += 1
        self.active = True
        self.offset = board_now - time_usec
        return board_now
