"""Signing under attack: unsigned, forged and replayed frames change nothing and are
counted; the key never leaves the board nor appears in a log, an export or the CLI's
output; key files are 0600. Existing tests this extends: tests/codec/test_signing.py
(parser rules), tests/firmware/test_b2fc_commands.py (unsigned refused, persisted),
tests/link/test_b2fc.py (wrong key), tests/link/test_signing.py (key files)."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
from pathlib import Path

from bench.reliability import wire
from bench.reliability.oracle import wire_bits
from bench.reliability.proc import FcChild
from bench.reliability.vrig import VirtualBench
from groundstation.hil.ground import WaitHeartbeat
from groundstation.link.client import FlightComputer
from groundstation.link.commands import CommandService
from groundstation.link.connection import Connection
from groundstation.link.messages import SetupSigning
from groundstation.link.params import ParamWrite
from groundstation.telemetry.tlog import TlogWriter
from protocols.wire import MavCmd

KEY = hashlib.sha256(b"bat bot signing test").digest()
TS0 = 400_000_000_000


def _signed_bench(tmp_path: Path, rec: TlogWriter | None = None) -> VirtualBench:
    vb = VirtualBench(tmp_path / "flash", recorder=rec)
    vb.run([("hb", WaitHeartbeat(10.0))], 10.0)
    vb.ground.send(SetupSigning(1, 1, KEY, TS0))
    vb.ticks(0.2)
    assert vb.fw.signing.config is not None
    vb.ground.codec.enable_signing(KEY, initial_timestamp=TS0 + 1)
    return vb


def _set(vb: VirtualBench, value: int) -> bytes:
    """A signed PARAM_SET through the ground's service; returns the frame as captured."""
    vb.run([("set", ParamWrite("TRIG_COUNT", value))], 10.0)
    return next(raw for raw in reversed(vb.ground.sent) if raw[7] == 23)


def _bad_signature_count(vb: VirtualBench) -> int:
    c = vb.fw.telem_parser.counters
    return c.bad_signature + c.unsigned_refused + c.replayed


def test_unsigned_forged_and_replayed_frames_change_nothing_and_are_counted(
    tmp_path: Path,
) -> None:
    vb = _signed_bench(tmp_path)
    captured = _set(vb, 9)
    _set(vb, 4)
    key_file = (tmp_path / "flash" / "signing.bin").read_bytes()
    before = _bad_signature_count(vb)
    other = hashlib.sha256(b"attacker").digest()
    attacks = [
        wire.frame_v2(*wire.param_set(b"TRIG_COUNT", wire_bits("TRIG_COUNT", 20))),  # unsigned
        wire.sign(
            *wire.param_set(b"TRIG_COUNT", wire_bits("TRIG_COUNT", 21)), other, TS0 + 10**9
        ),  # wrong key
        captured,  # a replay, byte for byte
        wire.frame_v2(*wire.pack("SETUP_SIGNING", TS0, 1, 1, other)),  # unsigned new key
        wire.frame_v2(*wire.command_long(246, 1.0)),  # unsigned reboot
        wire.ftp_frame(wire.ftp_payload(1, 2)),  # unsigned FTP reset
    ]
    broken = bytearray(
        wire.sign(*wire.param_set(b"TRIG_COUNT", wire_bits("TRIG_COUNT", 22)), KEY, TS0 + 10**9)
    )
    broken[-1] ^= 0x40
    attacks.append(bytes(broken))
    for _ in range(5):
        for a in attacks:
            vb.g_tel.write(a)
            vb.tick()
    vb.ticks(1.0)
    assert vb.fw.params.values["TRIG_COUNT"] == 4
    assert (tmp_path / "flash" / "signing.bin").read_bytes()[:32] == key_file[:32] == KEY
    assert vb.fw.boots == 1 and vb.fw.ftp.counters.requests == 0
    assert _bad_signature_count(vb) - before == 5 * len(attacks)  # each one, exactly
    status = vb.session.observer.status
    assert status is not None and status.signing == 1
    assert status.rx_bad_signature == _bad_signature_count(vb)
    c = vb.fw.telem_parser.counters
    assert c.replayed >= 5 and c.bad_signature >= 10 and c.unsigned_refused >= 20


