"""Soak: long virtual flight time of telemetry through the ground's codec and recorder.

Repeated flights on one flight computer: one 20 s reference uploaded once, then
arm -> throw -> FLYING -> DONE -> B2_CLEAR_FAULTS -> arm ..., until ``minutes`` of virtual
time have passed, all in lockstep (faster than real time), every frame recorded to a .tlog.

* ``inprocess``: :class:`~bench.reliability.vrig.VirtualBench` (firmware in-process, a
  clean line); RSS of this process.
* ``process``: the real ``b2fc --lockstep`` on its two ptys, a still plant on the HIL pty,
  the ground's ``SyncLink`` + ``GroundSession`` on the telemetry pty; RSS of ``b2fc``.

Figures: flights, ``tx_dropped`` against the baud budget's prediction (0 at 115200: the
plan sends B2_CONTROL every tick plus the periodic streams within 75 % of the line), the
B2_CONTROL frames received against one per tick, the log read back (records, undecodable,
FC sequence numbers missing from it), RSS samples every virtual minute.
"""

from __future__ import annotations

import math
import os
import select
import tempfile
import time
from pathlib import Path
from typing import Any, Protocol

from bench.reliability.faults import table
from bench.reliability.proc import FcChild, open_raw
from bench.reliability.rig import rss_kib
from bench.reliability.vrig import VirtualBench
from firmware_emulator.board.uart import Uart
from firmware_emulator.mavlink import Dialect, Parser
from groundstation.hil.ground import GroundSession, SyncLink, WaitHeartbeat
from groundstation.hil.port import FdPort
from groundstation.link import commands
from groundstation.link.client import STAGED_PATH
from groundstation.link.commands import CommandService
from groundstation.link.ftp import FtpUpload
from groundstation.link.monitor import SequenceLoss
from groundstation.link.params import ParamReadAll
from groundstation.telemetry.tlog import ReadReport, TlogWriter, read_frames
from protocols import b2r, dialect
from protocols.wire import B2Command

REF_SAMPLES = 2000  # 20 s at 100 Hz, 5 channels: 40 KB, inside the 64 KiB store


class Bench(Protocol):
    session: GroundSession
    t_us: int

    def tick(self) -> None: ...
    def throw(self, ticks: int = 6) -> None: ...


