"""The on-board flight log: the format both sides read, and the firmware's logger.

The logger is driven by the real control core (``core_step`` over the core tests' launch
scenario), so the states it records are the state machine's own. Flash faults come from the
board's fault seam (``FaultPlan``), as a full or failing sector would give them.
"""

from __future__ import annotations

import errno
import os
import signal
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from firmware_emulator.board import LOG_PARTITION_BYTES, RAM_BUDGET, SRAM_BYTES
from firmware_emulator.board.flash import FaultPlan, FlashOp, FlashStore
from firmware_emulator.core import CoreConfig, SensorSample, core_init, core_step
from firmware_emulator.services.flightlog import (
    POST_TICKS,
    PRETRIGGER_TICKS,
    FlightLogger,
)
from firmware_emulator.services.params import PARAMS, ParamTable
from firmware_emulator.services.refstore import ReferenceStore
from groundstation.errors import HilError
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.plan_source import default_reference
from groundstation.hil.session import HilSession
from protocols import flightlog as fl
from protocols.wire import FcState
from tests.firmware_core.scenarios import N_REF, Event, launch_table, sensor_ticks

#: ARMED ticks of the scenario: armed at tick 5, the trigger's third sample at tick 42
TICKS_ARMED = 37


def _logger(tmp: Path, **kw: object) -> tuple[FlightLogger, FlashStore]:
    faults = kw.pop("faults", None)
    flash = FlashStore(tmp, faults=faults)  # type: ignore[arg-type]
    ref = ReferenceStore(flash)
    ref.active, ref.identity = launch_table(), 0x1234ABCD
    return FlightLogger(flash, ParamTable(flash), ref, 1, 1, 0x000100FF, **kw), flash  # type: ignore[arg-type]


def _fly(logger: FlightLogger, *, ticks: int = 40 + N_REF + 150, start_us: int = 0,
         ev: Event | None = None) -> list[list]:  # fmt: skip
    """The core's launch scenario through the logger; returns the STATUSTEXTs of each
    service() call."""
    cfg = CoreConfig()
    st = core_init(cfg)
    ref = logger.refstore.active
    texts = []
    for inp in sensor_ticks(ticks, ev or Event()):
        st, out = core_step(cfg, st, inp, ref)
        sensor = SensorSample(inp.sensor_fresh, inp.pitch, inp.pitch_rate, inp.acc_x,
                              inp.pressure, acc_y=7, acc_z=-642_000)  # fmt: skip
        logger.record(start_us + inp.time_us, st, out, sensor if inp.sensor_fresh else None)
        texts.append([o.fields["text"] for o in logger.service()])
    return texts


def _logs(flash: FlashStore) -> dict[int, fl.FlightLog]:
    out = {}
    for e in flash.listdir("/log"):
        n = fl.flight_of(e.name)
        assert n is not None, e.name
        data = flash.read(f"/log/{e.name}")
        assert data is not None
        out[n] = fl.decode(data)
    return out


# --- the format ---------------------------------------------------------------------------
def _header(**kw: object) -> bytes:
    args: dict[str, object] = {
        "flight": 7, "flights_dropped": 2, "start_us": START, "firmware": "b2fc 0.1.0",
        "sw_version": 0x000100FF, "sysid": 1, "compid": 1, "ref_identity": 0xCAFE0001,
        "ref_samples": 94, "ref_period_us": 10_000,
        "params": [fl.Param("TRIG_ACC", fl.PARAM_INT32, 983040),
                   fl.Param("PD_KP_PITCH", fl.PARAM_REAL32, 1.5)],
    }  # fmt: skip
    args.update(kw)
    return fl.encode_header(**args)  # type: ignore[arg-type]


START = 5_000_000_123  # the test header's start_us


