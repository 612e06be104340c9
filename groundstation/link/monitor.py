"""Link health, sans-I/O: state (connecting, connected, lost), packet loss per source.

Fed received frames and clock ticks; returns the state changes to publish. Packet loss is
counted from the MAVLink sequence numbers per (sysid, compid), the way ``mavutil`` and
QGroundControl do: a jump of ``k`` in the 8-bit sequence means ``k - 1`` frames missing.
Unlike them, a missing number that arrives late (a sender whose priority queue lets an ACK
or a heartbeat overtake queued telemetry, as the flight computer's does) is taken back: a
frame counts as lost only once it is ``REORDER_WINDOW`` numbers overdue. A step back that
fills no gap is a duplicate or a restarted sender, not loss.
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


@dataclass(slots=True)
class _Source:
    next_seq: int
    received: int = 0
    lost: int = 0  # confirmed: overdue by more than REORDER_WINDOW
    missing: dict[int, int] = field(default_factory=dict)  # seq -> arrival count when missed

    def on_seq(self, seq: int) -> None:
        self.received += 1
        gap = (seq - self.next_seq) % 256
        if gap == 0:
            self.next_seq = (seq + 1) % 256
        elif gap <= 128:
            for k in range(gap):
                self.missing[(self.next_seq + k) % 256] = self.received
            self.next_seq = (seq + 1) % 256
        elif self.missing.pop(seq, None) is not None:
            return  # a late frame: reordered, not lost
        if self.missing:
            overdue = [m for m, at in self.missing.items() if self.received - at > REORDER_WINDOW]
            for m in overdue:
                del self.missing[m]
            self.lost += len(overdue)

    @property
    def lost_so_far(self) -> int:
        """Confirmed losses plus the numbers still missing (overdue or not)."""
        return self.lost + len(self.missing)


@dataclass
class LinkMonitor:
    lost_after_s: float = LOST_AFTER_S
    state: LinkState = LinkState.CONNECTING
    last_rx_s: float | None = None
    _sources: dict[tuple[int, int], _Source] = field(default_factory=dict)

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
            self._sources[(sysid, compid)] = _Source(next_seq=(seq + 1) % 256, received=1)
        else:
            src.on_seq(seq)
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
            SourceStats(sysid, compid, s.received, s.lost_so_far)
            for (sysid, compid), s in sorted(self._sources.items())
        )
