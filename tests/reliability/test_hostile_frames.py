"""Issue 14's defects against a real ``b2fc`` process: each one ended it (or locked the signed
link out) on main; now each is answered, counted, and the flight computer goes on.

The ground is pymavlink over the pty (tests/firmware/ground.py); a full flash is a real
tmpfs mounted by the test (root only, as CI runs; the same faults are injected in-process in
tests/firmware/test_dispatch_guard.py).
"""

from __future__ import annotations

import contextlib
import os
import struct
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocols import b2r
from tests.firmware.ground import (
    ACK,
    CRC32,
    CREATE,
    FAIL_ERRNO,
    MKDIR,
    NAK,
    OPEN_RO,
    REMOVE,
    TERMINATE,
    WRITE,
    B2fc,
    Hil,
    Peer,
    ftp_fields,
    reference_bytes,
    running,
    upload,
)

ARM, REBOOT, ACTIVATE, REQUEST_MESSAGE = 400, 246, 45300, 512
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3
FLYING, DONE = 4, 5
ENOSPC = 28
REAL32 = 9  # MAV_PARAM_TYPE_REAL32: parameters in engineering units
KEY = bytes(range(7, 39))
TS0 = 300_000_000_000  # 10 us units since 2015


def _sign(peer: Peer, ts: int) -> None:
    s = peer.mav.signing
    s.secret_key, s.timestamp, s.link_id, s.sign_outgoing = KEY, ts, 0, True


def _setup_signing(tel: Peer, ts: int) -> None:
    tel.send(tel.mav.setup_signing_encode(1, 1, KEY, ts))
    _sign(tel, ts + 1)
    tel.wait(lambda m: m.get_type() == "STATUSTEXT" and "signing enabled" in m.text, 20.0)


def _until_text(tel: Peer, text: str, timeout: float = 5.0) -> None:
    """Wait until the STATUSTEXTs received (chunks joined) hold ``text``."""
    tel.wait(lambda m: m.get_type() == "STATUSTEXT" and text in tel.texts(), timeout)


def _fly(tel: Peer, hil: Hil, ref: bytes) -> None:
    """Lockstep: activate ``ref``, arm, zero the baro, throw: FLYING."""
    tel.idle = hil.step
    upload(tel, "/ref/staged.b2r", ref)
    ident = b2r.identity(ref)
    assert tel.command_ack(ACTIVATE, ident & 0xFFFF, ident >> 16).result == ACCEPTED
    tel.command(ARM, 1.0)
    assert tel.wait_type("COMMAND_ACK", command=ARM).result == ACCEPTED, tel.texts()
    tel.idle = None
    for _ in range(15):
        hil.step()
    for _ in range(3):
        a = hil.step(xacc=30.0)
    assert a.controls[2] == 1.0, tel.texts()  # FLYING: the reference's full throttle


