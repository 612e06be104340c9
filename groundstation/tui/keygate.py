"""The key gate: no key is lost or sent to the wrong widget while the focus moves.

Textual delivers a key to the focused widget, or to the screen when nothing has the focus.
Right after a tab switch, a dialog opening or the app starting, nothing has the focus for a
moment (the new pane or dialog focuses its widget after its next refresh); keys typed in that
moment (a burst: Enter opens the editor, then Backspaces and digits) reach the screen, which
drops them. The gate holds such keys until the focus lands in the new context, or for
:attr:`KeyGate.HOLD_S` at most, and hands them back in order.

Pure bookkeeping: the app passes the focus context (the screen and tab now) and whether
anything has the focus, and dispatches what :meth:`release` returns.
"""

from __future__ import annotations

import time
from collections.abc import Hashable

from textual import events


class KeyGate:
    HOLD_S = 1.0

    def __init__(self) -> None:
        self.held: list[events.Key] = []
        self.context: Hashable = None
        self.settling_until = 0.0
        self.held_total = 0  # keys ever held (for tests and the benchmark)

    def _moved(self, context: Hashable, now: float) -> bool:
        if context == self.context:
            return False
        self.context = context
        self.settling_until = now + self.HOLD_S
        return True

    def hold(self, key: events.Key, context: Hashable, focused: bool) -> bool:
        """True if ``key`` is held (the caller must not dispatch it now): nothing has the
        focus yet in a context entered less than HOLD_S ago, or earlier keys are held."""
        now = time.monotonic()
        self._moved(context, now)
        if self.held or (not focused and now < self.settling_until):
            self.held.append(key)
            self.held_total += 1
            return True
        return False

    def next_key(
        self, context: Hashable, focused: bool, *, force: bool = False
    ) -> events.Key | None:
        """The next held key to dispatch now, or None: a key is released once the focus has
        landed, when the hold time is over, or with ``force`` (the hold timer fired) unless
        the previous key moved the focus context (then its own hold time starts)."""
        if not self.held:
            return None
        now = time.monotonic()
        moved = self._moved(context, now)
        if focused or now >= self.settling_until or (force and not moved):
            return self.held.pop(0)
        return None
