"""The firmware in-process for the tests: memory links, a host clock the test moves, the
ground and the plant spoken for by pymavlink's own bindings (an independent codec)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FaultPlan, FlashStore
from firmware_emulator.board.hostport import memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from protocols import dialect

MAV = dialect.load()


class _Sink:
    def write(self, data: bytes) -> None:
        raise AssertionError("pack() only")


class FakeHost:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


class Bench:
    """``fw`` on memory ports; ``ground`` packs as 255/190, ``plant`` as 1/26; ``faults``
    is the flash's fault plan."""

    def __init__(self, flash_dir: Path, *, lockstep: bool = False) -> None:
        self.host = FakeHost()
        self.g_tel, f_tel = memory_pair()
        self.g_hil, f_hil = memory_pair()
        self.faults = FaultPlan()
        self.flash = FlashStore(flash_dir, faults=self.faults)
        cfg = FirmwareConfig(lockstep=lockstep)
        self.fw = Firmware(cfg, self.flash, f_tel, f_hil, HostClock(self.host))
        self.ground = MAV.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
        self.ground.robust_parsing = True
        self.plant = MAV.MAVLink(_Sink(), srcSystem=1, srcComponent=26)
        self.seen: list[Any] = []
        self.hil_seen: list[Any] = []
        self.t_hil = 1_000_000

    def send(self, msg: Any) -> None:
        self.g_tel.write(msg.pack(self.ground))

    def step(self, dt_us: int = 10_000) -> list[Any]:
        """Move the host clock, step the firmware; the telemetry frames it sent."""
        self.host.t += dt_us
        self.fw.step()
        new = [m for m in self.ground.parse_buffer(self.g_tel.read()) or []]
        new = [m for m in new if m.get_type() != "BAD_DATA"]
        self.seen += new
        hil = self.plant.parse_buffer(self.g_hil.read()) or []
        self.hil_seen += [m for m in hil if m.get_type() != "BAD_DATA"]
        return new

    def run(self, us: int, dt_us: int = 10_000) -> list[Any]:
        out = []
        for _ in range(us // dt_us):
            out += self.step(dt_us)
        return out

    def of(self, name: str, msgs: list[Any] | None = None) -> list[Any]:
        return [m for m in (self.seen if msgs is None else msgs) if m.get_type() == name]

    def texts(self) -> str:
        """Every STATUSTEXT so far (MAVLink 2 chunks joined by id), joined with " | "."""
        order: list[str | int] = []
        chunks: dict[int, str] = {}
        for m in self.of("STATUSTEXT"):
            if m.id == 0:
                order.append(m.text)
            elif m.id in chunks:
                chunks[m.id] += m.text
            else:
                chunks[m.id] = m.text
                order.append(m.id)
        return " | ".join(x if isinstance(x, str) else chunks[x] for x in order)

    def pair(self, t_us: int | None = None, *, xacc: float = 0.0, pitch: float = 0.0) -> None:
        """One HIL_SENSOR + HIL_STATE_QUATERNION pair (10 ms after the last by default)."""
        self.t_hil = self.t_hil + 10_000 if t_us is None else t_us
        t = self.t_hil
        q = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
        data = MAV.MAVLink_hil_sensor_message(
            t, xacc, 0, -9.81, 0, 0, 0, 0.2, 0, 0.4, 1013.25, 0, 0, 20.0, 0x1FFF, 0
        ).pack(self.plant) + MAV.MAVLink_hil_state_quaternion_message(
            t, q, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        ).pack(self.plant)
        self.g_hil.write(data)
