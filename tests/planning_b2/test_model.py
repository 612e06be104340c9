"""The longitudinal Euler-Lagrange model: structure, energy, and the PFL helpers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from groundstation.planning.longitudinal import LongitudinalModel, build_model
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import full_state, plant_step, reduced_dynamics, wing_references

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def model() -> LongitudinalModel:
    return build_model(B2Params())


@pytest.fixture(scope="module")
def model_noaero() -> LongitudinalModel:
    return build_model(B2Params(), aerodynamics=False)


def _random_state() -> tuple[np.ndarray, np.ndarray]:
    q = RNG.uniform(-1, 1, 6) * np.array([1.0, 5, 5, 0.8, 0.6, 0.5])
    qd = RNG.uniform(-1, 1, 6) * np.array([5.0, 9, 9, 30, 20, 5])
    return q, qd


def test_mass_matrix_symmetric_positive_definite(model: LongitudinalModel) -> None:
    for _ in range(50):
        q, _ = _random_state()
        D = np.asarray(model.mass_matrix(q))
        assert np.allclose(D, D.T, atol=1e-15)
        assert np.linalg.eigvalsh(D).min() > 1e-7
        # translation block is the total mass, whatever the pose
        assert np.allclose(D[1:3, 1:3], 0.1 * np.eye(2), atol=1e-12)


def test_coriolis_matches_the_lagrangian_derivative(model: LongitudinalModel) -> None:
    """h is built Newton-Euler style; check it against (dD/dt) qd - dT/dq + dV/dq."""
    q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    D = model.mass_matrix(q)
    T = 0.5 * ca.dot(qd, D @ qd)
    V = model.energy(q, qd)[1]
    h_ref = ca.jtimes(D @ qd, q, qd) - ca.gradient(T, q) + ca.gradient(V, q)
    diff = ca.Function("d", [q, qd], [model.bias(q, qd) - h_ref])
    for _ in range(20):
        assert np.abs(np.asarray(diff(*_random_state()))).max() < 1e-12


def test_energy_is_conserved_without_aerodynamics_or_inputs(
    model_noaero: LongitudinalModel,
) -> None:
    m = model_noaero
    q0 = np.array([0.3, 0.0, 0.0, 0.4, -0.2, 0.1])
    qd0 = np.array([1.0, 3.0, 2.0, 20.0, -10.0, 4.0])

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        qdd = np.asarray(m.forward(x[:6], x[6:], np.zeros(3))).ravel()
        return np.concatenate([x[6:], qdd])

    sol = solve_ivp(
        rhs,
        (0, 1),
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=np.linspace(0, 1, 201),
    )
    assert sol.success
    energy = np.array([float(ca.sum1(m.energy(x[:6], x[6:]))) for x in sol.y.T])
    drift = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    assert drift < 1e-6
    # and the motion is not trivial: the joints swung and the body moved
    assert np.ptp(sol.y[3]) > 0.5 and np.ptp(sol.y[2]) > 0.5


def test_full_accel_is_the_unactuated_part_of_forward(model: LongitudinalModel) -> None:
    for _ in range(20):
        q, qd = _random_state()
        u = RNG.normal(size=3) * 0.01
        qdd = np.asarray(model.forward(q, qd, u)).ravel()
        qdd_u = np.asarray(model.full_accel(q, qd, qdd[3:])).ravel()
        assert np.allclose(qdd_u, qdd[:3], rtol=1e-9, atol=1e-9)
        tau = np.asarray(model.inverse(q, qd, qdd)).ravel()
        assert np.allclose(tau[3:], u, atol=1e-10) and np.allclose(tau[:3], 0, atol=1e-10)


def test_wings_mirror_so_lateral_forces_cancel(model: LongitudinalModel) -> None:
    for _ in range(10):
        F = np.asarray(model.plate_forces(*_random_state()))
        assert abs(F[1, 0] + F[1, 1]) < 1e-12 and abs(F[1, 2]) < 1e-12
        assert abs(F[0, 0] - F[0, 1]) < 1e-12


def test_reduced_dynamics_follow_the_references(model: LongitudinalModel) -> None:
    p = model.params
    f = reduced_dynamics(model)
    x = np.array([0.3, 1.0, 0.5, 0.1, 0.5, 8.0, 1.0, 0.2])
    for t in (0.0, 0.013, 0.37):
        xdot = np.asarray(f(x, 2.5, t)).ravel()
        q, qd = (np.asarray(v).ravel() for v in full_state(p, x, t))
        _, _, ddfl, _, _, ddps = wing_references(p, t)
        qdd_u = np.asarray(model.full_accel(q, qd, [ddfl, ddps, 2.5])).ravel()
        assert np.allclose(xdot, np.concatenate([x[4:], qdd_u, [2.5]]))


def test_plant_step_matches_an_accurate_integrator(model: LongitudinalModel) -> None:
    """1 kHz RK4 steps with the actuated joints on their references vs DOP853 on f."""
    p = model.params
    step = plant_step(model)
    f = reduced_dynamics(model)
    x0 = np.array([0.35, 0.0, 0.0, 0.0, 0.0, 8.4, 3.1, 0.0])
    sol = solve_ivp(
        lambda t, x: np.asarray(f(x, 0.0, t)).ravel(),
        (0, 0.2),
        x0,
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
    )
    xu = x0[[0, 1, 2, 4, 5, 6]]
    dt = 1e-3
    for k in range(200):
        t = k * dt
        fl, dfl, _, ps, dps, _ = wing_references(p, t)
        # the plant sees the actuated motion one step at a time; the acceleration it holds
        # over the step is the reference's at mid-step (second order in dt)
        _, _, ddfl, _, _, ddps = wing_references(p, t + dt / 2)
        xu, _, _, _ = step(xu, [fl, ps, 0.0], [dfl, dps, 0.0], [ddfl, ddps, 0.0], dt)
        xu = np.asarray(xu).ravel()
    ref = sol.y[[0, 1, 2, 4, 5, 6], -1]
    assert np.abs(xu[:3] - ref[:3]).max() < 2e-3  # positions and pitch after 0.2 s
    assert np.abs(xu[3:] - ref[3:]).max() < 0.2  # rates (the held-acceleration error)
