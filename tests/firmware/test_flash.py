"""The emulated flash: atomic writes that leave nothing behind, and its fault-injection seam."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from firmware_emulator.board.flash import FaultPlan, FlashOp, FlashStore, Usage

WRITE_OPS = (FlashOp.OPEN, FlashOp.WRITE, FlashOp.SYNC, FlashOp.RENAME)


@pytest.mark.parametrize("op", WRITE_OPS)
@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EIO])
def test_a_failed_atomic_write_keeps_the_old_file_and_leaves_no_temporary(
    tmp_path: Path, op: FlashOp, err: int
) -> None:
    plan = FaultPlan()
    flash = FlashStore(tmp_path, faults=plan)
    flash.write_atomic("/params.bin", b"old")
    plan.add(err, ops=[op], path="/params.bin")
    with pytest.raises(OSError) as info:
        flash.write_atomic("/params.bin", b"new contents")
    assert info.value.errno == err
    assert plan.log == [(op, "/params.bin", err)]
    assert (tmp_path / "params.bin").read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.bin", "ref"]
    flash.write_atomic("/params.bin", b"new contents")  # the fault fired once
    assert flash.read("/params.bin") == b"new contents"


def test_faults_filter_by_operation_path_and_count(tmp_path: Path) -> None:
    plan = FaultPlan()
    flash = FlashStore(tmp_path, faults=plan)
    plan.add(errno.EIO, ops=[FlashOp.READ], path="/ref/", skip=1, times=2)
    flash.write_atomic("/signing.bin", b"k")
    assert flash.read("/signing.bin") == b"k"  # outside /ref/: not affected
    assert flash.read("/ref/a") is None  # the skipped one
    for _ in range(2):
        with pytest.raises(OSError, match="Input/output error"):
            flash.read("/ref/a")
    assert flash.read("/ref/a") is None  # times=2 used up
    plan.add(errno.ENOSPC, times=None)  # every operation from now on
    for call in (lambda: flash.mkdir("/ref/d"), lambda: flash.remove("/signing.bin")):
        with pytest.raises(OSError) as info:
            call()
        assert info.value.errno == errno.ENOSPC
    assert [e for _, _, e in plan.log] == [errno.EIO, errno.EIO, errno.ENOSPC, errno.ENOSPC]
    plan.clear()
    flash.mkdir("/ref/d")
    assert [e.name for e in flash.listdir("/ref")] == ["d"]


def test_write_sessions_pass_the_fault_point_and_real_errors_come_through(tmp_path: Path) -> None:
    plan = FaultPlan()
    flash = FlashStore(tmp_path, faults=plan)
    f = flash.open_write("/ref/staged.b2r", truncate=True)
    f.write_at(0, b"abc")
    plan.add(errno.ENOSPC, ops=[FlashOp.WRITE])
    with pytest.raises(OSError, match="No space left"):
        f.write_at(3, b"def")
    f.write_at(3, b"de")
    assert f.size() == 5
    f.close()
    f.close()  # idempotent
    assert flash.read("/ref/staged.b2r") == b"abcde"
    # what the host file system says itself, with no injected fault
    with pytest.raises(FileNotFoundError):
        flash.mkdir("/ref/a/b")  # missing parent
    with pytest.raises(NotADirectoryError):
        flash.read("/ref/staged.b2r/x")  # a path under a file
    assert flash.usage("/ref").bytes == 5


def test_usage_counts_what_is_really_on_flash_and_boot_removes_stale_temporaries(
    tmp_path: Path,
) -> None:
    flash = FlashStore(tmp_path)
    flash.write_atomic("/ref/active.b2r", b"x" * 100)
    for name in ("ref/.active.b2r.tmp", ".params.bin.tmp", ".signing.bin.tmp"):
        (tmp_path / name).write_bytes(b"y" * 1000)  # writes killed before their rename
    (tmp_path / "ref" / ".keep.tmp").mkdir()  # a directory is not a temporary of ours
    assert flash.usage("/ref") == Usage(1100, 3)
    removed = flash.remove_stale_temporaries()
    assert removed == ["/.params.bin.tmp", "/.signing.bin.tmp", "/ref/.active.b2r.tmp"]
    assert flash.usage("/ref").bytes == 100
    assert (tmp_path / "ref" / ".keep.tmp").is_dir()


def test_stale_temporaries_that_cannot_be_removed_are_reported_after_trying_all(
    tmp_path: Path,
) -> None:
    plan = FaultPlan()
    flash = FlashStore(tmp_path, faults=plan)
    for name in (".params.bin.tmp", ".signing.bin.tmp"):
        (tmp_path / name).write_bytes(b"y")
    plan.add(errno.EIO, ops=[FlashOp.REMOVE], path="/.params.bin.tmp")
    with pytest.raises(OSError) as info:
        flash.remove_stale_temporaries()
    assert info.value.errno == errno.EIO
    assert sorted(p.name for p in tmp_path.iterdir()) == [".params.bin.tmp", "ref"]


def test_rename_truncate_and_rmdir_pass_the_fault_point(tmp_path: Path) -> None:
    plan = FaultPlan()
    flash = FlashStore(tmp_path, faults=plan)
    flash.write_atomic("/ref/a", b"abcdef")
    flash.mkdir("/ref/d")
    plan.add(errno.EIO, ops=[FlashOp.RENAME, FlashOp.TRUNCATE, FlashOp.RMDIR], times=3)
    for call in (
        lambda: flash.rename("/ref/a", "/ref/b"),
        lambda: flash.truncate("/ref/a", 2),
        lambda: flash.rmdir("/ref/d"),
    ):
        with pytest.raises(OSError, match="Input/output error"):
            call()
    assert [op for op, _, _ in plan.log] == [FlashOp.RENAME, FlashOp.TRUNCATE, FlashOp.RMDIR]
    flash.rename("/ref/a", "/ref/b")
    flash.truncate("/ref/b", 2)
    flash.rmdir("/ref/d")
    assert [(e.name, e.size) for e in flash.listdir("/ref")] == [("b", 2)]
