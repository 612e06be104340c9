"""Servo and flapping-motor models against their analytic responses (through the plant's
actual tick Function, so the integrator is checked too)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from groundstation.hil.model import ballistic_model
from groundstation.hil.plant import (
    IDX_OMEGA,
    IDX_THDL,
    IDX_THL,
    IDX_THR,
    Plant,
)
from groundstation.hil.servo import (
    MotorParams,
    ServoParams,
    motor_spinup,
    servo_poles,
    servo_step_response,
)


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(ballistic_model(), integrator="vm")


def run(plant: Plant, cmd: tuple[float, float, float], ticks: int) -> list[np.ndarray]:
    plant.set_state(np.zeros(13))
    out = [plant.x.copy()]
    for _ in range(ticks):
        plant.step(*cmd, 0.01, True)
        out.append(plant.x.copy())
    return out


def test_small_step_follows_the_two_pole_response(plant: Plant) -> None:
    p = ServoParams()
    t1, t2 = servo_poles(p)
    assert t1 == pytest.approx(0.0177, abs=2e-4) and t2 == pytest.approx(0.00225, abs=5e-5)
    step = 0.05  # rad: 2.5 rad/s asked at most, well inside the 10.5 rad/s limit
    states = run(plant, (step, -step, 0.0), 10)
    for k, x in enumerate(states):
        expected = servo_step_response(0.01 * k, step, p)
        assert x[IDX_THL] == pytest.approx(expected, abs=2e-5 * step / 0.05)
        assert x[IDX_THR] == pytest.approx(-expected, abs=2e-5)
    # 63 % after about one slow time constant plus the fast one: the "20 ms lag"
    assert 0.55 * step < states[2][IDX_THL] < 0.75 * step


def test_large_step_is_rate_limited(plant: Plant) -> None:
    p = ServoParams()
    r, tv = p.rate_max_rads, p.tau_vel_s
    assert r == pytest.approx(10.47, abs=0.01)  # 0.1 s per 60 degrees
    states = run(plant, (1.0, 0.0, 0.0), 4)
    # while saturated: thetad = r (1 - exp(-t/tau_v)), theta = r (t - tau_v (1 - exp(-t/tau_v)))
    for k in (1, 2, 3):
        t = 0.01 * k
        assert states[k][IDX_THL] == pytest.approx(r * (t - tv * (1 - math.exp(-t / tv))), rel=1e-4)
        assert states[k][IDX_THDL] == pytest.approx(r * (1 - math.exp(-t / tv)), rel=1e-4)


def test_saturation_fraction_is_reported(plant: Plant) -> None:
    plant.set_state(np.zeros(13))
    assert plant.step(1.0, 0.0, 0.0, 0.01, True) == pytest.approx(1.0)
    plant.set_state(np.zeros(13))
    assert plant.step(0.05, 0.05, 0.0, 0.01, True) == 0.0


def test_motor_spins_up_and_down_critically_damped(plant: Plant) -> None:
    m = MotorParams()
    omega_n = ballistic_model().omega_nominal
    states = run(plant, (0.0, 0.0, 1.0), 30)
    for k in (3, 10, 30):
        assert states[k][IDX_OMEGA] == pytest.approx(motor_spinup(0.01 * k, omega_n, m), rel=1e-5)
    assert states[30][IDX_OMEGA] > 0.99 * omega_n
    # cut: the mirror image, decaying to rest without overshoot below zero
    x = states[30]
    plant.set_state(x)
    w = []
    for _ in range(60):
        plant.step(0.0, 0.0, 0.0, 0.01, True)
        w.append(plant.x[IDX_OMEGA])
    assert min(w) > -1e-6 * omega_n and w[-1] < 0.01 * omega_n
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(w[5:]))


def test_throttle_deadband_keeps_the_motor_off(plant: Plant) -> None:
    states = run(plant, (0.0, 0.0, 0.01), 10)
    assert states[-1][IDX_OMEGA] == 0.0


def test_servo_parameters_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="rate_max"):
        ServoParams(rate_max_rads=0.0)
    with pytest.raises(ValueError, match="tau_s"):
        MotorParams(tau_s=-1.0)
