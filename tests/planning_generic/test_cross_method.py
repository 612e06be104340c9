"""Hermite-Simpson against an independent transcription (multiple shooting with RK4)."""

from __future__ import annotations

import numpy as np
import pytest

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
