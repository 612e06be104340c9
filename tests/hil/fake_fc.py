"""A minimal lockstep flight computer built on pymavlink, as an independent peer for tests.

It owns the master ends of two pseudo-terminals (the driver opens the slaves by path). Per
HIL pair it: reads whatever the ground station wrote on telemetry (which the ground station
did before this pair, so the order is fixed), answers COMMAND_LONG with an accepted
COMMAND_ACK (arming on ARM_DISARM), sends a heartbeat every 50 pairs and an ATTITUDE every
pair, and answers HIL_ACTUATOR_CONTROLS: throttle 1 once armed and 3 samples of x
acceleration above 15 m/s^2 arrived, servos at +0.1. Everything it does is a function of the
bytes it gets, so it is deterministic.
"""

from __future__ import annotations

import math
import os
import select
import threading
import tty
from typing import Any

from protocols import dialect

MAV_MODE_FLAG_HIL_ENABLED = 32
MAV_MODE_FLAG_SAFETY_ARMED = 128


class FakeFc(threading.Thread):
    def __init__(self, *, stall_after: int | None = None, die_after: int | None = None,
                 stale_reply_at: int | None = None) -> None:  # fmt: skip
        super().__init__(daemon=True)
        self.mod: Any = dialect.load()
        self.hil_m, hil_s = os.openpty()
        self.tel_m, tel_s = os.openpty()
        for fd in (self.hil_m, self.tel_m, hil_s, tel_s):
            tty.setraw(fd)
        self.hil_path, self.tel_path = os.ttyname(hil_s), os.ttyname(tel_s)
        self._slaves = (hil_s, tel_s)
        self.hil = self.mod.MAVLink(None, srcSystem=1, srcComponent=1)
        self.tel = self.mod.MAVLink(None, srcSystem=1, srcComponent=1)
        self.hil.robust_parsing = self.tel.robust_parsing = True
        self.stall_after, self.die_after, self.stale_reply_at = (
            stall_after,
            die_after,
            stale_reply_at,
        )
        self.pairs = 0
        self.armed = False
        self.above = 0
        self.fired = False
        self.stop = threading.Event()
        self._pending_sensor: Any = None

    def close_slaves(self) -> None:
        """The test's copies of the slave fds (the driver opens its own by path)."""
        for fd in self._slaves:
            os.close(fd)

    def _telemetry(self, t_us: int, pitch: float, rate: float) -> bytes:
        out = b""
        data = b""
        while True:  # until EAGAIN: an empty read flushes the pty's pending input first
            try:
                chunk = os.read(self.tel_m, 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            data += chunk
        for m in self.tel.parse_buffer(data) or []:
            if m.get_type() == "COMMAND_LONG":
                if m.command == 400:
                    self.armed = m.param1 == 1.0
                out += self.tel.command_ack_encode(m.command, 0).pack(self.tel)
        if self.pairs % 50 == 1:
            out += self.tel.heartbeat_encode(1, 3, 0, 0, 3).pack(self.tel)
        out += self.tel.attitude_encode(t_us // 1000, 0.0, pitch, 0.0, 0.0, rate, 0.0).pack(
            self.tel
        )
        return out

    def _answer(self, t_us: int, xacc: float) -> bytes:
        if self.armed and not self.fired:
            self.above = self.above + 1 if xacc > 15.0 else 0
            self.fired = self.above >= 3
        controls = [0.1, 0.1, 1.0 if self.fired else 0.0] + [0.0] * 13
        mode = MAV_MODE_FLAG_HIL_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return self.hil.hil_actuator_controls_encode(t_us, controls, mode, 1).pack(self.hil)

    def run(self) -> None:
        os.set_blocking(self.tel_m, False)
        try:
            while not self.stop.is_set():
                r, _, _ = select.select([self.hil_m], [], [], 0.05)
                if not r:
                    continue
                for m in self.hil.parse_buffer(os.read(self.hil_m, 65536)) or []:
                    if m.get_type() == "HIL_SENSOR":
                        self._pending_sensor = m
                    elif m.get_type() == "HIL_STATE_QUATERNION" and self._pending_sensor:
                        q = m.attitude_quaternion
                        pitch = 2.0 * math.atan2(q[2], q[0])
                        self._pair(m.time_usec, self._pending_sensor, pitch)
                        self._pending_sensor = None
                    if self.stop.is_set():
                        return
        finally:
            os.close(self.hil_m)
            os.close(self.tel_m)

    def _pair(self, t_us: int, sensor: Any, pitch: float) -> None:
        xacc = sensor.xacc
        self.pairs += 1
        if self.die_after is not None and self.pairs > self.die_after:
            self.stop.set()  # run() closes the masters: the driver sees EIO
            return
        if self.stall_after is not None and self.pairs > self.stall_after:
            return
        os.write(self.tel_m, self._telemetry(t_us, pitch, sensor.ygyro))
        if self.stale_reply_at == self.pairs:
            os.write(self.hil_m, self._answer(t_us - 10_000, xacc))
        os.write(self.hil_m, self._answer(t_us, xacc))
