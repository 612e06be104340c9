"""What every FTP client service shares: framing, pacing to the wire, control requests and
a window of data requests, with the MAVLink FTP service's timing.

* A request is re-sent when its reply has not come 50 ms after the reply could have arrived
  (``ack_timeout_s``): the client knows the baud, paces its frames at the line rate (one
  frame queued ahead) and starts each timer when its frame has left the wire and the replies
  queued before its own (a read's data, 21 ms at 115200 baud for 239 bytes) have come back,
  so a window of requests does not time out by construction.
* Control requests (open, CRC, terminate, list, remove, ...) are re-sent with the same
  sequence number: the server answers a repeated one with its previous reply. Data
  requests (WriteFile, ReadFile) are idempotent and re-sent with a fresh one.
* A data request whose reply has not come while the reply to a later one has is re-sent at
  once (fast retransmit: a serial link does not reorder).
* The retry limit counts silence: a request fails the service (``LinkTimeout``) after
  ``retries`` timeouts with nothing at all heard from the flight computer since it was sent.
  A timeout while other messages did arrive (a reply to another request, telemetry, a
  heartbeat) means the request or its reply was lost on a live link: it is re-sent without
  counting, up to :data:`MAX_CONTROL_SENDS` sends per control request and
  :data:`MAX_SENDS_PER_CHUNK` per data request.
* After :data:`BACKOFF_AFTER` silent timeouts in a row (a poll in which several requests
  expire counts once) the timeout doubles per further one, up to :data:`MAX_ACK_TIMEOUT_S`;
  any answer resets it: a host that pauses for a few hundred ms is not taken for a dead link,
  a lossy but live link keeps its short timeout.
* Data request sizes adapt to loss (:class:`ChunkSizer`): with independent byte loss ``p`` a
  frame of ``n`` bytes survives with ``(1 - p)**n``, so 239-byte chunks almost never pass at
  1 %; the size maximising ``d / (d + 27) * (1 - p)**(d + 54)`` is used (27 bytes of framing
  each way). On a clean link it stays at 239.
* Every reply must come from the target and be addressed to us; once a session is open,
  echo its id.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link.codec import FC_COMPID, FC_SYSID, GCS_COMPID, GCS_SYSID
from groundstation.link.events import MessageEvent
from groundstation.link.messages import FileTransferProtocol, Message
from groundstation.link.service import Outgoing, Service, due
from protocols.ftp import HEADER, MAX_DATA, FtpOpcode, FtpPayload

T = TypeVar("T")

ACK_TIMEOUT_S = 0.05
RETRIES = 6
MAX_ACK_TIMEOUT_S = 1.0
BACKOFF_AFTER = 3
MAX_SENDS_PER_CHUNK = 64  # fast retransmits included: beyond this the link is unusable
MAX_CONTROL_SENDS = 16
FRAMING = 10 + 3 + HEADER.size + 2  # MAVLink 2 header, FTP target bytes, FTP header, CRC
CHUNK_SIZES = (16, 24, 32, 40, 48, 64, 80, 96, 128, 160, 200, MAX_DATA)
ProgressFn = Callable[[int, int], None]


class FtpRefused(CommandRefused):
    """The flight computer's FTP server answered NAK (or a transfer did not check)."""


def refused(what: str, reply: FtpPayload) -> FtpRefused:
    return FtpRefused(f"flight computer refused {what}: {reply.nak_text()}")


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


@dataclass(slots=True)
class InFlight:
    chunk: int  # index into the chunks, -1 for a control request
    payload: FtpPayload
    tx_no: int
    timeout_at: float
    sent_at: float  # when it was handed to the wire
    reply: int  # bytes of data its reply carries (for the downlink's time)


