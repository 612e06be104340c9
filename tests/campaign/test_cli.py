"""``b2gs sweep`` refuses bad input with one line naming the cause, before any flight."""

from __future__ import annotations

import math
from pathlib import Path

import distributed
import pytest

from groundstation.campaign import runner
from groundstation.cli import main
from groundstation.hil import refsim
from groundstation.hil.flight import shared_plant


@pytest.fixture(scope="module")
def ref_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ref") / "sim.b2r"
    path.write_bytes(refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5)))
    return path


def refused(capsys: pytest.CaptureFixture[str], out: Path, *argv: str) -> str:
    assert main(["sweep", "--out", str(out), *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("b2gs sweep: error: ")
    assert not out.exists()  # nothing flown, nothing written
    return err


@pytest.mark.parametrize(
    ("axis", "cause"),
    [
        (["--speed", "11:7:0.5"], "speed 11:7:0.5 is inverted (stop below start): write 7:11:0.5"),
        (["--angle", "-6:6:0"], "angle -6:6:0: the step must be > 0"),
        (["--speed", ":"], "speed ':': give START:STOP:STEP"),
        (["--throw", ""], "throw '': give START:STOP:STEP"),
        (["--fc", "TRIG_COUNT"], "fc parameter 'TRIG_COUNT': write NAME=VALUES"),
        (["--plant", "servo_tau=0.01"], "plant parameter servo_tau does not exist (the plant"),
        (["--plant", "servo_tau_pos_s=-0.01"], "servo_tau_pos_s = -0.01 out of range"),
        (["--band", "spin=3", "--speed", "8,9"], "--band 'spin=3': name an axis of the sweep"),
    ],
)
def test_bad_axes(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], axis: list[str],
    cause: str,
) -> None:  # fmt: skip
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), *axis)
    assert cause in err


def test_a_sweep_larger_than_stated_needs_yes(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), "--speed", "7:11:0.5",
                  "--angle", "-6:6:1", "--runs", "20")  # fmt: skip
    assert "the sweep is 2340 flights (117 points x 20 runs), more than --max-flights 2000" in err
    assert "--yes" in err


@pytest.mark.slow
def test_flight_computer_parameters_are_tried_on_a_b2fc_first(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), "--fc", "TRIG_CNT=3,4")
    assert "the flight computer has no parameter 'TRIG_CNT' (it has: " in err
    assert "TRIG_COUNT" in err
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), "--fc", "TRIG_COUNT=3,999")
    assert "fc.TRIG_COUNT = 999: flight computer refused TRIG_COUNT = 999" in err


def test_an_unreachable_scheduler_is_named(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 0.5)
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), "--speed", "8",
                  "--executor", "tcp://127.0.0.1:9")  # fmt: skip
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err
    err = refused(capsys, tmp_path / "out", "--ref", str(ref_file), "--executor", "cluster9")
    assert "executor 'cluster9': use 'local' or a Dask scheduler address" in err
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as empty:
        err = refused(capsys, tmp_path / "out", "--ref", str(ref_file),
                      "--executor", empty.scheduler_address)  # fmt: skip
    assert f"the Dask scheduler at {empty.scheduler_address} has no workers" in err


def test_an_output_holding_files_of_ours_but_no_campaign_is_refused(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "flights.parquet").write_bytes(b"not ours")
    assert main(["sweep", "--out", str(out), "--ref", str(ref_file), "--runs", "1"]) == 1
    err = capsys.readouterr().err
    assert "holds flights.parquet but no campaign.json; pass --force" in err
    assert (out / "flights.parquet").read_bytes() == b"not ours"
