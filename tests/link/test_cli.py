"""``b2gs upload | params | arm | disarm | fly | signing``: exit codes and one-line errors."""

from __future__ import annotations

import io
import os
import random
import stat
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_emulator.board.pty import PtyPair, open_pty_pair
from groundstation.cli import main
from groundstation.link.client import FlightComputer, validate_reference
from groundstation.link.signing import key_from_passphrase, read_key_file
from groundstation.telemetry.tlog import read_frames
from protocols import b2r
from protocols.wire import REF_STORE_BYTES
from tests.link.relay import B2fc, Relay
from tests.link.test_b2fc import reference


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def pty() -> Iterator[PtyPair]:
    with open_pty_pair() as p:
        yield p


def test_port_that_does_not_exist(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "params", "list", "--port", "/dev/does-not-exist")
    assert code == 1 and err.count("\n") == 1
    assert "serial port /dev/does-not-exist does not exist" in err


def test_garbage_at_the_wrong_baud_and_silence(
    pty: PtyPair, capsys: pytest.CaptureFixture[str]
) -> None:
    os.write(pty.master_fd, random.Random(1).randbytes(3000).replace(b"\xfd", b"\x00"))
    code, _, err = run(
        capsys, "arm", "--port", pty.slave_path, "--baud", "57600", "--timeout", "0.5"
    )
    assert code == 1 and err.count("\n") == 1
    assert (
        f"no MAVLink heartbeat from the flight computer within 0.5 s on {pty.slave_path} "
        "at 57600 baud: check the port and baud"
    ) in err
    code, _, err = run(capsys, "disarm", "--port", pty.slave_path, "--timeout", "0.3")
    assert code == 1 and "no MAVLink heartbeat" in err


