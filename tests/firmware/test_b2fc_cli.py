"""The b2fc command: pty lines on stdout, clean stop on SIGTERM/SIGINT, argument errors."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.firmware.ground import B2fc, Peer


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_prints_pty_paths_and_stops_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    flash = tmp_path / "flash"
    fc = B2fc(flash)
    try:
        assert set(fc.paths) == {"telemetry", "hil"}
        assert fc.paths["telemetry"].startswith("/dev/pts/")
        tel = Peer(fc.paths["telemetry"])
        try:
            tel.wait_type("HEARTBEAT")
            tel.send(tel.mav.param_set_encode(1, 1, b"TRIG_COUNT", 4.0, 9))  # REAL32
            tel.wait_type("PARAM_VALUE", param_id="TRIG_COUNT")
        finally:
            tel.close()
        fc.proc.send_signal(sig)
        assert fc.proc.wait(timeout=10) == 0
        assert fc.stderr_text() == ""
    finally:
        fc.kill()
    # flash is consistent: no temporaries, and the next boot reads the value back
    assert not [p for p in flash.rglob(".*.tmp")]
    fc2 = B2fc(flash)
    try:
        tel = Peer(fc2.paths["telemetry"])
        try:
            tel.send(tel.mav.param_request_read_encode(1, 1, b"TRIG_COUNT", -1))
            m = tel.wait_type("PARAM_VALUE", param_id="TRIG_COUNT")
            assert m.param_value == 4.0
            assert "params.bin" not in tel.texts()
        finally:
            tel.close()
        assert fc2.stop() == 0
    finally:
        fc2.kill()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--bogus"], "unrecognized arguments"),
        ([], "--pty or --port"),
        (["--pty", "--baud", "0"], "--baud must be positive"),
        (["--pty", "--sysid", "300"], "--sysid"),
        (["--pty", "--port", "/dev/null"], "not allowed with"),
        (["--pty", "--lockstep"], "--lockstep needs the HIL link"),
    ],
)
def test_bad_arguments_one_line_exit_2(args: list[str], needle: str) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "firmware_emulator.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
