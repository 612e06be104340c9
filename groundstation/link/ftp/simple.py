"""FTP requests without a session, sans-I/O: ListDirectory (paged), and one request with
one answer (RemoveFile, RemoveDirectory, Rename, CalcFileCRC32). Timing and retries:
:mod:`groundstation.link.ftp.base`."""

from __future__ import annotations

from typing import Any

from groundstation.link.ftp.base import FtpClient, refused
from groundstation.link.service import Outgoing
from protocols.ftp import MAX_DATA, FtpError, FtpOpcode, FtpPayload, ListEntry, parse_list


class FtpList(FtpClient[list[ListEntry]]):
    """The entries of a directory, by ListDirectory pages from entry index 0 until EOF."""

    def __init__(self, path: str, **kw: Any) -> None:
        super().__init__(**kw)
        self.path = path
        self.entries: list[ListEntry] = []

    def _page(self, now: float) -> Outgoing:
        data = self.path.encode()
        op = FtpOpcode.LIST_DIRECTORY
        return self._control_request(op, now, data, offset=len(self.entries), reply=MAX_DATA)

    def start(self, now: float) -> Outgoing:
        self._wire_free = self._down_free = now
        return self._page(now)

    def _on_control(self, op: FtpOpcode, reply: FtpPayload, now: float) -> Outgoing:
        if reply.opcode == FtpOpcode.NAK:
            if reply.data[:1] == bytes((FtpError.EOF,)):
                return self._finish(self.entries)
            return self._fail(refused(f"ListDirectory {self.path}", reply))
        page = parse_list(reply.data[: reply.size])
        if not page:  # an empty page (PX4 sends one for an empty directory): the end
            return self._finish(self.entries)
        self.entries += page
        return self._page(now)


class FtpRequest(FtpClient[FtpPayload]):
    """One request; its ACK is the result, a NAK is :class:`FtpRefused` naming ``what``."""

    def __init__(
        self, op: FtpOpcode, data: bytes, what: str, *, offset: int = 0, **kw: Any
    ) -> None:
        super().__init__(**kw)
        if len(data) > MAX_DATA:
            raise ValueError(f"{what}: {len(data)} bytes of names, at most {MAX_DATA}")
        self.op, self.data, self.what, self.offset = op, data, what, offset

    def start(self, now: float) -> Outgoing:
        self._wire_free = self._down_free = now
        return self._control_request(self.op, now, self.data, offset=self.offset, reply=4)

    def _on_control(self, op: FtpOpcode, reply: FtpPayload, now: float) -> Outgoing:
        if reply.opcode == FtpOpcode.NAK:
            return self._fail(refused(self.what, reply))
        return self._finish(reply)


def remove_file(path: str, **kw: Any) -> FtpRequest:
    return FtpRequest(FtpOpcode.REMOVE_FILE, path.encode(), f"RemoveFile {path}", **kw)


def remove_directory(path: str, **kw: Any) -> FtpRequest:
    return FtpRequest(FtpOpcode.REMOVE_DIRECTORY, path.encode(), f"RemoveDirectory {path}", **kw)


def rename(old: str, new: str, **kw: Any) -> FtpRequest:
    data = old.encode() + b"\0" + new.encode()
    return FtpRequest(FtpOpcode.RENAME, data, f"Rename {old} to {new}", **kw)


def calc_crc32(path: str, **kw: Any) -> FtpRequest:
    return FtpRequest(FtpOpcode.CALC_FILE_CRC32, path.encode(), f"CalcFileCRC32 {path}", **kw)
