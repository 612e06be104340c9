"""What a :class:`~groundstation.link.connection.Connection` pushes to its subscribers.

All frozen; the Textual UI receives them in the reader thread's callbacks and hands them on
with ``call_from_thread`` (or drains an :class:`EventQueue`).
"""

from __future__ import annotations

import enum
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.link.codec import Frame
from groundstation.link.messages import Message


class LinkState(enum.Enum):
    CONNECTING = "connecting"  # port open, nothing heard yet
    CONNECTED = "connected"  # packets arriving
    LOST = "lost"  # no packet for ``lost_after_s``, or the port failed
    CLOSED = "closed"  # closed by us


@dataclass(frozen=True, slots=True)
class MessageEvent:
    """A received message with its header and receive time (the connection's clock)."""

    message: Message
    sysid: int
    compid: int
    seq: int
    signed: bool
    time_s: float

    @classmethod
    def from_frame(cls, frame: Frame, time_s: float) -> MessageEvent:
        return cls(frame.message, frame.sysid, frame.compid, frame.seq, frame.signed, time_s)


@dataclass(frozen=True, slots=True)
class LinkStateEvent:
    """The link changed state; ``reconnected`` is True for LOST -> CONNECTED."""

    state: LinkState
    previous: LinkState
    reason: str
    time_s: float

    @property
    def reconnected(self) -> bool:
        return self.previous is LinkState.LOST and self.state is LinkState.CONNECTED


@dataclass(frozen=True, slots=True)
class LinkErrorEvent:
    """The port failed (``connection_lost(exc)``); the connection keeps trying to reopen it."""

    error: OSError
    time_s: float


Event = MessageEvent | LinkStateEvent | LinkErrorEvent
Callback = Callable[[Event], None]


class Subscription:
    """A registered callback; ``close()`` unsubscribes."""

    def __init__(
        self,
        callback: Callback,
        types: tuple[type, ...] | None,
        unsubscribe: Callable[[Subscription], None],
    ) -> None:
        self.callback = callback
        self.types = types
        self._unsubscribe = unsubscribe

    def wants(self, event: Event) -> bool:
        if self.types is None:
            return True
        if isinstance(event, MessageEvent):
            return isinstance(event.message, self.types) or MessageEvent in self.types
        return isinstance(event, self.types)

    def close(self) -> None:
        self._unsubscribe(self)


class EventQueue:
    """A thread-safe, bounded queue of events fed by the reader thread.

    The reader never blocks: when the queue is full the new event is dropped and
    counted in :attr:`dropped`.
    """

    def __init__(self, maxsize: int = 10_000) -> None:
        self._q: queue.Queue[Event] = queue.Queue(maxsize)
        self._lock = threading.Lock()
        self.dropped = 0
        self.subscription: Subscription | None = None

    def put(self, event: Event) -> None:
        try:
            self._q.put_nowait(event)
        except queue.Full:
            with self._lock:
                self.dropped += 1

    def get(self, timeout: float | None = None) -> Event | None:
        """The next event, or None after ``timeout`` seconds (real time)."""
        try:
            return self._q.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        if self.subscription is not None:
            self.subscription.close()

    def __enter__(self) -> EventQueue:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
