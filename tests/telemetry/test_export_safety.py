"""``b2gs export`` and ``b2gs plot`` never destroy what they did not make (issue 14, items
6, 8 and 10), against real files; Parquet read back with pyarrow and compared with
pymavlink's own reading of the same log."""

from __future__ import annotations

import hashlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil

from groundstation.cli import main
from groundstation.telemetry.tlog import TlogWriter
from protocols import b2r, dialect
from tests.telemetry.synth import make_log

Q16 = 65536
#: B2_CONTROL fields b2.xml declares Q16.16 (exported in rad or m).
Q16_FIELDS = {"pitch_meas", "pitch_ref", "alt_meas", "alt_ref", "pitch_err", "alt_err",
              "tail_cmd", "tail_rot_cmd"}  # fmt: skip


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def digest(root: Path) -> dict[str, str]:
    """Every file under ``root`` (relative name -> SHA-256): to show nothing changed."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def log(tmp_path: Path) -> Path:
    path = tmp_path / "flight.tlog"
    make_log(path, 30)
    return path


@pytest.fixture
def umask_027() -> Iterator[None]:
    old = os.umask(0o027)
    yield
    os.umask(old)


def export(capsys: pytest.CaptureFixture[str], log: Path, fmt: str, out: Path | str,
           *extra: str) -> tuple[int, str, str]:  # fmt: skip
    return run(capsys, "export", str(log), "--format", fmt, "--out", str(out), *extra)


# ---- item 6: export deletes data ---------------------------------------------------------


def test_an_existing_directory_with_other_files_is_never_replaced(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flights = tmp_path / "flights"
    flights.mkdir()
    (flights / "yesterday.tlog").write_bytes(b"another flight")
    (flights / "B2_CONTROL.csv").write_text("an export's name, but beside a log\n")
    before = digest(flights)
    for fmt in ("csv", "parquet"):
        code, _, err = export(capsys, log, fmt, flights)
        assert code == 1 and err.count("\n") == 1 and "exists; pass --force" in err
        code, _, err = export(capsys, log, fmt, flights, "--force")
        assert code == 1 and err.count("\n") == 1
        assert "holds yesterday.tlog, which this command did not write" in err
    assert digest(flights) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.tlog", "flights"]  # no temps


def test_an_earlier_export_is_replaced_only_with_force(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "csv"
    assert export(capsys, log, "csv", out)[0] == 0
    (out / "B2_OLD_MESSAGE.csv").write_text("from an older export\n")
    code, _, err = export(capsys, log, "csv", out)
    assert code == 1 and "exists; pass --force" in err
    assert (out / "B2_OLD_MESSAGE.csv").exists()
    assert export(capsys, log, "csv", out, "--force")[0] == 0
    assert not (out / "B2_OLD_MESSAGE.csv").exists() and (out / "B2_CONTROL.csv").exists()
    assert export(capsys, log, "parquet", out, "--force")[0] == 0  # an export of either kind
    assert sorted(p.suffix for p in out.iterdir()) == [".parquet"] * 5


def test_the_input_log_is_never_an_output(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = log.read_bytes()
    link = tmp_path / "same.mat"
    link.symlink_to(log)  # the log under another name
    for fmt, out in (("mat", log), ("mat", link), ("csv", log), ("csv", tmp_path)):
        for force in ((), ("--force",)):
            code, _, err = export(capsys, log, fmt, out, *force)
            assert code == 1 and err.count("\n") == 1, (fmt, out, force, err)
            assert "input" in err or "not a directory" in err or "name a directory" in err
    assert log.read_bytes() == before


def test_export_out_dot_is_one_line_and_touches_nothing(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    monkeypatch.chdir(work)
    for fmt in ("csv", "parquet", "mat"):
        for force in ((), ("--force",)):
            code, _, err = export(capsys, log, fmt, ".", *force)
            assert code == 1 and err.count("\n") == 1, err
    assert [p.name for p in work.iterdir()] == ["notes.txt"]
    code, _, err = export(capsys, log, "csv", str(tmp_path / "nowhere" / "out"))
    assert code == 1 and "does not exist" in err


def test_parquet_out_named_like_a_file_is_refused(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = export(capsys, log, "parquet", tmp_path / "flight.parquet")
    assert code == 1 and err.count("\n") == 1
    assert "one .parquet file per message type" in err and "name a directory" in err
    code, _, err = export(capsys, log, "mat", tmp_path / "flight.csv")
    assert code == 1 and "name it FILE.mat" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.tlog"]


def test_outputs_get_the_users_umask(log: Path, tmp_path: Path, umask_027: None,
                                     capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    mode = stat.S_IMODE
    for fmt, out in (("csv", "c"), ("parquet", "p"), ("mat", "f.mat"), ("csv", "z.zip")):
        assert export(capsys, log, fmt, tmp_path / out)[0] == 0
        target = tmp_path / out
        if target.is_dir():
            assert mode(target.stat().st_mode) == 0o750
            assert {mode(p.stat().st_mode) for p in target.iterdir()} == {0o640}
        else:
            assert mode(target.stat().st_mode) == 0o640
    assert main(["plot", str(log), "--out", str(tmp_path / "fig.png")]) == 0
    assert mode((tmp_path / "fig.png").stat().st_mode) == 0o640


# ---- Parquet: files pyarrow reads as what they are, checked against pymavlink ------------


def pymavlink_messages(path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, list[Any]]:
    """The log as pymavlink's own ``mavlogfile`` reads and decodes it (B2 bindings)."""
    monkeypatch.setattr(mavutil, "mavlink", dialect.load())
    conn = mavutil.mavlogfile(str(path))
    out: dict[str, list[Any]] = {}
    while (msg := conn.recv_msg()) is not None:
        out.setdefault(msg.get_type(), []).append(msg)
    conn.close()
    return out


