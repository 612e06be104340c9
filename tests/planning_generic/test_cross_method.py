"""Hermite-Simpson against an independent transcription (multiple shooting with RK4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.shooting import solve_multiple_shooting
from groundstation.trajopt.verify import verify
from tests.planning_generic.problems import van_der_pol


def test_van_der_pol_agrees_with_multiple_shooting() -> None:
    ocp = van_der_pol(5.0)
    hs = HermiteSimpson(101).solve(ocp, check=True)
    ms = solve_multiple_shooting(ocp, 101, substeps=4, x_guess=hs.x * 0, u_guess=hs.u * 0)
    assert ms.success, ms.status
    # both discretisations are accurate to well below these tolerances at N=101
    assert hs.cost == pytest.approx(ms.cost, rel=1e-4)
    np.testing.assert_allclose(hs.x, ms.x, atol=2e-3)
    np.testing.assert_allclose(hs.u, ms.u, atol=2e-2)
    # the state bound x1 >= -0.25 is active somewhere: the problem is not trivially smooth
    assert hs.x[:, 0].min() == pytest.approx(-0.25, abs=1e-6)


def test_van_der_pol_plan_survives_resimulation() -> None:
    ocp = van_der_pol(5.0)
    coarse = HermiteSimpson(21).solve(ocp, check=True)
    fine = HermiteSimpson(81).solve(ocp, check=True)
    v_coarse, v_fine = verify(coarse, ocp), verify(fine, ocp)
    assert v_fine.max_deviation < 1e-4
    assert v_fine.max_deviation < v_coarse.max_deviation / 10
    assert v_fine.max_segment_error < v_coarse.max_segment_error / 10
    assert v_fine.max_defect < 1e-8
    summary = v_fine.to_dict()
    assert {d["name"] for d in summary["deviations"]} == {"x1", "x2"}
    assert v_fine.segment_error.shape == (80, 2)


def test_compiled_resimulation_agrees_with_scipy_dop853() -> None:
    """The re-simulation (CVODES through CasADi, one compiled call) against an independent
    integrator: SciPy's DOP853 calling the dynamics from Python, same control, same tolerance."""
    ocp = van_der_pol(5.0)
    plan = HermiteSimpson(41).solve(ocp, check=True)
    v = verify(plan, ocp)
    x = np.array(plan.x[0])
    ref = [x]
    for k in range(plan.knots - 1):
        ta, tb = plan.t[k], plan.t[k + 1]
        sol = solve_ivp(
            lambda t, y: np.asarray(ocp.f(y, plan.control(t), t)).ravel(),
            (ta, tb), x, method="DOP853", rtol=1e-11, atol=1e-12,
            t_eval=np.linspace(ta, tb, 21)[1:],
        )  # fmt: skip
        ref.append(sol.y.T)
        x = sol.y[:, -1]
    np.testing.assert_allclose(v.x_sim, np.vstack(ref), atol=1e-7)
    assert v.t.shape == (1 + 40 * 20,) and v.integrator == "cvodes"
    # the plan drifts from its own re-simulation by its discretization error, not by zero
    assert 1e-9 < v.max_deviation < 1e-3
