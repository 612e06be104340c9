"""Bad inputs are refused clearly (ACK code, NAK, STATUSTEXT or a counter) and nothing is
lost: malformed .b2r files uploaded raw, out-of-range/NaN parameters, oversize references,
unknown commands, wrong ids, MAVLink 1. Extends tests/firmware/test_b2fc_ftp.py (truncated,
CRC mismatch, missing channel), tests/link/test_b2fc.py (not flight-ready) and
tests/firmware/test_b2fc_params.py (range, allowed values, stock peers)."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest

from bench.reliability import wire
from bench.reliability.faults import table
from bench.reliability.fuzzgen import NAN_BITS
from bench.reliability.oracle import DOC_PARAMS, DOC_SCALE, wire_bits
from bench.reliability.rig import InProcessFc, decode_params_bin
from bench.reliability.vrig import VirtualBench
from groundstation.errors import CommandRefused
from groundstation.hil.ground import WaitHeartbeat
from groundstation.link import commands
from groundstation.link.client import STAGED_PATH
from groundstation.link.ftp import FtpUpload
from protocols import b2r

GOOD = table(200)


def _recrc(d: bytearray) -> bytes:
    struct.pack_into("<I", d, len(d) - 4, zlib.crc32(bytes(d[:-4])))
    return bytes(d)


def _edit(offset: int, fmt: str, value: int, fix_crc: bool = True) -> bytes:
    d = bytearray(GOOD)
    struct.pack_into(fmt, d, offset, value)
    return _recrc(d) if fix_crc else bytes(d)


def _name(k: int, name: bytes) -> bytes:
    d = bytearray(GOOD)
    d[32 + 20 * k : 32 + 20 * k + 16] = name.ljust(16, b"\0")
    return _recrc(d)


def _no_throttle() -> bytes:
    cols = {"time": [0.0, 0.01], "pitch": [0.0] * 2, "alt": [0.0] * 2, "tail": [0.0] * 2}
    return b2r.encode(b2r.from_columns(cols, 10_000))


MALFORMED: dict[str, tuple[Callable[[], bytes], str]] = {
    "bad magic": (lambda: _recrc(bytearray(b"XXXX" + GOOD[4:])), "bad magic"),
    "unknown version": (lambda: _edit(4, "<H", 7), "unknown .b2r version 7"),
    "no channels": (lambda: _edit(6, "<H", 0), "0 channels"),
    "17 channels": (lambda: _edit(6, "<H", 17), "17 channels"),
    "zero samples": (lambda: _edit(8, "<I", 0), "zero samples"),
    "period zero": (lambda: _edit(12, "<I", 0), "sample period is zero"),
    "samples beyond the file": (lambda: _edit(8, "<I", 201), "truncated"),
    "trailing bytes": (lambda: _recrc(bytearray(GOOD[:-4] + bytes(8) + GOOD[-4:])), "trailing"),
    "trailer CRC wrong": (lambda: GOOD[:200] + bytes((GOOD[200] ^ 1,)) + GOOD[201:], "CRC mis"),
    "channel name upper case": (lambda: _name(1, b"PITCH"), "is not valid"),
    "channel name not ASCII": (lambda: _name(1, b"p\xe9tch"), "not ASCII"),
    "duplicate channel": (lambda: _name(2, b"pitch"), "duplicate channel"),
    "frac bits 40": (lambda: _edit(32 + 16, "<B", 40), "fractional bits"),
    "no throttle channel": (_no_throttle, "lacks required channels"),
    "header only": (lambda: GOOD[:20], "truncated"),
    "garbage": (lambda: bytes(range(256)) * 4, "bad magic"),
}


@pytest.fixture
def bench(tmp_path: Path) -> VirtualBench:
    flash = tmp_path / "flash"
    (flash / "ref").mkdir(parents=True)
    (flash / "ref" / "active.b2r").write_bytes(GOOD)
    vb = VirtualBench(flash)
    vb.run([("hb", WaitHeartbeat(10.0))], 10.0)
    return vb


def test_malformed_b2r_uploaded_raw_is_refused_by_name_and_the_old_table_stays(
    bench: VirtualBench, tmp_path: Path
) -> None:
    active = tmp_path / "flash" / "ref" / "active.b2r"
    for k, (what, (make, cause)) in enumerate(MALFORMED.items()):
        data = make()
        bench.session.observer.texts.clear()
        up = FtpUpload(data, STAGED_PATH, baud=115200)
        bench.run([(f"up{k}", up)], 60.0)  # FTP takes any bytes; the CRC32 matches
        with pytest.raises(CommandRefused, match="DENIED") as err:
            claimed = int.from_bytes(data[-4:], "little")  # what its trailer says it is
            bench.run([(f"act{k}", commands.activate_reference(claimed))], 10.0)
        said = "".join(t for _, t in bench.session.observer.texts)  # chunks reassembled
        assert cause in said and cause in str(err.value), (what, said)
        assert active.read_bytes() == GOOD and bench.fw.refstore.identity == b2r.identity(GOOD), (
            what
        )
    assert bench.fw.refstore.refusals == len(MALFORMED)
    # nothing lost: a good table still goes through afterwards
    new = table(300, phase=0.5)
    bench.run([("up", FtpUpload(new, STAGED_PATH, baud=115200)),
               ("act", commands.activate_reference(b2r.identity(new)))], 60.0)  # fmt: skip
    assert active.read_bytes() == new and bench.fw.refstore.identity == b2r.identity(new)


def test_a_reference_larger_than_the_ram_budget_is_refused_at_upload(
    bench: VirtualBench, tmp_path: Path
) -> None:
    big = table(2800)  # 6 channels x 2800 samples: 67 KB > 64 KiB
    assert len(big) > 65_536
    with pytest.raises(CommandRefused, match="refused") as err:
        bench.run([("up", FtpUpload(big, STAGED_PATH, baud=115200))], 120.0)
    assert "FailErrno" in str(err.value) or "ENOSPC" in str(err.value) or "28" in str(err.value)
    assert bench.fw.ftp.counters.budget_refused >= 1
    assert (tmp_path / "flash" / "ref" / "active.b2r").read_bytes() == GOOD


def _rig(tmp_path: Path) -> InProcessFc:
    rig = InProcessFc(tmp_path / "flash")
    rig.step()
    return rig


def _bad_values(name: str) -> list[int]:
    """REAL32 bits: just out of range, beyond int32 / Q16.16, NaN and inf, not allowed, and
    (for the integer and tick parameters) halfway between two stored values."""
    lo, hi, _d, allowed = DOC_PARAMS[name]
    out = [wire_bits(name, lo - 1), wire_bits(name, hi + 1), *NAN_BITS]
    out += [wire.float_bits(v) for v in (-3e38, 3e38, 65536.0, -1e10)]
    out += [wire_bits(name, v) for v in range(lo, hi + 1) if allowed and v not in allowed]
    if DOC_SCALE[name] != 65536:
        out.append(wire.float_bits((lo + 0.5) / DOC_SCALE[name]))
    return out


def test_out_of_range_nan_and_mistyped_parameters_are_refused_and_echo_the_old_value(
    tmp_path: Path,
) -> None:
    rig = _rig(tmp_path)
    rig.send(wire.frame_v2(*wire.param_set(b"TRIG_COUNT", wire_bits("TRIG_COUNT", 7))))  # valid
    rig.run_until_idle()
    stored = (tmp_path / "flash" / "params.bin").read_bytes()
    sent = 0
    for name in DOC_PARAMS:
        default = 7 if name == "TRIG_COUNT" else DOC_PARAMS[name][2]
        for bits in _bad_values(name):
            rig.out.params.clear()
            rig.out.texts.clear()
            rig.send(wire.frame_v2(*wire.param_set(name.encode(), bits)))
            rig.run_until_idle()
            rig.step()
            assert rig.out.params == {name: default}, (name, hex(bits))  # the old value
            assert any(name[:10] in t for t in rig.out.texts), (name, rig.out.texts)
            sent += 1
        ok = wire_bits(name, default)  # a valid value, typed INT32 (C-cast or byte-wise)
        rig.send(wire.frame_v2(*wire.param_set(name.encode(), ok, ptype=6)))
        rig.send(wire.frame_v2(*wire.param_set(name.encode(), default & 0xFFFFFFFF, ptype=6)))
        rig.run_until_idle()
        rig.step()
        sent += 2
    for bad in (b"NO_SUCH_PARAM", b"trig_count", b"", b"\xff" * 16):
        rig.send(wire.frame_v2(*wire.param_set(bad, 3)))
        sent += 1
    rig.run_until_idle()
    rig.step()
    assert rig.fw.param_service.refused == sent
    assert (tmp_path / "flash" / "params.bin").read_bytes() == stored
    assert decode_params_bin(stored)["TRIG_COUNT"] == 7 == rig.fw.params.values["TRIG_COUNT"]


def test_unknown_commands_wrong_ids_and_mavlink1_are_refused_and_counted(
    tmp_path: Path,
) -> None:
    rig = _rig(tmp_path)
    supported = {400, 246, 511, 512, 520, 45300, 45301}
    unknown = [c for c in range(0, 65536, 331) if c not in supported]
    for c in unknown:
        rig.send(wire.frame_v2(*wire.command_long(c, 1.0)))
    rig.run_until_idle()
    rig.step()
    assert rig.out.acks[3] == len(unknown)  # UNSUPPORTED, each one
    acks_before = sum(rig.out.acks.values())
    # addressed to another system or component: ignored, counted
    wrong = [(2, 1), (1, 2), (255, 190), (1, 191)]
    for t in wrong:
        rig.send(wire.frame_v2(*wire.command_long(45301, target=t)))
        rig.send(
            wire.frame_v2(*wire.param_set(b"TRIG_COUNT", wire_bits("TRIG_COUNT", 9), target=t))
        )
        rig.send(wire.ftp_frame(wire.ftp_payload(5, 2), target=t))
    # MAVLink 1 frames with correct CRCs: skipped, counted
    for msgid in (0, 20, 21, 76):
        rig.send(wire.frame_v1(msgid, bytes(wire.payload_len(msgid))))
    rig.run_until_idle()
    for _ in range(30):
        rig.step()
    assert rig.fw.wrong_target == 3 * len(wrong)
    assert rig.fw.telem_parser.counters.mavlink1 == 4
    assert sum(rig.out.acks.values()) == acks_before and rig.fw.params.values["TRIG_COUNT"] == 3
    assert rig.out.status["rx_dropped_bytes"] > 0
    # nothing lost: a correct request right behind them is answered
    rig.send(wire.frame_v2(*wire.command_long(45301)))
    rig.run_until_idle()
    rig.step()
    assert rig.out.acks[0] >= 1


def test_command_int_is_answered_unsupported(tmp_path: Path) -> None:
    """COMMAND_INT used to be ignored silently (the ground would retry into a timeout)."""
    rig = _rig(tmp_path)
    for target in (1, 2):  # the second is not for us
        payload = struct.pack("<4fiifHBBBBB", 1, 0, 0, 0, 0, 0, 0, 45301, target, 1, 0, 0, 0)
        rig.send(wire.frame_v2(75, payload))
    rig.run_until_idle()
    rig.step()
    assert rig.out.acks == {3: 1} and rig.fw.wrong_target == 1
