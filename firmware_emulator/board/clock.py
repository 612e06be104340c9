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


#: A HIL pair stamped more than this ahead of the previous accepted one (plus the board time
#: that passed between them) is refused: the plant's clock cannot carry the board, and with it
#: the signing timestamp, further than one second per pair (docs/firmware.md, "Clock and
#: lockstep").
MAX_HIL_STEP_US = 1_000_000


class HilTimebase:
    """Judges the plant's ``time_usec`` and, in lockstep, maps it onto board time.

    :meth:`admit` (both modes) refuses a pair more than :data:`MAX_HIL_STEP_US` ahead of the
    previous accepted pair plus the board time since it; :attr:`refused` counts them. A pair
    stamped earlier than the previous one is admitted (the plant started a new run).

    Lockstep (:meth:`on_pair`): board time is ``offset + time_usec``, with ``offset`` 0 from
    the first HIL pair on (the board clock has not moved before it, so board time *is* the
    plant's time and every ``time_boot_ms`` is a function of the HIL stream alone). The first
    pair may put board time anywhere: that jump is the plant's clock origin, not time that
    passed, and :meth:`elapsed_us` (the signing clock) leaves it out. If a pair
    would land earlier than board time (a first pair stamped before the bytes that carried it
    were received, the plant's clock going back for a new run, or a link too slow to carry a
    pair within one step), the offset is raised so the pair lands on the current board time:
    board time never goes back, and :attr:`rebases` counts the raises after the first pair.
    """

    __slots__ = ("_jump", "_last", "active", "offset", "rebases", "refused")

    def __init__(self) -> None:
        self.offset = 0
        self.active = False  # a pair has been received
        self.rebases = 0
        self.refused = 0
        self._jump: tuple[int, int] | None = None  # first pair: (board time before, after)
        self._last: tuple[int, int] | None = None  # (time_usec, board time) of the last pair

    def admit(self, time_usec: int, board_now: int) -> bool:
        """Whether a pair stamped ``time_usec``, completed at ``board_now``, is plausible."""
        last = self._last
        if last is not None and time_usec - last[0] > MAX_HIL_STEP_US + board_now - last[1]:
            self.refused += 1
            return False
        self._last = (time_usec, board_now)
        return True

    def on_pair(self, time_usec: int, board_now: int) -> int:
        """Lockstep: board time for an admitted pair stamped ``time_usec``, completed at
        ``board_now``."""
        t = self.offset + time_usec
        if t >= board_now:
            if not self.active:
                self._jump = (board_now, t)
            self.active = True
        else:
            if self.active:
                self.rebases += 1
            self.active = True
            self.offset = board_now - time_usec
            t = board_now
        self._last = (time_usec, t)
        return t

    def elapsed_us(self, board_now: int) -> int:
        """Board time without the first pair's jump: what passed on the board (monotonic;
        it stands still while the clock crosses the jump)."""
        if self._jump is None:
            return board_now
        before, after = self._jump
        return max(min(board_now, before), board_now - (after - before))
