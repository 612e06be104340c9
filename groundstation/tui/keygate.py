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
:class:`KeyGatedApp` is that app side: the base of the app, it takes every key into the gate,
delivers the one released and waits for it to be handled (:class:`KeyHandled` counts the
rounds) before it asks the gate for the next.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Hashable
from typing import TypeVar

from textual import events
from textual.app import App
from textual.message import Message
from textual.widget import Widget
from textual.widgets import TabbedContent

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


#: The longest a key waits for the one before it to be handled (a busy widget does not hold
#: the keyboard longer than this).
KEY_SETTLE_S = 0.5


async def settle(widgets: list[Widget], timeout: float) -> bool:
    """Wait until each of ``widgets`` has handled the messages queued to it now (one round;
    what they post to each other meanwhile needs another). False on timeout."""
    pending = 0
    done = asyncio.Event()

    def handled() -> None:
        nonlocal pending
        pending -= 1
        if pending == 0:
            done.set()

    for widget in widgets:
        if widget.is_attached and widget.call_later(handled):
            pending += 1
    if pending == 0:
        return True
    try:
        await asyncio.wait_for(done.wait(), timeout)
    except TimeoutError:
        return False
    return True


class KeyHandled(Message):
    """Internal to the key gate: the widgets up from ``target`` handled what was queued to
    them for one more cycle (``cycles`` still to go); then ``deliver`` is delivered, or, when
    None, the next key."""

    def __init__(self, target: Widget, cycles: int, deliver: events.Key | None = None) -> None:
        super().__init__()
        self.target = target
        self.cycles = cycles
        self.deliver = deliver


ReturnType = TypeVar("ReturnType")


class KeyGatedApp(App[ReturnType]):
    """An app whose keys go through a :class:`KeyGate`, one at a time."""

    def __init__(self) -> None:
        super().__init__()
        self.keys = KeyGate()

    async def on_event(self, event: events.Event) -> None:
        """Keys one at a time, through the gate."""
        if isinstance(event, events.Key) and not event.is_forwarded:
            self.keys.add(event)
            await self._pump_keys()
            return
        await super().on_event(event)

    async def _pump_keys(self, *, force: bool = False) -> None:
        """Deliver the next key if the gate lets it through; its handling is followed by
        :class:`KeyHandled` (then the next one)."""
        released = self.keys.next_key(self._focus_context(), self.focused is not None,
                                      force=force)  # fmt: skip
        if released is None:
            if self.keys.pending and not self.keys.in_flight:
                self.set_timer(self.keys.HOLD_S, self._release_keys)
            return
        key, settle_first = released
        target = self.focused or self.screen
        if settle_first:  # a new focus context: let it finish landing, then deliver
            self._after_key(target, HANDLED_CYCLES, deliver=key)
        else:
            await self._deliver(key)

    async def _deliver(self, key: events.Key) -> None:
        target = self.focused or self.screen
        await super().on_event(key)  # priority bindings run now; else to the focused widget
        self._after_key(target, HANDLED_CYCLES)

    def _after_key(self, target: Widget, cycles: int, deliver: events.Key | None = None) -> None:
        """Let the widgets from ``target`` up to its screen handle what is queued to them,
        then the app (where a key that bubbled up runs its binding): one cycle."""
        chain = [target, *(a for a in target.ancestors if isinstance(a, Widget))]

        async def rounds() -> None:
            try:
                for _round in range(len(chain) + 1):
                    if not await settle(chain, KEY_SETTLE_S):
                        break
            finally:  # whatever happened, the keyboard goes on (an error is the worker's)
                self.post_message(KeyHandled(target, cycles - 1, deliver))

        self.run_worker(rounds(), group="keys", exit_on_error=True)

    async def on_key_handled(self, message: KeyHandled) -> None:
        if message.cycles > 0:
            self._after_key(message.target, message.cycles, message.deliver)
        elif message.deliver is not None:
            await self._deliver(message.deliver)
        else:
            self.keys.handled()
            await self._pump_keys()

    async def _release_keys(self) -> None:
        await self._pump_keys(force=True)

    async def on_descendant_focus(self, _event: events.DescendantFocus) -> None:
        if self.keys.pending:
            await self._pump_keys()

    def _focus_context(self) -> tuple[int, str]:
        """Where keys go: the screen and, on the main screen, the tab."""
        screen = self.screen
        tabs = screen.query(TabbedContent) if screen is self.screen_stack[0] else None
        return id(screen), str(tabs.first().active) if tabs else ""
