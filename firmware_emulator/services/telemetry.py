"""Telemetry streams, their rates, and the telemetry link's baud budget.

=================  ==================  =========================================
message            default interval    notes
=================  ==================  =========================================
HEARTBEAT          1 s                 priority class (the link's liveness)
B2_FC_STATUS       500 ms              also on every state change
ATTITUDE           100 ms
SCALED_PRESSURE    100 ms
SERVO_OUTPUT_RAW   100 ms
B2_LATERAL         100 ms              the bank loop (roll, heading, folds); 10 Hz because
                                       B2_CONTROL cannot carry it at 100 Hz within the budget
B2_CONTROL         every control tick  decimated to fit the baud budget
=================  ==================  =========================================

Budget: of the link's ``baud / 10`` bytes per second, :data:`TELEMETRY_SHARE` (75 %) is for
telemetry and the rest is headroom for replies (ACKs, FTP, params). The periodic streams'
bytes per second (largest frame: 12 bytes of framing + full payload, + 13 when signing) are
subtracted first (on a link too slow for them, every stream but HEARTBEAT is stretched by
an integer ``stream_scale`` until they use at most half of the budget); B2_CONTROL is sent
every ``control_divisor``-th tick, the smallest divisor whose rate fits what is left (1 at
115200 baud unsigned, 2 signed, 3 at 57600). On top of
this static plan the TX queue drops whole telemetry frames when a burst of replies fills it.

``SET_MESSAGE_INTERVAL`` changes an interval (-1 disables, 0 restores the default); for
B2_CONTROL the interval is rounded up to whole ticks and the budget's divisor still applies.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emulator.mavlink import Dialect

TELEMETRY_SHARE_PERCENT = 75
FRAME_OVERHEAD = 12
SIGNATURE_OVERHEAD = 13

#: Message ids of what the firmware sends on its own, from the dialect (not written here).
_ID = {s.name: s.id for s in Dialect.load().by_name.values()}
HEARTBEAT, SCALED_PRESSURE, ATTITUDE = _ID["HEARTBEAT"], _ID["SCALED_PRESSURE"], _ID["ATTITUDE"]
SERVO_OUTPUT_RAW, AUTOPILOT_VERSION = _ID["SERVO_OUTPUT_RAW"], _ID["AUTOPILOT_VERSION"]
B2_FC_STATUS, B2_CONTROL, B2_LATERAL = _ID["B2_FC_STATUS"], _ID["B2_CONTROL"], _ID["B2_LATERAL"]

#: Periodic streams: message id -> default interval (us).
DEFAULT_INTERVALS: dict[int, int] = {
    HEARTBEAT: 1_000_000,
    B2_FC_STATUS: 500_000,
    ATTITUDE: 100_000,
    SCALED_PRESSURE: 100_000,
    SERVO_OUTPUT_RAW: 100_000,
    B2_LATERAL: 100_000,
}
#: Messages REQUEST_MESSAGE can ask for once.
REQUESTABLE = frozenset({*DEFAULT_INTERVALS, B2_CONTROL, AUTOPILOT_VERSION})


@dataclass
class _Stream:
    interval_us: int  # -1: off
    next_due_us: int


class TelemetryScheduler:
    """Which telemetry is due at a board time; pure bookkeeping, no I/O."""

    def __init__(self, dialect: Dialect, baud: int, tick_us: int, signed: bool = False) -> None:
        self.dialect = dialect
        self.baud = baud
        self.tick_us = tick_us
        self.streams = {mid: _Stream(us, 0) for mid, us in DEFAULT_INTERVALS.items()}
        self.control_interval_ticks = 1  # requested (1 = every tick, 0 = off)
        self.oneshots: list[int] = []
        self.signed = signed
        self.stream_scale = 1
        self.control_divisor = self.plan()

    def frame_bytes(self, msgid: int) -> int:
        extra = SIGNATURE_OVERHEAD if self.signed else 0
        return self.dialect.spec(msgid).wire_length + FRAME_OVERHEAD + extra

    def effective_interval_us(self, msgid: int) -> int:
        """Interval actually used: the requested one, stretched on a slow link (not HEARTBEAT)."""
        s = self.streams[msgid]
        if s.interval_us <= 0 or msgid == HEARTBEAT:
            return s.interval_us
        return s.interval_us * self.stream_scale

    def plan(self) -> int:
        """Recompute the stream stretch and the B2_CONTROL divisor; returns the divisor."""
        budget = self.baud // 10 * TELEMETRY_SHARE_PERCENT // 100

        def rate(mid: int, interval: int) -> int:
            return self.frame_bytes(mid) * 1_000_000 // interval

        on = {mid: s.interval_us for mid, s in self.streams.items() if s.interval_us > 0}
        fixed = sum(rate(mid, us) for mid, us in on.items() if mid == HEARTBEAT)
        rest = sum(rate(mid, us) for mid, us in on.items() if mid != HEARTBEAT)
        # periodic streams get at most half of what HEARTBEAT leaves; B2_CONTROL the rest
        half = max((budget - fixed) // 2, 1)
        self.stream_scale = max(1, -(-rest // half))
        used = fixed + sum(
            rate(mid, self.effective_interval_us(mid)) for mid in on if mid != HEARTBEAT
        )
        left = max(budget - used, 1)
        per_tick = self.frame_bytes(B2_CONTROL) * 1_000_000 // self.tick_us
        div = -(-per_tick // left)
        self.control_divisor = max(div, 1, self.control_interval_ticks)
        return self.control_divisor

    def set_signed(self, signed: bool) -> None:
        self.signed = signed
        self.plan()

    def set_interval(self, msgid: int, interval_us: int, now_us: int) -> bool:
        """SET_MESSAGE_INTERVAL; False for a message that is not streamed."""
        if msgid == B2_CONTROL:
            if interval_us < 0:
                self.control_interval_ticks = 0
            elif interval_us == 0:
                self.control_interval_ticks = 1
            else:
                self.control_interval_ticks = max(1, -(-interval_us // self.tick_us))
            self.plan()
            return True
        s = self.streams.get(msgid)
        if s is None:
            return False
        s.interval_us = DEFAULT_INTERVALS[msgid] if interval_us == 0 else max(interval_us, -1)
        if s.interval_us > 0:
            s.interval_us = max(s.interval_us, self.tick_us)
        s.next_due_us = now_us
        self.plan()
        return True

    def request(self, msgid: int) -> bool:
        if msgid not in REQUESTABLE:
            return False
        self.oneshots.append(msgid)
        return True

    def control_due(self, tick: int) -> bool:
        """Whether the tick numbered ``tick`` sends B2_CONTROL."""
        return self.control_interval_ticks > 0 and tick % self.control_divisor == 0

    def due(self, now_us: int) -> list[int]:
        """Message ids due at ``now_us`` (periodic first, then one-shot requests)."""
        out = []
        for mid, s in self.streams.items():
            if s.interval_us > 0 and now_us >= s.next_due_us:
                out.append(mid)
                every = self.effective_interval_us(mid)
                nxt = s.next_due_us + every
                s.next_due_us = nxt if nxt > now_us else now_us + every
        if self.oneshots:
            out += self.oneshots
            self.oneshots = []
        return out

    def next_due_us(self) -> int | None:
        times = [s.next_due_us for s in self.streams.values() if s.interval_us > 0]
        return min(times) if times else None
