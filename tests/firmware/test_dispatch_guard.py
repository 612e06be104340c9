"""The dispatch guard in-process: every handler's failure is answered the way its protocol
expects, counted and logged, and the loop (and a flight) goes on; the flash fails cleanly.

Frames are packed and parsed by pymavlink (tests/firmware/inproc.py); the flash fails
through its fault-injection seam (``FlashStore(faults=FaultPlan())``).
"""

from __future__ import annotations

import errno
import logging
import struct
from pathlib import Path
from typing import Any

import pytest

from firmware_emulator.board.flash import FlashOp
from firmware_emulator.services import Out
from firmware_emulator.services.signing_store import SAVE_PERIOD_US
from protocols import b2r
from tests.firmware.ground import reference_bytes
from tests.firmware.inproc import MAV, Bench

FTP_NAK, FTP_FAIL, FTP_FAIL_ERRNO = 129, 1, 2  # MAV_FTP spec numbers
OPEN_RO, CREATE, MKDIR = 4, 6, 9
FAILED, UNSUPPORTED = 4, 3  # MAV_RESULT
FLASH_FAULT = 32  # B2_FAULT_FLASH (b2.xml)
REF_LOADED, ARMED, FLYING = 2, 3, 4
KEY = bytes(range(1, 33))


def _ftp(seq: int, opcode: int, data: bytes = b"", session: int = 0) -> Any:
    payload = struct.pack("<HBBBBBBI", seq, session, opcode, len(data), 0, 0, 0, 0) + data
    return MAV.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload.ljust(251, b"\0")))


def _ftp_reply(bench: Bench, msgs: list[Any]) -> tuple[int, int, int, int, bytes]:
    (m,) = bench.of("FILE_TRANSFER_PROTOCOL", msgs)
    p = bytes(m.payload)
    seq, session, opcode, size, req_op = struct.unpack_from("<HBBBB", p)
    return seq, session, opcode, req_op, p[12 : 12 + size]


def _status(bench: Bench) -> Any:
    bench.send(MAV.MAVLink_command_long_message(1, 1, 512, 0, 52500, 0, 0, 0, 0, 0, 0))
    return bench.of("B2_FC_STATUS", bench.run(100_000))[-1]


def _alive(bench: Bench) -> None:
    """The flight computer still answers a request (an unsupported command's ACK)."""
    bench.send(MAV.MAVLink_command_long_message(1, 1, 31_999, 0, 0, 0, 0, 0, 0, 0, 0))
    acks = bench.of("COMMAND_ACK", bench.run(100_000))
    assert [(a.command, a.result) for a in acks] == [(31_999, UNSUPPORTED)]


