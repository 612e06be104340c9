"""The parser on whole streams: chunking, garbage, truncation, bad CRC, property tests."""

from __future__ import annotations

import dataclasses
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emulator.mavlink import (
    MAX_FRAME_LEN,
    Frame,
    Parser,
    ParserCounters,
    Serializer,
    SigningConfig,
)
from firmware_emulator.mavlink.crc import crc16
from tests.codec.peer import DIALECT, MAV, pymav_pack

NO_STX = bytes(b for b in range(256) if b not in (0xFD, 0xFE))


def clean(data: bytes) -> bool:
    """No start byte after the first (so rescanning a broken frame finds nothing in it)."""
    return 0xFD not in data[1:] and 0xFE not in data[1:]


def valid_frames(count: int, seed: int = 0) -> list[bytes]:
    rng = random.Random(seed)
    ser = Serializer(DIALECT, 1, 1)
    out = []
    for k in range(count):
        kind = k % 4
        if kind == 0:
            out.append(ser.pack("HEARTBEAT", type=2, custom_mode=rng.randrange(1 << 32)))
        elif kind == 1:
            xs = {n: rng.uniform(-20, 20) for n in ("xacc", "yacc", "zacc", "xgyro", "ygyro")}
            out.append(ser.pack("HIL_SENSOR", time_usec=rng.randrange(1 << 40), **xs))
        elif kind == 2:
            out.append(ser.pack("STATUSTEXT", severity=6, text=b"t%d" % k))
        else:
            pl = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 251)))
            out.append(ser.pack("FILE_TRANSFER_PROTOCOL", target_system=1, payload=pl))
    return out


def feed_in_chunks(stream: bytes, size: int) -> tuple[list[Frame], ParserCounters, int]:
    p = Parser(DIALECT)
    frames: list[Frame] = []
    for i in range(0, len(stream), size):
        frames += p.feed(stream[i : i + size])
    return frames, p.counters, p.pending


def hostile_stream() -> tuple[bytes, list[bytes], ParserCounters]:
    """Valid frames with each kind of damage between them, and the counters expected."""
    rng = random.Random(7)
    good = valid_frames(24, seed=3)
    ser = Serializer(DIALECT, 1, 1)
    truncated = ser.pack("HEARTBEAT", type=1, custom_mode=0x01020304)[:15]
    bad_crc = bytearray(ser.pack("ATTITUDE", roll=0.5, pitch=0.25, yaw=1.0, time_boot_ms=9))
    bad_crc[12] ^= 0x10
    bad_incompat = bytes((0xFD, 9, 0x02, 0, 0, 1, 1, 0, 0, 0)) + bytes(11)
    unknown = bytes((0xFD, 1, 0, 0, 0, 1, 1)) + (52599).to_bytes(3, "little") + b"\x05"
    unknown += crc16(unknown[1:]).to_bytes(2, "little")
    mav1 = MAV.MAVLink(None, 255, 190)
    v1 = bytes(MAV.MAVLink_heartbeat_message(1, 2, 3, 4, 5, 3).pack(mav1, force_mavlink1=True))
    garbage = bytes(rng.choice(NO_STX) for _ in range(37))
    for damaged in (truncated, bytes(bad_crc), bad_incompat, unknown):
        assert clean(damaged)
    assert v1[0] == 0xFE
    pieces = [garbage]
    for k, frame in enumerate(good):
        pieces.append(frame)
        pieces.append((truncated, bytes(bad_crc), bad_incompat, unknown, v1, garbage)[k % 6])
    stream = b"".join(pieces) + bytes(MAX_FRAME_LEN)  # idle line: flushes any candidate
    n = len(good) // 6
    dropped = (
        len(garbage) * (n + 1)
        + len(truncated) * n
        + len(bad_crc) * n
        + len(bad_incompat) * n
        + len(unknown) * n
        + len(v1) * n
        + MAX_FRAME_LEN
    )
    counters = ParserCounters(
        frames_ok=len(good),
        bad_crc=2 * n,
        unknown_id=n,
        bad_incompat=n,
        mavlink1=n,
        dropped_bytes=dropped,
    )  # bad_crc: the bit-flipped frame and the truncated one (which swallowed the next frame's
    # bytes as its payload) each fail once
    return stream, good, counters


def test_hostile_stream_exact_counters() -> None:
    stream, good, counters = hostile_stream()
    frames, got, pending = feed_in_chunks(stream, len(stream))
    assert [f.raw for f in frames] == good
    assert got == counters and pending == 0


def test_every_chunk_size_gives_the_same_frames_and_counters() -> None:
    stream, good, counters = hostile_stream()
    for size in range(1, 301):
        frames, got, pending = feed_in_chunks(stream, size)
        assert [f.raw for f in frames] == good, size
        assert (got, pending) == (counters, 0), size


