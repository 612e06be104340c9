"""``b2gs params``: engineering units, metadata shown in ``list``, one-line errors."""

from __future__ import annotations

import lzma
from pathlib import Path

import pytest

from firmware_emulator.services.param_metadata import ROM_FILES
from tests.firmware.ground import B2fc
from tests.link.test_cli import run

PARAMETERS = "/component_metadata/parameters.json.xz"


@pytest.mark.parametrize(
    ("argv", "why"),
    [
        (["params", "set", "TRIG_COUNT"], "params set needs a VALUE after TRIG_COUNT"),
        (["params", "get", "PÄRAM"], "parameter name 'PÄRAM' is not 1..16 printable ASCII"),
        (["params", "get", "A" * 17], "is not 1..16 printable ASCII"),
        (["params", "get"], "params get needs NAME"),
        (["params", "get", "TRIG_COUNT", "4"], "params get takes no VALUE"),
        (["params", "list", "TRIG_COUNT"], "params list takes no NAME"),
        (["params", "set", "TRIG_COUNT", "nan"], "parameter value 'nan' is not a number"),
    ],
)
def test_usage_errors_are_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], why: str
) -> None:
    code, out, err = run(capsys, *argv, "--port", "/dev/does-not-exist")
    assert code == 2 and out == ""
    assert why in err.strip().splitlines()[-1]  # argparse: usage, then the one error line


def test_unreadable_or_bad_metadata_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(capsys, "params", "list", "--metadata", str(tmp_path / "none.json"),
                       "--port", "/dev/x")  # fmt: skip
    assert code == 1 and err.count("\n") == 1 and "cannot read parameter metadata" in err
    bad = tmp_path / "bad.json"
    bad.write_bytes(b"{")
    code, _, err = run(capsys, "params", "list", "--metadata", str(bad), "--port", "/dev/x")
    assert code == 1 and err.count("\n") == 1 and "bad.json: not JSON" in err


@pytest.mark.slow
def test_list_get_set_in_engineering_units_with_metadata(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    meta = tmp_path / "parameters.json"
    meta.write_bytes(lzma.decompress(ROM_FILES[PARAMETERS]))  # as `ftp get` + `xz -d` give it
    fc = B2fc(tmp_path / "flash")
    try:
        port = ["--port", fc.paths["telemetry"], "--timeout", "15"]
        code, out, err = run(capsys, "params", "list", "--metadata", str(meta), *port)
        assert code == 0, err
        lines = {line.split(" = ")[0]: line for line in out.splitlines()}
        assert len(lines) == 30
        assert lines["PD_KP_PITCH"].split() == [
            "PD_KP_PITCH", "=", "1.00000", "rad/rad", "0..16", "Pitch", "P", "gain"
        ]  # fmt: skip
        assert "TRIG_ACC = 15.00000 m/s^2" in lines["TRIG_ACC"] and "1..160" in lines["TRIG_ACC"]
        assert "SENS_TO = 0.10 s" in lines["SENS_TO"]
        assert "-1 reversed, 1 normal" in lines["SRV_DIR_L"]
        # without --metadata: the same, from the flight computer's own files by MAVLink FTP
        code, by_ftp, err = run(capsys, "params", "list", *port)
        assert code == 0, err
        assert by_ftp == out
        code, bare, _ = run(capsys, "params", "list", "--no-metadata", *port)
        assert "PD_KP_PITCH = 1\n" in bare and "rad/rad" not in bare

        code, out, err = run(capsys, "params", "set", "PD_KD_PITCH", "0.05", *port)
        assert (code, out) == (0, "PD_KD_PITCH = 0.0500031\n"), err  # the stored value
        code, out, _ = run(capsys, "params", "get", "PD_KD_PITCH", "--metadata", str(meta), *port)
        assert out == "PD_KD_PITCH = 0.05000 rad/(rad/s)\n"
        code, out, _ = run(capsys, "params", "set", "SRV_TRIM_L", "-37", *port)
        assert (code, out) == (0, "SRV_TRIM_L = -37\n")

        code, _, err = run(capsys, "params", "set", "SENS_TO", "0.105", *port)
        assert code == 1 and err.count("\n") == 1
        assert "SENS_TO=0.105 refused: 0.105 is not a whole number" in err
        code, _, err = run(capsys, "params", "get", "NO_SUCH", *port)
        assert code == 1 and "has no parameter 'NO_SUCH'" in err and err.count("\n") == 1
    finally:
        fc.kill()
