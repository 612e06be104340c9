"""Bad input to the generic API is refused where it is given, naming the argument and the
group: NaN bounds, values of the wrong length (never broadcast silently), non-finite guesses."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.trajopt.collocation import ArrayGuess, HermiteSimpson, LinearGuess
from groundstation.trajopt.constraints import Window
from groundstation.trajopt.implicit import ImplicitProblem
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem
from tests.planning_generic.problems import double_integrator


def _ocp() -> OptimalControlProblem:
    return OptimalControlProblem(
        lambda x, u, t: ca.vertcat(x[1], u[0]), ["x", "v"], ["a"], tf=FreeTime(1.0, 0.5, 2.0)
    )


@pytest.mark.parametrize(
    ("define", "message"),
    [
        # a length-1 value is not broadcast over two states (it used to pin both)
        (lambda o: o.initial_equal("start", ["x", "v"], [0.5]), "'start'.*1 value.*2 entries"),
        (lambda o: o.final_equal("stop", ["x", "v"], [1.0, 0.0, 0.0]), "'stop'.*3 value"),
        (lambda o: o.initial_equal("start", ["x", "v"], [0.0, math.nan]), "'start'.*NaN"),
        # NaN bounds passed (lo > hi is false for NaN) and failed later as "LBX[2]=nan"
        (lambda o: o.bound_states(lower=[math.nan, 0.0]), r"bound_states\(lower\).*NaN for x"),
        (lambda o: o.bound_states(upper={"v": math.nan}), r"bound_states\(upper\)\['v'\].*NaN"),
        (lambda o: o.bound_controls(lower=[-1.0, -1.0]), r"bound_controls\(lower\).*2 value"),
        (lambda o: o.bound_states(lower={"w": 0.0}), "unknown name 'w'"),
        (lambda o: o.bound_states(at="middle"), "'at' must be"),
        (
            lambda o: o.path("speed", lambda x, u, t: x[1], [-1.0, -2.0], 1.0),
            "'speed' lower.*2 value",
        ),
        (lambda o: o.path("speed", lambda x, u, t: x[1], math.nan, 1.0), "'speed' lower.*NaN"),
        (lambda o: o.path("speed", lambda x, u, t: x[1], 2.0, 1.0), "'speed'.*lower bound above"),
        (lambda o: o.final_near("end", "x", 1.0, -0.1), "'end'.*tolerance >= 0"),
        (lambda o: o.final_near("end", "x", math.inf, 0.1), "'end'.*finite"),
        (lambda o: o.final_near("end", ["x", "w"], 1.0, 0.1), "'end'.*unknown state 'w'"),
        (lambda o: o.initial_equal("start", ["x", "x"], [0.0, 0.0]), "'start'.*named twice"),
        (lambda o: o.boundary("eq", lambda x0, xf, t0, tf: x0[0], math.inf), "'eq'.*equality"),
        (lambda o: o.running_cost(lambda x, u, t: u[0] ** 2, weight=math.nan), "weight"),
        (
            lambda o: o.integral_constraint("mean", lambda x, u, t: x[0], 0, 1, quadrature="gauss"),
            "'mean'.*quadrature",
        ),
    ],
)
def test_bad_definitions_are_refused_naming_the_group(define, message: str) -> None:
    ocp = _ocp()
    with pytest.raises(ParameterError, match=message):
        define(ocp)
    assert ocp.groups == [] and ocp.costs == []


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: FreeTime(math.nan, 0.0, 1.0), "guess must be finite"),
        (lambda: FreeTime(1.0, math.nan, 2.0), "must not be NaN"),
        (lambda: Window.last(0.0), "duration must be > 0"),
        (lambda: Window.between(2.0, 1.0), "before stop"),
        (lambda: LinearGuess([0.0, math.nan], [1.0, 0.0]), "LinearGuess x0.*nan"),
        (lambda: ArrayGuess([0.0, 1.0], [[0, 0], [math.inf, 0]], [[0], [0]]), "ArrayGuess x"),
        (lambda: HermiteSimpson(1), "knots must be an integer >= 2"),
        (lambda: HermiteSimpson(10.5), "knots must be an integer"),  # type: ignore[arg-type]
        (lambda: OptimalControlProblem(lambda x, u, t: x, ["x"], [], tf=math.nan), "final time"),
    ],
)
def test_bad_values_are_refused_at_construction(make, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        make()


@pytest.mark.parametrize(
    ("guess", "message"),
    [
        (LinearGuess([0.0], [1.0, 0.0]), r"LinearGuess x0: 1 value.*\(p, v\)"),
        (LinearGuess(0.0, 1.0), "one value per state"),  # type: ignore[arg-type]
        (LinearGuess([0.0, 0.0], [1.0, 0.0], u=[0.0, 1.0]), "LinearGuess u: 2 value"),
        (ArrayGuess([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]]), r"ArrayGuess x.*\(2, 1\)"),
    ],
)
def test_guesses_of_the_wrong_shape_are_named_before_the_solve(guess, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        HermiteSimpson(11).solve(double_integrator(1.0), guess)


def test_a_non_finite_result_used_as_a_guess_is_named() -> None:
    ocp = double_integrator(1.0)
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    res = HermiteSimpson(11).solve(ocp, check=True)
    x = np.array(res.x)
    x[3, 1] = math.nan
    broken = replace(res, x=x)
    with pytest.raises(ParameterError, match="v is nan at knot 3"):
        HermiteSimpson(11).solve(ocp, broken)


def test_implicit_problem_checks_its_algebraic_bounds() -> None:
    x, u, a, t = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("a"), ca.SX.sym("t")
    implicit = ca.Function("F", [x, u, a, t], [ca.vertcat(x[1], a), a - u])
    explicit = ca.Function("f", [x, u, t], [ca.vertcat(x[1], u)])
    with pytest.raises(ParameterError, match=r"algebraic_bounds lower.*2 value"):
        ImplicitProblem(
            explicit, ["p", "v"], ["u"], implicit=implicit, algebraic_names=["acc"],
            algebraic_bounds=([-1.0, -1.0], [1.0]),
        )  # fmt: skip
