"""The launch plan: convergence, constraints, the accuracy contract, the reach, the t_f
search, independence of the guesses, verification."""

from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from groundstation.errors import PlanInfeasible
from groundstation.planning import launch as launch_module
from groundstation.planning.launch import plan_launch, reach
from groundstation.planning.launch_problem import LaunchOptions
from groundstation.planning.limits import pitch_limit_deg
from groundstation.planning.longitudinal import build_model
from groundstation.planning.maneuver import Plan, PlanInaccurate
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import reduced_dynamics
from groundstation.trajopt.verify import verify

DEG = math.pi / 180
IDX = {n: i for i, n in enumerate(("q_y", "p_x", "p_z", "q_DV", "dq_y", "dp_x", "dp_z", "dq_DV"))}


def _mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    m = (t >= a - 1e-12) & (t <= b + 1e-12)
    return float(np.trapezoid(y[m], t[m]) / (b - a))


def _meets_its_bounds(plan: Plan, target: float) -> None:
    """The accuracy contract, checked here from the plan's own arrays (not its report)."""
    p, r, v = plan.params, plan.result, plan.verification
    a = p.launch_accuracy
    assert r.success and r.violations == ()
    assert (r.knots - 1) / (r.tf * p.flapping.frequency_hz) >= a.intervals_per_cycle_min
    assert float(np.max(v.segment_error)) <= a.segment_error_max
    drift = np.abs(v.x_sim - r.state(v.t))
    assert drift[:, [IDX["p_x"], IDX["p_z"]]].max() <= a.drift_position_max_m
    assert drift[:, IDX["q_y"]].max() <= a.drift_pitch_max_deg * DEG
    assert plan.accuracy.ok and all(c.ok for c in plan.accuracy.checks)
    assert abs(r.x[-1, IDX["p_z"]] - target) <= 0.05 + 1e-6
    # the flight computer's pitch abort, less its margins, holds on the dense spline
    t = np.linspace(r.t0, r.tf, 4001)
    assert np.abs(r.state(t)[:, IDX["q_y"]]).max() <= pitch_limit_deg(p) * DEG + 1e-3


def test_converges_from_the_linear_guess_and_meets_every_constraint(launch_plan: Plan) -> None:
    r, p = launch_plan.result, launch_plan.params
    _meets_its_bounds(launch_plan, 1.0)
    x0, xf = r.x[0], r.x[-1]
    # g2: origin, tail at 0 and at rest, launch velocity along the pitch
    assert np.allclose(
        x0[[IDX["p_x"], IDX["p_z"], IDX["dq_y"], IDX["q_DV"], IDX["dq_DV"]]], 0, atol=1e-8
    )
    assert math.hypot(x0[IDX["dp_x"]], x0[IDX["dp_z"]]) == pytest.approx(9.0, abs=1e-6)
    assert math.atan2(x0[IDX["dp_z"]], x0[IDX["dp_x"]]) == pytest.approx(x0[IDX["q_y"]], abs=1e-7)
    # f4 and the cycle-averaged end conditions, checked on the dense spline
    assert abs(xf[IDX["dp_z"]]) <= 1.0 + 1e-6 and abs(xf[IDX["dq_DV"]]) <= 0.05 + 1e-6
    T = p.flap_period_s
    t = np.linspace(r.tf - 2 * T, r.tf, 2001)
    assert _mean(t, r.state(t)[:, IDX["p_z"]], t[0], t[-1]) == pytest.approx(1.0, abs=0.025)
    # f1-f3: bounds at every knot and on t_f
    b = p.bounds
    assert np.all(r.x[:, IDX["q_DV"]] >= b.tail_min_deg * DEG - 1e-8)
    assert np.all(r.x[:, IDX["q_DV"]] <= b.tail_max_deg * DEG + 1e-8)
    assert np.all(np.abs(r.u) <= b.tail_accel_max_rads2 + 1e-6)
    assert np.all(r.x[:, IDX["p_z"]] >= b.pz_min_m - 1e-8) and np.all(r.x[:, IDX["p_x"]] >= -1e-8)
    assert b.tf_min_s <= r.tf <= b.tf_max_s
    # the tail is actually used (the degenerate nu = 0 answer is gone) and ends tilted up
    assert r.cost > 0 and 2.0 < xf[IDX["q_DV"]] / DEG < 20.0
    # the summary says what was planned, JSON-ready
    s = launch_plan.summary()
    assert s["maneuver"] == "launch" and s["success"] and s["accuracy"]["ok"]
    assert {c["name"] for c in s["accuracy"]["checks"]} >= {"intervals per flap cycle"}


def test_end_state_is_straight_sustained_flight(launch_plan: Plan) -> None:
    """Cycle averages from the accurate re-simulation, then 0.5 s more with the tail frozen."""
    r, v, p = launch_plan.result, launch_plan.verification, launch_plan.params
    T, tf = p.flap_period_s, r.tf
    assert abs(_mean(v.t, v.x_sim[:, IDX["dp_z"]], tf - 2 * T, tf)) < 0.06
    assert abs(_mean(v.t, v.x_sim[:, IDX["dq_y"]], tf - 2 * T, tf)) < 0.1
    f = reduced_dynamics(build_model(p))
    x = v.x_sim[-1].copy()
    x[IDX["dq_DV"]] = 0.0
    sol = solve_ivp(
        lambda t, y: np.asarray(f(y, 0.0, t)).ravel(), (tf, tf + 0.5), x, method="DOP853",
        rtol=1e-9, atol=1e-9, t_eval=np.linspace(tf, tf + 0.5, 501),
    )  # fmt: skip
    assert np.all(np.abs(sol.y[IDX["p_z"]] - 1.0) < 0.1)
    assert np.ptp(sol.y[IDX["q_y"]]) < 20 * DEG  # flap ripple only, no pitch divergence


