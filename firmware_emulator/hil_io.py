"""The HIL link at the driver edge: sensor frames in, actuator frames out (PX4 convention).

In (``protocols/hil.py``): per tick the plant sends HIL_SENSOR then HIL_STATE_QUATERNION
with the same ``time_usec``. :class:`HilInput` pairs them: a pair is complete when the
attitude frame arrives whose ``time_usec`` equals the pending sensor frame's. An attitude
frame without its sensor frame, or a sensor frame replaced before its attitude came, is
counted (``unpaired``) and produces no tick.

Conversion happens once, here, through the control core's driver
(``firmware_emulator.core.driver``): pitch from the quaternion as the VN-100 reports its EKF
attitude (:func:`~firmware_emulator.core.vn100_pitch`, ``asin(2(wy - zx))`` clamped), then
``(int32_t)(x * 65536.0f)`` of pitch, ``ygyro``, ``xacc`` and ``(int32_t)(p * 1048576.0f)``
of ``abs_pressure`` in hPa (:func:`~firmware_emulator.core.convert_sensors`); roll and yaw
from the same quaternion (``atan2``, as the VN-100 reports them) and ``xgyro``, ``zgyro``
the same way, for the bank loop (and, as floats, for ATTITUDE).

Out: HIL_ACTUATOR_CONTROLS with ``controls[0..4]`` computed from the compare registers
(TIM3: hindlimb servos ``(pulse - 1500) / 500``, ESC ``(pulse - 1000) / 1000``; TIM4: the
fold servos, right then left, ``(pulse - 1500) / 500``), the pair's ``time_usec``,
``mode`` = HIL_ENABLED (+ SAFETY_ARMED when armed), ``flags`` = 1 in lockstep.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from firmware_emulator.core import SensorSample, convert_sensors, vn100_pitch
from protocols.hil import servo_normalized, throttle_normalized

MAV_MODE_FLAG_HIL_ENABLED = 32
MAV_MODE_FLAG_SAFETY_ARMED = 128
HIL_ACTUATOR_LOCKSTEP_FLAG = 1


@dataclass(frozen=True, slots=True)
class HilSample:
    """One paired HIL sample: the core's integers plus floats kept for telemetry only."""

    time_usec: int
    sensor: SensorSample
    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float
    abs_pressure_hpa: float
    temperature_c: float


def euler_from_quaternion(q: tuple[float, ...]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of an FRD->NED quaternion (w, x, y, z), for telemetry."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, vn100_pitch(q), yaw


class HilInput:
    """Pairs HIL_SENSOR with HIL_STATE_QUATERNION and converts at the driver edge."""

    __slots__ = ("_sensor", "pairs", "unpaired")

    def __init__(self) -> None:
        self._sensor: Mapping[str, Any] | None = None
        self.pairs = 0
        self.unpaired = 0

    def on_sensor(self, fields: Mapping[str, Any]) -> None:
        if self._sensor is not None:
            self.unpaired += 1  # its attitude frame never came
        self._sensor = fields

    def on_state(self, fields: Mapping[str, Any]) -> HilSample | None:
        """The completed sample when ``fields`` matches the pending sensor frame."""
        s = self._sensor
        t = fields["time_usec"]
        if s is None or s["time_usec"] != t:
            self.unpaired += 1
            return None
        self._sensor = None
        self.pairs += 1
        q = fields["attitude_quaternion"]
        if all(math.isfinite(v) for v in q):
            roll, pitch, yaw = euler_from_quaternion(q)
        else:
            roll = pitch = yaw = math.nan  # convert_sensors marks the sample not fresh
        p_hpa = s["abs_pressure"]
        sensor = convert_sensors(pitch, s["ygyro"], s["xacc"], p_hpa, roll, s["xgyro"], yaw,
                                 s["zgyro"], s["yacc"], s["zacc"])  # fmt: skip
        return HilSample(
            t,
            sensor,
            roll,
            pitch,
            yaw,
            s["xgyro"],
            s["ygyro"],
            s["zgyro"],
            p_hpa,
            s["temperature"],
        )


def actuator_fields(
    time_usec: int, pulses: tuple[int, int, int, int, int], armed: bool, lockstep: bool
) -> dict[str, Any]:
    """HIL_ACTUATOR_CONTROLS fields from the pins' pulse widths (TIM3 CCR1..3, TIM4
    CCR1..2)."""
    left, right, thr, fold_r, fold_l = pulses
    mode = MAV_MODE_FLAG_HIL_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return {
        "time_usec": time_usec,
        "controls": (
            servo_normalized(left),
            servo_normalized(right),
            throttle_normalized(thr),
            servo_normalized(fold_r),
            servo_normalized(fold_l),
        ),
        "mode": mode,
        "flags": HIL_ACTUATOR_LOCKSTEP_FLAG if lockstep else 0,
    }
