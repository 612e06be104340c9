"""Benchmark of the emulated flight computer: lockstep control ticks per wall second.

Drives the firmware as fast as possible in lockstep, in FLYING (PD loop active) with all
telemetry on, and prints one JSON object:

* ``inprocess``: a :class:`Firmware` on in-memory links (the board's UARTs still pace every
  byte on the virtual clock), frames prepared before timing;
* ``inprocess_empty_core``: the same loop with ``core_step`` replaced by one that returns
  its previous outputs (what the board, codec and services cost on their own);
* ``core_share``: fraction of the tick spent in the control core;
* ``pty``: a ``b2fc --lockstep`` process driven over pseudo-terminals with pyserial (the
  ground side waits for each HIL_ACTUATOR_CONTROLS before sending the next pair).

Usage: ``python bench/fc_bench.py [--ticks N] [--repeat R]`` (in-process runs: best of R,
interleaved).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import serial

import firmware_emulator.firmware as fwmod
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from firmware_emulator.mavlink import Serializer
from firmware_emulator.mavlink.dialect import Dialect
from groundstation.hil.fcproc import HIL_ARGS, FcProcess
from protocols import b2r

N_REF = 4_000  # 40 s (64 KB, the RAM budget's worth): the timed run stays in FLYING


def _reference() -> bytes:
    cols = {
        "pitch": [0.2] * N_REF,
        "alt": [0.001 * k for k in range(N_REF)],
        "tail": [0.05] * N_REF,
        "throttle": [1.0] * N_REF,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


class Ground:
    """Frames the plant and the ground station send, packed before timing."""

    def __init__(self) -> None:
        d = Dialect.load()
        self.plant = Serializer(d, 1, 26)
        self.gcs = Serializer(d, 255, 190)
        self.t = 1_000_000

    def pair(self, xacc: float = 0.0) -> bytes:
        self.t += 10_000
        s = self.plant.pack(
            "HIL_SENSOR", time_usec=self.t, xacc=xacc, zacc=-9.81, abs_pressure=1013.25,
            temperature=20.0, fields_updated=0x1FFF,
        )  # fmt: skip
        q = self.plant.pack(
            "HIL_STATE_QUATERNION", time_usec=self.t, attitude_quaternion=(0.995, 0, 0.0998, 0)
        )
        return s + q

    def arm(self) -> bytes:
        return self.gcs.pack(
            "COMMAND_LONG", target_system=1, target_component=1, command=400, param1=1.0
        )


def _launch_sequence(g: Ground) -> list[tuple[bytes, bytes]]:
    """(telemetry bytes, HIL bytes) per step: settle, arm, zero the baro, hand launch."""
    steps = [(b"", g.pair()) for _ in range(10)]
    steps[5] = (g.arm(), steps[5][1])
    steps += [(b"", g.pair()) for _ in range(20)]
    steps += [(b"", g.pair(xacc=30.0)) for _ in range(3)]
    return steps


def run_inprocess(ticks: int, empty_core: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        flash = FlashStore(Path(tmp))
        flash.write_atomic("/ref/active.b2r", _reference())
        g_tel, f_tel = memory_pair()
        g_hil, f_hil = memory_pair()
        fw = Firmware(FirmwareConfig(lockstep=True), flash, f_tel, f_hil)
        g = Ground()
        for tel_bytes, hil_bytes in _launch_sequence(g):
            g_tel.write(tel_bytes)
            g_hil.write(hil_bytes)
            fw.step()
            g_hil.read()
        if fw.core_state.fc_state != 4:
            raise RuntimeError(f"bench setup did not reach FLYING (state {fw.core_state.fc_state})")
        frames = [g.pair(xacc=2.0) for _ in range(ticks)]
        real_step = fwmod.core_step
        if empty_core:
            assert fw.last_out is not None
            last = dataclasses.replace(fw.last_out, reason=0, prev_state=fw.last_out.state)

            def empty(cfg: Any, st: Any, inp: Any, ref: Any) -> Any:
                return st, last

            fwmod.core_step = empty
            if hasattr(fw, "core_step"):  # a Firmware with an injectable core
                fw.core_step = empty
        try:
            t0 = time.perf_counter()
            ticks0 = fw.ticks
            replies = 0
            for f in frames:
                g_hil.write(f)
                fw.step()
                if g_hil.read():
                    replies += 1
                g_tel.read()
            wall = time.perf_counter() - t0
        finally:
            fwmod.core_step = real_step
        done = fw.ticks - ticks0
        return {
            "ticks": done,
            "actuator_replies": replies,
            "wall_s": round(wall, 4),
            "ticks_per_s": round(done / wall, 1),
            "telemetry_bytes_per_tick": round(fw.telem_uart.tx_bytes / max(fw.ticks, 1), 1),
            "tx_dropped": fw.tx_drops(),
            "state": fw.core_state.fc_state,
        }


def run_pty(ticks: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        flash = Path(tmp) / "flash"
        FlashStore(flash).write_atomic("/ref/active.b2r", _reference())
        with FcProcess(flash, HIL_ARGS, start_timeout_s=30.0) as proc:
            tel = serial.Serial(proc.telemetry_path, timeout=0)
            hil = serial.Serial(proc.hil_path, timeout=1.0)
            g = Ground()

            def exchange(frame: bytes, tel_bytes: bytes = b"") -> None:
                if tel_bytes:
                    tel.write(tel_bytes)
                hil.write(frame)
                got = b""
                # one HIL_ACTUATOR_CONTROLS (its id 93 after STX) per pair
                while b"\x5d\x00\x00" not in got:
                    chunk = hil.read(max(1, hil.in_waiting))
                    if not chunk:
                        raise RuntimeError("no HIL_ACTUATOR_CONTROLS within 1 s")
                    got += chunk
                tel.read(tel.in_waiting)

            for tel_bytes, hil_bytes in _launch_sequence(g):
                exchange(hil_bytes, tel_bytes)
            frames = [g.pair(xacc=2.0) for _ in range(ticks)]
            t0 = time.perf_counter()
            for f in frames:
                exchange(f)
            wall = time.perf_counter() - t0
            tel.close()
            hil.close()
            return {"ticks": ticks, "wall_s": round(wall, 4), "ticks_per_s": round(ticks / wall, 1)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if not 0 < args.ticks <= N_REF - 100:
        ap.error(f"--ticks must be 1..{N_REF - 100} (the reference's length)")
    # interleaved repeats, best of each: the machine is shared and noisy
    fulls, empties = [], []
    for _ in range(args.repeat):
        fulls.append(run_inprocess(args.ticks, empty_core=False))
        empties.append(run_inprocess(args.ticks, empty_core=True))
    full = max(fulls, key=lambda r: r["ticks_per_s"])
    empty = max(empties, key=lambda r: r["ticks_per_s"])
    pty = run_pty(args.ticks)
    # time per tick t = 1 / rate; the core's share is (t_full - t_empty) / t_full
    share = 1 - full["ticks_per_s"] / empty["ticks_per_s"]
    print(
        json.dumps(
            {
                "benchmark": "fc_bench",
                "mode": "lockstep, FLYING, telemetry on (115200 baud), HIL 921600 baud",
                "repeat_best_of": args.repeat,
                "goal_ticks_per_s": 2000,
                "inprocess": full,
                "inprocess_empty_core": empty,
                "ratio_full_over_empty": round(full["ticks_per_s"] / empty["ticks_per_s"], 3),
                "core_share": round(share, 3),
                "pty": pty,
                "load_1min": round(os.getloadavg()[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
