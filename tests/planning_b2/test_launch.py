"""The launch plan: convergence, constraints, independence of the t_f guess, verification."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from groundstation.errors import PlanInfeasible
from groundstation.planning.launch import LaunchOptions, LaunchPlan, plan_launch
from groundstation.planning.longitudinal import build_model
from groundstation.planning.pfl import reduced_dynamics

DEG = math.pi / 180
IDX = {n: i for i, n in enumerate(("q_y", "p_x", "p_z", "q_DV", "dq_y", "dp_x", "dp_z", "dq_DV"))}


def _mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    m = (t >= a - 1e-12) & (t <= b + 1e-12)
    return float(np.trapezoid(y[m], t[m]) / (b - a))


def test_converges_from_the_linear_guess_and_meets_every_constraint(
    launch_plan: LaunchPlan,
) -> None:
    r, p = launch_plan.result, launch_plan.params
    assert r.success and r.violations == ()
    x0, xf = r.x[0], r.x[-1]
    # g2: origin, tail at 0 and at rest, launch velocity along the pitch
    assert np.allclose(
        x0[[IDX["p_x"], IDX["p_z"], IDX["dq_y"], IDX["q_DV"], IDX["dq_DV"]]], 0, atol=1e-8
    )
    assert math.hypot(x0[IDX["dp_x"]], x0[IDX["dp_z"]]) == pytest.approx(9.0, abs=1e-6)
    assert math.atan2(x0[IDX["dp_z"]], x0[IDX["dp_x"]]) == pytest.approx(x0[IDX["q_y"]], abs=1e-7)
    # f4 and the cycle-averaged end conditions, checked on the dense spline
    assert abs(xf[IDX["p_z"]] - 1.0) <= 0.05 + 1e-6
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
    # the grid resolves the flapping: at least 10 intervals per cycle
    assert launch_plan.intervals_per_cycle >= 10


def test_end_state_is_straight_sustained_flight(launch_plan: LaunchPlan) -> None:
    """Cycle averages from the accurate re-simulation, then 0.5 s more with the tail frozen."""
    r, v, p = launch_plan.result, launch_plan.verification, launch_plan.params
    T, tf = p.flap_period_s, r.tf
    assert abs(_mean(v.t, v.x_sim[:, IDX["dp_z"]], tf - 2 * T, tf)) < 0.06
    assert abs(_mean(v.t, v.x_sim[:, IDX["dq_y"]], tf - 2 * T, tf)) < 0.1
    f = reduced_dynamics(build_model(p))
    x = v.x_sim[-1].copy()
    x[IDX["dq_DV"]] = 0.0
    sol = solve_ivp(
        lambda t, y: np.asarray(f(y, 0.0, t)).ravel(),
        (tf, tf + 0.5),
        x,
        method="DOP853",
        rtol=1e-9,
        atol=1e-9,
        t_eval=np.linspace(tf, tf + 0.5, 501),
    )
    assert np.all(np.abs(sol.y[IDX["p_z"]] - 1.0) < 0.1)
    assert np.ptp(sol.y[IDX["q_y"]]) < 20 * DEG  # flap ripple only, no pitch divergence


def test_plan_does_not_depend_on_the_tf_guess(launch_plan: LaunchPlan) -> None:
    other = plan_launch(LaunchOptions(tf_guess_s=1.5))
    assert other.result.success
    assert other.launch_angle_deg == pytest.approx(launch_plan.launch_angle_deg, abs=0.5)
    assert other.tf == pytest.approx(launch_plan.tf, abs=0.05)


def test_re_simulation_stays_within_the_stated_bound(launch_plan: LaunchPlan) -> None:
    """Bound (docs/model.md): defect < 1e-6, position drift < 5 cm, pitch < 1 deg at N=101."""
    v = launch_plan.verification
    assert v.max_defect < 1e-6
    assert v.deviation("p_x").max_abs < 0.05 and v.deviation("p_z").max_abs < 0.05
    assert v.deviation("q_y").max_abs < 1.0 * DEG
    assert v.segment_error.shape == (launch_plan.result.knots - 1, 8)
    assert np.all(np.isfinite(v.segment_error)) and v.max_segment_error < 0.5


def test_unreachable_altitude_names_the_constraint() -> None:
    with pytest.raises(PlanInfeasible, match="final altitude"):
        plan_launch(LaunchOptions(altitude_m=6.0))
