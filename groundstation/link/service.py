"""Sans-I/O services and the one driver that runs them on a connection.

A service (FTP upload, parameter read, command with ACK) is a state machine: messages in,
messages out, timeouts from the time it is given. It never touches a port or a clock of
its own, so tests script its peer frame by frame and the benchmark runs it on virtual
time. :func:`run_service` drives one on a :class:`~groundstation.link.connection.Connection`
from the calling thread (never the reader thread).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, Generic, TypeVar

from groundstation.errors import LinkError
from groundstation.link.events import LinkErrorEvent, MessageEvent
from groundstation.link.messages import Message

if TYPE_CHECKING:
    from groundstation.link.connection import Connection

T = TypeVar("T")
Outgoing = Sequence[Message]

#: A timeout is due this close before its time: a driver that keeps time in whole
#: microseconds (a virtual clock) wakes at ``ceil(deadline)``, which floating point can put
#: one ulp before the deadline, and a poll that then did nothing would be called forever.
DEADLINE_SLACK_S = 1e-6


def due(now: float, at: float) -> bool:
    """Whether a timeout set for ``at`` has come at ``now`` (see :data:`DEADLINE_SLACK_S`)."""
    return now + DEADLINE_SLACK_S >= at


class Service(ABC, Generic[T]):
    """Base of the sans-I/O services.

    ``start``, ``handle`` and ``poll`` return the messages to send now. ``deadline`` is the
    next time ``poll`` must be called (None: only when a message arrives); a poll at the
    deadline acts (:func:`due`). When ``done``,
    ``result()`` returns the outcome or raises the service's error.
    """

    done: bool = False
    deadline: float | None = None

    @abstractmethod
    def start(self, now: float) -> Outgoing: ...

    @abstractmethod
    def handle(self, event: MessageEvent, now: float) -> Outgoing: ...

    @abstractmethod
    def poll(self, now: float) -> Outgoing: ...

    @abstractmethod
    def result(self) -> T: ...


def run_service(conn: Connection, service: Service[T], *, max_wait_s: float = 0.05) -> T:
    """Run ``service`` on ``conn`` until done; returns its result or raises its error.

    Timeouts follow ``conn.clock``; the wait between checks is at most ``max_wait_s`` of
    real time, so a virtual clock advanced by another thread is followed closely.
    """
    clock = conn.clock
    with conn.queue((MessageEvent, LinkErrorEvent)) as q:
        for m in service.start(clock.monotonic()):
            conn.send(m)
        while not service.done:
            deadline = service.deadline
            wait = max_wait_s
            if deadline is not None:
                wait = min(max_wait_s, max(0.0, deadline - clock.monotonic()))
            event = q.get(timeout=wait)
            now = clock.monotonic()
            out: list[Message] = []
            if isinstance(event, LinkErrorEvent):
                raise LinkError(f"the link failed during the operation: {event.error}")
            if isinstance(event, MessageEvent):
                out.extend(service.handle(event, now))
            if not service.done:
                out.extend(service.poll(now))
            for m in out:
                conn.send(m)
    return service.result()
