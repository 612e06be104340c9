"""Layouts and CRC_EXTRA taken from b2.xml match pymavlink's generated bindings everywhere."""

from __future__ import annotations

import os
from types import ModuleType

from firmware_emulator.mavlink import Dialect
from firmware_emulator.mavlink.crc import crc16, crc16_table, rev16
from tests.codec.peer import DIALECT, MAV

fast: ModuleType | None
try:
    from fastcrc import crc16 as fast
except ImportError:  # pymavlink's own x25crc below stays the independent reference
    fast = None


def test_load_is_cached() -> None:
    assert Dialect.load() is Dialect.load()


def test_every_message_matches_the_generated_bindings() -> None:
    assert set(DIALECT.by_id) == set(MAV.mavlink_map)
    for msgid, cls in MAV.mavlink_map.items():
        spec = DIALECT.by_id[msgid]
        assert spec.name == cls.msgname
        assert spec.crc_extra == cls.crc_extra, spec.name
        assert spec.struct.size == cls.unpacker.size, spec.name
        assert list(spec.names) == cls.ordered_fieldnames, spec.name
        assert DIALECT.by_name[spec.name] is spec


def test_crc_check_value_and_implementations_agree() -> None:
    assert crc16(b"123456789") == crc16_table(b"123456789") == 0x6F91
    for n in range(0, 300, 7):
        data = os.urandom(n)
        ref = MAV.x25crc(data).crc
        assert crc16(data) == crc16_table(data) == ref
        if fast is not None:
            assert crc16(data) == fast.mcrf4xx(data, 0xFFFF)
        assert crc16(data[n // 2 :], crc16(data[: n // 2])) == ref  # continuation
    assert all(rev16(rev16(v)) == v for v in range(0, 1 << 16, 97))
