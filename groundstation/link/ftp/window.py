"""The window of data requests (WriteFile, ReadFile) of the upload and the download.

* Up to ``window`` requests in flight (6), paced at the line rate with one frame queued
  ahead; a download restarting after a stall opens it from one (:attr:`FtpWindowClient._cwnd`,
  one more per answer).
* A request whose reply has not come while the reply to a later one has is re-sent at
  once (fast retransmit: a serial link does not reorder); a late reply to an earlier send of
  a request still counts.
* Re-sent with a fresh sequence number (the requests are idempotent), up to
  :data:`MAX_SENDS_PER_CHUNK` sends each; the retry limit counts silence as the control
  requests' does (:mod:`.base`).
* Sizes adapt to loss (:class:`ChunkSizer`): with independent byte loss ``p`` a frame of
  ``n`` bytes survives with ``(1 - p)**n``, so 239-byte chunks almost never pass at 1 %; the
  size maximising ``d / (d + 27) * (1 - p)**(d + 54)`` is used (27 bytes of framing each way),
  from exchanges on a live link only (a timeout in silence is a fade, not byte loss). On a
  clean link it stays at 239.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, TypeVar

from groundstation.errors import LinkTimeout
from groundstation.link.ftp.base import FRAMING, FtpClient, InFlight
from groundstation.link.messages import Message
from groundstation.link.service import Outgoing, due
from protocols.ftp import MAX_DATA, FtpOpcode, FtpPayload

T = TypeVar("T")

MAX_SENDS_PER_CHUNK = 64  # fast retransmits included: beyond this the link is unusable
CHUNK_SIZES = (16, 24, 32, 40, 48, 64, 80, 96, 128, 160, 200, MAX_DATA)


class ChunkSizer:
    """Per-byte loss estimate from exchange outcomes, and the chunk size it suggests."""

    def __init__(self, size: int, adaptive: bool, min_outcomes: int = 6) -> None:
        if not 1 <= size <= MAX_DATA:
            raise ValueError(f"chunk size must be 1..{MAX_DATA}, got {size}")
        self.size = size
        self.adaptive = adaptive
        self.min_outcomes = min_outcomes
        self.outcomes = 0
        self.loss = 0.0  # EWMA of the fraction of failed exchanges

    def outcome(self, ok: bool, data_len: int) -> None:
        self.outcomes += 1
        alpha = max(1.0 / self.outcomes, 1.0 / 16.0)
        self.loss += alpha * ((0.0 if ok else 1.0) - self.loss)
        if self.adaptive and self.outcomes >= self.min_outcomes:
            exchange = 2 * FRAMING + data_len
            p = 1.0 - (1.0 - min(self.loss, 0.999)) ** (1.0 / exchange)
            self.size = max(
                CHUNK_SIZES, key=lambda d: d / (d + FRAMING) * (1.0 - p) ** (d + 2 * FRAMING)
            )


@dataclass(slots=True)
class Chunk:
    """A range of the file that a data request moves (written, or read)."""

    offset: int
    length: int
    acked: bool = False
    sends: int = 0
    timeouts: int = 0


class FtpWindowClient(FtpClient[T]):
    """A service with data requests. Subclasses say what a request carries
    (:meth:`_chunk_payload`), what its reply means (:meth:`_chunk_acked`, :meth:`_chunk_refused`),
    which chunk comes next (:meth:`_next_chunk`, :meth:`_has_more`) and what follows the
    last one (:meth:`_window_done`); they set ``_windowing`` when the data phase begins."""

    def __init__(
        self, *, window: int = 6, chunk_size: int = MAX_DATA, adaptive: bool = True, **kw: Any
    ) -> None:
        super().__init__(**kw)
        self.window = max(1, window)
        self._cwnd = self.window  # requests allowed in flight now (a download's restart: 1)
        self.sizer = ChunkSizer(chunk_size, adaptive)
        self.chunks: list[Chunk] = []
        self._windowing = False  # in the phase of data requests
        self._inflight: dict[int, InFlight] = {}  # data requests by seq
        self._sent: dict[int, InFlight] = {}  # every data request sent, by seq
        self._pending: list[int] = []  # chunks to (re)send before new ones

    def _ready_at(self) -> float:
        """When the next frame may be handed over (one full frame queued ahead at most)."""
        return self._wire_free - self._wire_time(MAX_DATA)

    def _record(self, flight: InFlight) -> None:
        if flight.chunk < 0:
            super()._record(flight)
        else:
            self._inflight[flight.payload.seq] = self._sent[flight.payload.seq] = flight

    def _timers(self) -> list[InFlight]:
        return [*super()._timers(), *self._inflight.values()]

    def _deadlines(self, now: float) -> list[float]:
        times = [*super()._deadlines(now), *(f.timeout_at for f in self._inflight.values())]
        if self._has_data_work():
            times.append(max(now, self._ready_at()))
        return times

    def _on_reply(self, reply: FtpPayload, now: float) -> Outgoing:
        # the reply to the latest send of a data request, or to an earlier one (it was late)
        req_seq = (reply.seq - 1) & 0xFFFF
        flight = self._sent.get(req_seq)
        if (
            flight is not None
            and reply.req_opcode == flight.payload.opcode
            and not self.chunks[flight.chunk].acked
        ):
            self._inflight.pop(req_seq, None)
            return self._on_chunk_reply(flight, reply, now)
        self._downlink_took(len(reply.data))  # a duplicate, or a burst's packet
        return self._on_other(reply, now)

    def _on_other(self, reply: FtpPayload, now: float) -> Outgoing:
        return []

    def _poll_more(self, now: float, silent_before: int) -> Outgoing:
        out: list[Message] = []
        for seq, f in sorted(self._inflight.items(), key=lambda kv: kv[1].tx_no):
            if not due(now, f.timeout_at):
                continue
            del self._inflight[seq]
            chunk = self.chunks[f.chunk]
            if self._heard_at < f.sent_at:  # silence since the send: not the bytes' loss
                chunk.timeouts += 1
                self._silent = silent_before + 1  # once per poll, however many frames expire
            else:  # lost on a live link
                self.sizer.outcome(False, chunk.length)
            self.timeouts += 1
            if chunk.timeouts > self.retries:
                what = "WriteFile" if f.payload.opcode == FtpOpcode.WRITE_FILE else "ReadFile"
                return [
                    *out,
                    *self._fail(
                        LinkTimeout(
                            f"no FTP ACK for {what} at offset {chunk.offset} after "
                            f"{self.retries} retries: the link went silent"
                        )
                    ),
                ]
            out.extend(self._resend(f.chunk, now))
            if self.done:
                return out
        out.extend(self._pump(now))
        return out

    @abstractmethod
    def _chunk_payload(self, chunk: Chunk) -> FtpPayload: ...

    @abstractmethod
    def _chunk_acked(self, chunk: Chunk, reply: FtpPayload) -> Chunk | None:
        """A data request's ACK; returns the rest of the chunk still to move (a short read)."""

    @abstractmethod
    def _chunk_refused(self, chunk: Chunk, reply: FtpPayload, now: float) -> Outgoing: ...

    @abstractmethod
    def _next_chunk(self) -> Chunk:
        """A new chunk to send (called while :meth:`_has_more`)."""

    @abstractmethod
    def _has_more(self) -> bool: ...

    @abstractmethod
    def _window_done(self, now: float) -> Outgoing:
        """Every chunk moved: the next phase."""

    def _has_data_work(self) -> bool:
        more = bool(self._pending) or self._has_more()
        return more and len(self._inflight) < min(self.window, self._cwnd)

    def _on_chunk_reply(self, flight: InFlight, reply: FtpPayload, now: float) -> Outgoing:
        chunk = self.chunks[flight.chunk]
        if reply.opcode == FtpOpcode.NAK:
            return self._chunk_refused(chunk, reply, now)
        self.sizer.outcome(True, chunk.length)
        self._cwnd = min(self.window, self._cwnd + 1)
        for seq in [s for s, f in self._inflight.items() if f.chunk == flight.chunk]:
            del self._inflight[seq]  # other copies of this chunk
        for c in self.chunks:
            c.timeouts = 0  # the link is alive: the retry limit counts silence only
        if not chunk.acked:
            rest = self._chunk_acked(chunk, reply)
            chunk.acked = True
            if rest is not None:
                self.chunks.append(rest)
                self._pending.append(len(self.chunks) - 1)
        out: list[Message] = []
        # requests sent before this one and still unanswered were lost (or their reply was)
        for seq, f in sorted(self._inflight.items(), key=lambda kv: kv[1].tx_no):
            if f.tx_no < flight.tx_no:
                del self._inflight[seq]
                self.sizer.outcome(False, self.chunks[f.chunk].length)
                out.extend(self._resend(f.chunk, now))
                if self.done:
                    return out
        out.extend(self._pump(now))
        return out

    def _resend(self, index: int, now: float) -> Outgoing:
        chunk = self.chunks[index]
        if chunk.sends >= MAX_SENDS_PER_CHUNK:
            return self._fail(
                LinkTimeout(
                    f"FTP request at offset {chunk.offset} sent {chunk.sends} times without an "
                    "answer: the link is losing too much, check the cable or radio"
                )
            )
        self.retransmissions += 1
        if chunk.length > self.sizer.size:
            # the link is lossier than this chunk's size allows: split, send the head now
            rest = Chunk(chunk.offset + self.sizer.size, chunk.length - self.sizer.size)
            chunk.length = self.sizer.size
            self.chunks.append(rest)
            self._pending.append(len(self.chunks) - 1)
        return self._send_chunk(index, now)

    def _send_chunk(self, index: int, now: float) -> Outgoing:
        chunk = self.chunks[index]
        chunk.sends += 1
        payload = self._chunk_payload(chunk)
        reply = chunk.length if payload.opcode == FtpOpcode.READ_FILE else 0
        return [self._transmit(payload, now, index, reply)]

    def _pump(self, now: float) -> Outgoing:
        out: list[Message] = []
        while self._has_data_work() and due(now, self._ready_at()):
            if self._pending:
                out.extend(self._send_chunk(self._pending.pop(0), now))
                continue
            self.chunks.append(self._next_chunk())
            out.extend(self._send_chunk(len(self.chunks) - 1, now))
        if (
            self._windowing
            and not self._pending
            and not self._has_more()
            and not self._inflight
            and all(c.acked for c in self.chunks)
        ):
            self._windowing = False
            out.extend(self._window_done(now))
            return out
        self._update_deadline(now)
        return out
