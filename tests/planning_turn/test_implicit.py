"""Implicit Hermite-Simpson against the explicit one on a problem with a known mass matrix."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.guesses import LinearGuess
from groundstation.trajopt.implicit import ImplicitHermiteSimpson, ImplicitProblem
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem

# a cart (mass 2) with a pendulum-like spring: m(p) a = u - k sin(p), m(p) = 2 + p^2 / 2
x, u, a, t = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("a", 1), ca.SX.sym("t")
MASS = 2 + x[0] ** 2 / 2
IMPLICIT = ca.Function("F", [x, u, a, t], [ca.vertcat(x[1], a), MASS * a - u + 0.3 * ca.sin(x[0])])
EXPLICIT = ca.Function("f", [x, u, t], [ca.vertcat(x[1], (u - 0.3 * ca.sin(x[0])) / MASS)])
ACCEL = ca.Function("acc", [x, u, t], [(u - 0.3 * ca.sin(x[0])) / MASS])


def _setup(ocp: OptimalControlProblem) -> OptimalControlProblem:
    ocp.initial_equal("start", ["p", "v"], [0.0, 0.0])
    ocp.final_equal("stop", ["p", "v"], [1.0, 0.0])
    ocp.bound_controls(-3.0, 3.0)
    ocp.path("speed limit", lambda x, u, t: x[1], -0.9, 0.9, midpoints=True)
    ocp.running_cost(lambda x, u, t: u[0] ** 2 + 0.1, quadrature="simpson")
    return ocp


def _implicit(tf: float | FreeTime) -> ImplicitProblem:
    ocp = ImplicitProblem(
        EXPLICIT, ["p", "v"], ["u"], tf=tf, implicit=IMPLICIT, algebraic_names=["acc"],
        residual_names=["newton"], algebraic_guess=ACCEL,
    )  # fmt: skip
    return _setup(ocp)  # type: ignore[return-value]


def test_same_solution_as_the_explicit_transcription() -> None:
    tf = FreeTime(2.0, 0.5, 4.0)
    ri = ImplicitHermiteSimpson(31).solve(_implicit(tf), LinearGuess([0, 0], [1, 0]))
    re = HermiteSimpson(31).solve(
        _setup(OptimalControlProblem(EXPLICIT, ["p", "v"], ["u"], tf=tf)),
        LinearGuess([0, 0], [1, 0]),
    )
    assert ri.success and re.success
    assert ri.tf == pytest.approx(re.tf, abs=1e-6)
    assert ri.cost == pytest.approx(re.cost, rel=1e-7)
    assert np.abs(ri.x - re.x).max() < 1e-6
    assert np.abs(ri.u - re.u).max() < 1e-5
    # the knot derivatives carry the accelerations, consistent with the explicit dynamics
    acc = np.asarray(ACCEL.map(31)(ri.x.T, ri.u.T, ri.t[None, :])).ravel()
    assert np.abs(ri.xdot[:, 1] - acc).max() < 1e-6
    assert ri.max_defect < 1e-8


def test_violations_name_the_implicit_rows() -> None:
    ocp = _implicit(1.0)
    ocp.bound_controls(-0.5, 0.5)  # cannot move 1 m in 1 s with |u| <= 0.5
    r = ImplicitHermiteSimpson(21, solver_options={"max_iter": 100}).solve(
        ocp, LinearGuess([0, 0], [1, 0])
    )
    assert not r.success
    names = {v.name for v in r.violations}
    assert names & {"stop", "implicit dynamics (newton)", "dynamics (p)", "dynamics (v)"}


def test_refuses_explicit_problems_and_bad_sizes() -> None:
    with pytest.raises(ParameterError, match="ImplicitProblem"):
        ImplicitHermiteSimpson(11).build(OptimalControlProblem(EXPLICIT, ["p", "v"], ["u"]))
    with pytest.raises(ParameterError, match="implicit"):
        ImplicitProblem(EXPLICIT, ["p", "v"], ["u"], implicit=IMPLICIT, algebraic_names=[])