def _records(n: int, t0: int = START & 0xFFFFFFFF) -> bytes:
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        vals = []
        for name, code, _ in fl.FIELDS:
            if name == "t_us":
                vals.append((t0 + 10_000 * k) & 0xFFFFFFFF)
            elif code == "i":
                vals.append(int(rng.integers(-(2**31), 2**31)))
            elif code == "H":
                vals.append(int(rng.integers(0, 2**16)))
            else:
                vals.append(int(rng.integers(0, 2**8)))
        out.append(fl.encode_record(vals))
    return b"".join(out)


def test_layout_is_the_documented_one() -> None:
    """Offsets of the module doc's table, and the record CRC over bytes 0..95 (zlib's)."""
    assert fl.RECORD.size == 100 and fl.HEADER_FIXED.size == 80
    rec = _records(1)
    (t, state, reason, flags, faults, pitch) = struct.unpack_from("<IBBBBi", rec, 0)
    log = fl.decode(_header() + rec)
    assert log.records["t_us"][0] == t and log.records["pitch"][0] == pitch
    assert log.records["state"][0] == state and log.records["faults"][0] == faults
    assert struct.unpack_from("<i", rec, 44)[0] == log.records["pressure"][0]
    assert struct.unpack_from("<H", rec, 84)[0] == log.records["servo_left"][0]
    assert struct.unpack_from("<H", rec, 92)[0] == log.records["fold_left"][0]
    assert struct.unpack_from("<I", rec, 96)[0] == zlib.crc32(rec[:96])
    assert (flags, reason) == (log.records["flags"][0], log.records["reason"][0])


def test_header_round_trip_and_si_view() -> None:
    data = _header() + _records(3)
    log = fl.decode(data)
    h = log.header
    assert (h.flight, h.flights_dropped, h.start_us, h.vehicle) == (7, 2, 5_000_000_123, "B2")
    assert (h.ref_identity, h.ref_samples, h.tick_us) == (0xCAFE0001, 94, 10_000)
    p = h.param("TRIG_ACC")
    assert p is not None and (p.type, p.value) == (fl.PARAM_INT32, 983040)
    real = h.param("PD_KP_PITCH")
    assert real is not None and real.value == pytest.approx(1.5)
    assert np.allclose(log.si("t_us"), [0.0, 0.01, 0.02])
    assert np.allclose(log.si("pitch"), log.records["pitch"] / 65536.0)
    assert np.allclose(log.si("pressure"), log.records["pressure"] / 2.0**20)


def test_a_log_cut_anywhere_keeps_every_whole_record() -> None:
    head, body = _header(), _records(5)
    for cut in range(len(body) + 1):
        log = fl.decode(head + body[:cut])
        assert len(log) == cut // 100
        assert log.trailing_bytes == cut % 100
        assert np.array_equal(log.records, fl.decode(head + body).records[: cut // 100])


def test_a_corrupt_record_is_skipped_and_counted() -> None:
    head, body = _header(), bytearray(_records(4))
    body[150] ^= 0x40  # inside record 1
    log = fl.decode(head + bytes(body))
    assert len(log) == 3 and log.bad_records == 1
    assert list(log.si("t_us")) == pytest.approx([0.0, 0.02, 0.03])


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda h: b"XXXX" + h[4:], "not a B2 flight log"),
        (lambda h: h[:4] + struct.pack("<H", 9) + h[6:], "version 9"),
        (lambda h: h[:30] + b"\xff" + h[31:], "CRC mismatch"),
        (lambda h: h[:50], "truncated"),
    ],
)
def test_bad_headers_are_refused_by_name(mutate, message: str) -> None:
    with pytest.raises(fl.FlightLogError, match=message):
        fl.decode(mutate(_header()))


def test_a_later_version_with_longer_records_is_read_field_by_field() -> None:
    """record_size > RECORD.size: a reader reads the fields it knows (appended fields skipped)."""
    head = bytearray(_header())
    struct.pack_into("<H", head, 8, 104)
    head[-4:] = struct.pack("<I", zlib.crc32(bytes(head[:-4])))
    recs = _records(3)
    longer = b"".join(recs[i * 100 : (i + 1) * 100] + b"\xee" * 4 for i in range(3))
    log = fl.decode(bytes(head) + longer)
    assert np.array_equal(log.records, fl.decode(_header() + recs).records)


