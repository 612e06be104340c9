"""BurstReadFile through the whole flight computer (UART pacing, TX queue, telemetry) on a
virtual clock: outside flight telemetry yields to the burst, in flight it keeps its rates;
nothing is dropped either way."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.fw_rig import FirmwareRig, reference_table
from groundstation.link.ftp import FtpDownload, FtpUpload
from protocols.wire import STAGED_PATH, Fault, FcState

pytestmark = pytest.mark.slow
RAW_S = 48156 * 10 / 115200  # the table's bytes alone at the 8N1 line rate: 4.18 s


def test_outside_flight_telemetry_yields_to_a_burst(tmp_path: Path) -> None:
    rig = FirmwareRig(tmp_path)
    table = reference_table()
    rig.run(FtpUpload(table, STAGED_PATH, baud=115200))
    rig.received.clear()
    res = rig.run(FtpDownload(STAGED_PATH, baud=115200))
    assert res.data == table and res.retransmissions == 0
    # the line is the burst's: 239 of every 266 bytes are the file's (0.898 at most)
    assert RAW_S / 0.898 < res.elapsed_s < RAW_S / 0.85
    got = rig.received
    assert got["Attitude"] == got["ScaledPressure"] == got["ServoOutputRaw"] == 0
    assert got["B2Control"] <= 2  # before the first packet left
    assert got["Heartbeat"] >= 4 and got["B2FcStatus"] >= 8  # liveness and state go on
    assert rig.fw.tx_drops() == 0 and not rig.fw.faults & Fault.TX_DROP
    rig.received.clear()
    for _ in range(500):
        rig.step()
    assert rig.received["Attitude"] >= 4  # the streams are back once the burst is done


def test_in_flight_telemetry_keeps_its_rates_during_a_burst(tmp_path: Path) -> None:
    rig = FirmwareRig(tmp_path)
    table = reference_table()
    rig.fly(table)
    rig.received.clear()
    res = rig.run(FtpDownload(STAGED_PATH, baud=115200))
    assert res.data == table and rig.state() is FcState.FLYING
    got, seconds = rig.received, res.elapsed_s
    assert got["B2Control"] >= 95 * seconds  # every control tick, as without a transfer
    assert got["Attitude"] >= 9 * seconds and got["ServoOutputRaw"] >= 9 * seconds
    assert rig.fw.tx_drops() == 0 and not rig.fw.faults & Fault.TX_DROP
    assert seconds < 4 * RAW_S  # the burst still has what telemetry leaves
