"""Link health, sans-I/O: state (connecting, connected, lost), packet loss per source.

Fed received frames and clock ticks; returns the state changes to publish. Packet loss is
counted from the MAVLink sequence numbers per (sysid, compid), the way ``mavutil`` and
QGroundControl do: a jump of ``k`` in the 8-bit sequence means ``k - 1`` frames missing.
Unlike them, a missing number that arrives late (a sender whose priority queue lets an ACK
or a heartbeat overtake queued telemetry, as the flight computer's does) is taken back: a
frame counts as lost only once it is ``REORDER_WINDOW`` numbers overdue. A step back that
fills no gap is a duplicate or a restarted sender, not loss. :class:`SequenceLoss` is that
count for one sender, and the only one in the project (the HIL ground and the benches use
it too).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from groundstation.link.events import LinkState, LinkStateEvent

LOST_AFTER_S = 5.0
#: A missing sequence number not seen within this many later numbers is lost.
REORDER_WINDOW = 32


@dataclass(frozen=True, slots=True)
class SourceStats:
    sysid: int
    compid: int
    received: int
    lost: int

    @property
    def loss_fraction(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


class SequenceLoss:
    """Frames missing from one sender's 8-bit MAVLink sequence numbers: the project's one
    packet-loss measure (the link monitor per source, the HIL ground, the benches).

    A jump of ``k`` is ``k - 1`` numbers missing; a missing number that arrives later is
    taken back (reordering); one still missing ``REORDER_WINDOW`` frames later is lost for
    good and forgotten, so memory stays bounded however long the session. A step back that
    fills no gap is a duplicate or a restarted sender, not loss.
    """

    __slots__ = ("_missing", "_next", "confirmed", "received")

    def __init__(self) -> None:
        self._next: int | None = None
        self.received = 0
        self.confirmed = 0  # overdue by more than REORDER_WINDOW frames
        self._missing: dict[int, int] = {}  # seq -> frames received when it was missed

    def add(self, seq: int) -> None:
        self.received += 1
        if self._next is None:
            self._next = (seq + 1) % 256
            return
        gap = (seq - self._next) % 256
        if gap == 0:
            self._next = (seq + 1) % 256
        elif gap <= 128:
            for k in range(gap):
                self._missing[(self._next + k) % 256] = self.received
            self._next = (seq + 1) % 256
        elif self._missing.pop(seq, None) is not None:
            return  # a late frame: reordered, not lost
        if self._missing:
            overdue = [m for m, at in self._missing.items() if self.received - at > REORDER_WINDOW]
            for m in overdue:
                del self._missing[m]
            self.confirmed += len(overdue)

    @property
    def pending(self) -> int:
        """Numbers missing but not yet overdue (they may still arrive)."""
        return len(self._missing)

    @property
    def lost(self) -> int:
        """Confirmed losses plus the numbers still missing."""
        return self.confirmed + len(self._missing)


@dataclass
class LinkMonitor:
    lost_after_s: float = LOST_AFTER_S
    state: LinkState = LinkState.CONNECTING
    last_rx_s: float | None = None
    _sources: dict[tuple[int, int], SequenceLoss] = field(default_factory=dict)

    def _change(self, state: LinkState, reason: str, now: float) -> list[LinkStateEvent]:
        if state is self.state:
            return []
        ev = LinkStateEvent(state=state, previous=self.state, reason=reason, time_s=now)
        self.state = state
        return [ev]

    def on_frame(self, sysid: int, compid: int, seq: int, now: float) -> list[LinkStateEvent]:
        self.last_rx_s = now
        src = self._sources.get((sysid, compid))
        if src is None:
            src = self._sources[(sysid, compid)] = SequenceLoss()
        src.add(seq)
        if self.state is LinkState.CLOSED:
            return []
        reason = "packets arriving again" if self.state is LinkState.LOST else "first packet"
        return self._change(LinkState.CONNECTED, reason, now)

    def poll(self, now: float) -> list[LinkStateEvent]:
        if self.state is LinkState.CONNECTED and self.last_rx_s is not None:
            silent = now - self.last_rx_s
            if silent >= self.lost_after_s:
                return self._change(LinkState.LOST, f"no packet for {silent:.1f} s", now)
        return []

    def port_failed(self, reason: str, now: float) -> list[LinkStateEvent]:
        if self.state is LinkState.CLOSED:
            return []
        return self._change(LinkState.LOST, reason, now)

    def port_reopened(self, now: float) -> None:
        # the link counts as connected again only once packets arrive; start the
        # silence timer afresh so an old last_rx does not trip ``lost`` at once
        if self.last_rx_s is not None:
            self.last_rx_s = now

    def closed(self, now: float) -> list[LinkStateEvent]:
        return self._change(LinkState.CLOSED, "closed", now)

    def sources(self) -> tuple[SourceStats, ...]:
        return tuple(
            SourceStats(sysid, compid, s.received, s.lost)
            for (sysid, compid), s in sorted(self._sources.items())
        )
