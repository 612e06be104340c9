"""MAVLink FTP upload as a sans-I/O state machine (https://mavlink.io/en/services/ftp.html).

Sequence: CreateFile (after ResetSessions if the server has no free session, after
RemoveFile if it says the file exists), WriteFile pipelined with a window,
TerminateSession, CalcFileCRC32 compared with the local bytes. Activation of the uploaded
reference is a separate command (:meth:`groundstation.link.client.FlightComputer.upload_reference`).

Timing follows the FTP service: a request is re-sent when no ACK came 50 ms after it left
the wire, at most 6 times in a row. "Left the wire" matters at 115200 baud, where a full
FTP frame takes 23 ms: given the link's baud the client paces its frames to the wire rate
(keeping one frame queued ahead so the UART never idles) and starts each ACK timer when its
frame has been transmitted, so pipelining does not trip the timers. Control requests are
re-sent with the same sequence number (the server answers a repeated sequence number
with its previous reply); a WriteFile is re-sent with a fresh one (writes at an offset are
idempotent, and several may be in flight). A frame whose ACK has not come while the ACK of
a later frame has is re-sent at once (fast retransmit: a serial link does not reorder).

On a link that loses bytes independently, a frame of ``n`` bytes arrives with probability
``(1 - p)**n``: full 239-byte chunks almost never make it at 1 % byte loss. The client
therefore estimates the per-byte loss from its exchanges and sizes new chunks to maximise
the expected goodput ``d / (d + 27) * (1 - p)**(d + 54)`` (27 bytes of framing per request,
27 per ACK). On a clean link chunks stay at 239 bytes.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link.codec import FC_COMPID, FC_SYSID, GCS_COMPID, GCS_SYSID
from groundstation.link.events import MessageEvent
from groundstation.link.messages import FileTransferProtocol, Message
from groundstation.link.service import Outgoing, Service, due
from protocols.ftp import HEADER, MAX_DATA, FtpError, FtpOpcode, FtpPayload, file_crc32

ACK_TIMEOUT_S = 0.05
RETRIES = 6
#: After :data:`BACKOFF_AFTER` timeouts in a row with nothing heard from the flight
#: computer since the send (a poll in which several in-flight frames expire counts once) the
#: ACK timeout doubles per further one, up to this (TCP-style backoff); any FTP answer
#: resets it. A busy host (the emulator, a loaded bench PC) that pauses for a few hundred ms
#: is not taken for a dead link, a lossy but live link keeps its short timeout (with 1 %
#: byte loss, backing off from the first timeout cut the upload's goodput from 0.21 to 0.12
#: of the line rate), and a dead link is declared after 1.65 s.
MAX_ACK_TIMEOUT_S = 1.0
BACKOFF_AFTER = 3
MAX_SENDS_PER_CHUNK = 64  # fast retransmits included: beyond this the link is unusable
#: A request whose timeout passes while other messages from the flight computer did arrive
#: (telemetry, heartbeats) was lost on a live link: it does not count towards the retry
#: limit (silence), only towards a cap on its sends: this one for a control request
#: (create, CRC, terminate), MAX_SENDS_PER_CHUNK for a write.
MAX_CONTROL_SENDS = 16
FRAMING = 10 + 3 + HEADER.size + 2  # MAVLink 2 header, FTP target bytes, FTP header, CRC
CHUNK_SIZES = (16, 24, 32, 40, 48, 64, 80, 96, 128, 160, 200, MAX_DATA)


class FtpRefused(CommandRefused):
    """The flight computer's FTP server answered NAK."""


def _refused(what: str, reply: FtpPayload) -> FtpRefused:
    return FtpRefused(f"flight computer refused {what}: {reply.nak_text()}")


@dataclass(frozen=True, slots=True)
class UploadResult:
    path: str
    size: int
    crc32: int
    elapsed_s: float
    frames_sent: int
    retransmissions: int
    timeouts: int
    final_chunk_size: int


