"""An STM32F4 USART in 8N1, as the firmware sees it, paced on the board clock.

RX
--
Bytes the host puts on the RX pin (:meth:`Uart.line_receive`) travel back to back, each
taking 10 bit-times (start, 8 data, stop) at the configured baud: byte ``k`` (1-based) of a
burst that started at ``t0`` completes at ``t0 + ceil(k * 10e6 / baud)`` us. A completed byte
is moved by the RX DMA stream into a circular buffer of ``rx_buffer`` bytes (512 on B2's
firmware); the firmware drains it with :meth:`read` (or byte-wise with :meth:`read_rdr`).

Overrun: when bytes complete while the buffer is full (the firmware did not drain in time),
the new bytes are lost, the ORE flag is set and :attr:`overruns` counts the event
(:attr:`rx_lost_bytes` the bytes). ``rx_buffer=1`` is the bare data register: RXNE when it
holds a byte, ORE when the next one completes before it was read; that is the single-register
model of the part, and the DMA ring is the same rule with a deeper buffer.

Evaluation is lazy: nothing happens between calls, and :meth:`service` settles everything
that completed up to the board clock's ``now``. That is exact for the rules above because
the only thing that can interleave with byte completions is the firmware's own draining.

TX
--
A bounded queue (``tx_queue_bytes``, counting frames not yet started) of whole frames in two
classes: priority frames (command ACKs, FTP, parameter replies, HIL actuators) always go
before telemetry frames. A telemetry frame that does not fit is dropped and counted
(:attr:`tx_dropped`); a priority frame that does not fit first evicts queued telemetry
(oldest first, counted as dropped), and only when the queue is all priority frames is it
dropped itself (:attr:`tx_dropped_priority`; the ground's retry covers it). The frame on
the shift register is never cut. Bytes leave at the baud rate and collect in an output
buffer the host side takes with :meth:`take_output`.
"""

from __future__ import annotations

from collections import deque

from firmware_emulator.board.clock import BoardClock

_BITS_PER_BYTE = 10  # 8N1
_US = 1_000_000


