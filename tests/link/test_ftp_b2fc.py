"""Our FTP client and ``b2gs ref`` against a running ``b2fc`` (over the fault-injecting relay):
downloads by BurstReadFile, listing, renaming, removing, and the /ref store filled by
strays (issue 14 item 10) emptied from the ground."""

from __future__ import annotations

import errno
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.hil.line import FaultConfig
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.ftp import FtpRefused
from protocols import b2r
from protocols.ftp import ListEntry, file_crc32
from tests.link.peer import mavlink_crc32
from tests.link.relay import B2fc, Relay
from tests.link.test_b2fc import reference
from tests.link.test_cli import run

pytestmark = pytest.mark.slow


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[B2fc, Connection]]:
    with (
        Relay() as relay,
        B2fc(relay.fc.slave_path, tmp_path / "flash") as fc,
        Connection(relay.ground.slave_path) as conn,
    ):
        conn.wait_heartbeat(15.0)
        yield fc, conn


def test_stage_download_list_crc_rename_remove(rig: tuple[B2fc, Connection]) -> None:
    fc, conn = rig
    client = FlightComputer(conn)
    table = reference(2000)  # 48 KB: bursts of 64 packets, continued
    staged = client.stage_reference(table)
    assert staged.crc32 == file_crc32(table) == mavlink_crc32(table)
    assert (fc.flash / "ref" / "staged.b2r").read_bytes() == table
    assert not (fc.flash / "ref" / "active.b2r").exists()  # staged, not activated

    got = client.download("/ref/staged.b2r")
    assert got.data == table and got.crc32 == mavlink_crc32(table)
    assert got.bursts == 4 and got.packets == 202  # 64 + 64 + 64 + 10 packets
    assert client.file_crc32("/ref/staged.b2r") == mavlink_crc32(table)

    client.rename("/ref/staged.b2r", "/ref/keep.b2r")
    assert client.list_directory() == [ListEntry("F", "keep.b2r", len(table))]
    client.upload_reference(reference(100))
    with pytest.raises(FtpRefused, match=r"RemoveFile /ref/active\.b2r: FILE_PROTECTED"):
        client.remove_file("/ref/active.b2r")
    with pytest.raises(FtpRefused, match=r"Rename .* /ref/active\.b2r: FILE_PROTECTED"):
        client.rename("/ref/keep.b2r", "/ref/active.b2r")
    client.remove_file("/ref/keep.b2r")
    names = [e.name for e in client.list_directory()]
    assert names == ["active.b2r", "staged.b2r"]
    assert client.wait_status(5.0).ref_id == b2r.identity(reference(100))


def test_download_is_bit_identical_through_byte_loss_and_bit_flips(tmp_path: Path) -> None:
    faults = FaultConfig(drop=0.005, bitflip=0.0005)
    table = reference(600)
    flash = tmp_path / "flash"
    (flash / "ref").mkdir(parents=True)
    (flash / "ref" / "t.b2r").write_bytes(table)
    with (
        Relay(faults_up=faults, faults_down=faults, seed=5) as relay,
        B2fc(relay.fc.slave_path, flash),
        Connection(relay.ground.slave_path) as conn,
    ):
        conn.wait_heartbeat(15.0)
        got = FlightComputer(conn).download("/ref/t.b2r")
        assert got.data == table
        assert relay.down.counters.dropped > 0 and relay.up.counters.bitflips > 0  # they bit


def test_ref_ls_rm_get_free_a_store_filled_with_strays(
    rig: tuple[B2fc, Connection], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 14 item 10: stray files filled /ref, every upload failed with errno 28, and
    nothing on the ground could list or remove them."""
    fc, conn = rig
    port = ["--port", conn.port, "--timeout", "15"]
    conn.close()  # the commands open the port themselves
    ref = fc.flash / "ref"
    for k in range(4):  # what another tool left: 4 x 64 KiB fill the 256 KiB partition
        (ref / f"stray{k}.bin").write_bytes(bytes(65536))
    (ref / "junk").mkdir()
    table = tmp_path / "t.b2r"
    table.write_bytes(reference(300))
    code, _, err = run(capsys, "upload", str(table), *port)
    assert code == 1 and f"(errno {errno.ENOSPC})" in err and err.count("\n") == 1

    code, out, _ = run(capsys, "ref", "ls", *port)
    assert code == 0
    assert out.splitlines() == [
        "      dir  junk/",
        "        0  staged.b2r  (the last upload)",  # created, then its first write refused
        *[f"    65536  stray{k}.bin" for k in range(4)],
        "/ref: 6 entries, 262144 bytes in files",
    ]
    code, out, _ = run(capsys, "ref", "rm", "stray0.bin", "/ref/stray1.bin", "junk", *port)
    assert code == 0 and out.count("removed ") == 3
    assert sorted(p.name for p in ref.iterdir()) == ["staged.b2r", "stray2.bin", "stray3.bin"]
    code, _, err = run(capsys, "ref", "rm", "nothing.bin", *port)
    assert (code, err) == (1, "b2gs ref: error: no /ref/nothing.bin on the flight computer "
                              "(see 'b2gs ref ls')\n")  # fmt: skip

    assert run(capsys, "upload", str(table), *port)[0] == 0
    code, _, err = run(capsys, "ref", "rm", "active.b2r", *port)
    assert code == 1 and "FILE_PROTECTED" in err and (ref / "active.b2r").exists()

    out_file = tmp_path / "back.b2r"
    code, out, _ = run(capsys, "ref", "get", "active.b2r", "--out", str(out_file), *port)
    assert code == 0 and out_file.read_bytes() == table.read_bytes()
    assert f"table 0x{b2r.identity(table.read_bytes()):08x}" in out
    code, _, err = run(capsys, "ref", "get", "active.b2r", "--out", str(out_file), *port)
    assert code == 1 and "exists" in err and "--force" in err
    assert run(capsys, "ref", "get", "stray2.bin", "--out", str(out_file), "--force", *port)[0] == 0
    assert out_file.read_bytes() == bytes(65536)