@pytest.mark.slow
def test_frames_that_ended_b2fc_are_answered_while_it_flies(tmp_path: Path) -> None:
    """FTP CreateDirectory with a missing parent, OpenFileRO/CalcFileCRC32 of a path under a
    file, SETUP_SIGNING with initial_timestamp >= 2^48: each ended b2fc, even while FLYING."""
    n = 300
    with running(tmp_path / "flash", lockstep=True) as (fc, tel, hil_peer):
        hil = Hil(hil_peer)
        _fly(tel, hil, reference_bytes(n=n))
        tel.idle = lambda: hil.step(xacc=2.0, pitch=0.2)  # the flight goes on meanwhile
        for seq, op, path in ((500, MKDIR, b"/ref/a/b"), (502, OPEN_RO, b"/ref/active.b2r/x"),
                              (504, CRC32, b"/ref/active.b2r/x")):  # fmt: skip
            reply = ftp_fields(tel.ftp(seq, op, data=path))
            assert (reply[0], reply[2], reply[4]) == (seq + 1, NAK, op), reply
        tel.send(tel.mav.setup_signing_encode(1, 1, KEY, 1 << 48))
        _until_text(tel, "SETUP_SIGNING refused: not while FLYING")
        tel.idle = None
        for _ in range(n):
            if hil.step(xacc=2.0, pitch=0.2).controls[2] != 1.0:
                break
        assert fc.proc.poll() is None
        acts = [m for m in hil_peer.seen if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        assert [a.time_usec for a in acts] == [1_000_000 + 10_000 * k for k in
                                               range(1, hil.steps + 1)]  # fmt: skip
        assert sum(a.controls[2] == 1.0 for a in acts) == n  # every sample flown, once
        tel.idle = hil.step  # (the telemetry of the flight is still queued on the pty)
        status = tel.wait_type("B2_FC_STATUS", 20.0, state=DONE)
        assert status.signing == 0
        assert fc.stop() == 0


@pytest.mark.slow
def test_hil_time_cannot_lock_the_signed_link_out(tmp_path: Path) -> None:
    """A HIL pair stamped 2^62 us drove the signing timestamp to 2^48-1, saved: from then on
    every signed ground frame was a replay, across reboots. Here the plant's first pair is
    at 2^62 (its clock origin: admitted) and a later one jumps 2^62 further (refused)."""
    flash = tmp_path / "flash"
    with running(flash, lockstep=True) as (fc, tel, hil_peer):
        hil = Hil(hil_peer)
        hil.t_us = 1 << 62
        tel.idle = hil.step
        _setup_signing(tel, TS0)
        for _ in range(10):
            hil.step()
        t = hil.t_us + (1 << 62)  # sent by hand: no answer is expected
        mav = hil_peer.mav
        hil_peer.send(mav.hil_sensor_encode(t, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 1013.25, 0, 0,
                                            20.0, 0x1FFF))  # fmt: skip
        hil_peer.send(mav.hil_state_quaternion_encode(t, [1, 0, 0, 0], *[0] * 14))
        _until_text(tel, "HIL pair refused (1 so far)")
        assert tel.command_ack(31_000).result == UNSUPPORTED  # signed, heard
        assert tel.command_ack(REBOOT, 1.0).result == ACCEPTED
        tel.wait(lambda m: m.get_type() == "STATUSTEXT" and "boot done" in m.text)
        assert tel.command_ack(31_001).result == UNSUPPORTED  # heard after the reboot too
        elapsed_units = (hil.t_us - (1 << 62)) // 10
        tel.idle = None
        assert fc.stop() == 0  # the shutdown saves the timestamp
    stored = struct.unpack_from("<Q", (flash / "signing.bin").read_bytes(), 32)[0]
    # at most the board time the plant's pairs covered, plus the frames signed (one unit each)
    assert TS0 <= stored <= TS0 + elapsed_units + 10_000


def _cut_short(flash: Path) -> None:
    for name in (".params.bin.tmp", ".signing.bin.tmp", "ref/.active.b2r.tmp"):
        (flash / name).write_bytes(bytes(60_000))  # 180 kB the /ref budget would not see


def test_boot_removes_the_temporaries_of_writes_cut_short(tmp_path: Path) -> None:
    flash = tmp_path / "flash"
    (flash / "ref").mkdir(parents=True)
    _cut_short(flash)  # a power cut during three atomic writes, then power-on
    with running(flash) as (fc, tel, _):
        tel.wait_type("HEARTBEAT", 20.0)
        assert sorted(p.name for p in flash.rglob("*")) == ["log", "ref"]
        _cut_short(flash)  # and the same before a commanded reboot
        tel.seen.clear()
        assert tel.command_ack(REBOOT, 1.0).result == ACCEPTED
        tel.wait(lambda m: m.get_type() == "STATUSTEXT" and "boot done" in m.text)
        assert tel.texts().count("(a write cut short)") == 3, tel.texts()
        assert sorted(p.name for p in flash.rglob("*")) == ["log", "ref"]
        assert fc.stop() == 0


@contextlib.contextmanager
def _tmpfs(path: Path, size: str) -> Iterator[Path]:
    path.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], check=True)
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=True)


