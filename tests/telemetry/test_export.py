"""b2gs export / plot on synthetic logs; values checked against the SI values put in."""

from __future__ import annotations

import csv
import io
import zipfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import scipy.io

from groundstation.cli import main
from groundstation.cli.telemetry import FORMATS
from groundstation.telemetry import export
from groundstation.telemetry.plots import NoFlightDataError, load_flight, plot_flights
from protocols import b2r
from tests.telemetry.synth import T0_US, alt_ref, make_log, pitch_ref

Q = 65536


def expected_pitch(k: int) -> float:
    t = (k + 1) * 0.01
    return round((pitch_ref(t) + 0.02) * Q) / Q


@pytest.fixture
def log(tmp_path: Path) -> Path:
    path = tmp_path / "flight.tlog"
    make_log(path, 50)
    return path


def test_formats_agree_with_the_module() -> None:
    assert FORMATS == export.FORMATS


def test_csv_directory_has_one_table_per_message_in_si(log: Path, tmp_path: Path) -> None:
    out = tmp_path / "csv"
    assert main(["export", str(log), "--format", "csv", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "B2_CONTROL.csv",
        "B2_FC_STATUS.csv",
        "HEARTBEAT.csv",
        "PARAM_VALUE.csv",
        "STATUSTEXT.csv",
    ]
    rows = list(csv.DictReader((out / "B2_CONTROL.csv").open()))
    assert len(rows) == 50
    assert float(rows[0]["time_s"]) == pytest.approx((T0_US + 10_000) / 1e6)
    assert int(rows[3]["time_boot_ms"]) == 10_030
    assert float(rows[3]["pitch_meas"]) == expected_pitch(3)  # rad, exact from Q16.16
    assert float(rows[3]["alt_ref"]) == round(alt_ref(0.04) * Q) / Q
    assert float(rows[3]["t_ref_s"]) == 0.04
    assert rows[0]["link"] == "0" and rows[0]["sysid"] == "1"
    hb = list(csv.DictReader((out / "HEARTBEAT.csv").open()))
    assert [r["link"] for r in hb] == ["3", "0"]  # sent by us, then received
    status = list(csv.DictReader((out / "STATUSTEXT.csv").open()))
    assert status[0]["text"] == "armed"


def test_csv_zip(log: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.zip"
    assert main(["export", str(log), "--format", "csv", "--out", str(out)]) == 0
    with zipfile.ZipFile(out) as z:
        text = z.read("B2_FC_STATUS.csv").decode()
    (row,) = csv.DictReader(io.StringIO(text))
    assert row["state"] == "5" and row["ref_id"] == "42"


def test_parquet_and_mat(log: Path, tmp_path: Path) -> None:
    assert main(["export", str(log), "--format", "parquet", "--out", str(tmp_path / "pq")]) == 0
    table = pq.read_table(tmp_path / "pq" / "B2_CONTROL.parquet")
    assert table.num_rows == 50
    assert table.column("pitch_meas").to_pylist()[7] == expected_pitch(7)
    assert table.schema.field("time_boot_ms").type == "int64"
    mat_path = tmp_path / "f.mat"
    assert main(["export", str(log), "--format", "mat", "--out", str(mat_path)]) == 0
    mat = scipy.io.loadmat(mat_path, squeeze_me=True, struct_as_record=False)
    ctl = mat["B2_CONTROL"]
    assert ctl.time_s.shape == (50,)
    assert ctl.pitch_meas[7] == expected_pitch(7)
    assert np.all(np.diff(ctl.time_s) > 0)
    assert mat["PARAM_VALUE"].param_id == "PD_KP_PITCH"


def test_truncated_last_record_is_skipped(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = log.read_bytes()
    log.write_bytes(data[:-5])  # cut inside the last record (B2_FC_STATUS)
    out = tmp_path / "t.mat"
    assert main(["export", str(log), "--format", "mat", "--out", str(out)]) == 0
    assert "skipped a truncated last record" in capsys.readouterr().err
    assert "B2_FC_STATUS" not in scipy.io.loadmat(out)


def test_missing_log_fails_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["export", str(tmp_path / "nope.tlog"), "--format", "csv", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "log " in err and "nope.tlog does not exist" in err
    assert list(tmp_path.iterdir()) == []


def test_plot_against_log_and_b2r_reference(log: Path, tmp_path: Path) -> None:
    trace = load_flight(log)
    assert trace.t_s[0] == 0.01 and len(trace.t_s) == 50
    assert trace.pitch[0] == expected_pitch(0)
    fig = tmp_path / "fig.png"
    assert main(["plot", str(log), "--out", str(fig)]) == 0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    n = 60
    table = b2r.from_columns(
        {
            "time": [k * 0.01 for k in range(n)],
            "pitch": [pitch_ref(k * 0.01) for k in range(n)],
            "alt": [alt_ref(k * 0.01) for k in range(n)],
            "tail": [0.0] * n,
            "throttle": [0.8] * n,
        },
        10_000,
    )
    ref = tmp_path / "ref.b2r"
    ref.write_bytes(b2r.encode(table))
    second = tmp_path / "second.tlog"
    make_log(second, 40, pitch_offset=-0.03)
    fig2 = tmp_path / "fig2.svg"
    out = plot_flights([log, second], fig2, reference=ref)
    svg = out.read_text()
    assert "min-max of 2 flights" in svg and "reference" in svg


def test_plot_without_flight_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "e.tlog"
    make_log(empty, 0)
    with pytest.raises(NoFlightDataError):
        load_flight(empty)
    assert main(["plot", str(empty), "--out", str(tmp_path / "f.png")]) == 1
    assert "no B2_CONTROL after a launch trigger" in capsys.readouterr().err
    assert not (tmp_path / "f.png").exists()
