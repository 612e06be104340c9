"""A whole bench on one virtual clock: flight computer in-process, a faulty line, the ground.

::

    ground services (groundstation.link, sans-I/O) -- MavCodec -- DuplexLink(LinkModel x2,
    FaultConfig each way) -- memory port -- Firmware (lockstep) <- HIL pairs (a still plant)

One :meth:`VirtualBench.tick` is 10 ms: the plant's HIL_SENSOR + HIL_STATE_QUATERNION go
in (held still, or thrown: 30 m/s^2 along x for a few ticks, which fires the launch
trigger), the flight computer runs its tick, its telemetry goes onto the line, and the
ground pumps its link (records, runs its service). Everything is a function of the seeds.
``cut`` drops every byte both ways (the link lost) while the flight goes on on board.
What the flight computer sends is also tallied before the line (``fc_out``), so losses are
measured, not guessed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bench.reliability.rig import FakeHost, OutputTally
from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from groundstation.hil.ground import GroundSession, Step
from groundstation.hil.line import DuplexLink, FaultConfig, VirtualClock
from groundstation.link.codec import FC_COMPID, FC_SYSID, MavCodec
from groundstation.link.connection import GCS_HEARTBEAT
from groundstation.link.events import MessageEvent
from groundstation.link.messages import Message, SetupSigning
from groundstation.link.monitor import SequenceLoss
from groundstation.telemetry.tlog import LINK_RX, LINK_TX, TlogWriter
from protocols import dialect

TICK_US = 10_000
EPOCH_US = 1_767_225_600_000_000  # .tlog time of virtual t = 0 (2026-01-01, as b2gs hil)


class VirtualLink:
    """The ground's end of the line, with the SyncLink interface GroundSession expects."""

    def __init__(self, bench: VirtualBench, recorder: TlogWriter | None) -> None:
        self.bench = bench
        self.recorder = recorder
        self.codec = MavCodec()
        self.seq = SequenceLoss()
        self.now_us = 0
        self.received: dict[str, int] = {}
        self.sent: list[bytes] = []  # the last frames sent (what an eavesdropper captures)
        self._next_hb = 0

    @property
    def now_s(self) -> float:
        return self.now_us / 1e6

    def send(self, message: Message) -> None:
        raw = self.codec.encode(message)
        if not self.bench.cut:
            self.bench.link.a.write(raw)
        self.sent.append(raw)
        del self.sent[:-256]
        if self.recorder is not None and not isinstance(message, SetupSigning):
            self.recorder.record(raw, LINK_TX, EPOCH_US + self.now_us)  # never the key

    def pump(self, now_us: int) -> list[MessageEvent]:
        self.now_us = now_us
        events = []
        for f in self.codec.feed(self.bench.link.a.read()):
            if self.recorder is not None:
                self.recorder.record(f.raw, LINK_RX, EPOCH_US + now_us)
            if (f.sysid, f.compid) == (FC_SYSID, FC_COMPID):
                self.seq.add(f.seq)
            name = type(f.message).__name__
            self.received[name] = self.received.get(name, 0) + 1
            events.append(MessageEvent.from_frame(f, self.now_s))
        if now_us >= self._next_hb:
            self._next_hb = now_us + 1_000_000
            self.send(GCS_HEARTBEAT)
        return events


class VirtualBench:
    def __init__(
        self,
        flash: Path,
        *,
        faults_up: FaultConfig | None = None,
        faults_down: FaultConfig | None = None,
        seed: int = 0,
        recorder: TlogWriter | None = None,
        baud: int = 115200,
        pitch_rad: float = 0.3,
    ) -> None:
        self.clock = VirtualClock()
        self.link = DuplexLink(baud, self.clock, faults_up, faults_down, seed=seed)
        self.host = FakeHost()
        self.g_tel, f_tel = memory_pair()
        self.g_hil, f_hil = memory_pair()
        cfg = FirmwareConfig(telem_baud=baud, lockstep=True)
        self.fw = Firmware(cfg, FlashStore(flash), f_tel, f_hil, HostClock(self.host))
        self.ground = VirtualLink(self, recorder)
        self.session = GroundSession(self.ground)  # type: ignore[arg-type]
        self.fc_out = OutputTally()
        self.cut = False
        self.t_us = 0
        self.pitch = pitch_rad
        self.throw_ticks = 0
        self.states: list[int] = []
        m = dialect.load()
        self._m = m
        self._mav = m.MAVLink(None, srcSystem=1, srcComponent=26)
        self.act_missing = 0

    def _pair(self, t: int, xacc: float) -> bytes:
        m, mav = self._m, self._mav
        p = self.pitch
        s = m.MAVLink_hil_sensor_message(
            t, xacc, 0, -9.81, 0, 0, 0, 0.2, 0, 0.4, 1013.25, 0, 0, 20.0, 0x1FFF, 0
        )
        q = [math.cos(p / 2), 0.0, math.sin(p / 2), 0.0]
        a = m.MAVLink_hil_state_quaternion_message(t, q, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        return bytes(s.pack(mav)) + bytes(a.pack(mav))

    def throw(self, ticks: int = 6) -> None:
        self.throw_ticks = ticks

    def tick(self) -> None:
        self.t_us += TICK_US
        t = self.t_us
        self.clock.advance_to(t)
        up = self.link.b.read()
        if up and not self.cut:
            self.g_tel.write(up)
        xacc = 0.0
        if self.throw_ticks:
            self.throw_ticks -= 1
            xacc = 30.0
        self.g_hil.write(self._pair(t, xacc))
        self.fw.step()
        out = self.g_tel.read()
        self.fc_out.feed(out, t)
        if out and not self.cut:
            self.link.b.write(out)
        if not self.g_hil.read():
            self.act_missing += 1
        self.states.append(self.fw.core_state.fc_state)
        self.session.on_tick(t)

    def run(self, steps: Sequence[Step], max_s: float) -> dict[str, Any]:
        """Run ground services one after the other (each raises its error when it fails)."""
        for name, svc in steps:
            self.session.add(name, svc)
        end = self.t_us + round(max_s * 1e6)
        while not self.session.idle:
            if self.t_us >= end:
                raise TimeoutError(f"ground session not done after {max_s} s of virtual time")
            self.tick()
        return self.session.results

    def drain(self, seconds: float = 0.2) -> None:
        """Let the bytes on the line arrive at the ground (no more ticks, nothing sent)."""
        self.clock.advance(round(seconds * 1e6))
        self.ground.pump(self.clock.now_us)

    def ticks(self, seconds: float) -> None:
        for _ in range(round(seconds * 1e6 / TICK_US)):
            self.tick()
