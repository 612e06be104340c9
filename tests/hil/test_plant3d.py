"""The 3D plant: against the longitudinal plant at rest, the robot's CoM ballistic with the
aerodynamics off while everything moves, the planner's own model, its parameter inputs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from groundstation.hil import plant3d as p3
from groundstation.hil.flight import shared_plant, shared_plant_3d
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.plant import Plant
from groundstation.hil.vehicle import Vehicle
from groundstation.planning.model3d import build_model3d
from groundstation.planning.params import B2Params

G = B2Params().environment.gravity_ms2


@pytest.fixture(scope="module")
def noaero3d() -> p3.Plant3D:
    return p3.Plant3D(p3.planning_model_3d(aero=False))


def _fly(plant: Plant | p3.Plant3D, ticks: int, commands: list[tuple[float, float]]) -> np.ndarray:
    """A hand launch at 20 deg then the given hindlimb commands at full throttle; rows of
    (pitch, p_x, p_z, v_x, v_z) after each tick."""
    plant.set_state(plant.rest_state())
    v = Vehicle(plant, HandLaunch(math.radians(20), delay_s=0.05))
    v.schedule_throw(0.0)
    rows = []
    for k in range(ticks):
        left, right = commands[k % len(commands)]
        tr = v.advance(left, right, 1.0 if k > 5 else 0.0, 0.01)
        rows.append((tr.pitch, tr.px, tr.pz, tr.vx, tr.vz, tr.roll, tr.yaw, tr.py))
    return np.array(rows)


def test_at_rest_laterally_it_flies_the_longitudinal_plants_launch() -> None:
    """Same hand launch, same commands (tail stepping through 0, 5, -5 deg, no rotation,
    wings open): the 3D model's flight is the longitudinal model's, the lateral states stay
    at rest. Equal to round-off at first; the launch is open-loop unstable in pitch, so the
    bound widens with time (measured: 1e-9 rad after 0.5 s, 1e-6 after 1.5 s)."""
    steps = [(0.0, 0.0)] * 30 + [(0.087, 0.087)] * 30 + [(-0.087, -0.087)] * 30
    a = _fly(shared_plant(), 150, steps)
    b = _fly(shared_plant_3d(), 150, steps)
    assert np.abs(b[:, 5:]).max() < 1e-12  # roll, yaw, p_y: nothing lateral happens
    early, late = slice(0, 50), slice(0, 150)
    assert np.abs(a[early, :5] - b[early, :5]).max() < 1e-7
    assert np.abs(a[late, :5] - b[late, :5]).max() < 1e-4
    assert np.ptp(a[:, 0]) > math.radians(10)  # and it did fly: the pitch moved


def test_the_robot_com_is_ballistic_while_everything_moves(noaero3d: p3.Plant3D) -> None:
    """No aerodynamics, the wings flapping, both hindlimbs and both folds moving, banked and
    yawing: the whole robot's CoM moves under gravity alone, which checks the actuated
    coordinates' positions, rates and accelerations against each other and the 3D model."""
    m3 = build_model3d(B2Params(), aerodynamics=False)
    coords = p3.coordinates_function(noaero3d.model)
    p = noaero3d.parameters.vector()
    x = noaero3d.rest_state()
    x[p3.IDX_ROLL], x[p3.IDX_PITCH] = 0.3, 0.2
    x[p3.IDX_ROLLD], x[p3.IDX_YAWD] = 1.0, -2.0
    x[p3.IDX_VX], x[p3.IDX_VZ], x[p3.IDX_VY] = 8.0, 2.0, 0.5
    x[p3.IDX_OMEGA] = noaero3d.omega_nominal
    noaero3d.set_state(x)

    def com(u: list[float]) -> tuple[np.ndarray, np.ndarray]:
        q, qd, _ = coords(noaero3d.x, u, p)
        c = np.asarray(m3.points(q))[:, 3]
        return c, (np.asarray(m3.points(q + 1e-7 * qd))[:, 3] - c) / 1e-7

    u = [0.2, -0.1, 1.0, 0.2, 0.18]
    c0, v0 = com(u)
    spin = []
    for k in range(30):
        u = [0.3 * math.sin(k / 5), 0.2 * math.cos(k / 7), 1.0, 0.2 + 0.02 * math.sin(k / 3),
             0.16 + 0.03 * math.cos(k / 4)]  # fmt: skip
        noaero3d.step(u[0], u[1], u[2], 0.01, False, (u[3], u[4]))
        spin.append(noaero3d.x[p3.IDX_ROLL])
    c1, v1 = com(u)
    t = 0.3
    expect = c0 + v0 * t + np.array([0.0, 0.0, -0.5 * G * t * t])
    assert np.abs(c1 - expect).max() < 3e-4
    assert np.abs(v1 - (v0 + np.array([0.0, 0.0, -G * t]))).max() < 3e-3
    assert max(spin) - min(spin) > 0.05  # the appendages do swing the body


