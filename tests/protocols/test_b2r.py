"""The .b2r reference-table format: round trip and every refusal path."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocols import b2r
from protocols.errors import ReferenceFormatError, ReferenceValueError
from protocols.scales import Q16_16, QFormat


def _table(n: int = 5) -> b2r.ReferenceTable:
    return b2r.from_columns(
        {
            "time": [k * 0.01 for k in range(n)],
            "pitch": [0.35 - 0.01 * k for k in range(n)],
            "alt": [0.1 * k for k in range(n)],
            "tail": [-0.02 * k for k in range(n)],
            "throttle": [1.0] * n,
        },
        10_000,
    )


def test_round_trip_is_exact_and_header_fields_survive() -> None:
    t = _table()
    data = b2r.encode(t)
    back = b2r.decode(data)
    assert back == t
    assert back.sample_period_us == 10_000 and back.n_samples == 5
    assert back.column("throttle") == [1.0] * 5
    assert abs(back.column("pitch")[0] - 0.35) <= 0.5 / Q16_16.scale


def test_layout_matches_the_documented_offsets() -> None:
    data = b2r.encode(_table(3))
    assert data[:4] == b"B2RF"
    version, n_ch, n_s, period = struct.unpack_from("<HHII", data, 4)
    assert (version, n_ch, n_s, period) == (2, 5, 3, 10_000)
    assert data[16:32] == bytes(16)  # reserved
    assert len(data) == 32 + 20 * 5 + 4 * 5 * 3 + 4
    assert data[32:36] == b"time"
    assert struct.unpack_from("<I", data, len(data) - 4)[0] == zlib.crc32(data[:-4])
    # First sample, channel "pitch" (index 1): round(0.35 * 65536)
    assert struct.unpack_from("<i", data, 32 + 100 + 4)[0] == round(0.35 * 65536)


@given(
    st.lists(
        st.floats(min_value=-32768.0, max_value=32767.99, allow_nan=False),
        min_size=1,
        max_size=50,
    ),
    st.integers(min_value=0, max_value=31),
)
def test_round_trip_property(values: list[float], frac: int) -> None:
    fmt = QFormat(frac)
    values = [v for v in values if fmt.representable(v)] or [0.0]
    t = b2r.from_columns({"x": values}, 1000, formats={"x": fmt})
    assert b2r.decode(b2r.encode(t)) == t
    for v, back in zip(values, b2r.decode(b2r.encode(t)).column("x"), strict=True):
        assert abs(v - back) <= 0.5 / fmt.scale + 1e-12 * abs(v)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encode_refuses_non_finite_naming_channel_and_sample(bad: float) -> None:
    with pytest.raises(ReferenceValueError, match=r"channel 'alt' sample 2"):
        b2r.from_columns({"pitch": [0, 0, 0], "alt": [0, 0, bad]}, 10_000)


def test_encode_refuses_values_outside_the_q_range() -> None:
    with pytest.raises(
        ReferenceValueError, match=r"channel 'alt' sample 1: 40000.0 outside the Q16.16"
    ):
        b2r.from_columns({"alt": [0.0, 40000.0]}, 10_000)


@pytest.mark.parametrize(
    ("columns", "period", "match"),
    [
        ({}, 10_000, "at least one channel"),
        ({"a": [1.0], "b": [1.0, 2.0]}, 10_000, "same, non-zero length"),
        ({"a": []}, 10_000, "same, non-zero length"),
        ({"Bad-Name": [1.0]}, 10_000, "channel name"),
        ({"a": [1.0]}, 0, "sample period"),
        ({f"c{i}": [0.0] for i in range(17)}, 10_000, "exceed the limit"),
    ],
)
def test_encode_refuses_malformed_tables(columns: dict, period: int, match: str) -> None:
    with pytest.raises(ReferenceValueError, match=match):
        b2r.from_columns(columns, period)


def test_decode_refuses_bad_magic() -> None:
    data = bytearray(b2r.encode(_table()))
    data[:4] = b"NOPE"
    with pytest.raises(ReferenceFormatError, match="bad magic"):
        b2r.decode(bytes(data))


def test_decode_refuses_unknown_version() -> None:
    data = bytearray(b2r.encode(_table()))
    struct.pack_into("<H", data, 4, 9)
    with pytest.raises(ReferenceFormatError, match=r"unknown \.b2r version 9"):
        b2r.decode(bytes(data))


@pytest.mark.parametrize("cut", [0, 10, 35, 100, -1])
def test_decode_refuses_truncation(cut: int) -> None:
    data = b2r.encode(_table())
    with pytest.raises(ReferenceFormatError, match="truncated"):
        b2r.decode(data[:cut])


def test_decode_refuses_crc_mismatch_and_trailing_bytes() -> None:
    data = bytearray(b2r.encode(_table()))
    data[40] ^= 0x01
    with pytest.raises(ReferenceFormatError, match="CRC mismatch"):
        b2r.decode(bytes(data))
    with pytest.raises(ReferenceFormatError, match="trailing bytes"):
        b2r.decode(b2r.encode(_table()) + b"\0")


def test_flight_validation_names_missing_channels() -> None:
    t = b2r.from_columns({"pitch": [0.0], "alt": [0.0]}, 10_000)
    with pytest.raises(ReferenceFormatError, match=r"\['tail', 'throttle'\]"):
        b2r.validate_for_flight(t)
    b2r.validate_for_flight(_table())


def test_identity_is_the_trailer_and_tells_tables_apart() -> None:
    a, b = b2r.encode(_table(5)), b2r.encode(_table(6))
    # the identity is zlib's CRC-32 of everything before the trailer: the trailer's value
    assert b2r.identity(a) == zlib.crc32(a[:-4]) == struct.unpack("<I", a[-4:])[0]
    assert b2r.decode(a).identity == b2r.identity(a) == _table(5).identity
    assert b2r.identity(a) != b2r.identity(b)
    # a CRC over the whole file is no identity: zlib's is the same residue for every table
    assert zlib.crc32(a) == zlib.crc32(b) == 0x2144DF1C
    with pytest.raises(ReferenceFormatError, match="CRC mismatch"):
        b2r.identity(a[:-1] + bytes([a[-1] ^ 1]))


def test_version_1_tables_are_read_and_their_old_id_is_ignored() -> None:
    v2 = b2r.encode(_table())
    body = bytearray(v2[:-4])
    struct.pack_into("<H", body, 4, 1)  # version 1 ...
    struct.pack_into("<I", body, 16, 42)  # ... with a planner-chosen id where it kept one
    v1 = bytes(body) + struct.pack("<I", zlib.crc32(body))
    assert b2r.decode(v1) == b2r.decode(v2)
    assert b2r.identity(v1) != b2r.identity(v2)  # different bytes, different tables
