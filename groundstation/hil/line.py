"""Virtual serial lines: a paced, faulty 8N1 line on a virtual clock (test and bench
infrastructure, not a wire contract).

* :class:`LinkModel` is one direction of an 8N1 serial line on a :class:`VirtualClock`
  (integer microseconds, advanced by its owner; nothing here sleeps). ``write(data)`` queues
  bytes on the line; the line sends them one after another, 10 bit-times per byte (start,
  8 data, stop), starting when the line is free; ``read(now_us)`` returns the bytes whose
  stop bit has arrived by then. Times are kept exactly as integers in units of
  1/baud microseconds, so 1,000 bytes at 115200 baud take 86805.6 us and the last one is
  readable from t = 86806 us on, with no drift however long the run.

  :class:`FaultConfig` injects seeded faults per byte (one ``random.Random(seed)`` per
  direction, so the same seed and the same writes give the same faults):

  ==============  ===========================================================================
  ``drop``        probability that a byte is lost (it still took its time on the line)
  ``bitflip``     probability that one random bit of a delivered byte is inverted
  ``duplicate``   probability that a delivered byte arrives twice (the copy takes a slot)
  ``burst_prob``  probability that a noise burst starts at a byte: it and the next
                  ``burst_len - 1`` bytes are lost
  ``delay_us``    fixed latency added to every byte (a radio modem, a USB bridge)
  ==============  ===========================================================================

  Counters of each fault are in :attr:`LinkModel.counters`. Without faults (or with all
  probabilities 0) bytes are kept in chunks and no per-byte Python work is done.

* :class:`DuplexLink` is two LinkModels on one clock, seen from two :class:`Endpoint` ends
  ``a`` and ``b``: ``link.a.write(x)`` is read by ``link.b.read()``.

Its users are the link tests (the ground's services against a scripted peer over a damaged
line), the fault-injecting relay between ``b2fc`` and the ground, and the link and
reliability benches. It lives beside the rest of the plant-side simulation (``hil/``); the
flight computer does not import it (its UARTs model their own wire, ``board/uart.py``).
"""

from __future__ import annotations

import bisect
import random
from collections import deque
from dataclasses import dataclass
from typing import Protocol

from groundstation.errors import B2Error

#: Bit-times per byte of an 8N1 frame: start bit, 8 data bits, stop bit.
BITS_PER_BYTE = 10
_US = 1_000_000


class LinkConfigError(B2Error, ValueError):
    """A link model or fault configuration that cannot be simulated."""


class Clock(Protocol):
    """What a line reads its time from: integer microseconds."""

    @property
    def now_us(self) -> int: ...


class VirtualClock:
    """Integer microseconds that only move when told to."""

    def __init__(self, start_us: int = 0) -> None:
        if start_us < 0:
            raise LinkConfigError(f"clock start must be >= 0 us, got {start_us}")
        self.now_us = start_us

    def advance(self, us: int) -> int:
        if us < 0:
            raise LinkConfigError(f"a clock cannot go back ({us} us)")
        self.now_us += us
        return self.now_us

    def advance_to(self, t_us: int) -> int:
        """Move to ``t_us`` if it is later than now (never backwards); returns now."""
        self.now_us = max(self.now_us, t_us)
        return self.now_us


@dataclass(frozen=True)
class FaultConfig:
    drop: float = 0.0
    bitflip: float = 0.0
    duplicate: float = 0.0
    burst_prob: float = 0.0
    burst_len: int = 0
    delay_us: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "bitflip", "duplicate", "burst_prob"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise LinkConfigError(f"fault probability {name} must be in [0, 1], got {p}")
        if self.burst_len < 0 or self.delay_us < 0:
            raise LinkConfigError("burst_len and delay_us must be >= 0")
        if self.burst_prob > 0 and self.burst_len < 1:
            raise LinkConfigError("burst_prob > 0 needs burst_len >= 1")

    @property
    def per_byte(self) -> bool:
        """True when some fault needs a random draw per byte."""
        return (self.drop, self.bitflip, self.duplicate, self.burst_prob) != (0.0,) * 4


@dataclass(frozen=True)
class LinkCounters:
    bytes_written: int = 0
    bytes_delivered: int = 0
    dropped: int = 0
    bitflips: int = 0
    duplicated: int = 0
    bursts: int = 0
    burst_dropped: int = 0


class _Segment:
    """Bytes of one write: byte j arrives at ``base + (slots[j] + 1) * byte_time``."""

    __slots__ = ("base", "data", "pos", "slots")

    def __init__(self, base: int, data: bytes, slots: list[int] | None) -> None:
        self.base = base
        self.data = data
        self.slots = slots  # None: slot j is j
        self.pos = 0  # bytes already read


