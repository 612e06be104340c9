"""MAVLink FTP server over the emulated flash (the reference store's upload path).

Payload of FILE_TRANSFER_PROTOCOL (251 bytes, little endian), as the MAVLink FTP spec has it::

    0  uint16 seq_number   2 uint8 session   3 uint8 opcode   4 uint8 size
    5  uint8  req_opcode   6 uint8 burst_complete   7 uint8 padding
    8  uint32 offset       12 uint8 data[239]

Supported opcodes: TerminateSession, ResetSessions, ListDirectory, OpenFileRO, ReadFile,
CreateFile, WriteFile, RemoveFile, CreateDirectory, OpenFileWO, CalcFileCRC32; every other
opcode is NAK UnknownCommand. One session at a time (id 0): opening a second gives
NoSessionsAvailable.

Sequence numbers: a reply carries ``seq_number + 1`` of its request. A request whose
``seq_number`` and opcode equal the previous request's is a retry (its reply was lost): the
previous reply is sent again, byte for byte, without redoing the action.

NAK payload: ``data[0]`` = error code, size 1; for ``FailErrno`` size 2 and ``data[1]`` = errno.

Rules of this server:

* paths are confined to the flash root (:class:`FlashStore`); ``..`` or a symlink out is
  refused with ``FailErrno``/``EACCES`` and counted in :attr:`FtpCounters.traversal_refused`;
* only ``/ref/`` is writable, and ``/ref/active.b2r`` (replaced only by activation) is not:
  writes and removals elsewhere are ``FileProtected``; so are names starting with ``.``
  (the flash's temporaries of atomic writes) and a directory named ``/ref/staged.b2r``
  (it would block every upload and activation); ``/signing.bin`` (the key) is never read;
* a write reaching past :data:`~firmware_emulator.board.REF_STORE_BYTES` (the RAM budget
  of the reference store) is ``FailErrno``/``ENOSPC``, counted in ``budget_refused``; so is
  a write that would take ``/ref/`` past :data:`~firmware_emulator.board.REF_PARTITION_BYTES`
  in total, and a new file or directory beyond
  :data:`~firmware_emulator.board.REF_PARTITION_ENTRIES` (many small uploads cannot fill
  the flash);
* ``CreateFile`` truncates an existing file (as PX4 does); ``OpenFileWO`` creates it if
  missing without truncating; ``CreateDirectory`` on an existing one is ``FileExists``;
* CRC32 is ``protocols.ftp.file_crc32`` of the whole file (a transfer check).
"""

from __future__ import annotations

import errno
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from firmware_emulator.board import REF_PARTITION_BYTES, REF_PARTITION_ENTRIES, REF_STORE_BYTES
from firmware_emulator.board.flash import FlashPathError, FlashStore
from protocols.ftp import file_crc32

PAYLOAD_LEN = 251
DATA_LEN = 239
HDR = struct.Struct("<HBBBBBBI")

OP_NONE = 0
OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_LIST_DIRECTORY = 3
OP_OPEN_FILE_RO = 4
OP_READ_FILE = 5
OP_CREATE_FILE = 6
OP_WRITE_FILE = 7
OP_REMOVE_FILE = 8
OP_CREATE_DIRECTORY = 9
OP_OPEN_FILE_WO = 11
OP_CALC_FILE_CRC32 = 14
OP_ACK = 128
OP_NAK = 129

ERR_FAIL = 1
ERR_FAIL_ERRNO = 2
ERR_INVALID_DATA_SIZE = 3
ERR_INVALID_SESSION = 4
ERR_NO_SESSIONS_AVAILABLE = 5
ERR_EOF = 6
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_EXISTS = 8
ERR_FILE_PROTECTED = 9
ERR_FILE_NOT_FOUND = 10

WRITABLE_DIR = "ref"
PROTECTED = frozenset({"/ref/active.b2r"})
STAGED_FILE = "/ref/staged.b2r"  # a file only: CreateDirectory there is refused
UNREADABLE = frozenset({"/signing.bin"})  # the signing key never leaves the board


@dataclass(frozen=True, slots=True)
class FtpRequest:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def decode(cls, payload: bytes) -> FtpRequest:
        if len(payload) < HDR.size:
            payload = payload + bytes(HDR.size - len(payload))
        seq, session, opcode, size, req_op, burst, _pad, offset = HDR.unpack_from(payload)
        return cls(seq, session, opcode, size, req_op, burst, offset, bytes(payload[12:251]))


