"""FTP upload (https://mavlink.io/en/services/ftp.html#uploading-a-file), sans-I/O.

CreateFile (after ResetSessions if the server has no free session, after RemoveFile if it
says the file exists), WriteFile pipelined with a window, TerminateSession, CalcFileCRC32
compared with the local bytes (``protocols.ftp.file_crc32``). Activation of an uploaded
reference is a separate command (:meth:`groundstation.link.client.FlightComputer.upload_reference`).
Timing and retries: :mod:`groundstation.link.ftp.base` and :mod:`.window`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from groundstation.link.ftp.base import FtpRefused, ProgressFn, refused
from groundstation.link.ftp.window import Chunk, FtpWindowClient
from groundstation.link.service import Outgoing
from protocols.ftp import FtpError, FtpOpcode, FtpPayload, file_crc32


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


class FtpUpload(FtpWindowClient[UploadResult]):
    """Upload ``data`` to ``path`` and check CalcFileCRC32 against it."""

    def __init__(
        self, data: bytes, path: str, *, on_progress: ProgressFn | None = None, **kw: Any
    ) -> None:
        super().__init__(**kw)
        self.data = bytes(data)
        self.path = path
        self.on_progress = on_progress
        self.phase = "create"
        self._next_offset = 0
        self._acked_bytes = 0

    @property
    def acked_bytes(self) -> int:
        return self._acked_bytes

    def start(self, now: float) -> Outgoing:
        self._t0 = now
        self._wire_free = self._down_free = now
        return self._control_request(FtpOpcode.CREATE_FILE, now, self.path.encode())

    def _on_control(self, op: FtpOpcode, reply: FtpPayload, now: float) -> Outgoing:
        nak = reply.opcode == FtpOpcode.NAK
        code = reply.data[0] if (nak and reply.data) else 0
        path = self.path.encode()
        if op is FtpOpcode.CREATE_FILE:
            if nak and code == FtpError.NO_SESSIONS_AVAILABLE and self.phase == "create":
                self.phase = "reset"  # a session left open by an interrupted upload of ours
                return self._control_request(FtpOpcode.RESET_SESSIONS, now)
            if nak and code == FtpError.FILE_EXISTS and self.phase in ("create", "reset"):
                self.phase = "remove"
                return self._control_request(FtpOpcode.REMOVE_FILE, now, path)
            if nak:
                return self._fail(refused(f"CreateFile {self.path}", reply))
            self._opened(reply)
            self.phase = "write"
            self._windowing = True
            return self._pump(now)
        if op is FtpOpcode.RESET_SESSIONS:
            return self._control_request(FtpOpcode.CREATE_FILE, now, path)
        if op is FtpOpcode.REMOVE_FILE:
            if nak and code != FtpError.FILE_NOT_FOUND:
                return self._fail(refused(f"RemoveFile {self.path}", reply))
            self.phase = "create_again"
            return self._control_request(FtpOpcode.CREATE_FILE, now, path)
        if op is FtpOpcode.TERMINATE_SESSION:
            # a NAK means the session was already closed (the first ACK was lost)
            self._session_open = False
            self.phase = "crc"
            return self._control_request(FtpOpcode.CALC_FILE_CRC32, now, path, reply=4)
        if op is FtpOpcode.CALC_FILE_CRC32:
            return self._on_crc(reply, nak, now)
        return []

    def _on_crc(self, reply: FtpPayload, nak: bool, now: float) -> Outgoing:
        if nak:
            return self._fail(refused("CalcFileCRC32", reply))
        remote = int.from_bytes(reply.data[:4].ljust(4, b"\0"), "little")
        local = file_crc32(self.data)
        if remote != local:
            return self._fail(
                FtpRefused(
                    f"uploaded {self.path} has CRC32 0x{remote:08x} on the flight computer, "
                    f"0x{local:08x} locally: the upload was corrupted, try again"
                )
            )
        self.phase = "done"
        return self._finish(
            UploadResult(
                self.path,
                len(self.data),
                remote,
                now - self._t0,
                self.frames_sent,
                self.retransmissions,
                self.timeouts,
                self.sizer.size,
            )
        )

    # ---- the window of writes -------------------------------------------------------

    def _has_more(self) -> bool:
        return self._windowing and self._next_offset < len(self.data)

    def _next_chunk(self) -> Chunk:
        length = min(self.sizer.size, len(self.data) - self._next_offset)
        chunk = Chunk(self._next_offset, length)
        self._next_offset += length
        return chunk

    def _chunk_payload(self, chunk: Chunk) -> FtpPayload:
        data = self.data[chunk.offset : chunk.offset + chunk.length]
        op, seq = FtpOpcode.WRITE_FILE, self._new_seq()
        return FtpPayload(seq, self.session, op, len(data), offset=chunk.offset, data=data)

    def _chunk_acked(self, chunk: Chunk, reply: FtpPayload) -> Chunk | None:
        self._acked_bytes += chunk.length
        if self.on_progress is not None:
            self.on_progress(self._acked_bytes, len(self.data))
        return None

    def _chunk_refused(self, chunk: Chunk, reply: FtpPayload, now: float) -> Outgoing:
        return self._fail(refused(f"WriteFile at offset {chunk.offset}", reply))

    def _window_done(self, now: float) -> Outgoing:
        self.phase = "terminate"
        return self._control_request(FtpOpcode.TERMINATE_SESSION, now)
