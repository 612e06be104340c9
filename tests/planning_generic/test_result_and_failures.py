"""Results: interpolation, warm starts, progress, named violations, JSON summaries."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from groundstation.errors import PlanInfeasible
from groundstation.trajopt import sparse_nlp
from groundstation.trajopt.collocation import ArrayGuess, HermiteSimpson, LinearGuess
from groundstation.trajopt.constraints import Window
from groundstation.trajopt.layout import build_layout
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem
from groundstation.trajopt.result import Progress, format_violations
from tests.planning_generic.problems import double_integrator, van_der_pol


def pendulum(tf: float | FreeTime = 3.0) -> OptimalControlProblem:
    ocp = OptimalControlProblem(
        lambda x, u, t: ca.vertcat(x[1], -9.81 * ca.sin(x[0]) - 0.1 * x[1] + u[0]),
        ["theta", "omega"],
        ["tau"],
        tf=tf,
    )
    ocp.bound_controls(lower=[-6.0], upper=[6.0])
    ocp.initial_equal("hang at rest", ["theta", "omega"], [0.0, 0.0])
    ocp.final_equal("upright at rest", ["theta", "omega"], [np.pi, 0.0])
    return ocp


def test_spline_is_exact_at_knots_and_is_the_hs_polynomial_at_midpoints() -> None:
    ocp = pendulum()
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    res = HermiteSimpson(31).solve(ocp, LinearGuess([0, 0], [np.pi, 0]), check=True)
    np.testing.assert_array_equal(res.state(res.t), res.x)
    np.testing.assert_array_equal(res.control(res.t), res.u)
    tm = 0.5 * (res.t[:-1] + res.t[1:])
    np.testing.assert_allclose(res.state(tm), res.x_mid, atol=1e-12)  # eq. 5
    np.testing.assert_allclose(res.control(tm), res.u_mid, atol=1e-12)
    # the spline's derivative is f at the knots and, the defects being ~0, f at the midpoints
    np.testing.assert_allclose(res.state_derivative(res.t), res.xdot, atol=1e-9)
    f_mid = np.asarray(ocp.f.map(30)(res.x_mid.T, res.u_mid.T, tm[None, :])).T
    np.testing.assert_allclose(res.state_derivative(tm), f_mid, atol=1e-7)
    assert res.max_defect < 1e-7
    assert res.defects.shape == (30,)
    assert res.x.flags.writeable is False


def test_simpson_and_trapezoid_costs_agree_as_the_grid_refines() -> None:
    gaps = []
    for n in (21, 41, 81):
        costs = {}
        for rule in ("trapezoid", "simpson"):
            ocp = van_der_pol(5.0)
            ocp.costs.clear()
            ocp.running_cost(lambda x, u, t: x[0] ** 2 + x[1] ** 2 + u[0] ** 2, quadrature=rule)
            costs[rule] = HermiteSimpson(n).solve(ocp, check=True).cost
        gaps.append(abs(costs["trapezoid"] - costs["simpson"]) / costs["simpson"])
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 1e-3


def test_warm_start_reduces_iterations_and_resamples_onto_a_new_grid() -> None:
    ocp = pendulum(FreeTime(guess=3.0, lower=1.0, upper=6.0))
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    ocp.terminal_cost(lambda xf, tf: 2.0 * tf)
    cold = HermiteSimpson(41).solve(ocp, LinearGuess([0, 0], [np.pi, 0]), check=True)
    warm = HermiteSimpson(41).solve(ocp, cold, check=True)
    assert warm.iterations < cold.iterations / 2
    assert warm.cost == pytest.approx(cold.cost, rel=1e-8)
    # warm start of a finer grid from the coarse result, tf included
    fine_cold = HermiteSimpson(81).solve(ocp, LinearGuess([0, 0], [np.pi, 0]), check=True)
    fine_warm = HermiteSimpson(81).solve(ocp, cold, check=True)
    assert fine_warm.iterations < fine_cold.iterations
    assert fine_warm.tf == pytest.approx(fine_cold.tf, rel=1e-6)
    # an explicit array guess is accepted too
    arr = HermiteSimpson(41).solve(ocp, ArrayGuess(cold.t, cold.x, cold.u), check=True)
    assert arr.iterations < cold.iterations / 2


def test_contradictory_constraints_are_named_with_their_size() -> None:
    ocp = double_integrator(1.0)
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    ocp.bound_controls(lower=[-1.0], upper=[1.0])  # 1 m in 1 s needs |a| >= 4
    res = HermiteSimpson(21, solver_options={"max_iter": 200}).solve(ocp)
    assert not res.success
    names = {v.name for v in res.violations}
    assert names & {"stop at 1 m", "dynamics (p)", "dynamics (v)", "start at rest"}
    worst = res.violations[0]
    assert worst.max_violation > 0.1
    with pytest.raises(PlanInfeasible) as info:
        res.raise_for_status()
    assert worst.name in str(info.value)
    assert f"{worst.max_violation:.3g}" in str(info.value)
    with pytest.raises(PlanInfeasible):
        HermiteSimpson(21, solver_options={"max_iter": 200}).solve(ocp, check=True)
    text = format_violations(res.violations, top=1)
    assert text.splitlines()[0].startswith(worst.name)


def test_infeasible_state_bound_is_reported_by_name() -> None:
    ocp = van_der_pol(5.0)
    ocp.bound_controls(lower=[-1.0], upper=[0.75])  # x1 >= -0.25 then needs u ~ 1 > 0.75
    res = HermiteSimpson(41).solve(ocp)
    assert not res.success
    assert res.status == "Infeasible_Problem_Detected"
    assert "violated:" in res.message


def test_progress_callback_and_history() -> None:
    seen: list[Progress] = []
    ocp = pendulum()
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    res = HermiteSimpson(31, progress=seen.append).solve(ocp, LinearGuess([0, 0], [np.pi, 0]))
    assert res.success
    assert [p.iteration for p in seen] == list(range(len(seen)))
    assert len(seen) == res.iterations + 1  # IPOPT reports iteration 0 too
    assert seen[0].inf_pr > 1.0
    assert seen[-1].inf_pr < 1e-6
    assert seen[-1].cost == pytest.approx(res.cost, rel=1e-8)
    assert len(res.history) == len(seen)
    assert res.history[-1].inf_du < 1e-6


def test_midpoint_path_and_windowed_average_constraints() -> None:
    ocp = pendulum(4.0)
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    ocp.path("speed limit", lambda x, u, t: x[1], -4.0, 4.0, midpoints=True)
    ocp.integral_constraint(
        "mean torque over the last second",
        lambda x, u, t: u[0],
        1.0,
        2.0,
        over=Window.last(1.0),
        average=True,
    )
    res = HermiteSimpson(41).solve(ocp, LinearGuess([0, 0], [np.pi, 0]), check=True)
    assert np.abs(res.x[:, 1]).max() <= 4.0 + 1e-6
    assert np.abs(res.x_mid[:, 1]).max() <= 4.0 + 1e-6
    last = res.t >= 3.0
    mean = np.trapezoid(res.u[last, 0], res.t[last]) / 1.0
    assert mean == pytest.approx(1.0, abs=1e-6)  # active at its lower bound
    unconstrained = pendulum(4.0)
    unconstrained.running_cost(lambda x, u, t: u[0] ** 2)
    free = HermiteSimpson(41).solve(unconstrained, LinearGuess([0, 0], [np.pi, 0]), check=True)
    assert np.abs(free.x[:, 1]).max() > 4.0  # the path constraint was active
    assert free.cost < res.cost
    free_last = free.t >= 3.0
    assert abs(np.trapezoid(free.u[free_last, 0], free.t[free_last])) < 0.5


def test_derivatives_assembled_from_blocks_match_casadi_ad() -> None:
    ocp = pendulum(FreeTime(guess=3.0, lower=1.0, upper=6.0))
    ocp.running_cost(lambda x, u, t: u[0] ** 2 * x[1] ** 2, quadrature="simpson")
    ocp.terminal_cost(lambda xf, tf: tf**2 * xf[0])
    ocp.path("energy", lambda x, u, t: ca.cos(x[0]) * x[1] * t, -10, 10, midpoints=True)
    ocp.integral_constraint(
        "mean", lambda x, u, t: ca.sin(x[0]) * u[0], -1, 1, over=Window.fraction(0.5), average=True
    )
    for lifted in (False, True):
        layout = build_layout(ocp, 6, lifted)
        derived = [sparse_nlp.derive(b.fn, True) for b in layout.blocks]
        nlp = sparse_nlp.assemble(layout.nw, layout.ng, layout.blocks, derived)
        rng = np.random.default_rng(1)
        w = rng.uniform(0.5, 1.5, layout.nw)
        lam = rng.normal(size=layout.ng)
        w_sym = nlp.w
        lag = 0.7 * nlp.f + ca.dot(ca.DM(lam), nlp.g)
        ref = ca.Function(
            "ref",
            [w_sym],
            [
                ca.gradient(nlp.f, w_sym),
                ca.jacobian(nlp.g, w_sym),
                ca.triu(ca.hessian(lag, w_sym)[0]),
            ],
        )
        grad_ref, jac_ref, hess_ref = (np.asarray(ca.densify(m)) for m in ref(w))
        _, grad = nlp.grad_f(w, [])
        _, jac = nlp.jac_g(w, [])
        assert nlp.hess_lag is not None
        hess = nlp.hess_lag(w, [], 0.7, lam)
        np.testing.assert_allclose(np.asarray(grad).ravel(), grad_ref.ravel(), atol=1e-10)
        np.testing.assert_allclose(np.asarray(ca.densify(jac)), jac_ref, atol=1e-10)
        np.testing.assert_allclose(np.asarray(ca.densify(hess)), hess_ref, atol=1e-10)


def test_lifted_jit_and_lbfgs_variants_find_the_same_plan(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("B2GS_CACHE_DIR", str(tmp_path))
    ocp = pendulum(FreeTime(guess=3.0, lower=1.0, upper=6.0))
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    ocp.terminal_cost(lambda xf, tf: 2.0 * tf)
    guess = LinearGuess([0, 0], [np.pi, 0])
    ref = HermiteSimpson(31).solve(ocp, guess, check=True)
    variants = (
        HermiteSimpson(31, lifted=True),
        HermiteSimpson(31, jit=True),
        HermiteSimpson(31, hessian="limited-memory"),
    )
    for method in variants:
        res = method.solve(ocp, guess, check=True)
        assert res.cost == pytest.approx(ref.cost, rel=1e-5)
        np.testing.assert_allclose(res.x, ref.x, atol=1e-3)
    assert list((tmp_path / "jit").glob("*.so"))  # compiled once, cached by hash


def test_to_dict_is_json_and_rebuild_is_cached() -> None:
    ocp = double_integrator(1.0)
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    method = HermiteSimpson(11)
    res = method.solve(ocp, check=True)
    assert method.build(ocp) is method.build(ocp)
    data = json.loads(json.dumps(res.to_dict(arrays=True)))
    assert data["success"] is True
    assert data["state_names"] == ["p", "v"]
    assert len(data["x"]) == 11
    ocp.bound_controls(lower=[-100.0], upper=[100.0])  # modifying the problem rebuilds
    assert method.build(ocp).version == ocp.version