def _fill(tel: Peer, seq: int) -> tuple[int, int]:
    """Write /ref/fill.bin until the flash says no; (bytes written, next seq)."""
    assert ftp_fields(tel.ftp(seq, CREATE, data=b"/ref/fill.bin"))[2] == ACK
    off = 0
    while True:
        seq += 2
        r = ftp_fields(tel.ftp(seq, WRITE, offset=off, data=bytes(239)))
        if r[2] == NAK:
            assert r[5] == bytes((FAIL_ERRNO, ENOSPC)), r
            break
        off += 239
        assert off < 64 * 1024, "the 64 KiB flash never filled"
    assert ftp_fields(tel.ftp(seq + 2, TERMINATE))[2] == ACK
    return off, seq + 4


def _no_temporaries(root: Path) -> bool:
    return not [p for p in root.rglob("*") if p.name.endswith(".tmp")]


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root (CI runs as root)")
def test_a_full_flash_is_a_clean_refusal_and_b2fc_goes_on(tmp_path: Path) -> None:
    """On a 64 KiB tmpfs as --flash, an FTP write, a valid PARAM_SET and (signing on) the
    periodic timestamp save each ended b2fc with [Errno 28]."""
    ref = reference_bytes()
    with _tmpfs(tmp_path / "flash", "64k") as flash, running(flash) as (fc, tel, _):
        seq = upload(tel, "/ref/staged.b2r", ref)
        ident = b2r.identity(ref)
        assert tel.command_ack(ACTIVATE, ident & 0xFFFF, ident >> 16).result == ACCEPTED
        tel.send(tel.mav.param_set_encode(1, 1, b"TRIG_COUNT", 4.0, REAL32))
        tel.wait_type("PARAM_VALUE", param_id="TRIG_COUNT")
        _setup_signing(tel, TS0)
        written, seq = _fill(tel, seq)
        assert written > 30_000
        before = {p.name: p.read_bytes() for p in flash.rglob("*") if p.is_file()}
        tel.send(tel.mav.param_set_encode(1, 1, b"TRIG_COUNT", 5.0, REAL32))
        _until_text(tel, "TRIG_COUNT not set: flash write ENOSPC")
        ack = tel.command_ack(ACTIVATE, ident & 0xFFFF, ident >> 16)  # active.b2r rewritten
        assert ack.result == DENIED
        assert "flash write failed (No space left on device)" in tel.texts()
        # the periodic save of the signing timestamp, every 10 s
        _until_text(tel, "saving the signing timestamp failed: flash: No space left", 30.0)
        assert fc.proc.poll() is None
        now = {p.name: p.read_bytes() for p in flash.rglob("*") if p.is_file()}
        assert now == before  # nothing torn, nothing half-written
        assert _no_temporaries(flash)
        tel.command(REQUEST_MESSAGE, 52500)
        status = tel.wait_type("B2_FC_STATUS")
        assert status.ref_id == ident and status.faults & 32  # B2_FAULT_FLASH

        # space back: the same requests go through
        assert ftp_fields(tel.ftp(seq, REMOVE, data=b"/ref/fill.bin"))[2] == ACK
        tel.send(tel.mav.param_set_encode(1, 1, b"TRIG_COUNT", 6.0, REAL32))
        tel.wait_type("PARAM_VALUE", param_id="TRIG_COUNT", param_value=6.0)
        assert (flash / "params.bin").read_bytes() != before["params.bin"]
        assert _no_temporaries(flash)
        assert fc.stop() == 0


def test_b2fc_logs_a_refusal_as_one_line_on_stderr(tmp_path: Path) -> None:
    fc = B2fc(tmp_path / "flash")
    try:
        tel = Peer(fc.paths["telemetry"])
        tel.send(tel.mav.setup_signing_encode(1, 1, KEY, 1 << 50))
        _until_text(tel, "initial_timestamp")
        tel.close()
        assert fc.stop() == 0
        err = fc.stderr_text()
    finally:
        fc.kill()
    assert err.splitlines() == [
        f"b2fc: SETUP_SIGNING from 255/190 refused: initial_timestamp {1 << 50} beyond 2^48-1"
    ]
