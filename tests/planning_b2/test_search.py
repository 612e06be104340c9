"""The t_f search: Brent's method against SciPy's, the bracket found from a far guess, failed
solves kept as walls and reported."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from groundstation.planning.search import brent, minimize_tf
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.result import ConstraintViolation, Result
from tests.planning_generic.problems import double_integrator


@pytest.mark.parametrize(
    "fn",
    [
        lambda x: (x - 0.731) ** 2,
        lambda x: math.cosh(3 * (x - 1.2)) + 0.1 * x,
        lambda x: abs(x - 0.9) ** 1.5 + 0.02 * math.sin(9 * x),
    ],
)
def test_brent_finds_what_scipy_finds(fn) -> None:  # type: ignore[no-untyped-def]
    bracket = (0.3, 1.0, 2.0)
    ours = brent(fn, bracket, tol=1e-5, maxiter=60)
    ref = minimize_scalar(fn, bracket=bracket, method="brent", options={"xtol": 1e-8}).x
    assert ours == pytest.approx(ref, abs=5e-5)


def _result(cost: float, success: bool = True) -> Result:
    base = HermiteSimpson(5).solve(double_integrator(1.0))
    violations = () if success else (ConstraintViolation("final altitude", 0.3, "boundary"),)
    return replace(base, cost=cost, success=success, violations=violations)


def test_the_search_walks_from_a_far_guess_and_reports_failures() -> None:
    template = _result(0.0)
    out_of_reach = _result(0.0, success=False).violations
    calls: list[float] = []

    def solve(tf: float) -> Result:
        calls.append(tf)
        if tf < 0.85:  # the target is out of reach in so short a flight
            return replace(template, success=False, cost=5.0, violations=out_of_reach)
        return replace(template, cost=(tf - 1.37) ** 2 + 1.0, success=True)

    found = minimize_tf(solve, lo=0.5, hi=2.0, guess=0.6, step=0.1, tol=0.01)
    assert found.best is not None
    assert found.best.cost == pytest.approx(1.0, abs=2e-4)  # t_f within 0.015 s of 1.37
    assert len(calls) == len(set(calls)) <= 16  # each t_f solved once
    failed = [t for t in found.trials if not t.success]
    assert failed and all("final altitude: violated by 0.3" in str(t) for t in failed)
    assert np.all(np.diff([t.tf for t in found.trials[:3]]) != 0)


def test_a_search_where_nothing_succeeds_lists_every_tf() -> None:
    failed = _result(0.0, success=False)
    found = minimize_tf(lambda tf: failed, lo=0.5, hi=2.0, guess=1.0, step=0.1, tol=0.01)
    assert found.best is None
    assert {round(t.tf, 3) for t in found.trials} >= {0.9, 1.0, 1.1}
    assert all(not t.success and "final altitude" in t.violated for t in found.trials)
