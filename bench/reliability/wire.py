"""MAVLink 2 frames built independently of the flight computer's codec.

The campaigns must not trust the code they test, so frames are packed here from the
MAVLink spec's wire layouts (fields sorted by type size, written out below), with the
CRC-16/MCRF4XX of ``fastcrc`` (a C implementation) and the CRC_EXTRA bytes of pymavlink's
generated bindings of ``protocols/b2.xml``. Signatures follow the MAVLink 2 signing spec:
the first 6 bytes of SHA-256(key + frame from 0xFD to the CRC + link id + timestamp).
A test checks every layout against pymavlink (sizes, CRC_EXTRA, packed bytes).
"""

from __future__ import annotations

import hashlib
import struct
from functools import cache
from typing import Any

from fastcrc import crc16

from protocols import dialect

STX_V2 = 0xFD
STX_V1 = 0xFE
GCS = (255, 190)
FC = (1, 1)

#: Wire layouts (payload order) of the messages the campaigns build field by field.
LAYOUTS: dict[str, tuple[int, struct.Struct]] = {
    "HEARTBEAT": (0, struct.Struct("<IBBBBB")),
    "PARAM_REQUEST_READ": (20, struct.Struct("<hBB16s")),
    "PARAM_REQUEST_LIST": (21, struct.Struct("<BB")),
    "PARAM_SET": (23, struct.Struct("<fBB16sB")),
    "COMMAND_INT": (75, struct.Struct("<4fiifHBBBBB")),
    "COMMAND_LONG": (76, struct.Struct("<7fHBBB")),
    "HIL_SENSOR": (107, struct.Struct("<Q13fIB")),
    "HIL_STATE_QUATERNION": (115, struct.Struct("<Q4f3f3i3h2H3h")),
    "FILE_TRANSFER_PROTOCOL": (110, struct.Struct("<BBB251s")),
    "SETUP_SIGNING": (256, struct.Struct("<QBB32s")),
}
FTP_HEADER = struct.Struct("<HBBBBBBI")


@cache
def mav() -> Any:
    """pymavlink's generated module for the B2 dialect."""
    return dialect.load()


@cache
def crc_extra(msgid: int) -> int:
    return int(mav().mavlink_map[msgid].crc_extra)


@cache
def known_ids() -> tuple[int, ...]:
    return tuple(sorted(mav().mavlink_map))


@cache
def payload_len(msgid: int) -> int:
    """Full payload length (extensions included) of a message of the dialect."""
    return int(mav().mavlink_map[msgid].unpacker.size)


def crc(data: bytes, msgid: int) -> int:
    """X.25 CRC over ``data`` (the frame after the start byte) and the message's CRC_EXTRA."""
    return int(crc16.mcrf4xx(data + bytes((crc_extra(msgid),))))


def frame_v2(
    msgid: int,
    payload: bytes,
    *,
    seq: int = 0,
    src: tuple[int, int] = GCS,
    incompat: int = 0,
) -> bytes:
    """A MAVLink 2 frame with a correct CRC (no signature block; see :func:`sign`)."""
    head = bytes((STX_V2, len(payload), incompat, 0, seq & 0xFF, src[0], src[1]))
    head += msgid.to_bytes(3, "little")
    return head + payload + crc(head[1:] + payload, msgid).to_bytes(2, "little")


def frame_v1(msgid: int, payload: bytes, *, seq: int = 0, src: tuple[int, int] = GCS) -> bytes:
    """A MAVLink 1 frame (0xFE) with a correct CRC."""
    head = bytes((STX_V1, len(payload), seq & 0xFF, src[0], src[1], msgid & 0xFF))
    return head + payload + crc(head[1:] + payload, msgid).to_bytes(2, "little")


def signature(key: bytes, signed_part: bytes) -> bytes:
    return hashlib.sha256(key + signed_part).digest()[:6]


def sign(
    msgid: int,
    payload: bytes,
    key: bytes,
    timestamp: int,
    *,
    link_id: int = 0,
    seq: int = 0,
    src: tuple[int, int] = GCS,
) -> bytes:
    """A signed MAVLink 2 frame (incompat flag 0x01, 13-byte signature block)."""
    body = frame_v2(msgid, payload, seq=seq, src=src, incompat=0x01)
    block = bytes((link_id,)) + timestamp.to_bytes(6, "little")
    return body + block + signature(key, body + block)


def pack(name: str, *values: Any) -> tuple[int, bytes]:
    """(msgid, payload) of a message from its fields in wire order."""
    msgid, st = LAYOUTS[name]
    return msgid, st.pack(*values)


def ftp_payload(
    seq: int,
    opcode: int,
    *,
    session: int = 0,
    size: int | None = None,
    offset: int = 0,
    data: bytes = b"",
    req_opcode: int = 0,
    burst: int = 0,
) -> bytes:
    """The 251-byte FTP payload (header + data, zero padded)."""
    n = len(data) if size is None else size
    head = FTP_HEADER.pack(seq & 0xFFFF, session, opcode, n & 0xFF, req_opcode, burst, 0, offset)
    return (head + data[:239]).ljust(251, b"\0")


def ftp_frame(payload: bytes, *, seq: int = 0, target: tuple[int, int] = FC) -> bytes:
    msgid, body = pack("FILE_TRANSFER_PROTOCOL", 0, target[0], target[1], payload)
    return frame_v2(msgid, body, seq=seq)


def param_set(
    name: bytes, bits: int, *, ptype: int = 9, target: tuple[int, int] = FC
) -> tuple[int, bytes]:
    """PARAM_SET whose float field holds the four bytes ``bits`` (REAL32 unless ``ptype``)."""
    msgid, body = pack("PARAM_SET", 0.0, target[0], target[1], name, ptype)
    return msgid, (bits & 0xFFFFFFFF).to_bytes(4, "little") + body[4:]


def param_read(index: int, name: bytes = b"", *, target: tuple[int, int] = FC) -> tuple[int, bytes]:
    return pack("PARAM_REQUEST_READ", index, target[0], target[1], name)


def command_long(
    command: int, *params: float, confirmation: int = 0, target: tuple[int, int] = FC
) -> tuple[int, bytes]:
    p = [*params, *([0.0] * (7 - len(params)))]
    return pack("COMMAND_LONG", *p, command, target[0], target[1], confirmation)


def command_int(
    command: int, *params: float, x: int = 0, y: int = 0, target: tuple[int, int] = FC
) -> tuple[int, bytes]:
    p = [*params, *([0.0] * (5 - len(params)))]
    return pack("COMMAND_INT", *p[:4], x, y, p[4], command, target[0], target[1], 0, 0, 0)


def hil_sensor(time_usec: int, values: tuple[float, ...]) -> tuple[int, bytes]:
    """HIL_SENSOR: xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag, abs_pressure,
    diff_pressure, pressure_alt, temperature (13 floats), all fields updated."""
    return pack("HIL_SENSOR", time_usec, *values, 0x1FFF, 0)


def hil_state(time_usec: int, q: tuple[float, float, float, float]) -> tuple[int, bytes]:
    """HIL_STATE_QUATERNION with attitude ``q`` (w, x, y, z); rates, position zero."""
    return pack("HIL_STATE_QUATERNION", time_usec, *q, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0,
                0, 0, 0)  # fmt: skip


def int32_bits(value: int) -> int:
    return value & 0xFFFFFFFF


def float_bits(value: float) -> int:
    return int.from_bytes(struct.pack("<f", value), "little")