def test_parse_char_matches_feed_including_two_frames_from_one_byte() -> None:
    # A false candidate (known id, claimed length 255) hides two short frames; both are
    # complete when the candidate's last byte arrives and its CRC fails.
    fake = bytes((0xFD, 255, 0, 0, 0, 1, 1, 0, 0, 0))
    two = valid_frames(1)[0] * 2
    stream = fake + two + bytes(300)
    p = Parser(DIALECT)
    got = []
    per_byte = []
    for b in stream:
        f = p.parse_char(b)
        per_byte.append(f is not None)
        if f is not None:
            got.append(f.raw)
    assert got == [two[:21], two[21:]]
    assert per_byte.index(True) == 10 + 255 + 2 - 1  # delivered when the fake one failed
    assert p.counters.bad_crc == 1 and p.counters.frames_ok == 2


def test_pymavlink_stream_in_every_chunk_size() -> None:
    mav = MAV.MAVLink(None, 1, 26)
    stream = b"".join(
        pymav_pack(
            mav,
            "HIL_ACTUATOR_CONTROLS",
            {"time_usec": k * 10_000, "controls": [k / 100] * 16, "mode": 129, "flags": 1},
        )
        for k in range(40)
    )
    reference, counters, _ = feed_in_chunks(stream, 1)
    assert [f.fields["time_usec"] for f in reference] == [k * 10_000 for k in range(40)]
    for size in (2, 3, 7, 64, 81, 82, 299, 300):
        frames, c, _ = feed_in_chunks(stream, size)
        assert frames == reference and c == counters


def test_pending_is_bounded_by_one_frame() -> None:
    p = Parser(DIALECT)
    p.feed(valid_frames(4)[3][:-1])
    assert 0 < p.pending < MAX_FRAME_LEN
    p.reset()
    assert p.pending == 0


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=2000), size=st.integers(1, 300))
def test_arbitrary_bytes_never_raise_and_every_byte_is_accounted(data: bytes, size: int) -> None:
    frames, c, pending = feed_in_chunks(data, size)
    assert sum(len(f.raw) for f in frames) + c.dropped_bytes + pending == len(data)
    assert pending < MAX_FRAME_LEN
    whole, c1, pending1 = feed_in_chunks(data, len(data) or 1)
    assert (whole, c1, pending1) == (frames, c, pending)


@settings(max_examples=150, deadline=None)
@given(gaps=st.lists(st.binary(max_size=60), min_size=9, max_size=9), size=st.integers(1, 300))
def test_valid_frames_survive_any_garbage_between_them(gaps: list[bytes], size: int) -> None:
    """Guaranteed for arbitrary garbage (0xFD and 0xFE included), up to a 2**-16 CRC
    collision per false candidate: no valid frame is lost, and frames come in order.

    When the garbage has no start byte, also nothing else is delivered and every garbage byte
    is counted as dropped. The idle tail lets a false candidate in the last gap fail.
    """
    good = valid_frames(8, seed=len(gaps[0]))
    stream = b"".join(g + f for g, f in zip(gaps, good, strict=False)) + gaps[8]
    stream += bytes(MAX_FRAME_LEN)
    frames, c, pending = feed_in_chunks(stream, size)
    assert [f.raw for f in frames] == good
    assert pending == 0
    if all(clean(b"\x00" + g) for g in gaps):
        assert c.dropped_bytes == sum(map(len, gaps)) + MAX_FRAME_LEN
        assert c == ParserCounters(frames_ok=8, dropped_bytes=c.dropped_bytes)


def test_frames_and_counters_are_immutable() -> None:
    p = Parser(DIALECT)
    (f,) = p.feed(valid_frames(1)[0])
    with pytest.raises(TypeError):
        f.fields["type"] = 3  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.counters.frames_ok = 0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.seq = 1  # type: ignore[misc]


@settings(max_examples=200, deadline=None)
@given(
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 7)), max_size=12),
    size=st.integers(1, 300),
    require=st.booleans(),
)
def test_damaged_signed_stream_never_raises(
    flips: list[tuple[int, int]], size: int, require: bool
) -> None:
    """Signed and unsigned frames with random bit flips through a signing parser."""
    key = bytes(range(32))
    signer = Serializer(DIALECT, 255, 190, signing=SigningConfig(key, 0, 1000))
    plain = Serializer(DIALECT, 255, 190)
    stream = bytearray()
    for k, raw in enumerate(valid_frames(12)):
        ser = signer if k % 3 else plain
        stream += ser.pack("COMMAND_LONG", command=400 + k, param1=1.0, confirmation=k)
        stream += raw
    for pos, bit in flips:
        stream[pos % len(stream)] ^= 1 << bit
    p = Parser(DIALECT, signing=SigningConfig(key, 0, 0, require_signed=require))
    frames = []
    for i in range(0, len(stream), size):
        frames += p.feed(bytes(stream[i : i + size]))
    assert sum(len(f.raw) for f in frames) + p.counters.dropped_bytes + p.pending == len(stream)
    if not flips:
        signed = [f for f in frames if f.signed]
        assert len(signed) == 8 and all(f.name == "COMMAND_LONG" for f in signed)
        assert len(frames) == (8 if require else 24)
