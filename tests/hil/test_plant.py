"""The plant with the planner's B2 model: analytic free flight with the aerodynamics off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.model import planning_model
from groundstation.hil.plant import IDX_PITCH, IDX_QD, Plant, coordinates_function
from groundstation.hil.vehicle import Vehicle
from groundstation.planning.longitudinal import build_model
from groundstation.planning.params import B2Params

G = B2Params().environment.gravity_ms2


@pytest.fixture(scope="module")
def noaero() -> Plant:
    return Plant(planning_model(aero=False))


def test_ballistic_with_flapping_off_and_tail_fixed(noaero: Plant) -> None:
    """No aero, nothing moving relative to the body: the body CoM follows the parabola and
    the pitch stays at the launch angle."""
    angle = math.radians(20)
    v = Vehicle(noaero, HandLaunch(angle, speed_ms=9.0, duration_s=0.1037, delay_s=0.0))
    v.schedule_throw(0.0)
    while v.release is None:
        v.advance(0.0, 0.0, 0.0, 0.01)
    assert v.release.t_s == pytest.approx(0.1037)
    vx0, vz0 = 9.0 * math.cos(angle), 9.0 * math.sin(angle)
    while v.landed_at is None:
        tr = v.advance(0.0, 0.0, 0.0, 0.01)
        t = tr.t_s - v.release.t_s
        assert tr.px == pytest.approx(vx0 * t, abs=1e-9)
        assert tr.pz == pytest.approx(vz0 * t - 0.5 * G * t * t, abs=1e-9)
        assert tr.pitch == pytest.approx(angle, abs=1e-12)
    # lands where the parabola meets the floor 1.5 m below the release point
    t_land = (vz0 + math.sqrt(vz0**2 + 2 * G * 1.5)) / G
    assert v.landed_at - v.release.t_s == pytest.approx(t_land, abs=0.0101)


def test_robot_com_is_ballistic_while_flapping_and_servoing(noaero: Plant) -> None:
    """With the wings flapping (motor spinning up) and the tail moving, no aero: the whole
    robot's CoM still moves under gravity alone. This checks the wing and tail kinematics
    (positions, rates, accelerations) fed to the model are mutually consistent."""
    params = B2Params()
    m = build_model(params, aerodynamics=False)
    coords = coordinates_function(planning_model(aero=False))
    v = Vehicle(noaero, HandLaunch(math.radians(15), delay_s=0.0))
    v.schedule_throw(0.0)
    while v.release is None:
        v.advance(0.0, 0.0, 1.0, 0.01)

    def com(u: list[float]) -> tuple[np.ndarray, np.ndarray]:
        q, qd, _ = coords(noaero.x, u)
        c = np.asarray(m.points(q))[:, 3]
        jac = (np.asarray(m.points(q + 1e-7 * qd))[:, 3] - c) / 1e-7
        return c, jac

    u = [0.2, -0.1, 1.0]
    c0, v0 = com(u)
    t0 = v.t
    pitch = []
    for k in range(30):
        u = [0.3 * math.sin(k / 5), 0.2 * math.cos(k / 7), 1.0]
        v.advance(u[0], u[1], u[2], 0.01)
        pitch.append(noaero.x[IDX_PITCH])
    c1, v1 = com(u)
    t = v.t - t0
    assert c1[0] == pytest.approx(c0[0] + v0[0] * t, abs=2e-4)
    assert c1[2] == pytest.approx(c0[2] + v0[2] * t - 0.5 * G * t * t, abs=2e-4)
    assert v1[0] == pytest.approx(v0[0], abs=2e-3)
    assert v1[2] == pytest.approx(v0[2] - G * t, abs=2e-3)
    # the flapping does rock the body (reaction), so this is not a trivially rigid case
    assert max(pitch) - min(pitch) > math.radians(1)


def test_the_tick_is_compiled_or_interpreted_the_same(noaero: Plant) -> None:
    vm = Plant(planning_model(aero=False), integrator="vm")
    x = np.zeros(13)
    x[IDX_PITCH], x[IDX_QD], x[4], x[11] = 0.3, 0.5, 8.0, 60.0
    for p in (vm, noaero):
        p.set_state(x)
        p.step(0.2, 0.1, 1.0, 0.01, False)
    assert np.allclose(vm.x, noaero.x, rtol=1e-12, atol=1e-12)


def test_divergence_is_an_error_not_nan() -> None:
    p = Plant(planning_model(aero=False), integrator="vm")
    x = np.zeros(13)
    x[IDX_PITCH] = float("nan")
    p.set_state(x)
    with pytest.raises(FloatingPointError, match="diverged"):
        p.step(0.0, 0.0, 0.0, 0.01, False)
