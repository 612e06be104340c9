"""Sensor models: the barometric formula both ways, specific force, noise statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.hil.plant import Truth
from groundstation.hil.sensors import (
    P0_HPA,
    SensorModel,
    SensorParams,
    altitude_from_pressure,
    pressure_from_altitude,
)

G = 9.81


def truth(pitch: float = 0.0, pz: float = 0.0, ax: float = 0.0, az: float = 0.0) -> Truth:
    return Truth(0.0, pitch, 0.0, 0.0, pz, 0.0, 0.0, ax, az, 0.0, 0.0, 0.0, True)


def paper_altitude(p_hpa: float) -> float:
    """Section IV of the paper, typed in independently."""
    return 44330 * (1 - (p_hpa / 1013.25) ** 0.1903)


@pytest.mark.parametrize("p_hpa", [1013.25, 1000.0, 987.6, 900.0, 700.0])
def test_pressure_inverts_the_papers_formula(p_hpa: float) -> None:
    h = paper_altitude(p_hpa)
    assert pressure_from_altitude(h) == pytest.approx(p_hpa, abs=1e-9)
    assert altitude_from_pressure(p_hpa) == pytest.approx(h, abs=1e-9)


def test_sea_level_and_sign() -> None:
    assert pressure_from_altitude(0.0) == P0_HPA
    assert pressure_from_altitude(10.0) < pressure_from_altitude(0.0)
    # about 0.12 hPa per metre near the ground: the 0.01 hPa step is ~8 cm
    slope = pressure_from_altitude(222.0) - pressure_from_altitude(223.0)
    assert 0.11 < slope < 0.13
    with pytest.raises(ValueError, match="range"):
        pressure_from_altitude(50_000.0)


def test_ideal_sensors_read_the_specific_force_in_frd() -> None:
    s = SensorModel(SensorParams.ideal(), np.random.default_rng(0))
    level = s.sample(10_000, truth())
    assert level.xacc == pytest.approx(0.0, abs=1e-12)
    assert level.zacc == pytest.approx(-G)  # at rest an FRD accelerometer reads -g on z
    th = math.radians(20)
    up = s.sample(20_000, truth(pitch=th))
    assert up.xacc == pytest.approx(G * math.sin(th))
    assert up.zacc == pytest.approx(-G * math.cos(th))
    # thrown along the body axis at 90 m/s^2
    thrown = s.sample(30_000, truth(pitch=th, ax=90 * math.cos(th), az=90 * math.sin(th)))
    assert thrown.xacc == pytest.approx(90 + G * math.sin(th))
    assert thrown.zacc == pytest.approx(-G * math.cos(th))
    # free fall reads zero
    falling = s.sample(40_000, truth(pitch=0.3, az=-G))
    assert abs(falling.xacc) < 1e-12 and abs(falling.zacc) < 1e-12


def test_baro_is_quantized_and_the_flight_computer_recovers_the_altitude() -> None:
    p = SensorParams(baro_noise_hpa=0.0)
    s = SensorModel(p, np.random.default_rng(0))
    for pz in (-1.0, 0.0, 0.37, 2.5):
        hpa = s.sample(0, truth(pz=pz)).abs_pressure
        assert round(hpa / 0.01) * 0.01 == pytest.approx(hpa, abs=1e-9)
        h = altitude_from_pressure(hpa) - (p.site_altitude_m + 1.5)
        assert h == pytest.approx(pz, abs=0.05)  # half a 0.01 hPa step is 4 cm


def test_noise_statistics_and_bias() -> None:
    p = SensorParams()
    s = SensorModel(p, np.random.default_rng(1234))
    n = 20_000
    rows = np.array(
        [
            (x.xacc, x.zacc, x.ygyro, x.pitch_meas, x.abs_pressure)
            for x in (s.sample(k, truth()) for k in range(n))
        ]
    )
    assert rows[:, 0].std() == pytest.approx(p.accel_noise_ms2, rel=0.05)
    assert rows[:, 2].std() == pytest.approx(p.gyro_noise_rads, rel=0.05)
    assert rows[:, 3].std() == pytest.approx(math.radians(p.pitch_noise_deg), rel=0.05)
    # the bias is constant over a flight: the sample mean is the drawn bias
    assert rows[:, 3].mean() == pytest.approx(s.pitch_bias, abs=4 * math.radians(0.4) / n**0.5)
    assert rows[:, 0].mean() == pytest.approx(s.accel_bias[0], abs=1e-3)
    # baro: noise 0.012 hPa plus the uniform quantization error (0.01 / sqrt(12))
    expected = math.hypot(p.baro_noise_hpa, p.baro_resolution_hpa / math.sqrt(12))
    assert rows[:, 4].std() == pytest.approx(expected, rel=0.08)
    # the documented RMS of the VN-100 pitch (0.5 deg) is bias and noise together
    assert math.hypot(p.pitch_noise_deg, p.pitch_bias_sd_deg) == pytest.approx(0.5)


def test_same_seed_same_samples() -> None:
    a = SensorModel(SensorParams(), np.random.default_rng(7))
    b = SensorModel(SensorParams(), np.random.default_rng(7))
    c = SensorModel(SensorParams(), np.random.default_rng(8))
    sa = [a.sample(k, truth()) for k in range(600)]
    sb = [b.sample(k, truth()) for k in range(600)]
    sc = [c.sample(k, truth()) for k in range(600)]
    assert sa == sb
    assert sa != sc


def test_hil_messages_carry_the_sample() -> None:
    s = SensorModel(SensorParams.ideal(), np.random.default_rng(0))
    smp = s.sample(123_000, truth(pitch=0.25))
    hs = smp.hil_sensor(20.0)
    assert hs.time_usec == 123_000 and hs.zacc == smp.zacc and hs.abs_pressure > 900
    hq = smp.hil_state(s.p)
    w, x, y, z = hq.attitude_quaternion
    assert (x, z) == (0.0, 0.0)
    assert 2 * math.atan2(y, w) == pytest.approx(0.25)  # pitch about FRD y, nose up
    assert hq.time_usec == 123_000


def test_negative_sigmas_are_refused() -> None:
    with pytest.raises(ValueError, match="baro_noise_hpa"):
        SensorParams(baro_noise_hpa=-1.0)


def test_state_message_saturates_its_int16_fields_on_impact() -> None:
    s = SensorModel(SensorParams.ideal(), np.random.default_rng(0))
    smp = s.sample(0, truth(az=700.0))  # the floor stopping 7 m/s within one tick
    hq = smp.hil_state(s.p)
    assert hq.zacc == -32768 and smp.zacc < -500.0  # HIL_SENSOR keeps the float value
