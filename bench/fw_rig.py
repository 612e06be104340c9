"""The whole flight computer in this process on a virtual clock, with a ground-station service
on its telemetry port and an optional stand-in plant on its HIL port.

``Firmware`` (``firmware_emulator.firmware``) runs in real-time mode on a host clock this rig
moves 1 ms at a time; its UARTs pace both directions at their baud in board time, so what
the ground sees is what the wire would carry, telemetry included. The ground side is the
station's own codec and a sans-I/O service (``groundstation.link``). bench/ is neither side,
so it may import both; the tests use the rig too.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from groundstation.link import commands
from groundstation.link.codec import MavCodec
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import FtpUpload
from groundstation.link.service import Service
from protocols import b2r, dialect
from protocols.wire import STAGED_PATH, FcState

STEP_US = 1000


def reference_table(n: int = 2000) -> bytes:
    """A 2,000 x 6 reference (48,156 bytes): the size of a full launch plan."""
    cols = {
        "time": [k * 0.01 for k in range(n)],
        "pitch": [0.35 + 0.1 * math.sin(k / 8) for k in range(n)],
        "alt": [0.002 * k for k in range(n)],
        "climb": [0.2] * n,
        "tail": [0.1 * math.cos(k / 50) for k in range(n)],
        "throttle": [0.8] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


class FirmwareRig:
    def __init__(self, flash_dir: Path, *, baud: int = 115200) -> None:
        self.t_us = 0
        self.g_tel, f_tel = memory_pair()
        self.g_hil, f_hil = memory_pair()
        cfg = FirmwareConfig(telem_baud=baud)
        self.fw = Firmware(cfg, FlashStore(flash_dir), f_tel, f_hil, HostClock(self.host_us))
        self.codec = MavCodec()
        self._mav = dialect.load().MAVLink(None, srcSystem=1, srcComponent=26)
        self.plant = False  # a HIL pair every 10 ms (sensors fresh, at rest)
        self.xacc = 0.0  # m/s^2 along the body x axis: the hand launch
        self.received: Counter[str] = Counter()  # messages the ground got, by name

    def host_us(self) -> int:
        return self.t_us

    @property
    def now(self) -> float:
        return self.t_us / 1e6

    def _pair(self) -> bytes:
        m, t = self._mav, self.t_us
        sensor = m.hil_sensor_encode(t, self.xacc, 0, -9.81, 0, 0, 0, 0, 0, 0, 1013.25, 0, 0, 20,
                                     0x1FFF, 0)  # fmt: skip
        state = m.hil_state_quaternion_encode(t, [1, 0, 0, 0], *([0] * 14))
        return bytes(sensor.pack(m)) + bytes(state.pack(m))

    def step(self) -> list[MessageEvent]:
        """One millisecond: the plant's pair when due, the firmware, what reached the ground."""
        self.t_us += STEP_US
        if self.plant and self.t_us % 10_000 == 0:
            self.g_hil.write(self._pair())
        self.fw.step()
        self.g_hil.read()  # the actuators go nowhere
        events = [MessageEvent.from_frame(f, self.now) for f in self.codec.feed(self.g_tel.read())]
        self.received.update(type(ev.message).__name__ for ev in events)
        return events

    def run(self, service: Service[Any], *, limit_s: float = 120.0) -> Any:
        """Run a ground service to its end on the rig's clock; returns its result."""
        for m in service.start(self.now):
            self.g_tel.write(self.codec.encode(m))
        end = self.now + limit_s
        while not service.done:
            if self.now > end:
                raise TimeoutError(f"{type(service).__name__} not done within {limit_s} s")
            out: list[Any] = []
            for ev in self.step():
                out.extend(service.handle(ev, self.now))
            if not service.done:
                out.extend(service.poll(self.now))
            for m in out:
                self.g_tel.write(self.codec.encode(m))
        return service.result()

    def state(self) -> FcState:
        return FcState(self.fw.core_state.fc_state)

    def fly(self, table: bytes) -> None:
        """Stage, activate and arm ``table`` with the plant on, then launch by hand: FLYING."""
        self.plant = True
        self.run(FtpUpload(table, STAGED_PATH, baud=self.fw.cfg.telem_baud))
        self.run(commands.activate_reference(b2r.identity(table)))
        self.run(commands.arm(True))
        self.xacc = 30.0  # above TRIG_ACC for TRIG_COUNT samples
        while self.state() is not FcState.FLYING:
            if self.now > 600.0:
                raise TimeoutError(f"no launch: the flight computer is {self.state().name}")
            self.step()
        self.xacc = 0.0