# --- the logger ---------------------------------------------------------------------------
def test_a_flight_is_logged_from_the_hold_to_a_second_after_the_end(tmp_path: Path) -> None:
    logger, flash = _logger(tmp_path)
    _fly(logger)
    logs = _logs(flash)
    assert list(logs) == [0]
    log = logs[0]
    st = log.records["state"]
    armed = int(np.sum(st == FcState.ARMED))
    assert armed == min(PRETRIGGER_TICKS, TICKS_ARMED)
    assert int(np.sum(st == FcState.FLYING)) == N_REF
    assert int(np.sum(st == FcState.DONE)) == POST_TICKS
    assert np.allclose(np.diff(log.si("t_us")), 0.01)  # contiguous ticks
    h = log.header
    assert (h.ref_identity, h.ref_samples, h.sysid, h.sw_version) == (0x1234ABCD, N_REF, 1,
                                                                      0x000100FF)  # fmt: skip
    p = h.param("TRIG_ACC")  # REAL32 in engineering units, as PARAM_VALUE has it
    assert p is not None and p.type == fl.PARAM_REAL32
    assert p.value == CoreConfig().trigger.threshold / 65536 == 15.0
    # what was logged is what the core computed: the FLYING ticks' servo pulses and errors
    flying = log.records[st == FcState.FLYING]
    assert flying["throttle"].min() == 2000 and log.records["throttle"][0] == 1000
    assert np.all(flying["ref_index"] == np.arange(N_REF))
    assert np.all(log.records["acc_z"] == -642_000) and np.all(log.records["acc_y"] == 7)
    assert np.all(log.records["flags"] & fl.FLAG_FRESH)
    assert logger.counters.records == len(log) and logger.counters.dropped_records == 0


def test_the_tick_never_touches_flash(tmp_path: Path) -> None:
    """record() packs into RAM; only service() (housekeeping) writes, in 1,000-byte blocks."""
    plan = FaultPlan()
    calls: list[tuple[FlashOp, str]] = []

    def spy(op: FlashOp, path: str) -> int | None:
        calls.append((op, path))
        return plan(op, path)

    logger, _ = _logger(tmp_path, faults=spy)
    cfg, st = CoreConfig(), None
    st = core_init(cfg)
    writes_in_record = 0
    sizes = []
    orig_write = logger.flash.open_write

    def open_write(path: str, *, truncate: bool):
        f = orig_write(path, truncate=truncate)
        real = f.write_at
        f.write_at = lambda off, data: (sizes.append(len(data)), real(off, data))[1]  # type: ignore[method-assign]
        return f

    logger.flash.open_write = open_write  # type: ignore[method-assign]
    for inp in sensor_ticks(40 + N_REF + 150, Event()):
        st, out = core_step(cfg, st, inp, logger.refstore.active)
        before = len(calls)
        logger.record(inp.time_us, st, out, None)
        writes_in_record += len(calls) - before
        logger.service()
    assert writes_in_record == 0
    assert sizes[0] < 1000 and all(s == 1000 for s in sizes[1:-1]) and sizes[-1] <= 1000


def test_armed_without_a_throw_logs_nothing(tmp_path: Path) -> None:
    logger, flash = _logger(tmp_path)
    _fly(logger, ev=Event(arm_at=5, launch_at=10_000, disarm_at=200), ticks=300)
    assert not flash.resolve("/log").exists() or flash.listdir("/log") == []


