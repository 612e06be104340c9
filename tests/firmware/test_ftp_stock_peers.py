"""Stock MAVLink FTP clients against a running ``b2fc``: pymavlink's ``mavftp.MAVFTP`` in this
process and MAVProxy (``mavproxy.py``, the test extra) as a subprocess, each on the real
pseudo-terminal; the flash directory is read directly to see what they did.

Neither client is ours: they check the server the way the issue found it broken (a second
put of one MAVFTP instance, MAVProxy's sessions, downloads by BurstReadFile, the CRC).
"""

from __future__ import annotations

import logging
import os
import re
import select
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from MAVProxy.modules.mavproxy_ftp import FTPWorker
from pymavlink import mavutil
from pymavlink.mavftp import MAVFTP, FtpError

from tests.firmware.ground import B2fc, reference_bytes

pytestmark = pytest.mark.slow


@pytest.fixture
def b2fc(tmp_path: Path) -> Iterator[B2fc]:
    fc = B2fc(tmp_path / "flash")
    try:
        yield fc
    finally:
        fc.kill()


def mavproxy_local_crc(path: Path) -> int:
    """MAVProxy's own CRC of a local file (``ftp crclocal``): what the vehicle should report."""
    return int(FTPWorker.local_file_crc(None, str(path)))  # type: ignore[arg-type]


def test_pymavlink_mavftp_put_twice_get_list_crc_rename_rm(
    b2fc: B2fc, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    flash = tmp_path / "flash"
    a, b = tmp_path / "a.b2r", tmp_path / "b.b2r"
    a.write_bytes(reference_bytes(n=400))
    b.write_bytes(reference_bytes(n=900, throttle=0.5))
    m = mavutil.mavlink_connection(b2fc.paths["telemetry"], baud=115200, source_system=255)
    try:
        m.wait_heartbeat(timeout=30)
        ftp = MAVFTP(m, 1, 1)
        ftp.ftp_settings.write_size = 239
        # two puts with one instance: its session id moves on after the first (issue 17)
        for local in (a, b):
            assert ftp.cmd_put([str(local), f"/ref/{local.name}"]).error_code == FtpError.Success
            assert ftp.process_ftp_reply("put", timeout=60).error_code == FtpError.Success
            assert (flash / "ref" / local.name).read_bytes() == local.read_bytes()

        listing = ftp.cmd_list(["/ref"])
        assert listing.error_code == FtpError.Success
        got = {e.name: e.size_b for e in listing.directory_listing or [] if not e.is_dir}
        assert got == {"a.b2r": a.stat().st_size, "b.b2r": b.stat().st_size}

        back = tmp_path / "back.b2r"
        assert ftp.cmd_get(["/ref/b.b2r", str(back)]).error_code == FtpError.Success
        assert ftp.process_ftp_reply("get", timeout=60).error_code == FtpError.Success
        assert back.read_bytes() == b.read_bytes()  # by BurstReadFile, MAVFTP's only way

        with caplog.at_level(logging.INFO):
            assert ftp.cmd_crc(["/ref/a.b2r"]).error_code == FtpError.Success
        (crc,) = re.findall(r"crc: /ref/a.b2r 0x([0-9a-f]{8})", caplog.text)
        assert int(crc, 16) == mavproxy_local_crc(a)

        assert ftp.cmd_rename(["/ref/a.b2r", "/ref/c.b2r"]).error_code == FtpError.Success
        assert not (flash / "ref" / "a.b2r").exists()
        assert (flash / "ref" / "c.b2r").read_bytes() == a.read_bytes()
        refused = ftp.cmd_rename(["/ref/c.b2r", "/ref/active.b2r"])
        assert refused.error_code == FtpError.FileProtected
        assert ftp.cmd_rm(["/ref/c.b2r"]).error_code == FtpError.Success
        assert sorted(p.name for p in (flash / "ref").iterdir()) == ["b.b2r"]
    finally:
        m.close()


class MavProxy:
    """``mavproxy.py`` on the flight computer's pty, driven line by line on its stdin."""

    def __init__(self, port: str, cwd: Path) -> None:
        exe = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
        assert exe is not None, "mavproxy.py is installed by the test extra"
        self.proc = subprocess.Popen(
            [sys.executable, exe, f"--master={port}", "--baudrate=115200", "--no-state",
             "--default-modules=ftp"],
            cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            bufsize=0, start_new_session=True,
        )  # fmt: skip
        self.out = b""

    def expect(self, pattern: str, timeout: float = 60.0) -> re.Match[str]:
        """Wait (on the pipe, with a deadline) for ``pattern`` in what it printed."""
        assert self.proc.stdout is not None
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while (found := rx.search(self.out.decode("utf-8", "replace"))) is None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.proc.stdout], [], [], left)[0]:
                raise TimeoutError(f"MAVProxy did not print {pattern!r}:\n{self.text()}")
            chunk = os.read(self.proc.stdout.fileno(), 65536)
            if not chunk:
                raise RuntimeError(f"MAVProxy exited:\n{self.text()}")
            self.out += chunk
        self.out = self.out[found.end() :]
        return found

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line.encode() + b"\n")

    def text(self) -> str:
        return self.out.decode("utf-8", "replace")[-3000:]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def test_mavproxy_ftp_put_get_and_crc(b2fc: B2fc, tmp_path: Path) -> None:
    flash = tmp_path / "flash"
    work = tmp_path / "gcs"
    work.mkdir()
    table = reference_bytes(n=2000)  # 40 KB: bursts end and are continued, MAVProxy-style
    (work / "t.b2r").write_bytes(table)
    mp = MavProxy(b2fc.paths["telemetry"], work)
    try:
        mp.expect(r"Detected vehicle 1:1")
        mp.send("ftp put t.b2r /ref/t.b2r")  # MAVProxy opens with a session id of its own
        mp.expect(rf"Sent file of length {len(table)} ")
        assert (flash / "ref" / "t.b2r").read_bytes() == table
        mp.send("ftp get /ref/t.b2r back.b2r")
        wrote = mp.expect(r"Wrote (\d+) bytes to back.b2r")
        assert int(wrote.group(1)) == len(table)
        mp.send("ftp crccmp t.b2r /ref")  # MAVProxy's CRC of its file against CalcFileCRC32
        done = mp.expect(r"crccmp: (\d+) match, (\d+) differ, (\d+) missing, (\d+) errors")
        assert done.groups() == ("1", "0", "0", "0"), mp.text()
        # read only now: MAVProxy prints "Wrote" before it drops (and so flushes) the file,
        # and it ran the crccmp after that, in the same loop
        assert (work / "back.b2r").read_bytes() == table
        mp.send("ftp put t.b2r /ref/active.b2r")
        mp.expect(r"Create failed")
        assert not (flash / "ref" / "active.b2r").exists()
    finally:
        mp.stop()
