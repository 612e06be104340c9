"""B2_LATERAL within the telemetry link's budget: at 10 Hz beside B2_CONTROL at 100 Hz."""

from __future__ import annotations

from firmware_emulator.mavlink import Dialect
from firmware_emulator.services.telemetry import (
    B2_CONTROL,
    B2_LATERAL,
    DEFAULT_INTERVALS,
    TELEMETRY_SHARE_PERCENT,
    TelemetryScheduler,
)


def test_the_lateral_stream_leaves_b2_control_every_tick_at_115200_baud() -> None:
    s = TelemetryScheduler(Dialect.load(), 115200, 10_000)
    assert DEFAULT_INTERVALS[B2_LATERAL] == 100_000  # 10 Hz
    assert s.control_divisor == 1  # B2_CONTROL still at 100 Hz
    per_s = sum(s.frame_bytes(m) * 1_000_000 // us for m, us in DEFAULT_INTERVALS.items())
    per_s += s.frame_bytes(B2_CONTROL) * 100
    assert per_s <= 115200 // 10 * TELEMETRY_SHARE_PERCENT // 100
    # at 100 Hz in B2_CONTROL (24 more bytes a frame) it would not fit: why it is its own
    wider = per_s - s.frame_bytes(B2_LATERAL) * 10 + 24 * 100
    assert wider > 115200 // 10 * TELEMETRY_SHARE_PERCENT // 100


def test_set_message_interval_reaches_the_lateral_stream() -> None:
    s = TelemetryScheduler(Dialect.load(), 115200, 10_000)
    assert s.set_interval(B2_LATERAL, 50_000, 0)
    assert s.due(0).count(B2_LATERAL) == 1 and B2_LATERAL not in s.due(40_000)
    assert B2_LATERAL in s.due(50_000)
    assert s.set_interval(B2_LATERAL, -1, 60_000) and B2_LATERAL not in s.due(1_000_000)
