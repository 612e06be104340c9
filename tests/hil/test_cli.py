"""``b2gs hil`` and ``b2gs demo`` end to end, and their refusals."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.hil import refsim
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.flight import FlightConfig, fly, shared_plant
from groundstation.hil.lockstep import TickRecord
from groundstation.hil.reference import from_bytes
from groundstation.telemetry.tlog import read_records
from tests.hil.turn_ref import turn_reference

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ref_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ref") / "launch.b2r"
    path.write_bytes(refsim.simulated_reference(shared_plant(), duration_s=1.0))
    return path


def test_hil_flies_and_records(ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
                               ) -> None:  # fmt: skip
    log, plot = tmp_path / "f.tlog", tmp_path / "f.png"
    code = main(["hil", "--ref", str(ref_file), "--seed", "4", "--log", str(log),
                 "--plot", str(plot)])  # fmt: skip
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0, captured.err
    assert "trigger: t = " in out and "pitch error: RMS" in out and "real time" in out
    assert plot.stat().st_size > 10_000
    assert len(list(read_records(log))) > 100


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "does not exist"), (b"not a reference at all, sorry", "not a valid .b2r")],
)
def test_hil_refuses_a_bad_reference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None, message: str
) -> None:
    path = tmp_path / "bad.b2r"
    if content is not None:
        path.write_bytes(content)
    assert main(["hil", "--ref", str(path)]) == 1
    assert message in capsys.readouterr().err


def test_hil_reports_a_flight_computer_that_will_not_start(
    ref_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["hil", "--ref", str(ref_file), "--b2fc", "/bin/false"]) == 1
    assert "flight computer exited" in capsys.readouterr().err


def test_monte_carlo_draws_figure_6(ref_file: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    code = main(["hil", "--ref", str(ref_file), "--runs", "3", "--workers", "2",
                 "--out", str(tmp_path), "--log-all"])  # fmt: skip
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0, captured.err
    assert "3/3 flights triggered" in out
    assert (tmp_path / "fig6.png").stat().st_size > 10_000
    assert sorted(p.name for p in (tmp_path / "tlogs").iterdir()) == [
        "flight-0000.tlog", "flight-0001.tlog", "flight-0002.tlog"]  # fmt: skip


def test_an_unknown_executor_is_refused(ref_file: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:  # fmt: skip
    assert main(["hil", "--ref", str(ref_file), "--runs", "2", "--executor", "cluster9"]) == 1
    assert "Dask scheduler address" in capsys.readouterr().err


def test_demo_writes_its_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "demo"
    assert main(["demo", "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    for name in ("launch.b2r", "flight.tlog", "flight.csv", "fig6.png", "tlog-csv"):
        assert (out_dir / name).exists() and str(out_dir / name) in out
    assert (out_dir / "tlog-csv" / "B2_CONTROL.csv").stat().st_size > 1000
    rows = list(csv.DictReader((out_dir / "flight.csv").open()))
    followed = [r for r in rows if r["pitch_ref_deg"]]
    assert len(followed) > 50
    # the flown pitch stays near the reference it followed (within the flapping ripple)
    err = [abs(float(r["pitch_deg"]) - float(r["pitch_ref_deg"])) for r in followed]
    assert max(err) < 45.0 and sum(err) / len(err) < 20.0


def test_interrupted_flight_leaves_no_flight_computer(ref_file: Path) -> None:
    ref = from_bytes(ref_file.read_bytes())
    started: list[FcProcess] = []

    def interrupt(rec: TickRecord) -> None:
        if rec.time_usec > 200_000:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fly(ref, FlightConfig(seed=1), on_started=started.append, on_tick=interrupt)
    pid = started[0].pid
    assert pid is not None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_demo_turn_flies_the_turn_and_draws_figure_5(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = turn_reference()  # planned (or read from the cache) outside the timed command
    out_dir = tmp_path / "demo"
    assert main(["demo", "--turn", "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    for name in ("turn.b2r", "flight.tlog", "flight.csv", "fig5.png", "tlog-csv"):
        assert (out_dir / name).exists() and str(out_dir / name) in out
    assert "yaw: final" in out and "flight computer state DONE" in out
    assert (out_dir / "tlog-csv" / "B2_LATERAL.csv").stat().st_size > 500
    rows = [r for r in csv.DictReader((out_dir / "flight.csv").open()) if r["yaw_ref_deg"]]
    assert len(rows) >= 100 * ref.duration_s  # the whole turn at 100 Hz
    # the flown heading follows the planned one through the turn (15 deg at the end, at most)
    assert abs(float(rows[-1]["yaw_deg"]) - float(rows[-1]["yaw_ref_deg"])) < 15.0
    assert (out_dir / "fig5.png").stat().st_size > 30_000


def test_monte_carlo_of_a_turn_draws_its_band(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = tmp_path / "turn.b2r"
    ref.write_bytes(turn_reference().data)
    code = main(["hil", "--ref", str(ref), "--runs", "2", "--workers", "2", "--out",
                 str(tmp_path)])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "2/2 flights triggered" in captured.out
    assert "final yaw error" in captured.out
    assert (tmp_path / "fig5.png").stat().st_size > 30_000


def test_demo_turn_refuses_a_launch_reference(
    ref_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", "--turn", "--ref", str(ref_file), "--out", str(tmp_path)]) == 1
    assert "not a turn" in capsys.readouterr().err
    assert not (tmp_path / "flight.tlog").exists()