def test_a_frame_captured_before_a_reboot_cannot_be_replayed_after_it(tmp_path: Path) -> None:
    """The signing timestamp used to restart from the one saved at setup, so after any
    reboot every frame captured since could be replayed as a 'new stream'."""
    vb = _signed_bench(tmp_path)
    captured = _set(vb, 9)
    _set(vb, 4)
    vb.ticks(70.0)  # more than the one minute a new stream may lag
    vb.run([("reboot", CommandService(MavCmd.PREFLIGHT_REBOOT_SHUTDOWN, (1.0,)))], 10.0)
    vb.ticks(0.5)
    assert vb.fw.boots == 2
    replayed = vb.fw.telem_parser.counters.replayed
    vb.g_tel.write(captured)
    vb.ticks(0.5)
    assert vb.fw.params.values["TRIG_COUNT"] == 4
    assert vb.fw.telem_parser.counters.replayed == replayed + 1
    _set(vb, 5)  # the legitimate ground station still gets through after the reboot
    assert vb.fw.params.values["TRIG_COUNT"] == 5


def _grep(blob: bytes, secrets: list[bytes]) -> list[bytes]:
    return [s for s in secrets if s in blob]


def test_key_and_passphrase_never_in_logs_exports_or_output(tmp_path: Path) -> None:
    passphrase = "correct horse battery staple 9"
    key = hashlib.sha256(passphrase.encode()).digest()
    secrets = [key, key.hex().encode(), key.hex().upper().encode(), passphrase.encode()]
    env = {**os.environ, "B2_PASS": passphrase}
    key_file = tmp_path / "keys" / "b2.key"
    log = tmp_path / "session.tlog"
    outputs = b""
    with FcChild(tmp_path / "flash", "--pty") as fc:
        port = fc.paths["telemetry"]
        old = os.umask(0)  # even a permissive umask gives a 0600 key file
        try:
            run = subprocess.run(
                [sys.executable, "-m", "groundstation.cli", "signing", "setup", "--port", port,
                 "--key-file", str(key_file), "--passphrase-env", "B2_PASS"],
                capture_output=True, env=env, timeout=60, check=False,
            )  # fmt: skip
        finally:
            os.umask(old)
        outputs += run.stdout + run.stderr
        assert run.returncode == 0, run.stderr
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
        for args in (["params", "set", "TRIG_COUNT", "7"], ["params", "list"]):
            run = subprocess.run(
                [sys.executable, "-m", "groundstation.cli", *args, "--port", port,
                 "--key-file", str(key_file)],
                capture_output=True, env=env, timeout=60, check=False,
            )  # fmt: skip
            outputs += run.stdout + run.stderr
            assert run.returncode == 0, run.stderr
        with TlogWriter(log) as rec, Connection(port, recorder=rec) as conn:
            conn.enable_signing(key)
            client = FlightComputer(conn)
            assert client.read_param("TRIG_COUNT").value == 7
            client.setup_signing(key)  # sent again, signed: must not be recorded either
            assert client.wait_status(5.0).signing == 1
    outputs += fc.stderr().encode()
    exports = []
    for fmt, out in (("csv", tmp_path / "csv"), ("csv", tmp_path / "e.zip"),
                     ("parquet", tmp_path / "pq"), ("mat", tmp_path / "e.mat")):  # fmt: skip
        run = subprocess.run(
            [sys.executable, "-m", "groundstation.cli", "export", str(log), "--format", fmt,
             "--out", str(out)],
            capture_output=True, timeout=120, check=False,
        )  # fmt: skip
        assert run.returncode == 0, run.stderr
        outputs += run.stdout + run.stderr
        exports += [p for p in ([out] if out.is_file() else out.rglob("*")) if p.is_file()]
    assert len(exports) >= 8
    assert _grep(outputs, secrets) == []
    assert _grep(log.read_bytes(), secrets) == []
    for path in exports:
        assert _grep(path.read_bytes(), secrets) == [], path
