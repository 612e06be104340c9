"""Small problems shared by the generic planning tests."""

from __future__ import annotations

import casadi as ca

from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem


def double_integrator(tf: float | FreeTime = 2.0) -> OptimalControlProblem:
    """p'' = a, rest to rest over one unit of distance."""
    ocp = OptimalControlProblem(
        lambda x, u, t: ca.vertcat(x[1], u[0]), ["p", "v"], ["a"], t0=0.0, tf=tf
    )
    ocp.initial_equal("start at rest", ["p", "v"], [0.0, 0.0])
    ocp.final_equal("stop at 1 m", ["p", "v"], [1.0, 0.0])
    return ocp


def van_der_pol(tf: float = 5.0) -> OptimalControlProblem:
    """The CasADi/rockit Van der Pol example with a bounded control."""
    ocp = OptimalControlProblem(
        lambda x, u, t: ca.vertcat((1 - x[1] ** 2) * x[0] - x[1] + u[0], x[0]),
        ["x1", "x2"],
        ["u"],
        tf=tf,
    )
    ocp.bound_controls(lower=[-1.0], upper=[1.0])
    ocp.bound_states(lower={"x1": -0.25})
    ocp.initial_equal("start", ["x1", "x2"], [0.0, 1.0])
    ocp.running_cost(lambda x, u, t: x[0] ** 2 + x[1] ** 2 + u[0] ** 2, quadrature="simpson")
    return ocp
