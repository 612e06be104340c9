"""The .tlog recorder: format read back by pymavlink, truncation, SIGKILL, stock tools."""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pymavlink
import pytest
from pymavlink import mavutil

from groundstation.link.b2_messages import B2Control
from groundstation.link.messages import Heartbeat
from groundstation.telemetry.tlog import (
    ReadReport,
    TlogFormatError,
    TlogWriter,
    log_name,
    open_flight_log,
    read_frames,
    read_records,
)
from tests.telemetry.synth import T0_US, make_log, pitch_ref

os.environ.setdefault("MAVLINK20", "1")
BIN = Path(sys.executable).parent


def test_pymavlink_reads_our_log_with_times_and_link_numbers(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    frames = make_log(log, 20)
    raw = log.read_bytes()
    assert len(raw) == sum(8 + len(f) for f in frames)
    assert struct.unpack(">Q", raw[:8])[0] == T0_US | 3  # sent by us: link 3
    mlog = mavutil.mavlink_connection(str(log), dialect="common")
    got = []
    while (msg := mlog.recv_msg()) is not None:
        # pymavlink's timestamp keeps the link bits: clear them as its users do
        got.append((msg.get_type(), msg._link, round(msg._timestamp * 1e6) & ~3))
    assert got[0] == ("HEARTBEAT", 3, T0_US)
    assert got[1] == ("HEARTBEAT", 0, T0_US + 1000)
    assert ("STATUSTEXT", 0, T0_US + 2000) in got
    assert len(got) == len(frames)


def test_reader_tolerates_a_truncated_last_record_at_every_byte(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    frames = make_log(log, 3)
    data = log.read_bytes()
    last = 8 + len(frames[-1])
    for cut in range(1, last):
        part = tmp_path / "part.tlog"
        part.write_bytes(data[: len(data) - cut])
        report = ReadReport()
        recs = list(read_records(part, report))
        assert len(recs) == len(frames) - 1
        assert report.truncated_bytes == last - cut
        assert [r.raw for r in recs] == frames[:-1]


def test_damage_before_the_end_is_an_error_naming_the_offset(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    make_log(log, 3)
    data = bytearray(log.read_bytes())
    data[8] = 0x00  # the first frame's start marker
    log.write_bytes(bytes(data))
    with pytest.raises(TlogFormatError, match="byte 8"):
        list(read_records(log))


def test_frames_decode_into_dataclasses(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    make_log(log, 5)
    msgs = [(rec.link, f.message) for rec, f in read_frames(log)]
    assert isinstance(msgs[0][1], Heartbeat) and msgs[0][0] == 3
    ctl = [m for _, m in msgs if isinstance(m, B2Control)]
    assert len(ctl) == 5 and ctl[0].si.t_ref_s == 0.01


def test_flight_log_names_are_unique_per_second(tmp_path: Path) -> None:
    t = 1_700_000_000_123_456  # 2023-11-14 22:13:20 UTC
    assert log_name(t, 1) == "20231114-221320-1.tlog"
    a = open_flight_log(tmp_path / "logs", time_us=t)
    b = open_flight_log(tmp_path / "logs", time_us=t)
    a.close()
    b.close()
    assert [a.path.name, b.path.name] == ["20231114-221320-1.tlog", "20231114-221320-2.tlog"]
    with pytest.raises(FileExistsError):
        TlogWriter(a.path)  # never overwrites a log


CHILD = r"""
import sys
from groundstation.telemetry.tlog import TlogWriter
from protocols import dialect
m = dialect.load()
mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
rec = TlogWriter(sys.argv[1])
n = 0
while True:
    f = [n, n, n % 65536, n, 0, 0, 0, 0, 0, 0, 0, 1500, 1500, 1000, 4, 0]
    msg = m.MAVLink_b2_control_message(*f)
    rec.record(bytes(msg.pack(mav)), 0, 1_700_000_000_000_000 + 4 * n)
    mav.seq = (mav.seq + 1) % 256
    n += 1
    if n == 2000:
        print("ready", flush=True)
"""


def test_sigkill_leaves_every_whole_record(tmp_path: Path) -> None:
    log = tmp_path / "killed.tlog"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(log)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"  # 2000 records written by now
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    assert child.returncode == -signal.SIGKILL
    report = ReadReport()
    frames = list(read_frames(log, report))
    assert len(frames) >= 2000 and report.undecodable == 0
    ticks = [f.message.time_boot_ms for _, f in frames]  # type: ignore[attr-defined]
    assert ticks == list(range(len(ticks)))  # nothing missing up to the last whole record


def run_tool(*args: str, env: dict[str, str] | None = None) -> str:
    tool = shutil.which("mavlogdump.py", path=str(BIN))
    assert tool is not None
    out = subprocess.run(
        [sys.executable, tool, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **(env or {})},
        check=True,
    )
    return out.stdout


def test_mavlogdump_reads_standard_messages_without_our_dialect(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    make_log(log, 5)
    out = run_tool("--dialect", "common", "--types", "HEARTBEAT,STATUSTEXT", str(log))
    assert out.count("HEARTBEAT {") == 2 and "STATUSTEXT {" in out and "armed" in out
    assert "B2_CONTROL" not in out


def shadow_pymavlink(tmp_path: Path) -> Path:
    """A private pymavlink (files linked to the real one) so installing does not touch the venv."""
    real = Path(pymavlink.__file__).parent
    root = tmp_path / "site"
    shadow = root / "pymavlink"
    for src in real.rglob("*"):
        rel = src.relative_to(real)
        dst = shadow / rel
        if "__pycache__" in rel.parts or src.name.startswith("b2."):
            continue  # no caches, and no B2 dialect installed to start with
        if src.is_dir():
            dst.mkdir(parents=True, exist_ok=True)
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.name == "__init__.py":
            shutil.copyfile(src, dst)  # real files: the package resolves to the shadow
        else:
            dst.symlink_to(src)
    return root


def test_dialect_install_lets_mavlogdump_decode_b2_messages(tmp_path: Path) -> None:
    log = tmp_path / "f.tlog"
    make_log(log, 5)
    site = shadow_pymavlink(tmp_path)
    env = {"PYTHONPATH": f"{site}{os.pathsep}{Path(__file__).parents[2]}"}
    b2gs = [sys.executable, "-m", "groundstation.cli", "dialect"]
    status = subprocess.run(
        [*b2gs, "status"], capture_output=True, text=True, env={**os.environ, **env}, check=True
    )
    assert status.stdout.startswith("absent") and str(site) in status.stdout
    with pytest.raises(subprocess.CalledProcessError):
        run_tool("--dialect", "b2", "--types", "B2_CONTROL", str(log), env=env)
    subprocess.run(
        [*b2gs, "install"], capture_output=True, text=True, env={**os.environ, **env}, check=True
    )
    out = run_tool("--dialect", "b2", "--types", "B2_CONTROL,B2_FC_STATUS", str(log), env=env)
    assert out.count("B2_CONTROL {") == 5 and "B2_FC_STATUS {" in out
    assert f"pitch_ref : {round(pitch_ref(0.01) * 65536)}," in out  # the first tick
    status = subprocess.run(
        [*b2gs, "status"], capture_output=True, text=True, env={**os.environ, **env}, check=True
    )
    assert status.stdout.startswith("current")
