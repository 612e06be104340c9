"""groundstation.fileio: atomic writes with the user's umask, and the output policy."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from groundstation.errors import InputError, OutputError
from groundstation.fileio import (
    atomic_directory,
    atomic_path,
    check_output,
    check_output_directory,
    read_input,
    shown,
    write_atomic,
)


@pytest.fixture
def umask_027() -> object:
    old = os.umask(0o027)
    yield
    os.umask(old)


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_write_atomic_replaces_whole_and_applies_the_umask(
    tmp_path: Path, umask_027: object
) -> None:
    out = tmp_path / "a.bin"
    write_atomic(out, b"old")
    write_atomic(out, "new")
    assert out.read_bytes() == b"new" and _mode(out) == 0o640
    write_atomic(tmp_path / "key", b"k", mode=0o600)
    assert _mode(tmp_path / "key") == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "key"]  # no temporaries


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    out = tmp_path / "plot.png"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(out) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer failed")
    assert out.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["plot.png"]


def test_atomic_directory_and_replace(tmp_path: Path, umask_027: object) -> None:
    out = tmp_path / "export"
    with atomic_directory(out) as d:
        (d / "x.csv").write_text("1")
    assert (out / "x.csv").read_text() == "1" and _mode(out) == 0o750
    with atomic_directory(out, replace=True) as d:
        (d / "y.csv").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == ["y.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["export"]


def test_check_output_refuses_existing_inputs_and_missing_directories(tmp_path: Path) -> None:
    src = tmp_path / "flight.tlog"
    src.write_bytes(b"log")
    with pytest.raises(OutputError, match="is the input"):
        check_output(src, force=True, inputs=[src])
    with pytest.raises(OutputError, match=r"exists .*--force"):
        check_output(src, force=False)
    assert check_output(src, force=True) == src
    with pytest.raises(OutputError, match="is a directory"):
        check_output(tmp_path, force=True)
    with pytest.raises(OutputError, match="does not exist"):
        check_output(tmp_path / "nope" / "x.csv", force=False)
    assert check_output(tmp_path / "new.csv", force=False) == tmp_path / "new.csv"


def test_read_input_refuses_what_is_not_a_regular_file_before_reading(tmp_path: Path) -> None:
    src = tmp_path / "t.b2r"
    src.write_bytes(b"12345")
    assert read_input(src, what="table", max_bytes=5) == b"12345"
    with pytest.raises(InputError, match=r"table .*t\.b2r is 5 bytes, larger than the store \(4"):
        read_input(src, what="table", max_bytes=4, limit="the store")
    fifo = tmp_path / "p"
    os.mkfifo(fifo)  # no writer: an open without O_NONBLOCK, or a read, would hang here
    with pytest.raises(InputError, match="is a FIFO, not a regular file"):
        read_input(fifo)
    with pytest.raises(InputError, match="is a directory"):
        read_input(tmp_path)
    with pytest.raises(InputError, match="is a character device"):
        read_input("/dev/zero", max_bytes=10)
    with pytest.raises(InputError, match="does not exist"):
        read_input(tmp_path / "missing")


def test_shown_prints_names_that_are_not_utf8() -> None:
    name = os.fsdecode(b"fl\xffght.tlog")
    assert shown(name) == "fl\\xffght.tlog"
    assert shown(name).encode("utf-8")  # strict UTF-8 takes it


def test_check_output_directory_replaces_only_its_own_earlier_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def ours(p: Path) -> bool:
        return p.suffix == ".csv"

    out = tmp_path / "export"
    assert check_output_directory(out, force=False, ours=ours) == out
    out.mkdir()
    (out / "A.csv").write_text("1")
    with pytest.raises(OutputError, match="exists; pass --force"):
        check_output_directory(out, force=False, ours=ours)
    assert check_output_directory(out, force=True, ours=ours) == out
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"holds notes\.txt, which this command did not write"):
        check_output_directory(out, force=True, ours=ours)
    log = out / "sub" / "flight.tlog"
    with pytest.raises(OutputError, match="holds the input"):
        check_output_directory(out, force=True, ours=lambda p: True, inputs=[log])
    with pytest.raises(OutputError, match="not a directory"):
        check_output_directory(out / "A.csv", force=True, ours=ours)
    monkeypatch.chdir(out)
    for here in (".", "sub/.."):
        with pytest.raises(OutputError, match="current directory"):
            check_output_directory(here, force=True, ours=lambda p: True)
    with pytest.raises(OutputError, match="does not exist"):
        check_output_directory(tmp_path / "no" / "x", force=False, ours=ours)
