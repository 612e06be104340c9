"""The VN-100 as the flight computer sees it: attitude, IMU and barometer at 100 Hz.

The paper's B2 reads a VectorNav VN-100 (section IV): roll, pitch and yaw from its EKF (pitch
used directly as ``q_y``; roll and yaw for the banked turn), and altitude from its barometer
through ``h_b = 44330 (1 - (p / p0)^0.1903)`` with
``p0 = 1013.25`` hPa. The plant inverts that formula, ``p = p0 (1 - h / 44330)^(1 / 0.1903)``,
so the flight computer recovers the true altitude up to noise and quantization.

Figures (the VN-100 datasheet's typical values where we have them; each one an option):

===================  ======================  ===============================================
attitude pitch, roll 0.5 deg RMS             datasheet "pitch/roll dynamic accuracy 0.5 deg
                                             RMS"; split here into a per-flight bias
                                             (sd 0.3 deg) and white noise (sd 0.4 deg),
                                             sqrt(0.3^2 + 0.4^2) = 0.5 deg, each angle
attitude yaw         2.0 deg RMS             datasheet "heading (magnetic) 2.0 deg RMS";
                                             mostly slow magnetic error, so split into a
                                             per-flight bias (sd 1.9 deg) and white noise
                                             (sd 0.6 deg, assumed): sqrt(1.9^2 + 0.6^2) =
                                             2.0 deg (the flight computer takes yaw relative
                                             to its heading at the launch trigger, so the
                                             bias cancels and the noise stays)
accelerometer        0.14 mg/sqrt(Hz)        datasheet noise density; white noise at the
                                             100 Hz output (50 Hz bandwidth):
                                             0.14e-3 * 9.80665 * sqrt(50) = 0.0097 m/s^2;
                                             bias sd 0.04 m/s^2 (assumed, ~4 mg turn-on)
gyroscope            0.0035 deg/s/sqrt(Hz)   datasheet noise density -> 4.3e-4 rad/s at
                                             50 Hz bandwidth; bias sd 0.002 rad/s (assumed);
                                             each axis (x roll, y pitch, z yaw rate: the
                                             body rates p, q, r)
barometer            0.012 hPa RMS noise     assumed (an MS5611-class sensor at its highest
                     0.01 hPa resolution     oversampling; 10 cm); the compensated output
                                             counts in 0.01 hPa
site                 222 m above sea level   assumed: Champaign-Urbana, where the paper flew
===================  ======================  ===============================================

The IMU is taken to sit at the body CoM. The accelerometer reports specific force in body FRD
axes (gravity reaction included: at rest level it reads ``zacc = -g``), averaged over the
sample interval (the VN-100 samples at 800 Hz and filters to its output rate; a single
instant inside a wingbeat would alias); the gyro reports the body rates at the sample time.
HIL_STATE_QUATERNION carries the EKF attitude as PX4's HIL does: the quaternion of the
measured (roll, pitch, yaw), body FRD to NED, with the measured body rates, the NED velocity
and the accelerations in mG.

Noise is drawn from a seeded ``numpy.random.Generator`` in blocks (same seed, same samples).
The lateral channels (roll, yaw, x and z gyro, y accelerometer) draw from a child generator
spawned from it (``Generator.spawn``), which leaves the parent's stream as it was: the
longitudinal channels of a flight are the same numbers whether or not it banks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.hil.plant import Truth
from groundstation.hil.vehicle import body_rates, specific_force_body
from groundstation.link.messages import HilSensor, HilStateQuaternion

P0_HPA = 1013.25
BARO_EXPONENT = 0.1903
BARO_SCALE_M = 44330.0
G_MAVLINK = 9.80665  # HIL_STATE_QUATERNION accelerations are in mG

#: HIL_SENSOR_UPDATED_FLAGS: accel xyz, gyro xyz, abs_pressure, temperature
FIELDS_UPDATED = 0x1 | 0x2 | 0x4 | 0x8 | 0x10 | 0x20 | 0x200 | 0x1000
_BLOCK = 512


def pressure_from_altitude(h_m: float, p0_hpa: float = P0_HPA) -> float:
    """Inverse of the paper's barometric formula: pressure (hPa) at altitude ``h_m``."""
    ratio = 1.0 - h_m / BARO_SCALE_M
    if ratio <= 0:
        raise ValueError(f"altitude {h_m} m is beyond the barometric formula's range")
    return p0_hpa * ratio ** (1.0 / BARO_EXPONENT)