class ChunkSizer:
    """Per-byte loss estimate from exchange outcomes, and the chunk size it suggests."""

    def __init__(self, size: int, adaptive: bool, min_outcomes: int = 6) -> None:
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
                (d for d in CHUNK_SIZES if d <= MAX_DATA),
                key=lambda d: d / (d + FRAMING) * (1.0 - p) ** (d + 2 * FRAMING),
            )


@dataclass(slots=True)
class _Chunk:
    offset: int
    length: int
    acked: bool = False
    sends: int = 0
    timeouts: int = 0


@dataclass(slots=True)
class _InFlight:
    chunk: int  # index into the chunks, -1 for a control request
    payload: FtpPayload
    tx_no: int
    timeout_at: float
    sent_at: float  # when it was handed to the wire


class FtpUpload(Service[UploadResult]):
    """Upload ``data`` to ``path`` and check CalcFileCRC32 against it."""

    def __init__(
        self,
        data: bytes,
        path: str,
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
        on_progress: Callable[[int, int], None] | None = None,
    ) -> None:
        if not 1 <= chunk_size <= MAX_DATA:
            raise ValueError(f"chunk size must be 1..{MAX_DATA}, got {chunk_size}")
        self.data = bytes(data)
        self.path = path
        self.baud = baud
        self.window = max(1, window)
        self.ack_timeout = ack_timeout_s
        self.crc_timeout = crc_timeout_s
        self.retries = retries
        self.signed = signed
        self.target = target
        self.me = me
        self.on_progress = on_progress
        self.sizer = ChunkSizer(chunk_size, adaptive)
        self.chunks: list[_Chunk] = []
        self.phase = "create"
        self.session = 0
        self.done = False
        self.deadline = None
        self._session_open = False
        self._seq = 0
        self._tx_no = 0
        self._inflight: dict[int, _InFlight] = {}  # by request seq
        self._control: _InFlight | None = None
        self._control_tries = 0  # timeouts of the control request with nothing heard
        self._control_sends = 0
        self._heard_at = -math.inf  # when a message from the flight computer last arrived
        self._next_offset = 0
        self._pending: list[int] = []  # chunks to (re)send before new data
        self._wire_free = 0.0
        self._t0 = 0.0
        self._acked_bytes = 0
        self._error: Exception | None = None
        self._result: UploadResult | None = None
        self.frames_sent = 0
        self.retransmissions = 0
        self.timeouts = 0
        self._silent = 0  # consecutive timeouts without any answer (backoff exponent)

    # ---- framing and pacing --------------------------------------------------------

    def _frame(self, payload: FtpPayload) -> FileTransferProtocol:
        return FileTransferProtocol(0, self.target[0], self.target[1], payload.encode())

    def _wire_time(self, data_len: int) -> float:
        if self.baud is None:
            return 0.0
        return (FRAMING + data_len + (13 if self.signed else 0)) * 10.0 / self.baud

    def _transmit(self, payload: FtpPayload, now: float, chunk: int) -> Message:
        start = max(now, self._wire_free)
        self._wire_free = start + self._wire_time(len(payload.data))
        self._tx_no += 1
        timeout = (
            self.crc_timeout if payload.opcode == FtpOpcode.CALC_FILE_CRC32 else self.ack_timeout
        )
        doublings = min(max(self._silent - BACKOFF_AFTER + 1, 0), 8)
        timeout = min(timeout * (1 << doublings), max(timeout, MAX_ACK_TIMEOUT_S))
        flight = _InFlight(chunk, payload, self._tx_no, self._wire_free + timeout, now)
        if chunk >= 0:
            self._inflight[payload.seq] = flight
        else:
            self._control = flight
        self.frames_sent += 1
        return self._frame(payload)

    def _ready_at(self) -> float:
        """When the next frame may be handed over (one full frame queued ahead at most)."""
        return self._wire_free - self._wire_time(MAX_DATA)

    def _new_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def _has_write_work(self) -> bool:
        more = bool(self._pending) or self._next_offset < len(self.data)
        return more and len(self._inflight) < self.window

    def _update_deadline(self, now: float) -> None:
        times = [f.timeout_at for f in self._inflight.values()]
        if self._control is not None:
            times.append(self._control.timeout_at)
        if self.phase == "write" and self._has_write_work():
            times.append(max(now, self._ready_at()))
        self.deadline = min(times) if times else None

    def _control_request(self, op: FtpOpcode, now: float, data: bytes = b"") -> Outgoing:
        self._control_tries = self._control_sends = 0
        payload = FtpPayload(self._new_seq(), self.session, op, len(data), data=data)
        out = [self._transmit(payload, now, -1)]
        self._update_deadline(now)
        return out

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

    def start(self, now: float) -> Outgoing:
        self._t0 = now
        self._wire_free = now
        return self._control_request(FtpOpcode.CREATE_FILE, now, self.path.encode())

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
        self._silent = 0  # the flight computer answers: back to the service's ACK timeout
        req_seq = (reply.seq - 1) & 0xFFFF
        if self._control is not None and self._control.payload.seq == req_seq:
            return self._on_control_reply(reply, now)
        flight = self._inflight.get(req_seq)
        if flight is None or reply.req_opcode != FtpOpcode.WRITE_FILE:
            return []  # late or duplicate reply
        del self._inflight[req_seq]
        return self._on_write_reply(flight, reply, now)

    def _on_control_reply(self, reply: FtpPayload, now: float) -> Outgoing:
        assert self._control is not None
        op = FtpOpcode(self._control.payload.opcode)
        if reply.req_opcode != op:
            return []
        self._control = None
        nak = reply.opcode == FtpOpcode.NAK
        code = reply.data[0] if (nak and reply.data) else 0
        path = self.path.encode()
        if op is FtpOpcode.CREATE_FILE:
            if nak and code == FtpError.NO_SESSIONS_AVAILABLE and self.phase == "create":
                self.phase = "reset"  # a session left open by an interrupted upload
                return self._control_request(FtpOpcode.RESET_SESSIONS, now)
            if nak and code == FtpError.FILE_EXISTS and self.phase in ("create", "reset"):
                self.phase = "remove"
                return self._control_request(FtpOpcode.REMOVE_FILE, now, path)
            if nak:
                return self._fail(_refused(f"CreateFile {self.path}", reply))
            self.session = reply.session
            self._session_open = True
            self.phase = "write"
            return self._pump(now)
        if op is FtpOpcode.RESET_SESSIONS:
            return self._control_request(FtpOpcode.CREATE_FILE, now, path)
        if op is FtpOpcode.REMOVE_FILE:
            if nak and code != FtpError.FILE_NOT_FOUND:
                return self._fail(_refused(f"RemoveFile {self.path}", reply))
            self.phase = "create_again"
            return self._control_request(FtpOpcode.CREATE_FILE, now, path)
        if op is FtpOpcode.TERMINATE_SESSION:
            # a NAK means the session was already closed (the first ACK was lost)
            self._session_open = False
            self.phase = "crc"
            return self._control_request(FtpOpcode.CALC_FILE_CRC32, now, path)
        if op is FtpOpcode.CALC_FILE_CRC32:
            return self._on_crc(reply, nak, now)
        return []

    def _on_crc(self, reply: FtpPayload, nak: bool, now: float) -> Outgoing:
        if nak:
            return self._fail(_refused("CalcFileCRC32", reply))
        (remote,) = struct.unpack_from("<I", reply.data.ljust(4, b"\0"))
        local = file_crc32(self.data)
        if remote != local:
            return self._fail(
                FtpRefused(
                    f"uploaded {self.path} has CRC32 0x{remote:08x} on the flight computer, "
                    f"0x{local:08x} locally: the upload was corrupted, try again"
                )
            )
        self.phase = "done"
        self.done = True
        self.deadline = None
        self._result = UploadResult(
            self.path,
            len(self.data),
            remote,
            now - self._t0,
            self.frames_sent,
            self.retransmissions,
            self.timeouts,
            self.sizer.size,
        )
        return []

    def _on_write_reply(self, flight: _InFlight, reply: FtpPayload, now: float) -> Outgoing:
        chunk = self.chunks[flight.chunk]
        if reply.opcode == FtpOpcode.NAK:
            return self._fail(_refused(f"WriteFile at offset {chunk.offset}", reply))
        self.sizer.outcome(True, chunk.length)
        for seq in [s for s, f in self._inflight.items() if f.chunk == flight.chunk]:
            del self._inflight[seq]  # other copies of this chunk
        for c in self.chunks:
            c.timeouts = 0  # the link is alive: the retry limit counts silence only
        if not chunk.acked:
            chunk.acked = True
            self._acked_bytes += chunk.length
            if self.on_progress is not None:
                self.on_progress(self._acked_bytes, len(self.data))
        out: list[Message] = []
        # frames sent before this one and still unanswered were lost (or their ACK was)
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
                    f"WriteFile at offset {chunk.offset} sent {chunk.sends} times without an "
                    f"ACK: the link is losing too much, check the cable or radio"
                )
            )
        self.retransmissions += 1
        if chunk.length > self.sizer.size:
            # the link is lossier than this chunk's size allows: split, send the head now
            rest = _Chunk(chunk.offset + self.sizer.size, chunk.length - self.sizer.size)
            chunk.length = self.sizer.size
            self.chunks.append(rest)
            self._pending.append(len(self.chunks) - 1)
        return self._send_chunk(index, now)

    def _send_chunk(self, index: int, now: float) -> Outgoing:
        chunk = self.chunks[index]
        chunk.sends += 1
        data = self.data[chunk.offset : chunk.offset + chunk.length]
        payload = FtpPayload(
            self._new_seq(),
            self.session,
            FtpOpcode.WRITE_FILE,
            len(data),
            offset=chunk.offset,
            data=data,
        )
        return [self._transmit(payload, now, index)]

    def _pump(self, now: float) -> Outgoing:
        out: list[Message] = []
        while self._has_write_work() and due(now, self._ready_at()):
            if self._pending:
                out.extend(self._send_chunk(self._pending.pop(0), now))
                continue
            length = min(self.sizer.size, len(self.data) - self._next_offset)
            self.chunks.append(_Chunk(self._next_offset, length))
            self._next_offset += length
            out.extend(self._send_chunk(len(self.chunks) - 1, now))
        if (
            self.phase == "write"
            and not self._pending
            and self._next_offset >= len(self.data)
            and not self._inflight
            and all(c.acked for c in self.chunks)
        ):
            self.phase = "terminate"
            out.extend(self._control_request(FtpOpcode.TERMINATE_SESSION, now))
            return out
        self._update_deadline(now)
        return out

    def poll(self, now: float) -> Outgoing:
        if self.done:
            return []
        out: list[Message] = []
        ctl = self._control
        silent_before = self._silent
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
            out.append(self._transmit(ctl.payload, now, -1))
        for seq, f in sorted(self._inflight.items(), key=lambda kv: kv[1].tx_no):
            if not due(now, f.timeout_at):
                continue
            del self._inflight[seq]
            chunk = self.chunks[f.chunk]
            if self._heard_at < f.sent_at:  # silence since the send (else: lost, live link)
                chunk.timeouts += 1
                self._silent = silent_before + 1  # once per poll, however many frames expire
            self.timeouts += 1
            self.sizer.outcome(False, chunk.length)
            if chunk.timeouts > self.retries:
                return [
                    *out,
                    *self._fail(
                        LinkTimeout(
                            f"no FTP ACK for WriteFile at offset {chunk.offset} after "
                            f"{self.retries} retries: the link went silent"
                        )
                    ),
                ]
            out.extend(self._resend(f.chunk, now))
            if self.done:
                return out
        if self.phase == "write":
            out.extend(self._pump(now))
        else:
            self._update_deadline(now)
        return out

    def result(self) -> UploadResult:
        if self._error is not None:
            raise self._error
        if self._result is None:
            raise RuntimeError("upload not finished")
        return self._result

    @property
    def acked_bytes(self) -> int:
        return self._acked_bytes