def encode_payload(
    seq: int, session: int, opcode: int, *, req_opcode: int = 0, offset: int = 0, data: bytes = b""
) -> bytes:
    """A 251-byte FTP payload (size = len(data))."""
    if len(data) > DATA_LEN:
        raise ValueError(f"FTP data of {len(data)} bytes exceeds {DATA_LEN}")
    head = HDR.pack(seq & 0xFFFF, session, opcode, len(data), req_opcode, 0, 0, offset)
    return head + data + bytes(DATA_LEN - len(data))


@dataclass
class FtpCounters:
    requests: int = 0
    acks: int = 0
    naks: int = 0
    resends: int = 0
    traversal_refused: int = 0
    budget_refused: int = 0


@dataclass
class _Session:
    path: str  # firmware path
    host: Path
    writable: bool
    data: bytes = b""  # read sessions: contents at open
    fd: int = -1  # write sessions
    others: int = 0  # write sessions: bytes of every other file under /ref/ at open


class _NakError(Exception):
    def __init__(self, code: int, err: int = 0) -> None:
        super().__init__(code, err)
        self.code = code
        self.err = err


@dataclass
class FtpServer:
    """Stateful FTP server: ``handle(payload) -> reply payload``."""

    flash: FlashStore
    budget: int = REF_STORE_BYTES
    partition_bytes: int = REF_PARTITION_BYTES
    partition_entries: int = REF_PARTITION_ENTRIES
    counters: FtpCounters = field(default_factory=FtpCounters)
    _session: _Session | None = None
    _last_key: tuple[int, int] | None = None
    _last_reply: bytes = b""

    def handle(self, payload: bytes) -> bytes:
        """Answer one request payload (retries get the previous reply again)."""
        req = FtpRequest.decode(payload)
        c = self.counters
        key = (req.seq, req.opcode)
        if key == self._last_key and self._last_reply:
            c.resends += 1
            return self._last_reply
        c.requests += 1
        try:
            offset, data = self._dispatch(req)
            reply = encode_payload(
                req.seq + 1, req.session, OP_ACK, req_opcode=req.opcode, offset=offset, data=data
            )
            c.acks += 1
        except _NakError as nak:
            body = bytes((nak.code, nak.err)) if nak.code == ERR_FAIL_ERRNO else bytes((nak.code,))
            reply = encode_payload(
                req.seq + 1, req.session, OP_NAK, req_opcode=req.opcode, data=body
            )
            c.naks += 1
        self._last_key = key
        self._last_reply = reply
        return reply

    def close(self) -> None:
        """Close any open session (reboot, shutdown)."""
        self._reset()

    # --- helpers ------------------------------------------------------------------------
    def _path(self, req: FtpRequest) -> tuple[str, Path]:
        if req.size == 0 or req.size > DATA_LEN:
            raise _NakError(ERR_INVALID_DATA_SIZE)
        raw = req.data[: req.size].split(b"\0", 1)[0]
        try:
            path = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise _NakError(ERR_FAIL) from None
        try:
            host = self.flash.resolve(path)
        except FlashPathError:
            self.counters.traversal_refused += 1
            raise _NakError(ERR_FAIL_ERRNO, errno.EACCES) from None
        rel = host.relative_to(self.flash.root).as_posix()
        return "/" + ("" if rel == "." else rel), host

    def _check_writable(self, path: str) -> None:
        parts = path.strip("/").split("/")
        if path in PROTECTED or len(parts) < 2 or parts[0] != WRITABLE_DIR:
            raise _NakError(ERR_FILE_PROTECTED)
        if any(p.startswith(".") for p in parts):
            raise _NakError(ERR_FILE_PROTECTED)

    def _ref_entries(self) -> list[Path]:
        """Everything under /ref/ but the flash's transient temporaries (``.name``)."""
        ref = self.flash.root / "ref"
        return [p for p in ref.rglob("*") if not p.relative_to(ref).as_posix().startswith(".")]

    def _check_new_entry(self, entries: list[Path]) -> None:
        if len(entries) >= self.partition_entries:
            self.counters.budget_refused += 1
            raise _NakError(ERR_FAIL_ERRNO, errno.ENOSPC)

    def _need_session(self, req: FtpRequest) -> _Session:
        s = self._session
        if s is None or req.session != 0:
            raise _NakError(ERR_INVALID_SESSION)
        return s

    def _reset(self) -> None:
        s = self._session
        if s is not None and s.fd >= 0:
            os.fsync(s.fd)
            os.close(s.fd)
        self._session = None

    def _open(self, req: FtpRequest, *, write: bool, truncate: bool) -> tuple[int, bytes]:
        path, host = self._path(req)
        if self._session is not None:
            raise _NakError(ERR_NO_SESSIONS_AVAILABLE)
        if write:
            self._check_writable(path)
            entries = self._ref_entries()  # one walk of /ref/ for both budgets
            if not host.exists():
                self._check_new_entry(entries)
            others = sum(f.stat().st_size for f in entries if f.is_file() and f != host)
            flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if truncate else 0)
            try:
                fd = os.open(host, flags, 0o644)
            except OSError as exc:
                raise _NakError(ERR_FAIL_ERRNO, exc.errno or errno.EIO) from None
            self._session = _Session(path, host, True, fd=fd, others=others)
            return 0, b""
        if path in UNREADABLE:
            raise _NakError(ERR_FILE_PROTECTED)
        try:
            data = host.read_bytes()
        except FileNotFoundError:
            raise _NakError(ERR_FILE_NOT_FOUND) from None
        except IsADirectoryError:
            raise _NakError(ERR_FAIL_ERRNO, errno.EISDIR) from None
        self._session = _Session(path, host, False, data=data)
        return 0, struct.pack("<I", len(data))

    def _dispatch(self, req: FtpRequest) -> tuple[int, bytes]:
        op = req.opcode
        if op == OP_NONE:
            return 0, b""
        if op == OP_RESET_SESSIONS:
            self._reset()
            return 0, b""
        if op == OP_TERMINATE_SESSION:
            self._need_session(req)
            self._reset()
            return 0, b""
        if op == OP_OPEN_FILE_RO:
            return self._open(req, write=False, truncate=False)
        if op == OP_CREATE_FILE:
            return self._open(req, write=True, truncate=True)
        if op == OP_OPEN_FILE_WO:
            return self._open(req, write=True, truncate=False)
        if op == OP_READ_FILE:
            s = self._need_session(req)
            if s.writable:
                raise _NakError(ERR_FAIL)
            if req.offset >= len(s.data):
                raise _NakError(ERR_EOF)
            n = min(req.size or DATA_LEN, DATA_LEN)
            return req.offset, s.data[req.offset : req.offset + n]
        if op == OP_WRITE_FILE:
            s = self._need_session(req)
            if not s.writable:
                raise _NakError(ERR_FAIL)
            if req.size > DATA_LEN:
                raise _NakError(ERR_INVALID_DATA_SIZE)
            end = max(req.offset + req.size, os.fstat(s.fd).st_size)
            if req.offset + req.size > self.budget or s.others + end > self.partition_bytes:
                self.counters.budget_refused += 1
                raise _NakError(ERR_FAIL_ERRNO, errno.ENOSPC)
            os.pwrite(s.fd, req.data[: req.size], req.offset)
            return req.offset, b""
        if op == OP_REMOVE_FILE:
            path, host = self._path(req)
            self._check_writable(path)
            try:
                host.unlink()
            except FileNotFoundError:
                raise _NakError(ERR_FILE_NOT_FOUND) from None
            except OSError as exc:
                raise _NakError(ERR_FAIL_ERRNO, exc.errno or errno.EIO) from None
            return 0, b""
        if op == OP_CREATE_DIRECTORY:
            path, host = self._path(req)
            self._check_writable(path)
            if host.exists():
                raise _NakError(ERR_FILE_EXISTS)
            if path == STAGED_FILE:
                raise _NakError(ERR_FILE_PROTECTED)
            self._check_new_entry(self._ref_entries())
            host.mkdir()
            return 0, b""
        if op == OP_CALC_FILE_CRC32:
            path, host = self._path(req)
            if path in UNREADABLE:
                raise _NakError(ERR_FILE_PROTECTED)
            try:
                data = host.read_bytes()
            except FileNotFoundError:
                raise _NakError(ERR_FILE_NOT_FOUND) from None
            except IsADirectoryError:
                raise _NakError(ERR_FAIL_ERRNO, errno.EISDIR) from None
            return 0, struct.pack("<I", file_crc32(data))
        if op == OP_LIST_DIRECTORY:
            return self._list(req)
        raise _NakError(ERR_UNKNOWN_COMMAND)

    def _list(self, req: FtpRequest) -> tuple[int, bytes]:
        _, host = self._path(req)
        if not host.is_dir():
            raise _NakError(ERR_FILE_NOT_FOUND)
        entries = []
        for p in sorted(host.iterdir()):
            if p.name.startswith("."):
                continue  # temporaries of atomic writes
            if p.is_dir():
                entries.append(f"D{p.name}".encode() + b"\0")
            else:
                entries.append(f"F{p.name}\t{p.stat().st_size}".encode() + b"\0")
        if req.offset >= len(entries):
            raise _NakError(ERR_EOF)
        out = b""
        for e in entries[req.offset :]:
            if len(out) + len(e) > DATA_LEN:
                break
            out += e
        return req.offset, out
