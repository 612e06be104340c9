"""The FTP wire helpers of ``protocols.ftp``: MAVLink's CRC-32 and the ListDirectory entries."""

from __future__ import annotations

import random
import zlib

import pytest

from protocols.ftp import ListEntry, file_crc32, parse_list


def spec_crc32(data: bytes) -> int:
    """Bit by bit from mavlink.io/en/guide/crc.html: reflected 0xEDB88320, from 0, no XOR."""
    crc = 0
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


@pytest.mark.parametrize("n", [0, 1, 9, 239, 1000])
def test_file_crc32_is_mavlinks_and_not_zlibs(n: int) -> None:
    data = random.Random(n).randbytes(n)
    assert file_crc32(data) == spec_crc32(data)
    if n:
        assert file_crc32(data) != zlib.crc32(data)
        cut = n // 3
        assert file_crc32(data[cut:], file_crc32(data[:cut])) == file_crc32(data)


def test_crc_of_a_file_ending_with_its_own_zlib_crc_depends_on_its_length_alone() -> None:
    """A .b2r ends with zlib's CRC of what precedes it, so zlib's CRC of the whole file is a
    constant (issue 14 item 3) and MAVLink's depends on the length alone: CalcFileCRC32
    detects a corrupted transfer (the bytes no longer end with their own CRC), not which of
    two valid tables arrived; that is the identity's job (``protocols.b2r.identity``)."""
    a, b = bytes(100), bytes(99) + b"\x01"
    whole = [x + zlib.crc32(x).to_bytes(4, "little") for x in (a, b)]
    assert zlib.crc32(whole[0]) == zlib.crc32(whole[1])  # the constant residue
    assert file_crc32(whole[0]) == file_crc32(whole[1])  # the same length: the same CRC
    corrupted = bytes([whole[0][0] ^ 1]) + whole[0][1:]
    assert file_crc32(corrupted) != file_crc32(whole[0])


def test_list_entries_round_trip() -> None:
    entries = [ListEntry("F", "a b\tc.b2r", 48156), ListEntry("D", "dir"), ListEntry("S", "")]
    data = b"".join(e.encode() for e in entries)
    assert data == b"Fa b\tc.b2r\t48156\0Ddir\0S\0"
    assert parse_list(data) == entries
    assert [e.is_dir for e in entries] == [False, True, False]
