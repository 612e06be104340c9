"""Driver edge: sensor floats (as the VN-100 / HIL_SENSOR deliver them) to the core's Q formats.

This is the only place floats enter the firmware. Each conversion is the C expression
``(int32_t)(x * (float)(1 << FRAC))`` evaluated in float32 with truncation toward zero
(:func:`firmware_emulator.core.fixedpoint.f32_to_q`). A non-finite value makes the whole
sample not fresh (the core then holds the previous sample and counts toward the sensor
timeout), so the NaN / saturation rules of ``f32_to_q`` never reach the control path.

=============  ===========================  ==========  ===================
signal         HIL source                   unit        core format
=============  ===========================  ==========  ===================
pitch          HIL_STATE_QUATERNION         rad         Q16.16
pitch_rate     HIL_SENSOR.ygyro             rad/s       Q16.16
acc_x          HIL_SENSOR.xacc              m/s^2       Q16.16
pressure       HIL_SENSOR.abs_pressure      hPa         Q12.20
roll           HIL_STATE_QUATERNION         rad         Q16.16
roll_rate      HIL_SENSOR.xgyro             rad/s       Q16.16
yaw            HIL_STATE_QUATERNION         rad         Q16.16 (+-pi)
yaw_rate       HIL_SENSOR.zgyro             rad/s       Q16.16
acc_y, acc_z   HIL_SENSOR.yacc, zacc        m/s^2       Q16.16 (flight log only)
=============  ===========================  ==========  ===================

``acc_y`` and ``acc_z`` are converted for the flight log (``services/flightlog.py``); the
control path does not read them, so they take no part in freshness: a non-finite one is
recorded as 0.

Pitch from the attitude quaternion (w, x, y, z; FRD body to NED) is what the VN-100
computes internally and reports as a float; :func:`vn100_pitch` does that in float64 and the
result is rounded to float32 by the conversion, like the VN-100's float32 output.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from firmware_emulator.core.baro import PRESSURE_FRAC_BITS
from firmware_emulator.core.fixedpoint import f32_to_q

Q16 = 16


@dataclass(frozen=True, slots=True)
class SensorSample:
    """One converted sample; ``fresh`` is False when any input was not finite."""

    fresh: bool
    pitch: int = 0
    pitch_rate: int = 0
    acc_x: int = 0
    pressure: int = 0
    roll: int = 0
    roll_rate: int = 0
    yaw: int = 0
    yaw_rate: int = 0
    acc_y: int = 0
    acc_z: int = 0


def vn100_pitch(quaternion: Sequence[float]) -> float:
    """Pitch (rad, nose up positive) of an FRD->NED attitude quaternion (w, x, y, z)."""
    w, x, y, z = quaternion
    s = 2.0 * (w * y - z * x)
    return math.asin(max(-1.0, min(1.0, s)))


def convert_sensors(  # noqa: PLR0917
    pitch_rad: float,
    ygyro: float,
    xacc: float,
    abs_pressure_hpa: float,
    roll_rad: float = 0.0,
    xgyro: float = 0.0,
    yaw_rad: float = 0.0,
    zgyro: float = 0.0,
    yacc: float = 0.0,
    zacc: float = 0.0,
) -> SensorSample:
    """Convert one HIL sample at the driver edge (C semantics, see module doc)."""
    vals = (pitch_rad, ygyro, xacc, abs_pressure_hpa, roll_rad, xgyro, yaw_rad, zgyro)
    if not all(math.isfinite(v) for v in vals):
        return SensorSample(False)
    log_only = [f32_to_q(v, Q16) if math.isfinite(v) else 0 for v in (yacc, zacc)]
    return SensorSample(
        True,
        f32_to_q(pitch_rad, Q16),
        f32_to_q(ygyro, Q16),
        f32_to_q(xacc, Q16),
        f32_to_q(abs_pressure_hpa, PRESSURE_FRAC_BITS),
        f32_to_q(roll_rad, Q16),
        f32_to_q(xgyro, Q16),
        f32_to_q(yaw_rad, Q16),
        f32_to_q(zgyro, Q16),
        *log_only,
    )
