"""The hand launch: release speed, angle and position; the spike the trigger waits for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.hil.launch_profile import HandLaunch, LaunchSpread, perturbed
from groundstation.hil.model import ballistic_model
from groundstation.hil.plant import Plant
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.vehicle import Vehicle

G = 9.81


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(ballistic_model(), integrator="vm")


@pytest.mark.parametrize(("angle_deg", "duration", "delay"), [(20, 0.1, 0.3), (8, 0.0837, 0.123)])
def test_release_speed_angle_and_point(
    plant: Plant, angle_deg: float, duration: float, delay: float
) -> None:
    plant.set_state(np.zeros(13))
    launch = HandLaunch(math.radians(angle_deg), 9.0, duration, delay)
    v = Vehicle(plant, launch)
    x0, z0 = launch.start_position
    assert math.hypot(x0, z0) == pytest.approx(0.5 * 9.0 * duration)
    assert math.atan2(-z0, -x0) == pytest.approx(math.radians(angle_deg))
    v.schedule_throw(delay)
    rows = []
    while v.release is None:
        tr = v.advance(0.0, 0.0, 0.0, 0.01)
        rows.append(tr)
        assert tr.pitch == pytest.approx(math.radians(angle_deg))
    assert v.release.t_s == pytest.approx(delay + duration)
    # one tick after release (split at the release instant) the state is the ballistic one
    tau = v.t - v.release.t_s
    th = math.radians(angle_deg)
    assert v.truth.px == pytest.approx(9.0 * math.cos(th) * tau, abs=1e-9)
    assert v.truth.pz == pytest.approx(9.0 * math.sin(th) * tau - 0.5 * G * tau**2, abs=1e-9)
    assert v.truth.vx == pytest.approx(9.0 * math.cos(th), abs=1e-9)
    assert v.truth.vz == pytest.approx(9.0 * math.sin(th) - G * tau, abs=1e-9)
    # before the throw the hand holds still
    assert all(r.ax_mean == 0 and r.px == pytest.approx(x0) for r in rows if r.t_s <= delay)


def test_the_throw_is_a_spike_in_body_x_specific_force(plant: Plant) -> None:
    plant.set_state(np.zeros(13))
    th = math.radians(20)
    v = Vehicle(plant, HandLaunch(th, 9.0, 0.1, 0.2))
    v.schedule_throw(0.2)
    s = SensorModel(SensorParams.ideal(), np.random.default_rng(0))
    xacc = []
    while v.release is None:
        xacc.append(s.sample(0, v.advance(0.0, 0.0, 0.0, 0.01)).xacc)
    at_rest, during = xacc[:20], xacc[21:-1]
    assert max(at_rest) == pytest.approx(G * math.sin(th))
    assert len(during) >= 8
    assert all(a == pytest.approx(90.0 + G * math.sin(th)) for a in during)
    # far above the flight computer's default trigger (15 m/s^2 for 3 samples)
    assert min(during) > 15.0 * 5


def test_perturbations_have_the_requested_spread() -> None:
    nominal = HandLaunch(math.radians(20))
    spread = LaunchSpread(speed_sd_ms=0.5, angle_sd_deg=2.0, duration_sd_s=0.01, delay_sd_s=0.05)
    rng = np.random.default_rng(42)
    draws = [perturbed(nominal, spread, rng) for _ in range(4000)]
    speeds = np.array([d.speed_ms for d in draws])
    angles = np.degrees([d.angle_rad for d in draws])
    assert speeds.mean() == pytest.approx(9.0, abs=0.05)
    assert speeds.std() == pytest.approx(0.5, rel=0.06)
    assert angles.mean() == pytest.approx(20.0, abs=0.2)
    assert angles.std() == pytest.approx(2.0, rel=0.06)
    again = [perturbed(nominal, spread, np.random.default_rng(42)) for _ in range(1)]
    assert again[0] == draws[0]
    assert perturbed(nominal, LaunchSpread.none(), rng) == nominal


def test_bad_launches_are_refused() -> None:
    with pytest.raises(ValueError, match="duration"):
        HandLaunch(0.3, duration_s=0.0)
    with pytest.raises(ValueError, match="angle"):
        HandLaunch(math.radians(95))
    with pytest.raises(ValueError, match="speed_sd_ms"):
        LaunchSpread(speed_sd_ms=-0.1)
