"""Soak slices: a couple of minutes of virtual flight time of telemetry through the ground's
codec and .tlog recorder, in lockstep (the 30-minute runs: python -m bench.reliability soak).
No drops beyond the baud budget, flat memory, every frame of the flight computer in the log."""

from __future__ import annotations

from typing import Any

import pytest

from bench.reliability import soak


def _check(r: dict[str, Any], minutes: float) -> None:
    assert r["virtual_min"] >= minutes
    assert r["flights_done"] >= 3 * minutes  # a 20 s reference flown again and again
    assert r["tx_dropped"] == r["tx_dropped_predicted"] == 0
    assert r["tlog_records"] == r["tlog_records_written"]
    assert r["tlog_undecodable"] == 0 and r["tlog_truncated_bytes"] == 0
    assert r["fc_seq_missing_in_log"] == 0
    assert r["rss_growth_after_first_minute_kib"] < 2048


def test_soak_in_process_two_virtual_minutes() -> None:
    r = soak.inprocess(2.0)
    _check(r, 2.0)
    # the budget plan: B2_CONTROL every tick at 115200 baud unsigned, and all of it arrives
    # (what the stopped board still holds in its TX queue is on its way, not lost)
    assert r["b2_control_sent"] + r["b2_control_queued_at_end"] == r["b2_control_predicted"]
    assert r["b2_control_in_log"] == r["b2_control_sent"]
    assert r["frames_received"] == r["frames_sent_by_fc"]


@pytest.mark.slow
def test_soak_against_the_real_b2fc_one_virtual_minute() -> None:
    r = soak.process(1.0)
    _check(r, 1.0)
    assert r["uart_overruns"] == 0
    assert abs(r["b2_control_in_log"] - r["b2_control_predicted"]) <= 2
