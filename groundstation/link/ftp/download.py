"""FTP download by BurstReadFile, sans-I/O.

OpenFileRO (the ACK gives the size), BurstReadFile from offset 0: the server streams the
file in packets of up to 239 bytes, each placed at its offset. A burst ends with a packet
marked ``burst_complete`` (short at the end of the file; full when the server ends a burst
before it, as PX4 does every 35,000 bytes and ``b2fc`` every 64 packets: then the next
burst is asked for where it stopped), or with a NAK EOF after a full last packet. What the
bursts did not bring (lost packets; everything after a stall: no packet for
``stall_timeout_s``) is read by ReadFile requests in a window, each timed and retried on its
own (:mod:`groundstation.link.ftp.window`): a window of reads keeps the downlink as busy as a
burst, while a second stream asked for behind a first one still coming (an ArduPilot server
finishes each burst) would send the file twice. After a stall one read is in flight until
one is answered. A server without bursts (``UnknownCommand``) is read by ReadFile alone.
Then TerminateSession, and CalcFileCRC32 compared with the bytes received.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from groundstation.link.ftp.base import FtpRefused, ProgressFn, refused
from groundstation.link.ftp.window import Chunk, FtpWindowClient
from groundstation.link.service import Outgoing, due
from protocols.ftp import MAX_DATA, FtpError, FtpOpcode, FtpPayload, file_crc32

#: Largest file a download accepts (the server announces the size; memory is taken for it).
MAX_DOWNLOAD_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True, slots=True)
class DownloadResult:
    path: str
    data: bytes
    crc32: int
    elapsed_s: float
    frames_sent: int
    retransmissions: int
    timeouts: int
    bursts: int  # BurstReadFile requests
    packets: int  # burst packets received


class FtpDownload(FtpWindowClient[DownloadResult]):
    """Download ``path``; the transfer is checked by CalcFileCRC32."""

    def __init__(
        self,
        path: str,
        *,
        on_progress: ProgressFn | None = None,
        stall_timeout_s: float = 0.25,
        max_size: int = MAX_DOWNLOAD_BYTES,
        **kw: Any,
    ) -> None:
        super().__init__(**kw)
        self.path = path
        self.on_progress = on_progress
        self.stall_timeout = stall_timeout_s
        self.max_size = max_size
        self.phase = "open"
        self.size = 0
        self.bursts = 0
        self.packets = 0
        self._buf = bytearray()
        self._have = bytearray()  # 1 per byte received
        self._received = 0
        self._burst_seq: int | None = None  # of the burst request in progress
        self._burst_due = 0.0  # the stream has stalled if no packet came by then
        self._burst_sent_at = 0.0
        self._burst_mark = 0  # bytes received when the burst was asked for
        self._gaps: list[tuple[int, int]] = []  # holes left for ReadFile
        self._read_mark = 0  # bytes received when the reads of the holes began
        self._can_burst = True  # False once the server said it has no BurstReadFile

    def start(self, now: float) -> Outgoing:
        self._t0 = now
        self._wire_free = self._down_free = now
        return self._control_request(FtpOpcode.OPEN_FILE_RO, now, self.path.encode(), reply=4)

    # ---- control replies -----------------------------------------------------------

    def _on_control(self, op: FtpOpcode, reply: FtpPayload, now: float) -> Outgoing:
        nak = reply.opcode == FtpOpcode.NAK
        if op is FtpOpcode.OPEN_FILE_RO:
            if nak:
                return self._fail(refused(f"OpenFileRO {self.path}", reply))
            self._opened(reply)
            self.size = int.from_bytes(reply.data[:4].ljust(4, b"\0"), "little")
            if self.size > self.max_size:
                return self._fail(
                    FtpRefused(
                        f"{self.path} is {self.size} bytes on the flight computer, more than "
                        f"the {self.max_size} a download takes"
                    )
                )
            self._buf, self._have = bytearray(self.size), bytearray(self.size)
            return self._next_step(now)
        if op is FtpOpcode.TERMINATE_SESSION:
            self._session_open = False  # a NAK: already closed (the first ACK was lost)
            self.phase = "crc"
            path = self.path.encode()
            return self._control_request(FtpOpcode.CALC_FILE_CRC32, now, path, reply=4)
        if op is FtpOpcode.CALC_FILE_CRC32:
            if nak:
                return self._fail(refused("CalcFileCRC32", reply))
            remote = int.from_bytes(reply.data[:4].ljust(4, b"\0"), "little")
            data = bytes(self._buf)
            if remote != file_crc32(data):
                return self._fail(
                    FtpRefused(
                        f"{self.path} has CRC32 0x{remote:08x} on the flight computer, "
                        f"0x{file_crc32(data):08x} as received: it changed during the "
                        "download, try again"
                    )
                )
            self.phase = "done"
            elapsed = now - self._t0
            counts = (self.frames_sent, self.retransmissions, self.timeouts)
            return self._finish(
                DownloadResult(self.path, data, remote, elapsed, *counts, self.bursts, self.packets)
            )
        return []

    # ---- what is missing, and how to get it -----------------------------------------

    def _missing(self) -> list[tuple[int, int]]:
        out, pos, have = [], 0, self._have
        while (start := have.find(0, pos)) >= 0:
            end = have.find(1, start)
            end = self.size if end < 0 else end
            out.append((start, end - start))
            pos = end
        return out

    def _store(self, offset: int, data: bytes) -> None:
        data = data[: max(0, self.size - offset)]
        if not data:
            return
        end = offset + len(data)
        self._received += len(data) - self._have.count(1, offset, end)
        self._buf[offset:end] = data
        self._have[offset:end] = b"\1" * len(data)
        if self.on_progress is not None:
            self.on_progress(self._received, self.size)

    def _next_step(self, now: float, *, stalled: bool = False) -> Outgoing:
        """A burst after the open, and after a burst that ended (not stalled) while the
        file's tail is missing; reads of whatever else is missing; then terminate."""
        missing = self._missing()
        if not missing:
            self.phase = "terminate"
            return self._control_request(FtpOpcode.TERMINATE_SESSION, now)
        start, length = missing[-1]
        tail = start + length == self.size
        if tail and self._can_burst and not stalled and self.phase in ("open", "burst"):
            return self._burst(start, now)
        if self.phase == "read" and self._received == self._read_mark:
            return self._fail(
                FtpRefused(
                    f"the flight computer answers reads of {self.path} without data below the "
                    f"{self.size} bytes it announced: it changed during the download"
                )
            )
        self.phase = "read"
        self._read_mark = self._received
        self._gaps = missing
        self._windowing = True
        return self._pump(now)

    def _burst(self, offset: int, now: float) -> Outgoing:
        self.phase = "burst"
        self.bursts += 1
        seq = self._new_seq()
        size = self.sizer.size
        req = FtpPayload(seq, self.session, FtpOpcode.BURST_READ_FILE, size, offset=offset)
        self._burst_seq = seq
        self._burst_sent_at = now
        self._burst_mark = self._received
        msg = self._send_unanswered(req, now)
        self._burst_due = self._wire_free + self._data_time(size) + self.stall_timeout
        self._update_deadline(now)
        return [msg]

    def _deadlines(self, now: float) -> list[float]:
        times = super()._deadlines(now)
        return times if self._burst_seq is None else [*times, self._burst_due]

    def _on_other(self, reply: FtpPayload, now: float) -> Outgoing:
        if reply.req_opcode != FtpOpcode.BURST_READ_FILE or not self._session_open:
            return []
        current = (
            self._burst_seq is not None and (reply.seq - self._burst_seq - 1) & 0xFFFF < 0x8000
        )
        if reply.opcode == FtpOpcode.NAK:
            if not current:
                return []
            if reply.data[:1] == bytes((FtpError.UNKNOWN_COMMAND,)):
                self._burst_seq = None  # a server without bursts: ReadFile alone
                self._can_burst = False
                return self._next_step(now)
            if reply.data[:1] != bytes((FtpError.EOF,)):
                return self._fail(refused(f"BurstReadFile {self.path}", reply))
            return self._burst_ended(now)
        self.packets += 1
        self._store(reply.offset, reply.data)
        if self._burst_seq is not None:  # any packet shows a stream still coming
            self._burst_due = now + self._data_time(MAX_DATA) + self.stall_timeout
            if self._received == self.size or (current and reply.burst_complete):
                return self._burst_ended(now)
        self._update_deadline(now)
        return []

    def _burst_ended(self, now: float) -> Outgoing:
        """A burst ended; one that brought nothing new is not asked for again."""
        self._burst_seq = None
        return self._next_step(now, stalled=self._received == self._burst_mark)

    def _poll_more(self, now: float, silent_before: int) -> Outgoing:
        if self._burst_seq is None or not due(now, self._burst_due):
            return super()._poll_more(now, silent_before)
        # the stream stalled (lost packets, or the request itself): read the rest, one read
        # in flight until one is answered (the downlink may still carry the stream)
        self.timeouts += 1
        if self._heard_at < self._burst_sent_at:
            self._silent += 1
        self._cwnd = 1
        self._burst_seq = None
        return self._next_step(now, stalled=True)

    # ---- the window of reads (holes) ------------------------------------------------

    def _prune_gaps(self) -> None:
        """Drop from the holes what has arrived since (a stream's packets still coming)."""
        while self._gaps:
            offset, length = self._gaps[0]
            start = self._have.find(0, offset, offset + length)
            if start >= 0:
                self._gaps[0] = (start, offset + length - start)
                return
            self._gaps.pop(0)

    def _has_more(self) -> bool:
        self._prune_gaps()
        return self._windowing and bool(self._gaps)

    def _next_chunk(self) -> Chunk:
        self._prune_gaps()
        offset, length = self._gaps[0]
        end = self._have.find(1, offset, offset + min(length, self.sizer.size))
        n = (end - offset) if end >= 0 else min(length, self.sizer.size)
        if n == length:
            self._gaps.pop(0)
        else:
            self._gaps[0] = (offset + n, length - n)
        return Chunk(offset, n)

    def _chunk_payload(self, chunk: Chunk) -> FtpPayload:
        op = FtpOpcode.READ_FILE
        return FtpPayload(self._new_seq(), self.session, op, chunk.length, offset=chunk.offset)

    def _chunk_acked(self, chunk: Chunk, reply: FtpPayload) -> Chunk | None:
        data = reply.data[: min(reply.size, chunk.length)]
        self._store(chunk.offset, data)
        if 0 < len(data) < chunk.length:  # a short read: ask for the rest
            return Chunk(chunk.offset + len(data), chunk.length - len(data))
        return None

    def _chunk_refused(self, chunk: Chunk, reply: FtpPayload, now: float) -> Outgoing:
        if reply.data[:1] == bytes((FtpError.EOF,)):
            return self._fail(
                FtpRefused(
                    f"{self.path} ends at {chunk.offset} on the flight computer, not at the "
                    f"{self.size} bytes it announced: it changed during the download"
                )
            )
        return self._fail(refused(f"ReadFile {self.path} at offset {chunk.offset}", reply))

    def _window_done(self, now: float) -> Outgoing:
        return self._next_step(now)
