"""What every FTP client service shares: framing, pacing to the wire, control requests, with
the MAVLink FTP service's timing (the window of data requests: :mod:`.window`).

* A request is re-sent when its reply has not come 50 ms after the reply could have arrived
  (``ack_timeout_s``): the client knows the baud, paces its frames at the line rate (one
  frame queued ahead) and starts each timer when its frame has left the wire and the replies
  queued before its own (a read's data, 21 ms at 115200 baud for 239 bytes) have come back,
  so a window of requests does not time out by construction.
* Control requests (open, CRC, terminate, list, remove, ...) are re-sent with the same
  sequence number: the server answers a repeated one with its previous reply. Data
  requests (WriteFile, ReadFile) are idempotent and re-sent with a fresh one.
* The retry limit counts silence: a request fails the service (``LinkTimeout``) after
  ``retries`` timeouts with nothing at all heard from the flight computer since it was sent.
  A timeout while other messages did arrive (a reply to another request, telemetry, a
  heartbeat) means the request or its reply was lost on a live link: it is re-sent without
  counting, up to :data:`MAX_CONTROL_SENDS` sends per control request (and
  ``window.MAX_SENDS_PER_CHUNK`` per data request).
* After :data:`BACKOFF_AFTER` silent timeouts in a row (a poll in which several requests
  expire counts once) the timeout doubles per further one, up to :data:`MAX_ACK_TIMEOUT_S`;
  any answer resets it: a host that pauses for a few hundred ms is not taken for a dead link,
  a lossy but live link keeps its short timeout.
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
from protocols.ftp import HEADER, FtpOpcode, FtpPayload

T = TypeVar("T")

ACK_TIMEOUT_S = 0.05
RETRIES = 6
MAX_ACK_TIMEOUT_S = 1.0
BACKOFF_AFTER = 3
MAX_CONTROL_SENDS = 16
FRAMING = 10 + 3 + HEADER.size + 2  # MAVLink 2 header, FTP target bytes, FTP header, CRC
ProgressFn = Callable[[int, int], None]


class FtpRefused(CommandRefused):
    """The flight computer's FTP server answered NAK (or a transfer did not check)."""


def refused(what: str, reply: FtpPayload) -> FtpRefused:
    return FtpRefused(f"flight computer refused {what}: {reply.nak_text()}")


@dataclass(slots=True)
class InFlight:
    chunk: int  # index into the chunks, -1 for a control request
    payload: FtpPayload
    tx_no: int
    timeout_at: float
    sent_at: float  # when it was handed to the wire
    reply: int  # bytes of data its reply carries (for the downlink's time)


class FtpClient(Service[T]):
    """Base of the FTP services: framing, pacing, one control request at a time.

    Subclasses say what a control reply does (:meth:`_on_control`); the services with data
    requests derive from :class:`~groundstation.link.ftp.window.FtpWindowClient`.
    """

    def __init__(
        self,
        *,
        baud: int | None = None,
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
        self.ack_timeout = ack_timeout_s
        self.crc_timeout = crc_timeout_s
        self.retries = retries
        self.signed = signed
        self.target = target
        self.me = me
        self.session = session & 0xFF
        self.done = False
        self.deadline = None
        self.frames_sent = 0
        self.retransmissions = 0
        self.timeouts = 0
        self._session_open = False
        self._seq = seq & 0xFFFF
        self._tx_no = 0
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
        self._record(flight)
        self.frames_sent += 1
        return self._frame(payload)

    def _send_unanswered(self, payload: FtpPayload, now: float) -> Message:
        """Hand a request whose answer is not one reply (a burst) to the wire."""
        self._wire_free = max(now, self._wire_free) + self._wire_time(len(payload.data))
        self.frames_sent += 1
        return self._frame(payload)

    def _record(self, flight: InFlight) -> None:
        """Keep a request's timer: the control request's (data requests: :mod:`.window`)."""
        self._control = flight

    def _update_deadline(self, now: float) -> None:
        times = self._deadlines(now)
        self.deadline = min(times) if times else None

    def _deadlines(self, now: float) -> list[float]:
        """When :meth:`poll` must be called next (subclasses add theirs)."""
        return [] if self._control is None else [self._control.timeout_at]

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
        return self._on_reply(reply, now)

    def _on_reply(self, reply: FtpPayload, now: float) -> Outgoing:
        """A reply that does not answer the control request (late, or a data reply)."""
        return []

    def _downlink_took(self, data_len: int) -> None:
        """A frame that answers nothing of ours (a burst's packet, a duplicate) held the
        downlink: the replies still to come are later by its wire time."""
        dt = self._wire_time(data_len)
        self._down_free = max(self._down_free, self._heard_at) + dt
        for f in self._timers():
            f.timeout_at += dt

    def _timers(self) -> list[InFlight]:
        return [] if self._control is None else [self._control]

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
        out.extend(self._poll_more(now, silent_before))
        return out

    def _poll_more(self, now: float, silent_before: int) -> Outgoing:
        """Subclass work at a poll (``silent_before``: the silent timeouts before it)."""
        self._update_deadline(now)
        return []

    def result(self) -> T:
        if self._error is not None:
            raise self._error
        if self._result is None:
            raise RuntimeError(f"{type(self).__name__} not finished")
        return self._result
