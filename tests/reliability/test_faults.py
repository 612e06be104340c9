"""Faults on the line during upload and flight (virtual bench: firmware in-process, seeded
LinkModel faults both ways), and the link lost mid-flight against the real b2fc with a
reconnecting Connection. Extends tests/link/test_b2fc.py (one upload through 1 % loss, a
cut upload) and tests/link/test_connection.py (reconnect by path)."""

from __future__ import annotations

import pytest

from bench.reliability.faults import flight_trial, upload_trial
from bench.reliability.linkloss import run as linkloss


@pytest.mark.parametrize(("kind", "rate"), [("drop", 0.001), ("drop", 0.01), ("flip", 0.01),
                                             ("burst", 0.05)])  # fmt: skip
def test_upload_through_faults_is_bit_exact(kind: str, rate: float) -> None:
    r = upload_trial(kind, rate, seed=1)
    assert r["outcome"] == "ok", r
    assert rate < 0.01 or r["retransmissions"] > 0  # the faults did bite


def test_upload_that_cannot_finish_keeps_the_old_table() -> None:
    r = upload_trial("drop", 0.05, seed=1, max_s=60.0)
    assert r["outcome"] == "failed" and r["error"], r  # never "mixed"


@pytest.mark.parametrize(("kind", "rate", "seed"), [("drop", 0.01, 1), ("flip", 0.01, 1),
                                                     ("burst", 0.05, 1)])  # fmt: skip
def test_flight_through_faults_finishes_on_board_and_the_log_stays_readable(
    kind: str, rate: float, seed: int
) -> None:
    r = flight_trial(kind, rate, seed)
    assert r["setup_error"] is None, r
    assert r["flew"] and r["fc_final_state"] == 5  # DONE, whatever the line did
    assert r["actuator_answers_missing"] == 0  # every tick answered
    assert r["tlog_records_read"] == r["tlog_records_written"] and r["tlog_undecodable"] == 0
    assert r["tlog_truncated_bytes"] == 0 and r["tx_dropped"] == 0
    # received = sent - lost on the line, nothing else (seq numbers agree)
    # (frames lost before the first or after the last one received are not in the span)
    assert abs(r["frames_sent_by_fc"] - r["frames_received"] - r["seq_lost"]) <= 3
    if r["b2_control_loss_predicted"] is not None:
        assert abs(r["b2_control_loss"] - r["b2_control_loss_predicted"]) < 0.06


def test_line_dead_mid_flight_the_flight_goes_on_and_logging_resumes() -> None:
    r = flight_trial("drop", 0.0, seed=0, cut_s=1.0)
    assert r["flew"] and r["fc_final_state"] == 5 and r["actuator_answers_missing"] == 0
    assert 0.99 <= r["largest_rx_gap_s"] <= 1.05  # the outage, and then records again
    assert r["seq_lost"] == 0  # 8-bit numbers: whole laps lost in a cut look like none
    assert abs(r["b2_control_sent"] - r["b2_control_received"] - 100) <= 1  # 1 s of ticks


@pytest.mark.slow
def test_real_link_unplugged_mid_flight_reconnects_and_records_again() -> None:
    r = linkloss(outage_s=1.0, seed=2, speed=2.0)
    assert r["link_error"] == "LinkError" and r["reconnects"] == 1
    assert r["fc_final_state"] == 5 and r["ticks_contiguous"]  # flown on board throughout
    assert r["fc_ticks_during_outage"] >= 100
    assert r["tlog_records_read"] == r["tlog_records"] and r["tlog_undecodable"] == 0
    assert r["state_before_gap"] == 4 and r["tlog_gap_s"] >= 1.0
    # the flight's clock ran on (virtual time, 2x the host's at speed 2)
    assert abs(r["t_ref_jump_s"] - 2.0 * r["tlog_gap_s"]) < 0.3