class ProcBench:
    """The real ``b2fc --lockstep``: a still plant on its HIL pty, the ground on telemetry."""

    def __init__(self, flash: Path, recorder: TlogWriter) -> None:
        self.fc = FcChild(flash, "--pty", "--hil-pty", "--lockstep")
        self.hil = open_raw(self.fc.paths["hil"])
        self.port = FdPort(self.fc.paths["telemetry"])
        self.ground = SyncLink(self.port, recorder=recorder)
        self.session = GroundSession(self.ground)
        self.t_us = 0
        self.throw_ticks = 0
        self._parser = Parser(Dialect.load())
        m = dialect.load()
        self._m, self._mav = m, m.MAVLink(None, srcSystem=1, srcComponent=26)

    def throw(self, ticks: int = 6) -> None:
        self.throw_ticks = ticks

    def tick(self) -> None:
        self.t_us += 10_000
        t = self.t_us
        xacc = 0.0
        if self.throw_ticks:
            self.throw_ticks -= 1
            xacc = 30.0
        m, mav, p = self._m, self._mav, 0.3
        s = m.MAVLink_hil_sensor_message(
            t, xacc, 0, -9.81, 0, 0, 0, 0.2, 0, 0.4, 1013.25, 0, 0, 20.0, 0x1FFF, 0
        )
        q = [math.cos(p / 2), 0.0, math.sin(p / 2), 0.0]
        a = m.MAVLink_hil_state_quaternion_message(t, q, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        os.write(self.hil, bytes(s.pack(mav)) + bytes(a.pack(mav)))
        deadline = time.monotonic() + 5.0
        while True:
            if not select.select([self.hil], [], [], max(0.0, deadline - time.monotonic()))[0]:
                raise TimeoutError(f"b2fc did not answer the HIL pair at t = {t / 1e6} s")
            frames = self._parser.feed(os.read(self.hil, 65536))
            if any(f.name == "HIL_ACTUATOR_CONTROLS" and f.fields["time_usec"] == t
                   for f in frames):  # fmt: skip
                break
        self.session.on_tick(t)

    def close(self) -> None:
        self.port.close()
        os.close(self.hil)
        self.fc.stop()


def _state(session: GroundSession) -> int | None:
    ctl = session.observer.control
    return ctl[-1][1].state if ctl else None


def _wait(b: Bench, pred: Any, max_s: float) -> None:
    end = b.t_us + max_s * 1e6
    while not pred():
        if b.t_us >= end:
            raise TimeoutError(f"condition not met within {max_s} s of virtual time")
        b.tick()


def _run_service(b: Bench, name: str, svc: Any) -> None:
    b.session.add(name, svc)
    _wait(b, lambda: b.session.idle, 120.0)


def fly_cycles(b: Bench, minutes: float, rss: Any) -> dict[str, Any]:
    ref = table(REF_SAMPLES)
    for name, svc in (("hb", WaitHeartbeat(10.0)), ("params", ParamReadAll()),
                      ("upload", FtpUpload(ref, STAGED_PATH, baud=115200)),
                      ("activate", commands.activate_reference(b2r.identity(ref)))):  # fmt: skip
        _run_service(b, name, svc)
    samples = [(round(b.t_us / 6e7, 2), rss())]
    flights = 0
    next_sample = b.t_us + 60_000_000
    end = minutes * 60e6
    while b.t_us < end:
        _run_service(b, "arm", commands.arm(True))
        for _ in range(30):
            b.tick()
        b.throw()
        _wait(b, lambda: _state(b.session) in (5, 6), REF_SAMPLES / 100 + 10)
        flights += _state(b.session) == 5
        _run_service(b, "clear", CommandService(B2Command.CLEAR_FAULTS))
        _wait(b, lambda: _state(b.session) == 2, 5.0)
        b.session.observer.control.clear()  # the ground keeps per-flight lists: per flight
        b.session.observer.texts.clear()
        if b.t_us >= next_sample:
            samples.append((round(b.t_us / 6e7, 2), rss()))
            next_sample += 60_000_000
    samples.append((round(b.t_us / 6e7, 2), rss()))
    return {"flights_done": flights, "rss_kib": samples}


def _log_figures(log: Path) -> dict[str, Any]:
    report = ReadReport()
    seq = SequenceLoss()
    ctl = 0
    for rec, f in read_frames(log, report):
        if rec.link == 0 and (f.sysid, f.compid) == (1, 1):
            seq.add(f.seq)
            ctl += type(f.message).__name__ == "B2Control"
    return {"tlog_records": report.records, "tlog_undecodable": report.undecodable,
            "tlog_truncated_bytes": report.truncated_bytes, "fc_seq_missing_in_log": seq.lost,
            "b2_control_in_log": ctl}  # fmt: skip


def _rss_summary(samples: list[tuple[float, int]]) -> dict[str, Any]:
    warm = samples[1][1] if len(samples) > 2 else samples[0][1]
    return {"rss_kib_samples": samples, "rss_kib_after_first_minute": warm,
            "rss_kib_end": samples[-1][1], "rss_growth_after_first_minute_kib":
            samples[-1][1] - warm}  # fmt: skip


def _queued(uart: Uart, name: str) -> int:
    """Frames ``name`` still in the flight computer's TX queue when the run stops (the
    lockstep board stops with its last HIL pair: they are late, not lost)."""
    msgid = getattr(dialect.load(), f"MAVLINK_MSG_ID_{name}")
    return sum(int.from_bytes(f[7:10], "little") == msgid for f in uart.tx_pending_frames())


def inprocess(minutes: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="b2-soak-") as tmp:
        log = Path(tmp) / "soak.tlog"
        wall0 = time.perf_counter()
        with TlogWriter(log) as rec:
            flash = Path(tmp) / "flash"
            vb = VirtualBench(flash, recorder=rec)
            res = fly_cycles(vb, minutes, rss_kib)
            vb.drain()
            written = rec.records
        wall = time.perf_counter() - wall0
        figures = _log_figures(log)
        size = log.stat().st_size
    ticks = vb.fw.ticks
    return {
        "campaign": "soak in-process (VirtualBench, clean line)",
        "virtual_min": round(vb.t_us / 6e7, 2),
        "wall_s": round(wall, 1),
        "speedup": round(vb.t_us / 1e6 / wall, 1),
        "flights_done": res["flights_done"],
        "fc_ticks": ticks,
        "tx_dropped": vb.fw.tx_drops(),
        "tx_dropped_predicted": 0,
        "b2_control_sent": vb.fc_out.frames["B2_CONTROL"],
        "b2_control_queued_at_end": _queued(vb.fw.telem_uart, "B2_CONTROL"),
        "b2_control_predicted": ticks // vb.fw.sched.control_divisor,
        "frames_sent_by_fc": sum(vb.fc_out.frames.values()),
        "frames_received": sum(vb.ground.received.values()),
        "tlog_records_written": written,
        "tlog_bytes": size,
        **figures,
        **_rss_summary(res["rss_kib"]),
    }


def process(minutes: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="b2-soakp-", dir="/dev/shm") as tmp:
        log = Path(tmp) / "soak.tlog"
        wall0 = time.perf_counter()
        with TlogWriter(log) as rec:
            pb = ProcBench(Path(tmp) / "flash", rec)
            try:
                res = fly_cycles(pb, minutes, lambda: rss_kib(pb.fc.pid))
                status = pb.session.observer.status
                frames = pb.ground.codec.stats.frames
            finally:
                pb.close()
            written = rec.records
        wall = time.perf_counter() - wall0
        figures = _log_figures(log)
    ticks = round(pb.t_us / 10_000)
    return {
        "campaign": "soak over ptys (b2fc --lockstep process)",
        "virtual_min": round(pb.t_us / 6e7, 2),
        "wall_s": round(wall, 1),
        "speedup": round(pb.t_us / 1e6 / wall, 1),
        "flights_done": res["flights_done"],
        "plant_ticks": ticks,
        "tx_dropped": status.tx_dropped if status else None,
        "tx_dropped_predicted": 0,
        "uart_overruns": status.uart_overruns if status else None,
        "b2_control_predicted": ticks,
        "frames_received": frames,
        "tlog_records_written": written,
        **figures,
        **_rss_summary(res["rss_kib"]),
    }
