"""The MAVLink FTP wire format (both sides): the FILE_TRANSFER_PROTOCOL payload, opcodes, NAK
codes, the CRC-32 of CalcFileCRC32, the ListDirectory entry format.

Payload layout (little-endian): seq_number u16, session u8, opcode u8, size u8,
req_opcode u8, burst_complete u8, padding u8, offset u32, data[239]. A reply carries the
request's sequence number plus one (https://mavlink.io/en/services/ftp.html).
"""

from __future__ import annotations

import enum
import struct
import zlib
from dataclasses import dataclass

HEADER = struct.Struct("<HBBBBBxI")
MAX_DATA = 251 - HEADER.size  # 239


class FtpOpcode(enum.IntEnum):
    """``MAV_FTP_OPCODE`` (common.xml; https://mavlink.io/en/services/ftp.html)."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class FtpError(enum.IntEnum):
    """``MAV_FTP_ERR`` (common.xml): ``data[0]`` of a NAK."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


@dataclass(frozen=True, slots=True)
class FtpPayload:
    """The FILE_TRANSFER_PROTOCOL payload."""

    seq: int
    session: int
    opcode: int
    size: int = 0
    req_opcode: int = 0
    burst_complete: int = 0
    offset: int = 0
    data: bytes = b""

    def encode(self) -> bytes:
        head = HEADER.pack(
            self.seq & 0xFFFF,
            self.session,
            self.opcode,
            self.size,
            self.req_opcode,
            self.burst_complete,
            self.offset,
        )
        return head + self.data

    @classmethod
    def decode(cls, payload: bytes) -> FtpPayload:
        if len(payload) < HEADER.size:
            payload = payload.ljust(HEADER.size, b"\0")
        seq, session, opcode, size, req, burst, offset = HEADER.unpack_from(payload)
        data = payload[HEADER.size : HEADER.size + min(size, MAX_DATA)]
        return cls(seq, session, opcode, size, req, burst, offset, data.ljust(size, b"\0"))

    def nak_text(self) -> str:
        code = self.data[0] if self.data else 0
        try:
            name = FtpError(code).name
        except ValueError:
            name = f"error {code}"
        if code == FtpError.FAIL_ERRNO and len(self.data) > 1:
            name += f" (errno {self.data[1]})"
        return name


def file_crc32(data: bytes, crc: int = 0) -> int:
    """The CRC-32 CalcFileCRC32 reports, continued from ``crc`` over ``data``.

    MAVLink's CRC-32 (https://mavlink.io/en/guide/crc.html, as PX4's ``crc32part``, ArduPilot's
    ``crc_crc32`` and QGroundControl's ``QGC::crc32`` compute it): the reflected polynomial
    0xEDB88320 of ISO 3309, but starting from 0 and without the final inversion, so it is not
    zlib's value. zlib computes ``~raw(~crc)``; seeding it with ``~crc`` and inverting its
    result gives the raw register. It checks a transfer (the file on the flight computer holds
    the bytes sent), not a table's identity (``protocols.b2r.identity``).
    """
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


@dataclass(frozen=True, slots=True)
class ListEntry:
    """One ListDirectory entry: ``F<name>\\t<size>``, ``D<name>`` or ``S`` (skip), NUL-ended."""

    kind: str  # "F" file, "D" directory, "S" skipped (an entry the server could not send)
    name: str
    size: int = 0  # bytes, 0 for a directory or a skip

    @property
    def is_dir(self) -> bool:
        return self.kind == "D"

    def encode(self) -> bytes:
        if self.kind == "F":
            return f"F{self.name}\t{self.size}".encode("utf-8", "surrogateescape") + b"\0"
        if self.kind == "D":
            return f"D{self.name}".encode("utf-8", "surrogateescape") + b"\0"
        return b"S\0"


def parse_list(data: bytes) -> list[ListEntry]:
    """The entries of a ListDirectory ACK's data (each one counts towards the next offset)."""
    out = []
    for raw in data.split(b"\0"):
        if not raw:
            continue
        text = raw.decode("utf-8", "replace")
        kind, rest = text[0], text[1:]
        if kind == "F":
            name, _, size = rest.rpartition("\t")
            out.append(ListEntry("F", name, int(size) if size.isdigit() else 0))
        elif kind == "D":
            out.append(ListEntry("D", rest, 0))
        else:
            out.append(ListEntry("S", rest, 0))
    return out