class FtpClient(Service[T]):
    """Base of the FTP services: one control request at a time, a window of data requests.

    Subclasses say what a data request carries (:meth:`_chunk_payload`), what its reply
    means (:meth:`_chunk_acked`), which chunk comes next (:meth:`_next_chunk`) and what a
    control reply does (:meth:`_on_control`).
    """

    def __init__(
        self,
        *,
        baud: int | None = None,
        window: int = 6,
        chunk_size: int = MAX_DATA,
        adaptive: bool = True,
        ack_timeout_s: float = ACK_TIMEOUT_S,
        crc_timeout_s: float = 0.5,
        retries: int = RETRIES,
        signed: bool = False,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        me: tuple[int, int] = (GCS_SYSID, GCS_COMPID),
        session: int = 0,
        seq: int = 0,
    ) -> None:
        self.baud = baud
        self.window = max(1, window)
        self._cwnd = self.window  # requests allowed in flight now (a download's restart: 1)
        self.sizer = ChunkSizer(chunk_size, adaptive)
        self.ack_timeout = ack_timeout_s
        self.crc_timeout = crc_timeout_s
        self.retries = retries
        self.signed = signed
        self.target = target
        self.me = me
        self.session = session & 0xFF
        self.done = False
        self.deadline = None
        self.chunks: list[Chunk] = []
        self.frames_sent = 0
        self.retransmissions = 0
        self.timeouts = 0
        self._session_open = False
        self._windowing = False  # in the phase of data requests
        self._seq = seq & 0xFFFF
        self._tx_no = 0
        self._inflight: dict[int, InFlight] = {}  # data requests by seq
        self._sent: dict[int, InFlight] = {}  # every data request sent, by seq
        self._pending: list[int] = []  # chunks to (re)send before new ones
        self._control: InFlight | None = None
        self._control_tries = 0  # timeouts of the control request with nothing heard
        self._control_sends = 0
        self._heard_at = -math.inf  # when a message from the flight computer last arrived
        self._wire_free = 0.0  # when the uplink has sent everything handed to it
        self._down_free = 0.0  # when the downlink has brought every reply expected so far
        self._silent = 0  # consecutive timeouts without any answer (backoff exponent)
        self._t0 = 0.0
        self._error: Exception | None = None
        self._result: T | None = None

    # ---- framing and pacing --------------------------------------------------------

    def _frame(self, payload: FtpPayload) -> FileTransferProtocol:
        return FileTransferProtocol(0, self.target[0], self.target[1], payload.encode())

    def _wire_time(self, data_len: int) -> float:
        if self.baud is None:
            return 0.0
        return (FRAMING + data_len + (13 if self.signed else 0)) * 10.0 / self.baud

    def _data_time(self, data_len: int) -> float:
        """The wire time of ``data_len`` bytes of a reply's data (beyond a bare ACK's)."""
        return 0.0 if self.baud is None else data_len * 10.0 / self.baud

    def _ready_at(self) -> float:
        """When the next frame may be handed over (one full frame queued ahead at most)."""
        return self._wire_free - self._wire_time(MAX_DATA)

    def _new_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def _transmit(self, payload: FtpPayload, now: float, chunk: int, reply_data: int) -> Message:
        """Hand one request to the wire; its reply (``reply_data`` bytes of data) is due
        once the frame is out and the replies expected before it have come back."""
        start = max(now, self._wire_free)
        self._wire_free = start + self._wire_time(len(payload.data))
        self._down_free = max(self._wire_free, self._down_free) + self._wire_time(reply_data)
        self._tx_no += 1
        timeout = (
            self.crc_timeout if payload.opcode == FtpOpcode.CALC_FILE_CRC32 else self.ack_timeout
        )
        doublings = min(max(self._silent - BACKOFF_AFTER + 1, 0), 8)
        timeout = min(timeout * (1 << doublings), max(timeout, MAX_ACK_TIMEOUT_S))
        flight = InFlight(chunk, payload, self._tx_no, self._down_free + timeout, now, reply_data)
        if chunk >= 0:
            self._inflight[payload.seq] = self._sent[payload.seq] = flight
        else:
            self._control = flight
        self.frames_sent += 1
        return self._frame(payload)

    def _send_unanswered(self, payload: FtpPayload, now: float) -> Message:
        """Hand a request whose answer is not one reply (a burst) to the wire."""
        self._wire_free = max(now, self._wire_free) + self._wire_time(len(payload.data))
        self.frames_sent += 1
        return self._frame(payload)

    def _update_deadline(self, now: float) -> None:
        times = [f.timeout_at for f in self._inflight.values()]
        if self._control is not None:
            times.append(self._control.timeout_at)
        if self._has_data_work():
            times.append(max(now, self._ready_at()))
        extra = self._extra_deadline()
        if extra is not None:
            times.append(extra)
        self.deadline = min(times) if times else None

    def _extra_deadline(self) -> float | None:
        """Another time a subclass must be polled at (a burst's stall timer)."""
        return None

    # ---- control requests ----------------------------------------------------------

    def _control_request(
        self, op: FtpOpcode, now: float, data: bytes = b"", *, offset: int = 0, reply: int = 0
    ) -> Outgoing:
        self._control_tries = self._control_sends = 0
        payload = FtpPayload(self._new_seq(), self.session, op, len(data), offset=offset, data=data)
        out = [self._transmit(payload, now, -1, reply)]
        self._update_deadline(now)
        return out

    def _opened(self, reply: FtpPayload) -> None:
        """An open was ACKed: the session is the one the server names (ArduPilot echoes
        ours, PX4 allocates 0), and only its replies count from now on."""
        self.session = reply.session
        self._session_open = True

    def _finish(self, result: T) -> Outgoing:
        self._result = result
        self.done = True
        self.deadline = None
        return []

    def _fail(self, error: Exception) -> Outgoing:
        self._error = error
        self.done = True
        self.deadline = None
        if self._session_open:
            # best effort: free the server's only session; no answer is awaited
            self._session_open = False
            return [
                self._frame(FtpPayload(self._new_seq(), self.session, FtpOpcode.TERMINATE_SESSION))
            ]
        return []

    # ---- Service -------------------------------------------------------------------

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        msg = event.message
        if (event.sysid, event.compid) == self.target:
            self._heard_at = now  # any message: the flight computer and the link are alive
        if self.done or not isinstance(msg, FileTransferProtocol):
            return []
        if (event.sysid, event.compid) != self.target or msg.target_system not in (0, self.me[0]):
            return []
        reply = FtpPayload.decode(msg.payload)
        if reply.opcode not in (FtpOpcode.ACK, FtpOpcode.NAK):
            return []
        if self._session_open and reply.session != self.session:
            return []  # another session's (a stale one's) reply
        self._silent = 0  # the flight computer answers: back to the service's ACK timeout
        req_seq = (reply.seq - 1) & 0xFFFF
        ctl = self._control
        if ctl is not None and (ctl.payload.seq, ctl.payload.opcode) == (req_seq, reply.req_opcode):
            self._control = None
            return self._on_control(FtpOpcode(ctl.payload.opcode), reply, now)
        # the reply to the latest send of a data request, or to an earlier one (it was late)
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

    def _downlink_took(self, data_len: int) -> None:
        """A frame that answers nothing of ours (a burst's packet) held the downlink: the
        replies still to come are later by its wire time."""
        dt = self._wire_time(data_len)
        self._down_free = max(self._down_free, self._heard_at) + dt
        for f in self._inflight.values():
            f.timeout_at += dt
        if self._control is not None:
            self._control.timeout_at += dt

    @abstractmethod
    def _on_control(self, op: FtpOpcode, reply: FtpPayload, now: float) -> Outgoing: ...

    def poll(self, now: float) -> Outgoing:
        if self.done:
            return []
        out: list[Message] = []
        silent_before = self._silent
        ctl = self._control
        if ctl is not None and due(now, ctl.timeout_at):
            self._control_sends += 1
            if self._heard_at < ctl.sent_at:  # silence since the send
                self._control_tries += 1
                self._silent = silent_before + 1
            self.timeouts += 1
            name = FtpOpcode(ctl.payload.opcode).name
            if self._control_tries > self.retries:
                return self._fail(
                    LinkTimeout(
                        f"no FTP answer to {name} after {self.retries} "
                        f"retries: is the flight computer running and the link up?"
                    )
                )
            if self._control_sends >= MAX_CONTROL_SENDS:
                return self._fail(
                    LinkTimeout(
                        f"no FTP answer to {name} in {MAX_CONTROL_SENDS} sends while the flight "
                        "computer was heard: its FTP service does not answer, or the link "
                        "loses nearly every frame"
                    )
                )
            self.retransmissions += 1
            out.append(self._transmit(ctl.payload, now, -1, ctl.reply))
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
        out.extend(self._poll_more(now))
        return out

    def _poll_more(self, now: float) -> Outgoing:
        """Subclass work at a poll (new data requests by default)."""
        return self._pump(now)

    def result(self) -> T:
        if self._error is not None:
            raise self._error
        if self._result is None:
            raise RuntimeError(f"{type(self).__name__} not finished")
        return self._result

    # ---- the window of data requests -----------------------------------------------

    def _chunk_payload(self, chunk: Chunk) -> FtpPayload:
        raise NotImplementedError

    def _chunk_acked(self, chunk: Chunk, reply: FtpPayload) -> Chunk | None:
        """A data request's ACK; returns the rest of the chunk still to move (a short read)."""
        raise NotImplementedError

    def _chunk_refused(self, chunk: Chunk, reply: FtpPayload, now: float) -> Outgoing:
        raise NotImplementedError

    def _next_chunk(self) -> Chunk | None:
        """A new chunk to send, or None when there is no more."""
        return None

    def _has_more(self) -> bool:
        return False

    def _window_done(self, now: float) -> Outgoing:
        """Every chunk moved: the next phase."""
        return []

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
            new = self._next_chunk()
            if new is None:
                break
            self.chunks.append(new)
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