def test_guesses_a_factor_of_two_apart_give_the_same_plan(launch_plan: Plan) -> None:
    """The t_f guess and the launch angle of the linear guess, each halved and doubled."""
    base = launch_plan
    for options in (LaunchOptions(tf_guess_s=0.6, launch_guess_deg=10.0),
                    LaunchOptions(tf_guess_s=1.5, launch_guess_deg=40.0)):  # fmt: skip
        other = plan_launch(options)
        _meets_its_bounds(other, 1.0)
        # the same plan within the accuracy bounds: along the trajectory, the states the
        # flight computer tracks differ by less than the drift the bounds allow
        assert other.tf == pytest.approx(base.tf, abs=base.params.flap_period_s / 2)
        assert other.launch_pitch_deg == pytest.approx(base.launch_pitch_deg, abs=1.0)
        s = np.linspace(0.0, 1.0, 200)
        xa, xb = base.result.state(s * base.tf), other.result.state(s * other.tf)
        assert np.abs(xa[:, IDX["p_z"]] - xb[:, IDX["p_z"]]).max() < 0.05
        assert np.abs(xa[:, IDX["q_DV"]] - xb[:, IDX["q_DV"]]).max() < 2 * DEG


def test_the_re_simulation_is_one_compiled_call(
    launch_plan: Plan, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Verification runs in CasADi's CVODES, not by calling the dynamics from Python (the
    old DOP853 path made 14k Python calls of f for the default plan)."""
    numeric_calls = 0
    original = ca.Function.__call__

    def counting(self: ca.Function, *args: object, **kwargs: object) -> object:
        nonlocal numeric_calls
        if args and not isinstance(args[0], ca.SX | ca.MX):
            numeric_calls += 1
        return original(self, *args, **kwargs)

    monkeypatch.setattr(ca.Function, "__call__", counting)
    v = verify(launch_plan.result, launch_plan.problem)
    assert numeric_calls <= 5
    assert v.x_sim.shape == (1 + (launch_plan.knots - 1) * 20, 8)


def test_above_the_reach_is_refused_with_the_figure_before_any_solve(
    launch_plan: Plan, monkeypatch: pytest.MonkeyPatch
) -> None:
    top = reach(B2Params())  # cached by the fixture's plan
    assert launch_plan.details["reach_m"] == top.altitude_m
    # the wings add energy: the reach is above what a 9 m/s throw reaches ballistically,
    # even within the flight computer's pitch limit (45 deg)
    assert top.altitude_m > 9.0**2 / (2 * 9.81) - 0.2

    def no_solve(*args: object, **kwargs: object) -> None:
        raise AssertionError("a solve ran for a target above the reach")

    monkeypatch.setattr(launch_module.HermiteSimpson, "solve", no_solve)
    with pytest.raises(PlanInfeasible, match=rf"above the launch's reach, {top.altitude_m:.3f} m"):
        plan_launch(LaunchOptions(altitude_m=top.altitude_m + 0.1))
    with pytest.raises(PlanInfeasible, match=r"below bounds\.pz_min_m"):
        plan_launch(LaunchOptions(altitude_m=-0.5))


def test_a_user_grid_that_cannot_meet_the_bounds_is_refused_with_the_figures() -> None:
    with pytest.raises(PlanInaccurate) as info:
        plan_launch(LaunchOptions(knots=51))
    text = str(info.value)
    assert "on 51 knots breaks its accuracy bounds" in text
    assert "intervals per flap cycle" in text and "(bound >= 10): VIOLATED" in text
    assert re.search(r"give at least (9\d|1\d\d) knots", text)  # the grid it would take


def test_a_failed_search_says_which_tf_were_tried_and_what_each_violated() -> None:
    with pytest.raises(PlanInfeasible) as info:
        plan_launch(LaunchOptions(max_iter=2))  # no solve can converge in two iterations
    text = str(info.value)
    assert "no launch plan to 1 m meets the constraints on 101 knots; tried:" in text
    lines = [line for line in text.splitlines() if line.startswith("  t_f = ")]
    assert len(lines) >= 3
    assert all("failed (2 iterations): " in line and "violated by" in line for line in lines)


def test_altitudes_up_to_the_reach_are_planned_within_the_bounds() -> None:
    """A few points of the sweep (the whole sweep, 0.25 m to the reach, is bench/plan_bench.py
    --sweep): low, a target the old search gave up on from its 1 s guess (the optimum is past
    1.4 s), and just under the reach, each on the planner's own grid."""
    top = reach(B2Params()).altitude_m
    for target in (0.25, 3.0, top - 0.05):
        plan = plan_launch(LaunchOptions(altitude_m=target, tf_guess_s=1.0))
        _meets_its_bounds(plan, target)
        if target >= 3.0:
            assert plan.tf > 1.3 and plan.knots > 101  # a longer flight, a refined grid