class LinkModel:
    """One direction of a serial line at ``baud`` on a virtual clock (see module docs)."""

    def __init__(
        self,
        baud: int,
        clock: Clock,
        faults: FaultConfig | None = None,
        seed: int | str = 0,
    ) -> None:
        if baud <= 0:
            raise LinkConfigError(f"baud must be > 0, got {baud}")
        self.baud = baud
        self.clock = clock
        self.faults = faults or FaultConfig()
        self._rng = random.Random(seed)
        self._byte = BITS_PER_BYTE * _US  # one byte's duration in 1/baud us
        self._delay = self.faults.delay_us * baud
        self._free = 0  # when the line is next free, in 1/baud us
        self._queue: deque[_Segment] = deque()
        self._c = [0] * 7
        self._burst_left = 0

    @property
    def counters(self) -> LinkCounters:
        return LinkCounters(*self._c)

    def _ceil_us(self, t: int) -> int:
        return -(-t // self.baud)

    def write(self, data: bytes | bytearray | memoryview) -> int:
        """Queue ``data``; returns the time (us) at which its last byte will have arrived."""
        data = bytes(data)
        start = max(self._free, self.clock.now_us * self.baud)
        if not data:
            return self._ceil_us(start)
        self._c[0] += len(data)
        if self.faults.per_byte:
            out, slots, used = self._inject(data)
            if out:
                self._queue.append(_Segment(start + self._delay, bytes(out), slots))
        else:
            used = len(data)
            self._queue.append(_Segment(start + self._delay, data, None))
        self._free = start + used * self._byte
        return self._ceil_us(self._free + self._delay)

    def _inject(self, data: bytes) -> tuple[bytearray, list[int], int]:
        """Apply faults to one write: delivered bytes, the line slot of each, slots used."""
        f = self.faults
        rnd = self._rng.random
        c = self._c
        out = bytearray()
        slots: list[int] = []
        slot = 0
        burst_left = self._burst_left
        for byte in data:
            if burst_left:
                burst_left -= 1
                c[6] += 1
                slot += 1
                continue
            if f.burst_prob and rnd() < f.burst_prob:
                c[5] += 1
                c[6] += 1
                burst_left = f.burst_len - 1
                slot += 1
                continue
            if f.drop and rnd() < f.drop:
                c[2] += 1
                slot += 1
                continue
            b = byte
            if f.bitflip and rnd() < f.bitflip:
                b ^= 1 << self._rng.randrange(8)
                c[3] += 1
            out.append(b)
            slots.append(slot)
            slot += 1
            if f.duplicate and rnd() < f.duplicate:
                out.append(b)
                slots.append(slot)
                slot += 1
                c[4] += 1
        self._burst_left = burst_left  # a burst may run on into the next write
        return out, slots, slot

    def read(self, now_us: int | None = None) -> bytes:
        """All bytes whose stop bit has arrived by ``now_us`` (default: the clock's now)."""
        t = (self.clock.now_us if now_us is None else now_us) * self.baud
        q = self._queue
        parts: list[bytes] = []
        while q:
            seg = q[0]
            if t < seg.base + self._byte:
                break
            k = (t - seg.base) // self._byte  # slots complete by t
            if seg.slots is None:
                end = min(len(seg.data), k)
            else:
                end = bisect.bisect_right(seg.slots, k - 1)
            if end > seg.pos:
                parts.append(seg.data[seg.pos : end])
                seg.pos = end
            if seg.pos < len(seg.data):
                break
            q.popleft()
        out = b"".join(parts)
        self._c[1] += len(out)
        return out

    def next_arrival_us(self) -> int | None:
        """When the next unread byte will have arrived (us), or None if nothing is queued."""
        if not self._queue:
            return None
        seg = self._queue[0]
        slot = seg.pos if seg.slots is None else seg.slots[seg.pos]
        return self._ceil_us(seg.base + (slot + 1) * self._byte)

    @property
    def in_flight(self) -> int:
        """Bytes written (and not lost) that have not been read yet."""
        return sum(len(s.data) - s.pos for s in self._queue)


class Endpoint:
    """One end of a :class:`DuplexLink`: writes go out on ``tx``, reads come from ``rx``."""

    def __init__(self, tx: LinkModel, rx: LinkModel) -> None:
        self.tx = tx
        self.rx = rx

    def write(self, data: bytes | bytearray | memoryview) -> int:
        return self.tx.write(data)

    def read(self, now_us: int | None = None) -> bytes:
        return self.rx.read(now_us)

    def next_arrival_us(self) -> int | None:
        return self.rx.next_arrival_us()


class DuplexLink:
    """Two LinkModels (a->b and b->a) at one baud on one clock, each with its own faults."""

    def __init__(
        self,
        baud: int,
        clock: Clock,
        faults_ab: FaultConfig | None = None,
        faults_ba: FaultConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.clock = clock
        self.a_to_b = LinkModel(baud, clock, faults_ab, seed=f"{seed}:a->b")
        self.b_to_a = LinkModel(baud, clock, faults_ba, seed=f"{seed}:b->a")
        self.a = Endpoint(self.a_to_b, self.b_to_a)
        self.b = Endpoint(self.b_to_a, self.a_to_b)

    def next_arrival_us(self) -> int | None:
        """The earliest pending arrival in either direction."""
        pending = (self.a_to_b.next_arrival_us(), self.b_to_a.next_arrival_us())
        times = [t for t in pending if t is not None]
        return min(times) if times else None
