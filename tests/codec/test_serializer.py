"""Serializer API: defaults, sequence numbers, value checks with clear errors."""

from __future__ import annotations

import pytest

from firmware_emulator.mavlink import (
    FieldValueError,
    Parser,
    Serializer,
    UnknownFieldError,
    UnknownMessageError,
)
from tests.codec.peer import DIALECT, MAV, pymav_parse


def test_missing_fields_default_to_zero_and_mavlink_version_to_dialect_version() -> None:
    (f,) = Parser(DIALECT).feed(Serializer(DIALECT).pack("HEARTBEAT", type=2))
    assert dict(f.fields) == {
        "custom_mode": 0,
        "type": 2,
        "autopilot": 0,
        "base_mode": 0,
        "system_status": 0,
        "mavlink_version": 3,
    }


def test_seq_increments_and_wraps() -> None:
    ser = Serializer(DIALECT, sysid=1, compid=1)
    ser.seq = 254
    frames = Parser(DIALECT).feed(b"".join(ser.pack("HEARTBEAT") for _ in range(4)))
    assert [f.seq for f in frames] == [254, 255, 0, 1]
    assert ser.frames_packed == 4


def test_str_and_short_arrays_accepted() -> None:
    ser = Serializer(DIALECT)
    raw = ser.pack("PARAM_VALUE", param_id="B2_KP_PITCH", param_value=1.5, param_type=9)
    raw += ser.pack("FILE_TRANSFER_PROTOCOL", payload=b"\x01\x02")
    raw += ser.pack("HIL_ACTUATOR_CONTROLS", controls=[0.5, -0.5])
    a, b, c = Parser(DIALECT).feed(raw)
    assert a.fields["param_id"] == b"B2_KP_PITCH"
    assert b.fields["payload"] == (1, 2) + (0,) * 249
    assert c.fields["controls"] == (0.5, -0.5) + (0.0,) * 14
    pa, _, pc = pymav_parse(MAV.MAVLink(None, 255, 190), raw)
    assert pa.param_id == "B2_KP_PITCH" and list(pc.controls[:3]) == [0.5, -0.5, 0.0]


def test_unknown_message() -> None:
    with pytest.raises(UnknownMessageError, match="NOT_A_MESSAGE"):
        Serializer(DIALECT).pack("NOT_A_MESSAGE")
    with pytest.raises(KeyError):
        DIALECT.spec(999_999)


def test_unknown_field_named() -> None:
    with pytest.raises(UnknownFieldError, match="colour"):
        Serializer(DIALECT).pack("HEARTBEAT", type=1, colour=3)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"type": 256}, r"HEARTBEAT.type \(uint8_t\): 256 outside 0..255"),
        ({"custom_mode": -1}, r"custom_mode .*-1 outside 0..4294967295"),
        ({"type": 1.5}, r"type .*1.5 is not an integer"),
    ],
)
def test_bad_values_raise_field_value_error(fields: dict[str, object], match: str) -> None:
    ser = Serializer(DIALECT)
    with pytest.raises(FieldValueError, match=match):
        ser.pack("HEARTBEAT", **fields)
    assert ser.seq == 0  # nothing was sent


def test_bad_array_and_string_values() -> None:
    ser = Serializer(DIALECT)
    with pytest.raises(FieldValueError, match="17 bytes given, at most 16"):
        ser.pack("PARAM_SET", param_id="X" * 17)
    with pytest.raises(FieldValueError, match="17 items given, at most 16"):
        ser.pack("HIL_ACTUATOR_CONTROLS", controls=[0.0] * 17)
    with pytest.raises(FieldValueError, match="252 bytes given, at most 251"):
        ser.pack("FILE_TRANSFER_PROTOCOL", payload=bytes(252))
    with pytest.raises(FieldValueError, match="not a number"):
        ser.pack("ATTITUDE", roll="high")
    with pytest.raises(FieldValueError, match="float32"):
        ser.pack("ATTITUDE", roll=1e39)
    with pytest.raises(FieldValueError):
        ser.pack("FILE_TRANSFER_PROTOCOL", payload=[300])
    assert isinstance(FieldValueError("x"), ValueError)


def test_bad_ids() -> None:
    with pytest.raises(FieldValueError, match="sysid"):
        Serializer(DIALECT, sysid=300)
