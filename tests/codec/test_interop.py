"""Our codec against pymavlink, both directions, for every message the project uses."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_emulator.mavlink import Parser, Serializer
from firmware_emulator.mavlink.crc import crc16
from tests.codec.peer import (
    DIALECT,
    MAV,
    PROJECT_MESSAGES,
    expected,
    fields_strategy,
    pymav_fields,
    pymav_pack,
    pymav_parse,
)

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ids = st.integers(0, 255)


def test_project_messages_are_in_the_dialect() -> None:
    for name in PROJECT_MESSAGES:
        spec = DIALECT.by_name[name]
        cls = getattr(MAV, f"MAVLink_{name.lower()}_message")
        assert (spec.id, spec.crc_extra, spec.struct.size) == (
            cls.id,
            cls.crc_extra,
            cls.unpacker.size,
        )


@pytest.mark.parametrize("name", PROJECT_MESSAGES)
@SETTINGS
@given(data=st.data(), sysid=ids, compid=ids, seq=ids)
def test_pymavlink_to_ours(
    name: str, data: st.DataObject, sysid: int, compid: int, seq: int
) -> None:
    spec = DIALECT.by_name[name]
    fields = data.draw(fields_strategy(spec))
    mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    raw = pymav_pack(mav, name, fields)
    frames = Parser(DIALECT).feed(raw)
    assert len(frames) == 1
    f = frames[0]
    assert (f.name, f.msgid, f.sysid, f.compid, f.seq) == (name, spec.id, sysid, compid, seq)
    assert dict(f.fields) == expected(spec, fields)
    assert f.raw == raw and not f.signed and f.link_id is None and f.timestamp is None


@pytest.mark.parametrize("name", PROJECT_MESSAGES)
@SETTINGS
@given(data=st.data(), sysid=ids, compid=ids, seq=ids)
def test_ours_to_pymavlink_byte_identical(
    name: str, data: st.DataObject, sysid: int, compid: int, seq: int
) -> None:
    spec = DIALECT.by_name[name]
    fields = data.draw(fields_strategy(spec))
    ser = Serializer(DIALECT, sysid=sysid, compid=compid)
    ser.seq = seq
    ours = ser.pack(name, **fields)
    mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    assert ours == pymav_pack(mav, name, fields)  # same truncation, header, CRC
    peer = MAV.MAVLink(None, srcSystem=255, srcComponent=190)
    (msg,) = pymav_parse(peer, ours)
    assert msg.get_type() == name
    assert (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq()) == (sysid, compid, seq)
    assert pymav_fields(spec, msg) == expected(spec, fields)


@pytest.mark.parametrize("name", PROJECT_MESSAGES)
def test_all_zero_payload_keeps_one_byte(name: str) -> None:
    ours = Serializer(DIALECT).pack(name, **_zeros(name))
    assert ours[1] == 1 and ours[10] == 0 and len(ours) == 13
    (f,) = Parser(DIALECT).feed(ours)
    assert dict(f.fields) == expected(DIALECT.by_name[name], _zeros(name))


def _zeros(name: str) -> dict[str, Any]:
    spec = DIALECT.by_name[name]
    return {f.name: 0 for f in spec.fields if not f.array_length and f.type != "char"}


def test_truncation_drops_trailing_zero_bytes_only() -> None:
    ours = Serializer(DIALECT).pack("STATUSTEXT", severity=6, text=b"ok")
    assert ours[1] == 3  # severity + "ok": the 48 NULs and the zero extensions are not sent
    (f,) = Parser(DIALECT).feed(ours)
    assert dict(f.fields) == {"severity": 6, "text": b"ok", "id": 0, "chunk_seq": 0}


def test_extension_fields_round_trip_and_zero_extend() -> None:
    spec = DIALECT.by_name["COMMAND_ACK"]
    assert any(f.extension for f in spec.fields)
    ser = Serializer(DIALECT, 1, 1)
    with_ext = ser.pack("COMMAND_ACK", command=400, result=0, progress=7, target_system=255)
    base_only = ser.pack("COMMAND_ACK", command=400, result=4)
    assert base_only[1] == 3  # command (2) + result (1); extensions zero -> not sent
    a, b = Parser(DIALECT).feed(with_ext + base_only)
    assert (a.fields["progress"], a.fields["target_system"]) == (7, 255)
    assert (b.fields["progress"], b.fields["target_system"], b.fields["result"]) == (0, 0, 4)
    mav = MAV.MAVLink(None, 255, 190)
    ma, mb = pymav_parse(mav, with_ext + base_only)
    assert (ma.progress, ma.target_system, mb.result, mb.progress) == (7, 255, 4, 0)


def test_longer_payload_than_known_is_accepted_and_cut() -> None:
    """A newer peer may send extensions this dialect lacks: CRC covers them, decode ignores."""
    spec = DIALECT.by_name["SYSTEM_TIME"]
    payload = spec.struct.pack(123456789, 42) + b"\x07\x08"
    head = bytes((0xFD, len(payload), 0, 0, 9, 1, 1)) + spec.id.to_bytes(3, "little")
    crc = crc16(head[1:] + payload + bytes((spec.crc_extra,)))
    (f,) = Parser(DIALECT).feed(head + payload + crc.to_bytes(2, "little"))
    assert dict(f.fields) == {"time_unix_usec": 123456789, "time_boot_ms": 42}
