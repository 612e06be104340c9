"""``b2gs logs list | download`` against a running ``b2fc`` holding flight logs in its flash,
and the downloaded logs read by ``b2gs export`` like a ``.tlog``."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import scipy.io

from groundstation.cli.main import main
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.ftp import FtpRefused, FtpUpload
from groundstation.link.service import run_service
from groundstation.telemetry.flightlog import read_flight_log
from protocols import flightlog as fl
from tests.fit.flights import Logged
from tests.link.relay import B2fc, Relay

pytestmark = pytest.mark.slow


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_and_download_by_ftp(
    changed_logs: list[Logged], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flash = tmp_path / "flash"
    (flash / "log").mkdir(parents=True)
    for k, lg in enumerate(changed_logs):  # what two flights left on board
        shutil.copy(lg.path, flash / "log" / fl.log_name(k))
    with Relay() as relay, B2fc(relay.fc.slave_path, flash):
        port = ["--port", relay.ground.slave_path, "--timeout", "15"]
        with Connection(relay.ground.slave_path) as conn:
            conn.wait_heartbeat(15.0)
            logs = FlightComputer(conn).list_flight_logs()
            # the logs are the flight computer's: FTP reads them, never writes them
            with pytest.raises(FtpRefused, match="FILE_PROTECTED"):
                run_service(conn, FtpUpload(b"x", "/log/000000.b2l"))
        paths = [(i.flight, i.path) for i in logs]
        assert paths == [(0, "/log/000000.b2l"), (1, "/log/000001.b2l")]
        code, out, _ = _run(capsys, "logs", "list", *port)
        assert code == 0 and out.splitlines()[-1].startswith("2 flight logs, ")
        got = tmp_path / "got"
        code, out, _ = _run(capsys, "logs", "download", "--all", "--out", str(got), *port)
        assert code == 0
        for k in (0, 1):
            name = fl.log_name(k)
            assert (got / name).read_bytes() == (flash / "log" / name).read_bytes()
        assert out.count("ARMED/DONE/FLYING, reference 0x") == 2
        # the newest by default; an existing file needs --force; a flight not on board: named
        code, _, err = _run(capsys, "logs", "download", "--out", str(got), *port)
        assert code == 1 and "000001.b2l exists" in err
        code, _, err = _run(capsys, "logs", "download", "7", "--out", str(got), *port)
        assert code == 1 and "no flight 7 on the flight computer (it has: 0, 1)" in err


def test_a_downloaded_log_exports_like_a_tlog(
    changed_logs: list[Logged], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """CSV, Parquet and MAT hold the decoded log's SI values (read back by csv, pyarrow and
    scipy, not by our reader)."""
    src = changed_logs[0].path
    log = read_flight_log(src)
    n = len(log)
    for fmt, out in (("csv", tmp_path / "csv"), ("parquet", tmp_path / "pq"),
                     ("mat", tmp_path / "log.mat")):  # fmt: skip
        code, stdout, _ = _run(capsys, "export", str(src), "--format", fmt, "--out", str(out))
        assert code == 0 and "of 3 types" in stdout
    with (tmp_path / "csv" / "FLIGHT_LOG.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n
    assert float(rows[50]["pitch"]) == pytest.approx(log.records["pitch"][50] / 65536)
    assert int(rows[50]["servo_left"]) == log.records["servo_left"][50]
    assert rows[-1]["state_name"] == "DONE"
    table = pq.read_table(tmp_path / "pq" / "FLIGHT_LOG.parquet")
    assert np.allclose(table.column("acc_z").to_numpy(), log.si("acc_z"))
    assert np.allclose(table.column("time_s").to_numpy(), np.arange(n) * 0.01)
    mat = scipy.io.loadmat(tmp_path / "log.mat", squeeze_me=True)
    assert np.allclose(mat["FLIGHT_LOG"]["pressure"].item(), log.si("pressure"))
    header = pq.read_table(tmp_path / "pq" / "FLIGHT_LOG_HEADER.parquet").to_pylist()[0]
    assert header["vehicle"] == "B2" and header["ref_identity"] == log.header.ref_identity
    params = pq.read_table(tmp_path / "pq" / "FLIGHT_LOG_PARAMS.parquet").to_pylist()
    assert {p["name"] for p in params} >= {"TRIG_ACC", "PD_KP_PITCH", "THR_MAX"}
