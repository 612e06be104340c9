"""Hermite-Simpson against problems with known answers."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem
from tests.planning_generic.problems import double_integrator


@pytest.mark.parametrize("T", [1.0, 2.0])
def test_min_energy_transfer_simpson_is_exact(T: float) -> None:
    # the optimum u(t) = 6/T^2 (1 - 2t/T) is linear and x cubic: both are in the HS spaces,
    # and Simpson's rule integrates u^2 exactly, so the discrete optimum is the analytic one
    ocp = double_integrator(T)
    ocp.running_cost(lambda x, u, t: u[0] ** 2, quadrature="simpson")
    res = HermiteSimpson(11).solve(ocp, check=True)
    assert res.cost == pytest.approx(12 / T**3, rel=1e-9)
    np.testing.assert_allclose(res.u[:, 0], 6 / T**2 * (1 - 2 * res.t / T), atol=1e-8)
    p_exact = 3 * (res.t / T) ** 2 - 2 * (res.t / T) ** 3
    np.testing.assert_allclose(res.x[:, 0], p_exact, atol=1e-9)
    tt = np.linspace(0, T, 97)
    np.testing.assert_allclose(
        res.state(tt)[:, 0], 3 * (tt / T) ** 2 - 2 * (tt / T) ** 3, atol=1e-9
    )


def test_min_energy_transfer_trapezoid_converges_at_second_order() -> None:
    errors = []
    for n in (11, 21, 41):
        ocp = double_integrator(1.0)
        ocp.running_cost(lambda x, u, t: u[0] ** 2)  # eq. 9: trapezoid on the knots
        res = HermiteSimpson(n).solve(ocp, check=True)
        errors.append(abs(res.cost - 12.0))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-2 * 12
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.15)  # O(h^2)


def test_minimum_time_bang_bang() -> None:
    d, umax = 1.0, 2.0
    ocp = double_integrator(FreeTime(guess=1.0, lower=0.1, upper=10.0))
    ocp.bound_controls(lower=[-umax], upper=[umax])
    ocp.terminal_cost(lambda xf, tf: tf)
    res = HermiteSimpson(61).solve(ocp, LinearGuess([0, 0], [1, 0], u=0.0), check=True)
    assert res.tf == pytest.approx(2 * math.sqrt(d / umax), rel=2e-3)
    switch = res.tf / 2
    before = res.t < switch - 2 * (res.t[1] - res.t[0])
    after = res.t > switch + 2 * (res.t[1] - res.t[0])
    np.testing.assert_allclose(res.u[before, 0], umax, atol=1e-3)
    np.testing.assert_allclose(res.u[after, 0], -umax, atol=1e-3)


def test_long_horizon_lqr_matches_riccati() -> None:
    # xdot = A x + B u, cost int x'Qx + u'Ru: over a long horizon J* -> x0' P x0 and
    # u(0) -> -R^-1 B' P x0, with P from the algebraic Riccati equation (python-control's check)
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    Q = np.diag([2.0, 1.0])
    R = np.array([[0.5]])
    x0 = np.array([1.0, -0.5])
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    Am, Bm, Qm, Rm = (ca.DM(m) for m in (A, B, Q, R))
    ocp = OptimalControlProblem(
        lambda x, u, t: Am @ x + Bm @ u, ["x1", "x2"], ["u"], t0=0.0, tf=12.0
    )
    ocp.initial_equal("x0", ["x1", "x2"], x0)
    ocp.running_cost(lambda x, u, t: x.T @ Qm @ x + u.T @ Rm @ u, quadrature="simpson")
    res = HermiteSimpson(121).solve(ocp, check=True)
    # cost error is O(h^4) with Simpson's rule (measured 4e-6 at N=121), controls O(h^2)
    assert res.cost == pytest.approx(float(x0 @ P @ x0), rel=1e-4)
    assert res.u[0, 0] == pytest.approx(float(-(K @ x0)[0]), abs=6e-3)
    # along the trajectory (away from the end) the plan follows the feedback law u = -K x
    mid = res.t < 6.0
    np.testing.assert_allclose(res.u[mid, 0], -(res.x[mid] @ K.T)[:, 0], atol=6e-3)