def test_invalid_reference_is_refused_before_any_port_is_opened(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = reference(10)
    bad = tmp_path / "bad.b2r"
    bad.write_bytes(good[:-1] + bytes([good[-1] ^ 1]))  # CRC broken
    code, _, err = run(capsys, "upload", str(bad), "--port", "/dev/does-not-exist")
    assert code == 1 and err.count("\n") == 1
    assert "bad.b2r is not a valid .b2r: CRC mismatch" in err
    lacking = tmp_path / "lacking.b2r"
    lacking.write_bytes(b2r.encode(b2r.from_columns({"pitch": [0.0]}, 10_000)))
    code, _, err = run(capsys, "upload", str(lacking), "--port", "/dev/does-not-exist")
    assert code == 1 and "lacks required channels" in err
    code, _, err = run(capsys, "upload", str(tmp_path / "none.b2r"), "--port", "/dev/x")
    assert code == 1 and "reference " in err and "none.b2r does not exist" in err


def upload_in_thread(capsys: pytest.CaptureFixture[str], path: str) -> tuple[int, str, str]:
    """``b2gs upload PATH`` with a missing port, given 60 s (a FIFO once hung it forever)."""
    result: list[tuple[int, str, str]] = []
    worker = threading.Thread(
        target=lambda: result.append(run(capsys, "upload", path, "--port", "/dev/does-not-exist")),
        daemon=True,
    )
    worker.start()
    worker.join(60)
    assert result, f"b2gs upload {path} did not return"
    return result[0]


def test_upload_refuses_what_is_not_a_table_it_could_send_before_opening_the_port(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "pipe.b2r"
    os.mkfifo(fifo)
    sparse = tmp_path / "huge.b2r"
    with sparse.open("wb") as f:
        f.truncate(100 * 1024 * 1024)  # 100 MB, no blocks: "read whole" would take them all
    big = tmp_path / "big.b2r"  # a valid table, 4 KiB larger than the store
    big.write_bytes(reference((REF_STORE_BYTES + 4096) // 24))
    assert b2r.decode(big.read_bytes()).n_samples > 2000
    cases = [
        (str(fifo), "is a FIFO, not a regular file"),
        ("/dev/zero", "is a character device, not a regular file"),
        (str(tmp_path), "is a directory, not a regular file"),
        (str(sparse), "is 104857600 bytes, larger than the flight computer's reference store"),
        (str(big), f"larger than the flight computer's reference store ({REF_STORE_BYTES} bytes)"),
    ]
    for path, message in cases:
        code, out, err = upload_in_thread(capsys, path)
        assert code == 1 and out == "" and err.count("\n") == 1, err
        assert message in err and "does-not-exist" not in err  # refused before the port


def test_a_table_larger_than_the_store_is_refused_by_the_library_too() -> None:
    data = reference((REF_STORE_BYTES + 4096) // 24)
    with pytest.raises(b2r.ReferenceFormatError, match="larger than the flight computer's"):
        validate_reference(data)
    # (FlightComputer.upload_reference validates before its first frame: no link needed)
    with pytest.raises(b2r.ReferenceFormatError, match="reference store"):
        FlightComputer(None).upload_reference(data)  # type: ignore[arg-type]


@pytest.mark.slow
def test_upload_of_a_non_utf8_name_to_a_strict_stdout_reports_success(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    name = os.fsdecode(b"launch-\xff.b2r")  # a Latin-1 name on a UTF-8 system
    ref = tmp_path / name
    ref.write_bytes(reference(50))
    strict = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="strict")
    with Relay() as relay, B2fc(relay.fc.slave_path, tmp_path / "flash") as fc:
        with monkeypatch.context() as m:
            m.setattr(sys, "stdout", strict)
            code = main(["upload", str(ref), "--port", relay.ground.slave_path, "--timeout", "15"])
        assert code == 0, capsys.readouterr().err
        assert (fc.flash / "ref" / "active.b2r").read_bytes() == ref.read_bytes()
    strict.flush()
    out = strict.buffer.getvalue().decode()  # type: ignore[attr-defined]
    assert "uploaded " in out and "launch-\\xff.b2r" in out and "active (confirmed" in out


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "arm")[0] == 2  # --port missing
    assert run(capsys, "params", "frobnicate", "--port", "x")[0] == 2
    code, _, err = run(capsys, "params", "set", "TRIG_COUNT", "lots", "--port", "/dev/x")
    assert code == 2 and "'lots' is not a number" in err
    assert run(capsys, "export", "x.tlog", "--format", "xls", "--out", "o")[0] == 2


@pytest.mark.slow
def test_commands_against_b2fc(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref = tmp_path / "ref.b2r"
    ref.write_bytes(reference(500))
    with Relay() as relay, B2fc(relay.fc.slave_path, tmp_path / "flash"):
        port = ["--port", relay.ground.slave_path, "--timeout", "15"]
        code, out, err = run(capsys, "upload", str(ref), *port)
        assert code == 0, err
        assert f"table 0x{b2r.identity(ref.read_bytes()):08x} active" in out and "100 %" in err
        assert run(capsys, "params", "set", "TRIG_COUNT", "4", *port)[:2] == (0, "TRIG_COUNT = 4\n")
        assert run(capsys, "params", "get", "TRIG_COUNT", *port)[:2] == (0, "TRIG_COUNT = 4\n")
        code, out, _ = run(capsys, "params", "list", *port)
        assert code == 0 and "\nTRIG_COUNT = 4  " in out and out.count(" = ") > 10  # + metadata
        code, _, err = run(capsys, "params", "set", "TRIG_COUNT", "-5", *port)
        assert code == 1 and err.count("\n") == 1, err
        assert (
            "refused TRIG_COUNT = -5 (VALUE_OUT_OF_RANGE): TRIG_COUNT=-5 refused: range 1..50"
            in err
        )
        # no sensors (no HIL plant): arming is refused with the flight computer's reasons
        log = tmp_path / "f.tlog"
        code, _, err = run(capsys, "fly", "--log", str(log), *port)
        assert code == 1 and "refused COMPONENT_ARM_DISARM (DENIED): PreArm" in err
        links = {rec.link for rec, _ in read_frames(log)}
        assert links == {0, 3}  # the attempt was recorded, both directions
        assert run(capsys, "disarm", *port)[0] == 0
        # signing: key from a passphrase in the environment, kept in a 0600 file
        key_file = tmp_path / "keys" / "b2.key"
        os.environ["B2_TEST_PASSPHRASE"] = "bat bot signs"
        try:
            code, out, err = run(
                capsys,
                "signing",
                "setup",
                "--key-file",
                str(key_file),
                "--passphrase-env",
                "B2_TEST_PASSPHRASE",
                *port,
            )
        finally:
            del os.environ["B2_TEST_PASSPHRASE"]
        assert code == 0, err
        assert "bat bot signs" not in out + err and read_key_file(key_file).hex() not in out + err
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
        assert read_key_file(key_file) == key_from_passphrase("bat bot signs")
        signed = ["--key-file", str(key_file)]
        assert run(capsys, "params", "get", "TRIG_COUNT", *port, *signed)[:2] == (
            0,
            "TRIG_COUNT = 4\n",
        )
        code, _, err = run(capsys, "params", "get", "TRIG_COUNT", "--port", port[1])
        assert code == 1 and "no answer for parameter 'TRIG_COUNT'" in err
