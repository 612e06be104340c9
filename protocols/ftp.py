"""The MAVLink FTP wire format (both sides): the FILE_TRANSFER_PROTOCOL payload, opcodes, NAK codes.

Payload layout (little-endian): seq_number u16, session u8, opcode u8, size u8,
req_opcode u8, burst_complete u8, padding u8, offset u32, data[239]. A reply carries the
request's sequence number plus one.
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


def file_crc32(data: bytes) -> int:
    """The CRC-32 CalcFileCRC32 reports for a whole file: it checks a transfer (that the file
    on the flight computer holds the bytes sent), not a table's identity (``protocols.b2r``)."""
    return zlib.crc32(data) & 0xFFFFFFFF
