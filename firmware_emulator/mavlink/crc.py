"""CRC-16/MCRF4XX ("X.25" in MAVLink's sources) over header, payload and CRC_EXTRA.

Parameters: reflected polynomial 0x8408 (0x1021 reversed), initial value 0xFFFF, no final
XOR; the check value of ``b"123456789"`` is 0x6F91.

Two implementations that must agree (the tests check them against each other and against
pymavlink's):

* :func:`crc16_table`: the byte-wise table-driven form a microcontroller would run (one
  256-entry table, one lookup per byte);
* :func:`crc16`: the same CRC computed by the C table inside :func:`binascii.crc_hqx`.
  ``crc_hqx`` is the *non-reflected* CRC-CCITT (poly 0x1021, MSB first). A reflected CRC
  equals the bit-reversed non-reflected CRC of the bit-reversed input bytes with the
  bit-reversed initial value, so ``crc16(d) == rev16(crc_hqx(rev8(d), rev16(0xFFFF)))``;
  ``rev8`` is one ``bytes.translate`` and 0xFFFF is its own reverse. This keeps the
  per-byte work in C, which is what makes the parser faster than pymavlink's.
"""

from __future__ import annotations

from binascii import crc_hqx

INIT = 0xFFFF


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


TABLE = _make_table()

#: ``REV8[b]`` is ``b`` with its 8 bits in reverse order (a ``bytes.translate`` table).
REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def rev16(value: int) -> int:
    """``value`` (16 bits) with its bits in reverse order."""
    return (REV8[value & 0xFF] << 8) | REV8[value >> 8]


def crc16_table(data: bytes | bytearray | memoryview, crc: int = INIT) -> int:
    """Byte-wise table-driven CRC-16/MCRF4XX (the reference; slow in Python)."""
    table = TABLE
    for b in bytes(data):
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc


def crc16(data: bytes | bytearray, crc: int = INIT) -> int:
    """CRC-16/MCRF4XX of ``data`` continuing from ``crc`` (fast path, same result)."""
    r = crc_hqx(data.translate(REV8), rev16(crc))
    return (REV8[r & 0xFF] << 8) | REV8[r >> 8]


def crc16_reflected_input(data_rev: bytes | bytearray) -> int:
    """CRC-16/MCRF4XX from 0xFFFF of bytes that are *already* bit-reversed.

    The parser and serializer reverse header + payload with one ``translate`` and append
    the pre-reversed CRC_EXTRA byte, then call this.
    """
    r = crc_hqx(data_rev, INIT)
    return (REV8[r & 0xFF] << 8) | REV8[r >> 8]
