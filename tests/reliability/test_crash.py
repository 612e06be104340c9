"""b2fc killed with SIGKILL mid-upload, mid-activation, mid-parameter write and mid-flight:
the flash holds the old or the new table (never a mix), parameters intact, and b2fc starts
again on the same --flash. The ground station killed mid-recording leaves a log readable
to its last whole record (the recorder alone: tests/telemetry/test_tlog.py
::test_sigkill_leaves_every_whole_record)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.reliability.crash import (
    flight_kill_trial,
    ground_kill_trial,
    param_kill_trial,
    upload_kill_trial,
)

pytestmark = pytest.mark.slow


def _restarted_clean(r: dict[str, object]) -> None:
    assert r["flash_params_intact"] and r["boot_params_match"], r
    assert not r["boot_flash_fault"] and r["boot_ref_matches_flash"], r
    assert r["upload_after_restart"], r


@pytest.mark.parametrize("at", [0.5, "activate", "ack"])
def test_kill_during_upload_or_activation_leaves_old_or_new(tmp_path: Path, at: object) -> None:
    r = upload_kill_trial(3, tmp_path, at=at)  # type: ignore[arg-type]
    assert r["exit"] == -9 and r["consistent"], r
    if at == 0.5:
        assert r["flash_active"] == "old"  # the staged file was never activated
    elif at == "ack":
        assert r["flash_active"] == "new"  # acknowledged: it is in flash
    _restarted_clean(r)


def test_kill_during_parameter_writes_leaves_a_whole_params_file(tmp_path: Path) -> None:
    r = param_kill_trial(4, tmp_path)
    assert r["params_bin_value_was_sent"] and r["flash_active"] == "new"  # the one table
    _restarted_clean(r)


def test_kill_mid_flight_then_restart_on_the_same_flash(tmp_path: Path) -> None:
    r = flight_kill_trial(5, tmp_path, after_s=0.4)
    assert r["fly_error"] and "exited" in r["fly_error"]  # the HIL driver saw it go
    assert r["flash_active"] == "new"  # (old == new here: the flown table)
    _restarted_clean(r)


def test_ground_station_killed_mid_recording_leaves_every_whole_record(tmp_path: Path) -> None:
    r = ground_kill_trial(6, tmp_path, record_s=1.5)
    assert r["records"] > 100 and r["undecodable"] == 0
    assert r["fc_seq_gaps"] == 0  # everything received up to the kill is in the log
