"""The lockstep driver: the plant's side of the HIL contract (``protocols/hil.py``).

Per 10 ms tick at virtual time ``t``:

1. sample the sensors at ``t`` and send ``HIL_SENSOR`` then ``HIL_STATE_QUATERNION``, both
   with ``time_usec = t``;
2. wait for the flight computer's ``HIL_ACTUATOR_CONTROLS`` with that ``time_usec`` (older
   answers are counted and skipped; none within ``reply_timeout_s`` of wall time is a
   :class:`~groundstation.errors.HilError`: the flight computer stalled or crashed);
3. hold its servo and throttle values while the vehicle integrates to ``t + 10 ms``;
4. call ``after_tick(t + 10 ms)`` (the ground station pumps its telemetry link there, so
   everything it does happens at a defined virtual time).

The virtual clock is the only clock: nothing here reads the host's time except the reply
timeout and the optional real-time pacing (:meth:`LockstepDriver.run_realtime`, for an
interactive session: ticks are spaced on the host clock and the hand launch is thrown when
:meth:`LockstepDriver.request_throw` is called).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.errors import HilError
from groundstation.hil.hilframes import ActuatorReader, FrameWriter
from groundstation.hil.port import FdPort, PortClosedError
from groundstation.hil.sensors import SensorModel, SensorSample
from groundstation.hil.vehicle import Vehicle
from groundstation.link.codec import MavCodec
from groundstation.link.messages import HilActuatorControls
from protocols.hil import SERVO_US_PER_RAD, TICK_US, fold_length_m

PLANT_SYSID = 1
PLANT_COMPID = 26  # docs/architecture.md: the plant simulator's fixed component id
MAV_MODE_FLAG_SAFETY_ARMED = 128
_RAD_PER_NORM = 500.0 / SERVO_US_PER_RAD


@dataclass(frozen=True)
class Actuators:
    """One HIL_ACTUATOR_CONTROLS as the plant uses it."""

    time_usec: int
    left: float  # normalized servo, -1..1
    right: float
    throttle: float  # 0..1
    mode: int
    fold_right: float = 1.0  # normalized fold servos, -1..1 (1: wing open)
    fold_left: float = 1.0

    @classmethod
    def from_message(cls, m: HilActuatorControls) -> Actuators:
        return cls.from_controls(m.time_usec, m.controls, int(m.mode))

    @classmethod
    def from_controls(cls, time_usec: int, c: tuple[float, ...], mode: int) -> Actuators:
        return cls(time_usec, float(c[0]), float(c[1]), float(c[2]), mode, float(c[3]),
                   float(c[4]))  # fmt: skip

    @property
    def armed(self) -> bool:
        return bool(self.mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def left_rad(self) -> float:
        return max(-1.0, min(1.0, self.left)) * _RAD_PER_NORM

    @property
    def right_rad(self) -> float:
        return max(-1.0, min(1.0, self.right)) * _RAD_PER_NORM

    @property
    def folds_m(self) -> tuple[float, float]:
        """(right, left) wing-length commands in m (``protocols.hil`` fold geometry)."""
        return (
            fold_length_m(max(-1.0, min(1.0, self.fold_right))),
            fold_length_m(max(-1.0, min(1.0, self.fold_left))),
        )

    @property
    def saturated(self) -> bool:
        """A servo command at its end stop (1000 or 2000 us)."""
        return abs(self.left) >= 0.999 or abs(self.right) >= 0.999


@dataclass(frozen=True)
class TickRecord:
    """One tick: what was sensed at ``time_usec`` and what the flight computer answered."""

    time_usec: int
    sample: SensorSample
    act: Actuators
    servo_rate_sat: float  # fraction of the following 10 ms a servo was rate limited


class LockstepDriver:
    def __init__(
        self,
        port: FdPort,
        vehicle: Vehicle,
        sensors: SensorModel,
        *,
        tick_us: int = TICK_US,
        start_us: int = TICK_US,
        reply_timeout_s: float = 2.0,
        first_reply_timeout_s: float = 20.0,
        after_tick: Callable[[int], None] | None = None,
        temperature_c: float = 20.0,
    ) -> None:
        self.port = port
        self.vehicle = vehicle
        self.sensors = sensors
        self.tick_us = tick_us
        self.time_us = start_us
        self.start_us = start_us
        self.reply_timeout_s = reply_timeout_s
        self.first_reply_timeout_s = first_reply_timeout_s
        self.after_tick = after_tick
        self.temperature_c = temperature_c
        self.codec = MavCodec(sysid=PLANT_SYSID, compid=PLANT_COMPID)
        mod = self.codec.module
        self._sensor_writer = FrameWriter(
            mod, mod.MAVLink_hil_sensor_message, PLANT_SYSID, PLANT_COMPID
        )
        self._state_writer = FrameWriter(
            mod, mod.MAVLink_hil_state_quaternion_message, PLANT_SYSID, PLANT_COMPID
        )
        self._reader = ActuatorReader(mod)
        self._partial = b""  # an incomplete answer frame, for the fast path
        self._via_codec = False
        self.records: list[TickRecord] = []
        self.ticks = 0  # answered, over the driver's life (records: since begin())
        self.stale_replies = 0
        #: host seconds spent waiting for the flight computer's answers
        self.wait_s = 0.0
        self._throw_requested = threading.Event()

    def begin(self, vehicle: Vehicle, sensors: SensorModel) -> int:
        """Fly a new vehicle with new sensors from the next tick on, on the same link and
        clock (a flight computer kept across flights): records and the wait time
        start afresh. Returns the ``time_usec`` of the new flight's first sample."""
        self.vehicle, self.sensors = vehicle, sensors
        self.records = []
        self.wait_s = 0.0
        self._throw_requested.clear()
        return self.time_us

    @property
    def t_s(self) -> float:
        """Virtual seconds since the first sample."""
        return (self.time_us - self.start_us) / 1e6

    # ---- one tick ------------------------------------------------------------------

    def _encode_pair(self, sample: SensorSample) -> bytes:
        """HIL_SENSOR + HIL_STATE_QUATERNION bytes, packed straight from the sample's values
        (:mod:`hilframes`; the generic ``MavCodec.encode`` path costs ~40 us for the pair)."""
        seq = self.codec.reserve_seq(2)
        out = self._sensor_writer.frame(seq, sample.hil_sensor_values(self.temperature_c))
        out += self._state_writer.frame((seq + 1) % 256, sample.hil_state_values(self.sensors.p))
        return out

    def _answers(self, data: bytes) -> list[Actuators]:
        """The HIL_ACTUATOR_CONTROLS in ``data``, unpacked directly while the link carries
        nothing but such frames (:mod:`hilframes`); from the first anything else on, through
        the codec (its framing, resynchronisation and counters)."""
        if not self._via_codec:
            buf = self._partial + data if self._partial else data
            split = self._reader.split(buf)
            if split is not None:
                answers, used = split
                self._partial = buf[used:]
                return [Actuators.from_controls(t, c, m) for t, c, m, _ in answers]
            self._via_codec = True
            data, self._partial = buf, b""
        return [
            Actuators.from_message(f.message)
            for f in self.codec.feed(data)
            if isinstance(f.message, HilActuatorControls)
        ]

    def _await_reply(self, t_us: int) -> Actuators:
        timeout = self.first_reply_timeout_s if not self.ticks else self.reply_timeout_s
        deadline = time.monotonic() + timeout
        port = self.port
        while True:
            now = time.monotonic()
            remaining = deadline - now
            if remaining <= 0:
                raise HilError(
                    f"flight computer stalled: no HIL_ACTUATOR_CONTROLS for time_usec {t_us} "
                    f"(t = {self.t_s:.2f} s) within {timeout:g} s on {self.port.path}"
                )
            ready = port.wait_readable(remaining)  # one select: the answer is never instant
            self.wait_s += time.monotonic() - now
            if not ready:
                continue
            try:
                data = port.read_available()
            except PortClosedError as exc:
                raise HilError(
                    f"HIL link closed at t = {self.t_s:.2f} s: the flight computer exited ({exc})"
                ) from exc
            for a in self._answers(data):
                if a.time_usec == t_us:
                    return a
                if a.time_usec < t_us:
                    self.stale_replies += 1
                    continue
                raise HilError(
                    f"flight computer answered time_usec {a.time_usec} to a sample at {t_us}: "
                    "it is not in lockstep (start b2fc with --lockstep)"
                )

    def step(self) -> TickRecord:
        """One lockstep tick (see the module docstring)."""
        t_us = self.time_us
        if self._throw_requested.is_set() and self.vehicle.throw_at is None:
            self.vehicle.schedule_throw(self.vehicle.t)
        sample = self.sensors.sample(t_us, self.vehicle.truth)
        out = self._encode_pair(sample)
        try:
            self.port.write(out)
        except PortClosedError as exc:
            raise HilError(f"HIL link closed: the flight computer exited ({exc})") from exc
        act = self._await_reply(t_us)
        sat = self.vehicle.advance(
            act.left_rad, act.right_rad, act.throttle, self.tick_us / 1e6, act.folds_m
        )
        rec = TickRecord(t_us, sample, act, sat.servo_rate_sat)
        self.records.append(rec)
        self.ticks += 1
        self.time_us = t_us + self.tick_us
        if self.after_tick is not None:
            self.after_tick(self.time_us)
        return rec

    def run(self, until: Callable[[], bool], *, max_ticks: int) -> int:
        """Tick until ``until()`` is true (checked before each tick) or ``max_ticks``."""
        n = 0
        while n < max_ticks and not until():
            self.step()
            n += 1
        return n

    # ---- interactive ---------------------------------------------------------------

    def request_throw(self) -> None:
        """Throw the hand launch at the next tick (thread-safe; for an interactive session)."""
        self._throw_requested.set()

    def clear_throw(self) -> None:
        """Forget a requested throw (a new vehicle is being put in the hand)."""
        self._throw_requested.clear()

    def run_realtime(
        self,
        stop: threading.Event,
        *,
        speed: float = 1.0,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], object] | None = None,
        until_landed: bool = True,
    ) -> int:
        """Tick paced on the host clock (``speed`` x real time) until ``stop`` is set (or,
        with ``until_landed``, the vehicle has landed); returns the number of ticks. Late
        ticks are not skipped (the plant never drops a sample), they run back to back until
        caught up."""
        if speed <= 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        wait = sleep or stop.wait
        t0 = monotonic()
        n = 0
        period = self.tick_us / 1e6 / speed
        while not stop.is_set() and not (until_landed and self.vehicle.landed_at is not None):
            self.step()
            n += 1
            delay = t0 + n * period - monotonic()
            if delay > 0:
                wait(delay)
        return n
