"""Driver edge: float sensor values to the core's Q formats with C semantics."""

from __future__ import annotations

import math

import numpy as np

from firmware_emulator.core import convert_sensors, vn100_pitch
from firmware_emulator.core.baro import PRESSURE_FRAC_BITS


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def test_vn100_pitch_of_zyx_euler_quaternions() -> None:
    for roll, pitch, yaw in [(0, 0.35, 0), (0.3, -0.5, 1.2), (-1.0, 1.2, -2.5), (0, 0, 3.0)]:
        assert abs(vn100_pitch(quat_from_euler(roll, pitch, yaw)) - pitch) < 1e-12
    # gimbal lock: rounding past |s| = 1 is clamped, not a math domain error
    assert vn100_pitch((math.sqrt(0.5), 0.0, math.sqrt(0.5) + 1e-16, 0.0)) == math.pi / 2


def test_convert_sensors_truncates_in_float32() -> None:
    s = convert_sensors(0.35, -0.1, 25.0, 1013.25)
    assert s.fresh
    assert s.pitch == int(np.float32(0.35) * np.float32(65536))  # 22937.6 -> 22937
    assert s.pitch == 22937
    assert s.pitch_rate == -6553  # toward zero, not -6554
    assert s.acc_x == 25 << 16
    assert s.pressure == 1013 * 2**PRESSURE_FRAC_BITS + 2**PRESSURE_FRAC_BITS // 4


def test_non_finite_sample_is_not_fresh() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        assert not convert_sensors(0.0, 0.0, bad, 1000.0).fresh
        assert not convert_sensors(bad, 0.0, 0.0, 1000.0).fresh
        assert not convert_sensors(0.0, 0.0, 0.0, bad).fresh