def test_the_planned_turn_flies_open_loop_as_planned() -> None:
    """The 3D plant given the plan's own actuator trajectory from the plan's launch follows
    the plan's states (the planner's equations; the plant's servo lag and wingbeat are the
    difference) for the first 0.15 s (a wingbeat and a half), before the open-loop pitch
    instability grows (measured on the default turn: at 0.15 s pitch 1.5 deg off, roll 0.13,
    yaw 0.32, altitude under 1 cm; at 0.2 s pitch 2.3 deg, at 0.3 s 3.7 deg)."""
    from tests.hil.turn_ref import turn_reference  # noqa: PLC0415

    ref = turn_reference()
    pl = shared_plant_3d()
    x = pl.rest_state()
    th = ref.launch_angle_rad
    x[p3.IDX_ROLL], x[p3.IDX_PITCH] = ref.launch_roll_rad, th
    x[p3.IDX_VX], x[p3.IDX_VZ] = 9 * math.cos(th), 9 * math.sin(th)
    x[p3.IDX_OMEGA] = pl.omega_nominal
    pl.set_state(x)
    assert ref.roll is not None and ref.yaw is not None and ref.tail_rot is not None
    assert ref.fold_r is not None and ref.fold_l is not None
    for k in range(15):  # 0.15 s at 100 Hz
        assert pl.x[p3.IDX_ROLL] == pytest.approx(ref.roll[k], abs=math.radians(1.0))
        assert pl.x[p3.IDX_YAW] == pytest.approx(ref.yaw[k], abs=math.radians(1.0))
        assert pl.x[p3.IDX_PITCH] == pytest.approx(ref.pitch[k], abs=math.radians(2.0))
        assert pl.x[p3.IDX_PZ] == pytest.approx(ref.alt[k], abs=0.03)
        t, r = ref.tail[k], ref.tail_rot[k]
        pl.step(t + r, t - r, 1.0, 0.01, False, (ref.fold_r[k], ref.fold_l[k]))


def test_parameters_are_inputs_not_constants() -> None:
    """A heavier robot falls away from the nominal one through the same compiled function;
    the nominal vector is the planner's parameter set."""
    pl = shared_plant_3d()
    fn = pl.tick_fn
    nominal = pl.parameters
    b2 = B2Params()
    assert nominal.pronation_amplitude_rad == pytest.approx(math.radians(30))
    assert nominal.omega_nominal_rads == pytest.approx(b2.omega)
    out = []
    for payload in (0.0, 0.02):
        pl.set_parameters(replace(nominal, payload_kg=payload))
        x = pl.rest_state()
        x[p3.IDX_VX], x[p3.IDX_OMEGA] = 8.0, pl.omega_nominal
        pl.set_state(x)
        for _ in range(30):
            pl.step(0.0, 0.0, 1.0, 0.01, False)
        out.append(pl.x[p3.IDX_PZ])
    pl.set_parameters(nominal)
    assert pl.tick_fn is fn
    assert out[1] < out[0] - 0.01  # 20 g more: lower after 0.3 s
    with pytest.raises(ValueError, match="servo_tau_pos_s"):
        p3.PlantParameters(servo_tau_pos_s=0.0)


def test_a_fold_command_outside_the_travel_stops_at_the_mechanical_end() -> None:
    pl = p3.Plant3D(p3.planning_model_3d(aero=False), integrator="vm")
    pl.set_state(pl.rest_state())
    for _ in range(60):
        pl.step(0.0, 0.0, 0.0, 0.01, True, (0.0, 0.5))
    span = B2Params().wing.span_m
    assert pl.folds[0] == pytest.approx(0.6 * span, abs=1e-4)
    assert pl.folds[1] == pytest.approx(span, abs=1e-9)


def test_divergence_is_an_error_not_nan() -> None:
    pl = p3.Plant3D(p3.planning_model_3d(aero=False), integrator="vm")
    x = pl.rest_state()
    x[p3.IDX_ROLL] = float("nan")
    pl.set_state(x)
    with pytest.raises(FloatingPointError, match="diverged"):
        pl.step(0.0, 0.0, 0.0, 0.01, False)