def altitude_from_pressure(p_hpa: float, p0_hpa: float = P0_HPA) -> float:
    """The paper's formula, ``h_b = 44330 (1 - (p / p0)^0.1903)``."""
    return BARO_SCALE_M * (1.0 - (p_hpa / p0_hpa) ** BARO_EXPONENT)


@dataclass(frozen=True)
class SensorParams:
    pitch_noise_deg: float = 0.4
    pitch_bias_sd_deg: float = 0.3
    roll_noise_deg: float = 0.4
    roll_bias_sd_deg: float = 0.3
    yaw_noise_deg: float = 0.6
    yaw_bias_sd_deg: float = 1.9
    accel_noise_ms2: float = 0.14e-3 * G_MAVLINK * math.sqrt(50.0)
    accel_bias_sd_ms2: float = 0.04
    gyro_noise_rads: float = math.radians(0.0035) * math.sqrt(50.0)
    gyro_bias_sd_rads: float = 0.002
    baro_noise_hpa: float = 0.012
    baro_resolution_hpa: float = 0.01
    p0_hpa: float = P0_HPA
    site_altitude_m: float = 222.0
    temperature_c: float = 20.0
    latitude_deg: float = 40.1164  # site position, for HIL_STATE_QUATERNION only
    longitude_deg: float = -88.2434

    def __post_init__(self) -> None:
        for name in (
            "pitch_noise_deg",
            "pitch_bias_sd_deg",
            "roll_noise_deg",
            "roll_bias_sd_deg",
            "yaw_noise_deg",
            "yaw_bias_sd_deg",
            "accel_noise_ms2",
            "accel_bias_sd_ms2",
            "gyro_noise_rads",
            "gyro_bias_sd_rads",
            "baro_noise_hpa",
            "baro_resolution_hpa",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"sensor {name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def ideal(cls) -> SensorParams:
        """No noise, no bias, no quantization (for tests that need exact values)."""
        return cls(*(0.0,) * 12)


@dataclass(frozen=True)
class SensorSample:
    """One 100 Hz sample as sent on the HIL link (FRD body axes, SI units, hPa)."""

    time_usec: int
    xacc: float
    zacc: float
    ygyro: float
    abs_pressure: float
    pitch_meas: float  # the VN-100 EKF's pitch (rad)
    truth: Truth
    yacc: float = 0.0
    xgyro: float = 0.0
    zgyro: float = 0.0
    roll_meas: float = 0.0  # the EKF's roll and yaw (rad)
    yaw_meas: float = 0.0

    def hil_sensor(self, temperature_c: float) -> HilSensor:
        return HilSensor(*self.hil_sensor_values(temperature_c))

    def hil_state(self, p: SensorParams) -> HilStateQuaternion:
        return HilStateQuaternion(*self.hil_state_values(p))

    def hil_sensor_values(self, temperature_c: float) -> tuple[Any, ...]:
        """HIL_SENSOR's fields in its constructor order (``HilSensor``'s field order)."""
        z = 0.0
        return (
            self.time_usec, self.xacc, self.yacc, self.zacc,  # time_usec, xacc, yacc, zacc
            self.xgyro, self.ygyro, self.zgyro,  # xgyro, ygyro, zgyro
            z, z, z,  # xmag, ymag, zmag
            self.abs_pressure, z, z, temperature_c,  # abs/diff pressure, pressure_alt, temp
            FIELDS_UPDATED, 0,  # fields_updated, id
        )  # fmt: skip

    def hil_state_values(self, p: SensorParams) -> tuple[Any, ...]:
        """HIL_STATE_QUATERNION's fields in constructor order (``HilStateQuaternion``'s)."""
        tr = self.truth
        speed_cms = min(round(math.sqrt(tr.vx**2 + tr.vy**2 + tr.vz**2) * 100), 65535)
        return (
            self.time_usec,
            attitude_quaternion(self.roll_meas, self.pitch_meas, self.yaw_meas),
            self.xgyro, self.ygyro, self.zgyro,  # rollspeed, pitchspeed, yawspeed
            round(p.latitude_deg * 1e7), round(p.longitude_deg * 1e7),
            round((p.site_altitude_m + tr.pz) * 1000),  # alt (mm)
            _i16(tr.vx * 100), _i16(-tr.vy * 100), _i16(-tr.vz * 100),  # vx, vy, vz (cm/s, NED)
            speed_cms, speed_cms,  # ind_airspeed, true_airspeed
            _i16(self.xacc / G_MAVLINK * 1000), _i16(self.yacc / G_MAVLINK * 1000),
            _i16(self.zacc / G_MAVLINK * 1000),  # mG
        )  # fmt: skip


def attitude_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the FRD -> NED rotation ``R_z(yaw) R_y(pitch) R_x(roll)``."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def _i16(x: float) -> int:
    """An int16 field (cm/s, mG), saturated: the floor impact exceeds 32 g."""
    return max(-32768, min(32767, round(x)))


class SensorModel:
    """Draws the per-flight biases at construction, then one sample per call."""

    def __init__(
        self,
        params: SensorParams,
        rng: np.random.Generator,
        *,
        gravity: float = 9.81,
        release_height_m: float = 1.5,
    ) -> None:
        self.p = params
        self.rng = rng
        self.lateral_rng = rng.spawn(1)[0]  # leaves rng's own stream untouched
        self.gravity = gravity
        self.base_altitude_m = params.site_altitude_m + release_height_m
        b = rng.standard_normal(4)
        self.pitch_bias = math.radians(params.pitch_bias_sd_deg) * b[0]
        self.accel_bias = params.accel_bias_sd_ms2 * b[1:3]
        self.gyro_bias = params.gyro_bias_sd_rads * b[3]
        lb = self.lateral_rng.standard_normal(5)
        self.roll_bias = math.radians(params.roll_bias_sd_deg) * lb[0]
        self.yaw_bias = math.radians(params.yaw_bias_sd_deg) * lb[1]
        self.gyro_bias_xz = params.gyro_bias_sd_rads * lb[2:4]
        self.accel_bias_y = params.accel_bias_sd_ms2 * lb[4]
        self._noise = np.empty((0, 5))
        self._lat_noise = np.empty((0, 5))
        self._k = 0

    def _next_noise(self) -> tuple[np.ndarray, np.ndarray]:
        if self._k >= len(self._noise):
            self._noise = self.rng.standard_normal((_BLOCK, 5))
            self._lat_noise = self.lateral_rng.standard_normal((_BLOCK, 5))
            self._k = 0
        k = self._k
        self._k += 1
        return self._noise[k], self._lat_noise[k]

    def pressure(self, pz: float, noise: float = 0.0) -> float:
        p = pressure_from_altitude(self.base_altitude_m + pz, self.p.p0_hpa)
        p += self.p.baro_noise_hpa * noise
        res = self.p.baro_resolution_hpa
        return round(p / res) * res if res > 0 else p

    def sample(self, time_usec: int, truth: Truth) -> SensorSample:
        n, m = self._next_noise()
        p = self.p
        fx, fy, fz = specific_force_body(truth, self.gravity)
        rate_p, rate_q, rate_r = body_rates(truth)
        gx, gz = self.gyro_bias_xz
        return SensorSample(
            time_usec=time_usec,
            xacc=fx + self.accel_bias[0] + p.accel_noise_ms2 * n[0],
            zacc=fz + self.accel_bias[1] + p.accel_noise_ms2 * n[1],
            ygyro=rate_q + self.gyro_bias + p.gyro_noise_rads * n[2],
            abs_pressure=self.pressure(truth.pz, n[3]),
            pitch_meas=truth.pitch + self.pitch_bias + math.radians(p.pitch_noise_deg) * n[4],
            truth=truth,
            yacc=fy + self.accel_bias_y + p.accel_noise_ms2 * m[0],
            xgyro=rate_p + gx + p.gyro_noise_rads * m[1],
            zgyro=rate_r + gz + p.gyro_noise_rads * m[2],
            roll_meas=truth.roll + self.roll_bias + math.radians(p.roll_noise_deg) * m[3],
            yaw_meas=wrap_pi(truth.yaw + self.yaw_bias + math.radians(p.yaw_noise_deg) * m[4]),
        )


def wrap_pi(a: float) -> float:
    """An angle in [-pi, pi) (the VN-100 reports yaw in +-180 deg)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
