"""The flight computer in-process for the campaigns: memory ports, a host clock we move.

:class:`InProcessFc` wraps ``firmware_emulator.firmware.Firmware`` as
``tests/firmware/test_firmware_inprocess.py`` does: the telemetry and HIL UARTs on
in-memory pipes, the host clock a counter, so board time passes only when the campaign
says and everything is a function of the seed. The UART model still paces every byte at
the configured baud and drains its 512-byte ring on the 1 ms grid, so the firmware sees
the same byte timing as over a pty. :class:`OutputTally` reads what the flight computer
sends (with the flight computer's own parser: this is the bench, and the frames counted
here are checked independently where it matters) and keeps the figures the campaigns
report: replies by kind and code, heartbeat gaps in board time, probe answers.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from bench.reliability.oracle import from_wire
from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FaultPlan, FlashStore
from firmware_emulator.board.hostport import MemoryPort, memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from firmware_emulator.mavlink import Dialect, Parser

STEP_US = 50_000  # host-clock step between firmware.step() calls


class FakeHost:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


@dataclass
class OutputTally:
    """What the flight computer sent, by kind; heartbeat gaps in board microseconds."""

    frames: Counter[str] = field(default_factory=Counter)
    ftp: Counter[str] = field(default_factory=Counter)  # "ACK" or "NAK:<code>"
    acks: Counter[int] = field(default_factory=Counter)  # COMMAND_ACK result
    texts: Counter[str] = field(default_factory=Counter)  # STATUSTEXT, first 24 characters
    probes: set[int] = field(default_factory=set)
    last_hb_us: int | None = None
    max_hb_gap_us: int = 0
    signed_frames: int = 0
    status: dict[str, int] = field(default_factory=dict)  # the last B2_FC_STATUS
    params: dict[str, int] = field(default_factory=dict)  # PARAM_VALUE as the stored int

    def __post_init__(self) -> None:
        self.parser = Parser(Dialect.load())

    def feed(self, data: bytes, now_us: int) -> None:
        for f in self.parser.feed(data):
            name = f.name
            self.frames[name] += 1
            self.signed_frames += f.signed
            if name == "HEARTBEAT":
                if self.last_hb_us is not None:
                    self.max_hb_gap_us = max(self.max_hb_gap_us, now_us - self.last_hb_us)
                self.last_hb_us = now_us
            elif name == "FILE_TRANSFER_PROTOCOL":
                p = bytes(f.fields["payload"])
                self.ftp["ACK" if p[3] == 128 else f"NAK:{p[12]}" if p[3] == 129 else "?"] += 1
            elif name == "COMMAND_ACK":
                self.acks[f.fields["result"]] += 1
                cmd = f.fields["command"]
                if cmd >= 31_000 and cmd < 32_000:
                    self.probes.add(cmd)
            elif name == "STATUSTEXT":
                self.texts[bytes(f.fields["text"]).decode("utf-8", "replace")[:24]] += 1
            elif name == "B2_FC_STATUS":
                self.status = dict(f.fields)
            elif name == "PARAM_VALUE":  # REAL32 in engineering units
                pid = bytes(f.fields["param_id"]).decode("ascii", "replace")
                self.params[pid] = from_wire(pid, f.fields["param_value"])


class CountingFirmware(Firmware):
    """Firmware whose service counters survive reboots (a reboot makes new services)."""

    def _boot(self) -> None:
        if hasattr(self, "ftp"):
            self.retired.append(self.service_counts())
        else:
            self.retired: list[dict[str, int]] = []
        super()._boot()

    def service_counts(self) -> dict[str, int]:
        c = vars(self.ftp.counters)
        return {
            **{f"ftp_{k}": v for k, v in c.items()},
            "param_refused": self.param_service.refused,
            "param_flash_failures": self.params.flash_failures,
            "reference_activations": self.refstore.activations,
            "reference_refusals": self.refstore.refusals,
            "commands_unsupported": self.commands.counters.unsupported,
            "command_retries_answered": self.commands.counters.retries_answered,
        }

    def service_totals(self) -> dict[str, int]:
        total: Counter[str] = Counter()
        for c in [*self.retired, self.service_counts()]:
            total.update(c)
        return dict(total)


class InProcessFc:
    """Firmware + memory links + a host clock that moves only when stepped."""

    def __init__(self, flash_dir: Path, *, baud: int = 115200, lockstep: bool = False) -> None:
        self.host = FakeHost()
        self.g_tel, f_tel = memory_pair()
        self.g_hil, f_hil = memory_pair()
        cfg = FirmwareConfig(telem_baud=baud, lockstep=lockstep)
        self.faults = FaultPlan()  # the flash's fault-injection seam (empty: no faults)
        flash = FlashStore(flash_dir, faults=self.faults)
        self.fw = CountingFirmware(cfg, flash, f_tel, f_hil, HostClock(self.host))
        self.out = OutputTally()
        self.hil_out: MemoryPort = self.g_hil

    @property
    def now_us(self) -> int:
        return self.fw.clock.now_us

    def step(self, dt_us: int = STEP_US) -> None:
        self.host.t += dt_us
        self.fw.step()
        self.out.feed(self.g_tel.read(), self.fw.clock.now_us)
        self.g_hil.read()  # actuator frames: not looked at here

    def send(self, data: bytes) -> None:
        self.g_tel.write(data)

    def send_hil(self, data: bytes) -> None:
        self.g_hil.write(data)

    def run_until_idle(self, probe: int | None = None, max_extra_us: int = 3_000_000) -> bool:
        """Step until the RX wire is empty and (with ``probe``) its answer came back; False
        when the answer did not come within ``max_extra_us`` of board time after that."""
        self.step(0)
        uart = self.fw.telem_uart
        while uart.rx_pending() or uart.rx_count():
            self.step()
        t_end = self.now_us + max_extra_us
        while probe is not None and probe not in self.out.probes:
            if self.now_us >= t_end:
                return False
            self.step()
        return True


def rss_kib(pid: int | None = None) -> int:
    """Resident set size of a process (default: this one), KiB, from /proc."""
    path = f"/proc/{pid or os.getpid()}/status"
    with open(path, encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError(f"no VmRSS in {path}")


def decode_params_bin(data: bytes) -> dict[str, int]:
    """``/params.bin`` read independently of the firmware (layout in docs/firmware.md:
    magic ``B2PM``, u16 version, u16 count, (char[16] name, int32) pairs, CRC32)."""
    magic, _version, count = struct.unpack_from("<4sHH", data)
    if magic != b"B2PM":
        raise ValueError(f"params.bin magic {magic!r}")
    end = 8 + 20 * count
    if len(data) != end + 4 or struct.unpack_from("<I", data, end)[0] != zlib.crc32(data[:end]):
        raise ValueError("params.bin length or CRC wrong")
    out = {}
    for k in range(count):
        name, value = struct.unpack_from("<16si", data, 8 + 20 * k)
        out[name.rstrip(b"\0").decode("ascii")] = value
    return out