def test_an_unexpected_ftp_failure_is_a_nak_fail_built_from_the_request(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    bench = Bench(tmp_path)
    bench.step()

    def broken(payload: bytes, *sender_and_time: object) -> bytes:
        raise KeyError("a bug in the FTP server")

    monkeypatch.setattr(bench.fw.ftp, "handle", broken)
    bench.send(_ftp(41, OPEN_RO, b"/ref/active.b2r", session=3))
    with caplog.at_level(logging.WARNING, logger="firmware_emulator"):
        msgs = bench.run(50_000)
    assert _ftp_reply(bench, msgs) == (42, 3, FTP_NAK, OPEN_RO, bytes((FTP_FAIL,)))
    assert "FILE_TRANSFER_PROTOCOL refused: internal error (KeyError)" in bench.texts()
    assert bench.fw.guard.counters.failed["FILE_TRANSFER_PROTOCOL"] == 1
    (record,) = caplog.records  # the traceback of the bug is kept
    assert record.levelno == logging.ERROR and record.exc_info is not None
    assert record.exc_info[0] is KeyError
    _alive(bench)


def test_a_flash_error_in_ftp_is_failerrno_with_its_errno_and_latches_the_flash_fault(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    bench = Bench(tmp_path)
    bench.step()

    def full(payload: bytes, *sender_and_time: object) -> bytes:
        raise OSError(errno.ENOSPC, "No space left on device", "/ref/staged.b2r")

    monkeypatch.setattr(bench.fw.ftp, "handle", full)
    bench.send(_ftp(7, CREATE, b"/ref/staged.b2r"))
    with caplog.at_level(logging.WARNING, logger="firmware_emulator"):
        msgs = bench.run(50_000)
    assert _ftp_reply(bench, msgs) == (8, 0, FTP_NAK, CREATE, bytes((FTP_FAIL_ERRNO, 28)))
    assert "No space left on device (/ref/staged.b2r)" in bench.texts()
    assert bench.fw.guard.counters.refused["FILE_TRANSFER_PROTOCOL"] == 1
    (record,) = caplog.records
    assert record.levelno == logging.WARNING and record.exc_info is None  # one line
    assert _status(bench).faults & FLASH_FAULT
    _alive(bench)


def test_a_command_handler_failure_is_acked_failed_with_the_cause(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bench = Bench(tmp_path)
    bench.step()
    monkeypatch.setattr(bench.fw, "activate_reference", lambda identity: 1 / 0)
    bench.send(MAV.MAVLink_command_long_message(1, 1, 45300, 0, 1, 2, 0, 0, 0, 0, 0))
    msgs = bench.run(50_000)
    acks = bench.of("COMMAND_ACK", msgs)
    assert [(a.command, a.result, a.target_system) for a in acks] == [(45300, FAILED, 255)]
    assert "COMMAND_LONG refused: internal error (ZeroDivisionError)" in bench.texts()
    assert bench.fw.guard.counters.failed["COMMAND_LONG"] == 1
    _alive(bench)


def test_an_answer_that_cannot_be_packed_sends_nothing_of_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A handler's reply the codec refuses (the STATUSTEXT overflow the fuzz once found):
    none of its messages go out, the failure answer does."""
    bench = Bench(tmp_path)
    bench.step()
    bad = [Out("STATUSTEXT", {"severity": 6, "text": b"first"}),
           Out("STATUSTEXT", {"severity": 6, "text": b"x" * 51})]  # fmt: skip
    monkeypatch.setattr(bench.fw.commands, "handle", lambda frame: bad)
    bench.send(MAV.MAVLink_command_long_message(1, 1, 31_000, 0, 0, 0, 0, 0, 0, 0, 0))
    msgs = bench.run(50_000)
    assert "first" not in bench.texts()
    assert [a.result for a in bench.of("COMMAND_ACK", msgs)] == [FAILED]
    assert bench.fw.guard.counters.failed["COMMAND_LONG"] == 1


def _with_reference(tmp_path: Path, *, lockstep: bool = False) -> Bench:
    (tmp_path / "ref").mkdir(parents=True, exist_ok=True)
    (tmp_path / "ref" / "active.b2r").write_bytes(reference_bytes(n=400))
    return Bench(tmp_path, lockstep=lockstep)


def _fly(bench: Bench) -> None:
    """Lockstep: arm, zero the baro, throw; FLYING."""
    bench.pair()
    bench.step(0)
    bench.send(MAV.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(15):
        bench.pair()
        bench.step(0)
    for _ in range(3):
        bench.pair(xacc=30.0)
        bench.step(0)
    assert bench.fw.core_state.fc_state == FLYING, bench.texts()


def test_services_failing_mid_flight_never_stop_the_flight(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bench = _with_reference(tmp_path, lockstep=True)
    _fly(bench)
    bench.faults.add(errno.ENOSPC, times=None)  # the flash is full from now on
    monkeypatch.setattr(bench.fw.ftp, "handle", lambda *request: {}["boom"])
    before = bench.fw.ticks
    for k in range(30):
        if k == 3:
            bench.send(_ftp(90, MKDIR, b"/ref/a/b"))
        if k == 6:
            bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, 1 << 48))
        if k == 9:
            bench.send(MAV.MAVLink_param_set_message(1, 1, b"TRIG_COUNT", 3.0, 9))
        bench.pair(pitch=0.2)
        bench.step(0)
    assert bench.fw.ticks == before + 30  # every pair got its tick
    assert bench.fw.core_state.fc_state == FLYING
    acts = [m for m in bench.hil_seen if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert acts[-1].time_usec == bench.t_hil and acts[-1].controls[2] > 0  # throttle on
    texts = bench.texts()
    assert "FILE_TRANSFER_PROTOCOL refused: internal error (KeyError)" in texts
    assert "SETUP_SIGNING refused: not while FLYING" in texts
    assert "not set: refused while FLYING" in texts


def test_setup_signing_refusals_change_nothing(tmp_path: Path) -> None:
    bench = Bench(tmp_path)
    bench.step()
    for target, ts in ((1, 1 << 48), (1, (1 << 64) - 1), (0, 1000)):
        bench.send(MAV.MAVLink_setup_signing_message(target, 1, KEY, ts))
    bench.run(100_000)
    texts = bench.texts()
    assert texts.count("initial_timestamp") == 2 and "must name this system" in texts
    assert bench.fw.signing.config is None and not (tmp_path / "signing.bin").exists()
    assert bench.fw.guard.counters.refused["SETUP_SIGNING"] == 3
    _alive(bench)


def test_a_new_key_that_cannot_be_saved_is_not_taken(tmp_path: Path) -> None:
    bench = Bench(tmp_path)
    bench.step()
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, 10_000))
    bench.run(50_000)
    assert bench.fw.signing.config is not None
    stored = (tmp_path / "signing.bin").read_bytes()
    bench.faults.add(errno.ENOSPC, ops=[FlashOp.WRITE], path="/signing.bin")
    bench.ground.signing.secret_key = KEY  # the ground signs with the current key
    bench.ground.signing.timestamp = 20_000
    bench.ground.signing.link_id = 0
    bench.ground.signing.sign_outgoing = True
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, bytes(32 * [7]), 30_000))
    bench.run(50_000)
    assert bench.fw.signing.config.secret_key == KEY  # type: ignore[union-attr]
    assert (tmp_path / "signing.bin").read_bytes() == stored
    assert "SETUP_SIGNING refused: flash: No space left on device" in bench.texts()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log", "ref", "signing.bin"]


def test_a_full_flash_at_the_periodic_signing_save_is_reported_and_retried(
    tmp_path: Path,
) -> None:
    bench = Bench(tmp_path)
    bench.step()
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, 10_000))
    bench.run(50_000)
    stored = (tmp_path / "signing.bin").read_bytes()
    bench.ground.signing.secret_key = KEY
    fault = bench.faults.add(errno.ENOSPC, ops=[FlashOp.WRITE], path="/signing.bin", times=None)
    bench.run(2 * SAVE_PERIOD_US + 500_000, dt_us=100_000)
    assert fault.fired == 2  # one attempt per period, not one per loop
    assert bench.texts().count("saving the signing timestamp failed: flash: No space") == 2
    assert (tmp_path / "signing.bin").read_bytes() == stored
    assert bench.of("B2_FC_STATUS")[-1].faults & FLASH_FAULT
    bench.faults.clear()
    bench.run(SAVE_PERIOD_US, dt_us=100_000)
    assert (tmp_path / "signing.bin").read_bytes() != stored  # the next period saved it


def test_a_parameter_whose_flash_write_fails_keeps_its_old_value(tmp_path: Path) -> None:
    """The parameter service refuses it (its own answer, not the guard's); the control core
    and the table agree with what flash holds."""
    bench = Bench(tmp_path)
    bench.step()
    bench.faults.add(errno.ENOSPC, ops=[FlashOp.WRITE], path="/params.bin")
    bench.send(MAV.MAVLink_param_set_message(1, 1, b"TRIG_COUNT", 4.0, 9))
    msgs = bench.run(50_000)
    assert "TRIG_COUNT not set: flash write ENOSPC" in bench.texts()
    assert [m.param_value for m in bench.of("PARAM_VALUE", msgs)] == [3.0]  # the old value
    fw = bench.fw
    assert fw.params.values["TRIG_COUNT"] == 3 and fw.core_cfg == fw.params.config()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log", "ref"]  # nothing half-written
    _alive(bench)


def test_boot_survives_a_failing_flash_and_removes_stale_temporaries(tmp_path: Path) -> None:
    (tmp_path / "ref").mkdir()
    good = reference_bytes()
    (tmp_path / "ref" / "active.b2r").write_bytes(good)
    for name in (".params.bin.tmp", ".signing.bin.tmp", "ref/.active.b2r.tmp"):
        (tmp_path / name).write_bytes(bytes(100))  # writes killed before their rename
    bench = Bench(tmp_path)
    bench.run(100_000)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log", "ref"]
    assert [p.name for p in (tmp_path / "ref").iterdir()] == ["active.b2r"]
    assert bench.texts().count("(a write cut short)") == 3
    assert bench.fw.refstore.identity == b2r.identity(good)
    # a reboot on a flash whose reads fail: defaults, the cause told, the fault latched
    bench.faults.add(errno.EIO, ops=[FlashOp.READ], path="/params.bin")
    bench.send(MAV.MAVLink_command_long_message(1, 1, 246, 0, 1, 0, 0, 0, 0, 0, 0))
    bench.run(100_000)
    assert "loading parameters failed: flash: Input/output error" in bench.texts()
    assert bench.fw.boots == 2 and bench.fw.core_state.fc_state == REF_LOADED
    assert _status(bench).faults & FLASH_FAULT


def test_a_repeated_refusal_is_counted_each_time_and_logged_sparsely(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A peer repeating a refused request at the line rate cannot flood the log."""
    bench = Bench(tmp_path)
    bench.step()
    for _ in range(10):
        bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, 1 << 60))
    with caplog.at_level(logging.WARNING, logger="firmware_emulator"):
        bench.run(300_000)
    assert bench.fw.guard.counters.refused["SETUP_SIGNING"] == 10
    assert bench.texts().count("initial_timestamp") == 10  # every sender is answered
    tails = [r.getMessage().rsplit("2^48-1", 1)[1] for r in caplog.records]
    assert tails == ["", " (2 so far)", " (4 so far)", " (8 so far)"]


def test_a_signed_setup_signing_rotates_the_key(tmp_path: Path) -> None:
    """Key rotation on the flight computer's side: the new key comes signed with the old
    one, is saved, and from then on only the new key is heard (the timestamp never goes
    back)."""
    bench = Bench(tmp_path)
    bench.step()
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, 10_000))
    bench.run(50_000)
    bench.ground.signing.secret_key = KEY
    bench.ground.signing.timestamp = 20_000
    bench.ground.signing.link_id = 0
    bench.ground.signing.sign_outgoing = True
    new = bytes(range(200, 232))
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, new, 5_000))  # an older timestamp
    bench.run(50_000)
    sc = bench.fw.signing.config
    assert sc is not None and sc.secret_key == new and sc.timestamp >= 20_000
    assert (tmp_path / "signing.bin").read_bytes()[:32] == new
    refused = bench.fw.telem_parser.counters.bad_signature
    bench.send(MAV.MAVLink_command_long_message(1, 1, 31_998, 0, 0, 0, 0, 0, 0, 0, 0))
    bench.run(50_000)
    assert bench.fw.telem_parser.counters.bad_signature == refused + 1
    bench.ground.signing.secret_key = new
    _alive(bench)
