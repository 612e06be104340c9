"""The longitudinal launch (H5's eq. 9 problem) stated on the 3D model reproduces the
longitudinal plan: same launch angle and trajectory, no lateral motion."""

from __future__ import annotations

import numpy as np

from groundstation.planning.launch3d import LONG_INDEX, embed_longitudinal
from groundstation.planning.launch_problem import LaunchOptions, launch_problem, linear_guess
from groundstation.planning.model3d import build_model3d
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import STATE_NAMES, turn_dynamics
from groundstation.planning.turn import solver
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.guesses import LinearGuess

KNOTS = 61
TF = 1.0  # fixed: at a free t_f the launch is degenerate in the flap phase (see launch_problem.py)


def test_3d_launch_reproduces_the_longitudinal_launch() -> None:
    p = B2Params()
    options = LaunchOptions(knots=KNOTS)
    long_ocp = launch_problem(p, options)
    # both solves to a tight tolerance: the optimum is flat, and at the default tol the point
    # where IPOPT stops depends on the linear algebra (MUMPS options), not only on the model
    tight = {"max_iter": 200, "tol": 1e-9}
    hs = HermiteSimpson(KNOTS, jit=False, solver_options=tight)
    guess = linear_guess(p, options, TF)
    r_long = hs.solve(long_ocp, guess, tf=TF)
    assert r_long.success, r_long.explain()

    ocp3 = embed_longitudinal(long_ocp, p, turn_dynamics(build_model3d(p)), TF)
    x0, xf = np.zeros(len(STATE_NAMES)), np.zeros(len(STATE_NAMES))
    x0[list(LONG_INDEX)], xf[list(LONG_INDEX)] = guess.x0, guess.xf
    for name in ("q_FO_r", "q_FO_l"):
        x0[STATE_NAMES.index(name)] = xf[STATE_NAMES.index(name)] = p.wing.span_m
    r3 = solver(KNOTS, solver_options=tight).solve(
        ocp3, LinearGuess(x0.tolist(), xf.tolist(), 0.0, TF)
    )
    assert r3.success, r3.explain()

    # launch angle within 0.001 deg, every longitudinal state within 1e-4 (SI) at every knot
    assert abs(r3.x[0, STATE_NAMES.index("q_y")] - r_long.x[0, 0]) < np.radians(1e-3)
    assert np.abs(r3.x[:, list(LONG_INDEX)] - r_long.x).max() < 1e-4
    assert np.abs(r3.u[:, 0] - r_long.u[:, 0]).max() < 1e-2 * np.abs(r_long.u).max()
    assert abs(r3.cost - r_long.cost) < 1e-5 * abs(r_long.cost)
    lateral = [STATE_NAMES.index(n) for n in ("q_x", "q_z", "p_y", "dq_x", "dq_z", "dp_y")]
    assert np.abs(r3.x[:, lateral]).max() < 1e-7  # round-off of the KKT solves, not motion