class Uart:
    """One USART with its RX DMA ring and bounded TX queue."""

    def __init__(
        self,
        name: str,
        baud: int,
        clock: BoardClock,
        *,
        rx_buffer: int = 512,
        tx_queue_bytes: int = 2048,
    ) -> None:
        if baud <= 0:
            raise ValueError(f"{name}: baud must be positive, got {baud}")
        if rx_buffer < 1 or tx_queue_bytes < 1:
            raise ValueError(f"{name}: buffer sizes must be >= 1")
        self.name = name
        self.baud = baud
        self.clock = clock
        self.rx_buffer = rx_buffer
        self.tx_queue_bytes = tx_queue_bytes
        self._den = _BITS_PER_BYTE * _US  # byte k completes when (t - t0) * baud >= k * den
        # RX line and ring
        self._rx_wire = bytearray()
        self._rx_t0 = 0
        self._rx_started = 0  # bytes of the current burst already completed
        self._ring = bytearray()
        self._ring_first_us = 0  # completion time of the oldest byte in the ring
        self.ore = False
        self.overruns = 0
        self.rx_lost_bytes = 0
        self.rx_bytes = 0
        self._rx_last_us = 0  # completion time of the last byte received
        # TX queue and shift register
        self._hi: deque[bytes] = deque()
        self._lo: deque[bytes] = deque()
        self._queued = 0
        self._cur: bytes = b""
        self._pos = 0
        self._tx_t0 = 0
        self._tx_sent = 0
        self._out = bytearray()
        self.tx_bytes = 0
        self.tx_dropped = 0
        self.tx_dropped_priority = 0

    # --- timing -----------------------------------------------------------------------
    def byte_time_us(self) -> float:
        """Duration of one 8N1 byte in microseconds (86.8 us at 115200 baud)."""
        return self._den / self.baud

    def _done_at(self, t0: int, k: int) -> int:
        """Completion time of byte ``k`` (1-based) of a burst started at ``t0``."""
        return t0 - (-(k * self._den) // self.baud)  # ceil division

    def _count(self, t0: int, now: int) -> int:
        return ((now - t0) * self.baud) // self._den

    # --- RX ---------------------------------------------------------------------------
    def line_receive(self, data: bytes) -> None:
        """Bytes put on the RX pin now, after whatever is still on the wire."""
        if not data:
            return
        self._service_rx(self.clock.now_us)
        if not self._rx_wire:
            self._rx_t0 = self.clock.now_us
            self._rx_started = 0
        self._rx_wire += data

    def rx_pending(self) -> int:
        """Bytes still on the wire (sent by the host, not yet completed)."""
        return len(self._rx_wire)

    def rx_wire_done_us(self) -> int | None:
        """Board time at which the last byte now on the wire completes (None: wire idle)."""
        if not self._rx_wire:
            return None
        return self._done_at(self._rx_t0, self._rx_started + len(self._rx_wire))

    def rx_next_service_us(self, period_us: int) -> int | None:
        """The first multiple of ``period_us`` at or after the completion of the oldest byte
        not yet read (in the ring, else on the wire); None when there is nothing to read.
        A loop that services the UART every ``period_us`` finds new bytes there first."""
        if self._ring:
            t = self._ring_first_us
        elif self._rx_wire:
            t = self._done_at(self._rx_t0, self._rx_started + 1)
        else:
            return None
        return -(-t // period_us) * period_us

    def _service_rx(self, now: int) -> None:
        wire = self._rx_wire
        if not wire:
            return
        n = self._count(self._rx_t0, now) - self._rx_started
        if n <= 0:
            return
        n = min(n, len(wire))
        free = self.rx_buffer - len(self._ring)
        take = n if n <= free else free
        if take > 0:
            if not self._ring:
                self._ring_first_us = self._done_at(self._rx_t0, self._rx_started + 1)
            self._ring += wire[:take]
        if n > take:
            self.ore = True
            self.overruns += 1
            self.rx_lost_bytes += n - take
        self.rx_bytes += n
        del wire[:n]
        self._rx_started += n
        self._rx_last_us = self._done_at(self._rx_t0, self._rx_started)

    def rx_idle_us(self) -> int:
        """How long the RX line has been idle at board time now (0 while bytes are on the
        wire). The USART's IDLE flag is this reaching one character time."""
        now = self.clock.now_us
        self._service_rx(now)
        if self._rx_wire:
            return 0
        return max(now - self._rx_last_us, 0)

    def rx_count(self) -> int:
        """Bytes waiting in the RX buffer at board time now."""
        self._service_rx(self.clock.now_us)
        return len(self._ring)

    @property
    def rxne(self) -> bool:
        """RXNE: a received byte is waiting (after :meth:`service`)."""
        return bool(self._ring)

    def read(self) -> bytes:
        """Drain the RX buffer (the DMA ring read up to its write pointer) at board time now."""
        self._service_rx(self.clock.now_us)
        if not self._ring:
            return b""
        data = bytes(self._ring)
        self._ring.clear()
        return data

    def read_rdr(self) -> int | None:
        """Read one byte from the data register (clears RXNE for that byte); None if empty."""
        self._service_rx(self.clock.now_us)
        if not self._ring:
            return None
        b = self._ring[0]
        del self._ring[0]
        return b

    def clear_ore(self) -> None:
        """Clear ORE (the part's SR-then-DR read sequence)."""
        self.ore = False

    # --- TX ---------------------------------------------------------------------------
    def send(self, frame: bytes, *, priority: bool = False) -> bool:
        """Queue a whole frame; False when it was dropped (and counted)."""
        self._service_tx(self.clock.now_us)
        size = len(frame)
        cap = self.tx_queue_bytes
        if self._queued + size > cap:
            if not priority:
                self.tx_dropped += 1
                return False
            lo = self._lo
            while lo and self._queued + size > cap:
                self._queued -= len(lo.popleft())
                self.tx_dropped += 1
            if self._queued + size > cap:
                self.tx_dropped_priority += 1
                return False
        (self._hi if priority else self._lo).append(frame)
        self._queued += size
        if not self._cur:
            self._tx_t0 = self.clock.now_us  # the line was idle: a new burst starts now
            self._tx_sent = 0
            self._next_frame()
        return True

    def _next_frame(self) -> None:
        q = self._hi if self._hi else self._lo
        if not q:
            self._cur = b""
            return
        self._cur = q.popleft()
        self._queued -= len(self._cur)
        self._pos = 0

    def _service_tx(self, now: int) -> None:
        while self._cur:
            budget = self._count(self._tx_t0, now) - self._tx_sent
            if budget <= 0:
                return
            cur, pos = self._cur, self._pos
            k = len(cur) - pos
            if budget < k:
                self._out += cur[pos : pos + budget]
                self._pos = pos + budget
                self._tx_sent += budget
                self.tx_bytes += budget
                return
            self._out += cur[pos:] if pos else cur
            self._tx_sent += k
            self.tx_bytes += k
            self._next_frame()  # back to back: the burst (t0, sent) goes on

    def tx_idle(self) -> bool:
        return not self._cur

    def tx_pending_frames(self) -> list[bytes]:
        """Frames not wholly on the line yet: the one being shifted out, then the queue."""
        return ([self._cur] if self._cur else []) + list(self._hi) + list(self._lo)

    def tx_queued_bytes(self) -> int:
        """Bytes waiting in the queue (excluding the frame on the shift register)."""
        return self._queued

    def tx_done_us(self) -> int | None:
        """Board time at which everything queued now will have been sent (None: idle)."""
        if not self._cur:
            return None
        rest = len(self._cur) - self._pos + self._queued
        return self._done_at(self._tx_t0, self._tx_sent + rest)

    def service(self) -> None:
        """Settle RX and TX up to the board clock's now."""
        now = self.clock.now_us
        self._service_rx(now)
        self._service_tx(now)

    def take_output(self) -> bytes:
        """Bytes that have left the TX pin since the last call (for the host side)."""
        self._service_tx(self.clock.now_us)
        if not self._out:
            return b""
        data = bytes(self._out)
        self._out.clear()
        return data
