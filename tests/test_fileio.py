"""groundstation.fileio: atomic writes with the user's umask, and the output policy."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from groundstation.errors import OutputError
from groundstation.fileio import atomic_directory, atomic_path, check_output, write_atomic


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