def test_flights_are_numbered_across_reboots_and_the_oldest_dropped_first(tmp_path: Path) -> None:
    """A partition for two flights: the third removes the first (counted in its header and
    said in a STATUSTEXT); a new logger (a reboot) numbers on from the flash."""
    one = 100 * (TICKS_ARMED + N_REF + POST_TICKS) + fl.HEADER_FIXED.size + 24 * len(PARAMS) + 4
    logger, flash = _logger(tmp_path, partition_bytes=2 * one + 500)
    _fly(logger)
    _fly(logger, start_us=10_000_000)
    assert sorted(_logs(flash)) == [0, 1]
    rebooted, _ = _logger(tmp_path, partition_bytes=2 * one + 500)
    texts = _fly(rebooted, start_us=20_000_000)
    logs = _logs(flash)
    assert sorted(logs) == [1, 2]
    assert logs[2].header.flights_dropped == 1 and logs[1].header.flights_dropped == 0
    assert any(b"flight log 0 removed" in t for ts in texts for t in ts)
    assert rebooted.counters.flights_dropped == 1
    assert 10 * one <= LOG_PARTITION_BYTES  # the real partition holds ten launches


def test_a_flight_filling_the_partition_alone_is_cut_and_flies_on(tmp_path: Path) -> None:
    logger, flash = _logger(tmp_path, partition_bytes=6000)
    texts = _fly(logger)
    log = _logs(flash)[0]
    assert 0 < len(log) < 60 and log.bad_records == 0
    assert any(b"partition full" in t for ts in texts for t in ts)
    assert logger.counters.dropped_records > 0


@pytest.mark.parametrize(
    ("op", "path", "skip"),
    [(FlashOp.WRITE, "/log/", 2), (FlashOp.OPEN, "/log/", 0), (FlashOp.MKDIR, "/log", 0)],
)
def test_a_failing_flash_ends_the_recording_not_the_flight(
    tmp_path: Path, op: FlashOp, path: str, skip: int
) -> None:
    plan = FaultPlan()
    plan.add(errno.ENOSPC, ops=[op], path=path, skip=skip, times=None)
    logger, _ = _logger(tmp_path, faults=plan)
    boot = [o.fields["text"] for o in logger.service()]  # the scan's mkdir, at boot
    texts = [boot, *_fly(logger)]  # no exception: the control loop went on
    flat = [t for ts in texts for t in ts]
    assert any(b"flight log:" in t and b"No space left" in t for t in flat)
    assert logger.counters.write_errors >= 1 and {op} == {e[0] for e in plan.log}
    assert logger.counters.records < TICKS_ARMED + N_REF + POST_TICKS


def test_a_flight_computer_killed_mid_flight_leaves_its_log_readable() -> None:
    """A real b2fc, SIGKILLed 0.4 s after the trigger: the log in its flash has a valid
    header and every record that reached flash, contiguous from the hold, up to at most one
    write block (0.1 s) before the kill (the block in RAM is what a crash loses)."""
    killed_at: list[float] = []
    trigger: list[int] = []
    with HilSession() as session:
        assert session.fc is not None and session.fc.proc is not None
        pid, flash = session.fc.proc.pid, session.fc.flash_dir

        def on_tick(rec) -> None:
            if not trigger and rec.act.throttle > 0:
                trigger.append(rec.time_usec)
            if trigger and not killed_at and rec.time_usec >= trigger[0] + 400_000:
                os.kill(pid, signal.SIGKILL)
                killed_at.append(rec.time_usec / 1e6)

        with pytest.raises(HilError, match=r"exited|stalled"):
            fly(default_reference(log=lambda _m: None), FlightConfig(seed=2), session=session,
                on_tick=on_tick)  # fmt: skip
        data = (flash / "log" / fl.log_name(0)).read_bytes()
    log = fl.decode(data)
    assert log.bad_records == 0 and len(log) > 0
    t = log.si("t_us")
    assert np.allclose(np.diff(t), 0.01)
    last = (log.header.start_us + 1e6 * t[-1]) / 1e6
    assert killed_at[0] - 0.12 <= last <= killed_at[0]
    st = log.records["state"]
    assert st[-1] == FcState.FLYING and FcState.ARMED in st


def test_the_ram_budget_holds_the_logger() -> None:
    assert RAM_BUDGET["flight log: pre-trigger ring + write blocks"] == 8000
    assert sum(RAM_BUDGET.values()) == SRAM_BYTES
    assert RAM_BUDGET["heap / .bss / .data slack"] > 0
