"""The minimum-effort turn at 141 knots (feasibility, then the control effort warm-started from
it): it converges to the requested tolerance, keeps the turn's constraints, spends less effort
than the feasible point it started from, and survives re-simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import STATE_NAMES
from groundstation.planning.turn import TurnPlan, TurnSpec, effort, plan_turn
from groundstation.planning.turn_export import resimulate

P = B2Params()
DEG = math.pi / 180


@pytest.fixture(scope="module")
def plan() -> TurnPlan:
    return plan_turn(P, TurnSpec(cost=True))


def _effort(plan_: TurnPlan, u: np.ndarray) -> float:
    """The effort integrand at the knots, integrated by the trapezoid rule (independent of the
    transcription's Simpson quadrature)."""
    fn = effort(P)
    vals = np.array([float(fn(row)) for row in u])
    return float(np.trapezoid(vals, plan_.result.t))


def test_effort_solve_converges_with_the_turn_constraints(plan: TurnPlan) -> None:
    r = plan.result
    # converged to tol (not IPOPT's "acceptable" level), no constraint beyond the solver's
    # tolerances violated in a way that matters: every reported violation is below 1e-4
    assert r.status == "Solve_Succeeded", r.explain()
    assert all(v.max_violation < 1e-4 for v in r.violations), r.explain()
    x = r.x
    assert abs(x[-1, STATE_NAMES.index("q_z")] - 90 * DEG) <= P.turn.yaw_tolerance_deg * DEG + 1e-6
    assert x[0, STATE_NAMES.index("q_x")] == pytest.approx(20 * DEG, abs=1e-8)
    assert x[-1, STATE_NAMES.index("p_y")] < -0.5  # turned right
    assert r.max_defect < 1e-6


def test_effort_is_lower_than_at_the_feasible_point(plan: TurnPlan) -> None:
    spent = _effort(plan, plan.result.u)
    started = _effort(plan, plan.feasibility.u)
    assert spent < 0.1 * started, (spent, started)


def test_effort_plan_resimulates_within_bounds(plan: TurnPlan) -> None:
    # the same bounds as the feasibility plan (test_turn.py). The effort optimum drifts 0.498 m
    # in p_x open loop (it flies with almost no control): this bound has almost no margin
    check = resimulate(plan)
    for name in ("q_x", "q_y", "q_z"):
        assert check.deviation(name).max_abs < 10 * DEG, name
    for name in ("p_x", "p_y", "p_z"):
        assert check.deviation(name).max_abs < 0.5, name
