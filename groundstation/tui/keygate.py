"""The key gate: every key is delivered, in order, to where a person typing slowly would have
delivered it, whatever the rate the keys arrive at.

Textual hands a key to the focused widget; the key then bubbles up through the queues of its
ancestors to the app, where the bindings that are not ``priority`` run (a pane's ``e``, the
screen's Tab, a table's Enter). A burst of keys is in the app's queue all at once, so without
a gate key 2 reaches the focused widget before key 1 has bubbled up and run its binding: the
text typed after an Enter that opens a dialog lands in the table behind it, and keys typed
right after a tab switch reach a screen with nothing focused, which drops them.

So the app delivers one key at a time (:class:`KeyGate` is the bookkeeping; the app does the
waiting): a key is delivered when the one before it has been handled (its bubbling and what
it triggered have run: :data:`HANDLED_CYCLES` rounds of the focused widgets' queues and the
app's), and, after the focus context changed (another tab, a dialog pushed or closed, the app
starting), only once the focus has landed there, or :attr:`KeyGate.HOLD_S` later at most.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Hashable

from textual import events

#: After a key is delivered: this many rounds of (the focused widgets' queues, then the
#: app's) before the next key. Two: the key bubbles and runs its binding; what the binding
#: posted (a row selected, so a dialog pushed) runs.
HANDLED_CYCLES = 2


class KeyGate:
    HOLD_S = 1.0

    def __init__(self) -> None:
        self.pending: deque[events.Key] = deque()
        self.in_flight = False  # a key was delivered and is not handled yet
        self.context: Hashable = None
        self.settling_until = 0.0
        self.delivered = 0  # keys delivered (for tests and the benchmark)
        self.delivered_in: Hashable = None  # the context the last key was delivered in

    def _moved(self, context: Hashable, now: float) -> bool:
        if context == self.context:
            return False
        self.context = context
        self.settling_until = now + self.HOLD_S
        return True

    def add(self, key: events.Key) -> None:
        self.pending.append(key)

    def next_key(
        self, context: Hashable, focused: bool, *, force: bool = False
    ) -> tuple[events.Key, bool] | None:
        """The next key to deliver now and whether the widgets must settle first, or None:
        none is pending, one is in flight, or the focus context changed and nothing has the
        focus there yet (unless the hold time is over, or ``force``: the hold timer fired and
        the context did not change since).

        Settle first: the context is new since the last key. The focus that just landed
        there has messages of its own still queued (Textual's tabs switch to the pane of a
        widget that gets the focus), which must run before the key does what it does."""
        now = time.monotonic()
        moved = self._moved(context, now)
        if not self.pending or self.in_flight:
            return None
        if focused or now >= self.settling_until or (force and not moved):
            self.in_flight = True
            self.delivered += 1
            fresh = self.context != self.delivered_in
            self.delivered_in = self.context
            return self.pending.popleft(), fresh
        return None

    def handled(self) -> None:
        self.in_flight = False
