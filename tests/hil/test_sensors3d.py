"""The VN-100's lateral channels: the attitude quaternion, the gyro's body rates and the
accelerometer in a bank, against scipy's rotations (an independent implementation of the
same conventions) and against the flight computer's own decoding of the quaternion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from firmware_emulator.hil_io import euler_from_quaternion
from groundstation.hil.plant import Truth
from groundstation.hil.sensors import SensorModel, SensorParams, attitude_quaternion, wrap_pi
from groundstation.hil.vehicle import body_rates, specific_force_body

G = 9.81
ANGLES = [(0.0, 0.0, 0.0), (0.35, 0.0, 0.0), (0.0, 0.4, 0.0), (0.0, 0.0, 1.2),
          (0.35, 0.4, 1.2), (-0.7, -0.2, -2.9), (1.2, 0.6, 3.1)]  # fmt: skip


def truth(roll: float, pitch: float, yaw: float, **kw: float) -> Truth:
    base = {"t_s": 0.0, "pitch": pitch, "pitch_rate": 0.0, "px": 0.0, "pz": 0.0, "vx": 0.0,
            "vz": 0.0, "ax_mean": 0.0, "az_mean": 0.0, "tail": 0.0, "tail_rate": 0.0,
            "omega": 0.0, "held": False, "roll": roll, "yaw": yaw}  # fmt: skip
    return Truth(**{**base, **kw})  # type: ignore[arg-type]


def ned_rotation(roll: float, pitch: float, yaw: float) -> Rotation:
    """FRD -> NED, aerospace ZYX (yaw, then pitch, then roll about the moving axes)."""
    return Rotation.from_euler("ZYX", [yaw, pitch, roll])


@pytest.mark.parametrize(("roll", "pitch", "yaw"), ANGLES)
def test_the_quaternion_is_the_aerospace_one(roll: float, pitch: float, yaw: float) -> None:
    w, x, y, z = attitude_quaternion(roll, pitch, yaw)
    ref = ned_rotation(roll, pitch, yaw).as_quat()  # scipy: (x, y, z, w)
    sign = 1.0 if ref[3] * w >= 0 else -1.0
    assert np.allclose(sign * np.array([x, y, z, w]), ref, atol=1e-12)
    # and the flight computer reads the same angles back (HIL_STATE_QUATERNION -> driver)
    r, p, yw = euler_from_quaternion((w, x, y, z))
    assert (r, p, yw) == pytest.approx((roll, pitch, yaw), abs=1e-9)


@pytest.mark.parametrize(("roll", "pitch", "yaw"), ANGLES)
def test_the_accelerometer_reads_gravity_in_body_axes(roll: float, pitch: float, yaw: float
                                                      ) -> None:  # fmt: skip
    """Held still: the specific force is minus gravity seen from the body (NED: (0, 0, -g))."""
    f = specific_force_body(truth(roll, pitch, yaw), G)
    ref = ned_rotation(roll, pitch, yaw).inv().apply([0.0, 0.0, -G])
    assert np.allclose(f, ref, atol=1e-12)
    # accelerating: world (x forward, y left, z up) = NED (N, -E, -D)
    a = (3.0, 2.0, -1.0)
    f = specific_force_body(truth(roll, pitch, yaw, ax_mean=a[0], ay_mean=a[1], az_mean=a[2]), G)
    ref = ned_rotation(roll, pitch, yaw).inv().apply([a[0], -a[1], -a[2] - G])
    assert np.allclose(f, ref, atol=1e-12)


@pytest.mark.parametrize(("roll", "pitch", "yaw"), ANGLES[1:])
def test_the_gyro_reads_the_body_rates_of_the_euler_rates(roll: float, pitch: float, yaw: float
                                                          ) -> None:  # fmt: skip
    """p, q, r from R^T dR/dt (the body rates by definition), differentiated numerically."""
    rates = (0.7, -0.4, 1.1)
    h = 1e-6
    r0 = ned_rotation(roll, pitch, yaw)
    r1 = ned_rotation(roll + h * rates[0], pitch + h * rates[1], yaw + h * rates[2])
    omega = (r0.inv() * r1).as_rotvec() / h
    got = body_rates(truth(roll, pitch, yaw, roll_rate=rates[0], pitch_rate=rates[1],
                           yaw_rate=rates[2]))  # fmt: skip
    assert np.allclose(got, omega, atol=1e-5)


def test_lateral_noise_comes_from_its_own_stream_and_has_its_figures() -> None:
    """The launch's channels are the same numbers with or without the lateral ones; the
    lateral noise has the documented standard deviations."""
    a = SensorModel(SensorParams(), np.random.default_rng(7))
    b = SensorModel(SensorParams(), np.random.default_rng(7))
    tr = truth(0.3, 0.2, 0.5)
    sa = [a.sample(k, tr) for k in range(4000)]
    sb = [b.sample(k, truth(0.0, 0.2, 0.0)) for k in range(4000)]
    assert [s.pitch_meas for s in sa] == [s.pitch_meas for s in sb]
    roll = np.degrees([s.roll_meas for s in sa])
    yaw = np.degrees([s.yaw_meas for s in sa])
    assert np.std(roll) == pytest.approx(0.4, rel=0.1)
    assert np.std(yaw) == pytest.approx(0.6, rel=0.1)
    p = SensorParams()
    assert math.hypot(p.yaw_bias_sd_deg, p.yaw_noise_deg) == pytest.approx(2.0, abs=0.01)
    assert math.hypot(p.roll_bias_sd_deg, p.roll_noise_deg) == pytest.approx(0.5, abs=1e-9)


def test_yaw_is_reported_within_plus_minus_180() -> None:
    assert wrap_pi(math.radians(190)) == pytest.approx(math.radians(-170))
    s = SensorModel(SensorParams.ideal(), np.random.default_rng(0))
    assert s.sample(0, truth(0.0, 0.0, math.radians(270))).yaw_meas == pytest.approx(-math.pi / 2)