def expected_column(name: str, column: str, msgs: list[Any]) -> list[Any] | None:
    """What ``column`` of our ``name`` table must hold, from pymavlink's messages."""
    if column == "time_s":
        return [m._timestamp for m in msgs]
    if column == "link":
        return [m._link for m in msgs]
    if column == "sysid":
        return [m.get_srcSystem() for m in msgs]
    if column == "compid":
        return [m.get_srcComponent() for m in msgs]
    if name == "B2_CONTROL" and column in Q16_FIELDS:
        return [getattr(m, column) / Q16 for m in msgs]
    if name == "B2_CONTROL" and column == "t_ref_s":
        return [m.t_ref_ms / 1000 for m in msgs]
    if column in msgs[0].get_fieldnames():
        return [getattr(m, column) for m in msgs]
    return None  # derived by the export (PARAM_VALUE's byte-wise value, raw bits)


def test_parquet_files_read_back_as_pymavlink_decodes_the_log(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "flight-parquet"
    assert export(capsys, log, "parquet", out)[0] == 0
    theirs = pymavlink_messages(log, monkeypatch)
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.parquet" for n in theirs)
    for name, msgs in theirs.items():
        table = pq.read_table(out / f"{name}.parquet").to_pydict()
        compared = 0
        for column, values in table.items():
            assert len(values) == len(msgs), (name, column)
            expected = expected_column(name, column, msgs)
            if expected is None:
                continue
            compared += 1
            if column == "time_s":  # pymavlink keeps the link in the low bits of the stamp
                assert values == pytest.approx(expected, abs=4e-6), name
            else:
                assert values == expected, (name, column)
        assert compared >= len(msgs[0].get_fieldnames()), name  # every field was checked


# ---- item 10: empty, damaged or undecodable logs -----------------------------------------


def test_an_empty_or_undecodable_log_is_an_error_and_writes_nothing(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    code, _, err = export(capsys, empty, "csv", tmp_path / "e")
    assert code == 1 and err.count("\n") == 1 and "the file is empty; nothing exported" in err
    data = bytearray(log.read_bytes())
    garbled = tmp_path / "garbled.tlog"
    garbled.write_bytes(_break_every_crc(bytes(data)))
    code, _, err = export(capsys, garbled, "mat", tmp_path / "g.mat")
    assert code == 1 and err.count("\n") == 1
    assert "none of its 35 records decodes" in err
    signing_only = tmp_path / "key.tlog"  # a log holding nothing that is ever exported
    m = dialect.load()
    mav = m.MAVLink(None, srcSystem=255, srcComponent=190)
    with TlogWriter(signing_only) as rec:
        rec.record(bytes(m.MAVLink_setup_signing_message(1, 1, [7] * 32, 1).pack(mav)), 3, 1)
    code, _, err = export(capsys, signing_only, "csv", tmp_path / "k")
    assert code == 1 and "only messages that are never exported (SETUP_SIGNING)" in err
    png = tmp_path / "photo.tlog"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    code, _, err = export(capsys, png, "csv", tmp_path / "p")
    assert code == 1 and err.count("\n") == 1 and "photo.tlog: byte 8" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["flight.tlog", "empty.tlog", "garbled.tlog", "key.tlog", "photo.tlog"]
    )


def test_frames_that_do_not_decode_are_counted_and_reported(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    records = _records(log.read_bytes())
    damaged = tmp_path / "damaged.tlog"
    broken = [_break_crc(r) if i % 10 == 5 else r for i, r in enumerate(records)]
    damaged.write_bytes(b"".join(broken))
    code, out, err = export(capsys, damaged, "csv", tmp_path / "d")
    assert code == 0
    assert "exported 32 messages of 5 types" in out
    assert err == "b2gs export: warning: skipped 3 of 35 frames that do not decode\n"


def _records(data: bytes) -> list[bytes]:
    """A .tlog cut into its records (8-byte stamp + MAVLink 2 frame, unsigned)."""
    out, pos = [], 0
    while pos < len(data):
        n = 8 + 12 + data[pos + 9]
        out.append(data[pos : pos + n])
        pos += n
    return out


def _break_crc(record: bytes) -> bytes:
    return record[:-1] + bytes([record[-1] ^ 0xFF])


def _break_every_crc(data: bytes) -> bytes:
    return b"".join(_break_crc(r) for r in _records(data))


# ---- item 8: plot refusals ---------------------------------------------------------------


def test_plot_refusals_are_one_line_and_write_nothing(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    no_pitch = tmp_path / "nopitch.b2r"
    no_pitch.write_bytes(b2r.encode(b2r.from_columns({"alt": [0.0, 0.1]}, 10_000)))
    figs = tmp_path / "figs"
    figs.mkdir()
    cases = [
        (["--ref", str(no_pitch), "--out", str(tmp_path / "a.png")], "has no pitch channel"),
        (["--ref", str(log), "--out", str(tmp_path / "a.png")], "is not a valid .b2r"),
        (["--out", str(tmp_path / "fig.jpeg")], "name it with one of .png, .pdf, .svg"),
        (["--out", str(tmp_path / "fig")], "name it with one of .png"),
        (["--out", str(figs)], "is a directory; name a file"),
        (["--out", str(log)], "is the input"),
    ]
    for extra, message in cases:
        code, _, err = run(capsys, "plot", str(log), *extra)
        assert code == 1 and err.count("\n") == 1 and message in err, (extra, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figs", "flight.tlog", "nopitch.b2r"]
    fig = tmp_path / "fig.svg"
    assert run(capsys, "plot", str(log), "--out", str(fig))[0] == 0
    code, _, err = run(capsys, "plot", str(log), "--out", str(fig))
    assert code == 1 and "exists as a file; pass --force" in err
    fig.write_text("old")
    assert run(capsys, "plot", str(log), "--out", str(fig), "--force")[0] == 0
    assert fig.read_text().startswith("<?xml")
