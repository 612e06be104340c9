"""The paced serial line model: exact timing, transparency, seeded faults and their rates."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.hil.line import (
    DuplexLink,
    FaultConfig,
    LinkConfigError,
    LinkModel,
    VirtualClock,
)


def byte_us(baud: int) -> Fraction:
    return Fraction(10 * 1_000_000, baud)


def test_thousand_bytes_at_115200_take_86_8_ms() -> None:
    clock = VirtualClock()
    line = LinkModel(115200, clock)
    done = line.write(bytes(1000))
    assert done == 86806  # 86805.56 us, readable from the next whole microsecond
    assert len(line.read(86805)) == 999
    assert line.next_arrival_us() == 86806
    assert line.read(86806) == b"\x00"
    assert line.next_arrival_us() is None and line.in_flight == 0


def test_read_uses_the_clock_and_writes_queue_behind_each_other() -> None:
    clock = VirtualClock(1000)
    line = LinkModel(9600, clock)  # 1041.67 us per byte
    line.write(b"ab")
    clock.advance(500)
    line.write(b"c")  # line still busy: starts after "b"
    assert line.read() == b""
    clock.advance_to(1000 + 1042)
    assert line.read() == b"a"
    clock.advance_to(1000 + 3125)
    assert line.read() == b"bc"
    clock.advance(10_000)  # idle line: a new write starts now, not in the past
    assert line.write(b"d") == clock.now_us + 1042


ops = st.lists(
    st.tuples(st.integers(0, 3000), st.one_of(st.none(), st.binary(max_size=50))), max_size=40
)


@settings(max_examples=150, deadline=None)
@given(baud=st.sampled_from([3, 9600, 57600, 115200, 921600, 1_000_000]), ops=ops)
def test_no_faults_output_equals_input_with_exact_timing(
    baud: int, ops: list[tuple[int, bytes | None]]
) -> None:
    """Interleaved writes and reads (None) at random times against an exact rational model."""
    clock = VirtualClock()
    line = LinkModel(baud, clock)
    expected: list[tuple[int, int]] = []  # (arrival us, byte)
    free = Fraction(0)
    got = b""
    for gap, data in ops:
        clock.advance(gap)
        if data is None:
            due = bytes(b for a, b in expected[len(got) :] if a <= clock.now_us)
            assert line.read() == due
            got += due
            continue
        start = max(free, Fraction(clock.now_us))
        expected += [(math.ceil(start + (k + 1) * byte_us(baud)), b) for k, b in enumerate(data)]
        free = start + len(data) * byte_us(baud)
        assert line.write(data) == math.ceil(free)
        if len(got) < len(expected):
            assert line.next_arrival_us() == expected[len(got)][0]
    got += line.read(10**12)
    assert got == b"".join(d for _, d in ops if d is not None)
    assert line.counters.bytes_delivered == line.counters.bytes_written == len(got)


def noisy(seed: int = 0, **kw: Any) -> tuple[bytes, LinkModel]:
    clock = VirtualClock()
    line = LinkModel(115200, clock, FaultConfig(**kw), seed=seed)
    data = bytes(range(256)) * 80  # 20,480 bytes
    for i in range(0, len(data), 1000):
        line.write(data[i : i + 1000])
    return data, line


def test_same_seed_same_faults_other_seed_other_faults() -> None:
    kw: dict[str, Any] = {
        "drop": 0.01,
        "bitflip": 0.01,
        "duplicate": 0.01,
        "burst_prob": 0.001,
        "burst_len": 8,
    }
    _, a = noisy(**kw)
    _, b = noisy(**kw)
    _, c = noisy(**kw, seed=1)
    out_a, out_b, out_c = a.read(10**9), b.read(10**9), c.read(10**9)
    assert out_a == out_b and a.counters == b.counters
    assert out_a != out_c


def within(observed: int, n: int, p: float, sigmas: float = 5.0) -> bool:
    return abs(observed - n * p) <= sigmas * math.sqrt(n * p * (1 - p)) + 1


@pytest.mark.parametrize("p", [0.001, 0.02, 0.2])
def test_drop_rate(p: float) -> None:
    data, line = noisy(drop=p)
    out = line.read(10**9)
    assert within(line.counters.dropped, len(data), p)
    assert len(out) == len(data) - line.counters.dropped


def test_bitflip_rate_flips_exactly_one_bit() -> None:
    data, line = noisy(bitflip=0.05)
    out = line.read(10**9)
    assert len(out) == len(data)
    flips = [bin(a ^ b).count("1") for a, b in zip(data, out, strict=True) if a != b]
    assert set(flips) == {1}
    assert len(flips) == line.counters.bitflips and within(len(flips), len(data), 0.05)


def test_duplicate_rate_and_extra_line_time() -> None:
    data, line = noisy(duplicate=0.03)
    out = line.read(10**9)
    d = line.counters.duplicated
    assert len(out) == len(data) + d and within(d, len(data), 0.03)
    dedup = bytearray()
    for b in out:  # the input is strictly cyclic, so a repeat is always a duplicate
        if not dedup or b != dedup[-1]:
            dedup.append(b)
    assert bytes(dedup) == data


def test_bursts_lose_burst_len_bytes_each() -> None:
    data, line = noisy(burst_prob=0.002, burst_len=16)
    out = line.read(10**9)
    c = line.counters
    assert c.bursts > 0 and within(c.bursts, len(data) - c.burst_dropped + c.bursts, 0.002)
    assert c.burst_dropped <= 16 * c.bursts and c.burst_dropped > 16 * (c.bursts - 1)
    assert len(out) == len(data) - c.burst_dropped


def test_dropped_bytes_still_take_line_time() -> None:
    clock = VirtualClock()
    line = LinkModel(1_000_000, clock, FaultConfig(drop=0.5), seed=3)
    done = line.write(bytes(100))
    assert done == 1000  # 100 bytes x 10 us, lost or not
    line2 = LinkModel(1_000_000, clock, FaultConfig(drop=0.5), seed=3)
    line2.write(bytes(100))
    assert line2.read(1000) == line.read(10**9)


def test_delay_shifts_every_arrival() -> None:
    clock = VirtualClock()
    line = LinkModel(1_000_000, clock, FaultConfig(delay_us=2500))
    assert line.write(b"xyz") == 2530
    assert line.next_arrival_us() == 2510
    assert line.read(2519) == b"x" and line.read(2530) == b"yz"


def test_duplex_directions_are_independent() -> None:
    clock = VirtualClock()
    link = DuplexLink(115200, clock, faults_ba=FaultConfig(drop=1.0))
    link.a.write(b"ping")
    link.b.write(b"pong")
    assert link.next_arrival_us() == 87
    clock.advance(1000)
    assert link.b.read() == b"ping" and link.a.read() == b""
    assert link.b_to_a.counters.dropped == 4


def test_bad_configs_refused() -> None:
    with pytest.raises(LinkConfigError, match="drop"):
        FaultConfig(drop=1.5)
    with pytest.raises(LinkConfigError, match="burst_len"):
        FaultConfig(burst_prob=0.1)
    with pytest.raises(LinkConfigError, match="baud"):
        LinkModel(0, VirtualClock())
    with pytest.raises(ValueError, match="back"):
        VirtualClock().advance(-1)
