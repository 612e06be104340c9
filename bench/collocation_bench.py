"""Build + solve times of the Hermite-Simpson layer on a B2-sized nonlinear test system.

The test system is a planar flapping glider with 4 degrees of freedom (pitch, x, z, tail
angle; 8 states), wings flapping on a prescribed sinusoid (time-varying dynamics), quasi-steady
lift/drag on wings and tail (atan2 angle of attack), a Lagrangian mass matrix from point masses
(trig in every entry) solved symbolically for the unactuated accelerations, and the tail angle
acceleration as the single control (partial feedback linearisation, as the paper does).
The problem mimics the launch: given launch speed, free launch angle, reach an altitude band
with small vertical speed, minimise the integral of the control squared, free final time.

Usage: python bench/collocation_bench.py [--knots 101] [--variants exact,lbfgs,jit,...]
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess
from groundstation.trajopt.constraints import Window
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem
from groundstation.trajopt.verify import verify

RHO = 1.1839
G = 9.81


def _rot(a: ca.SX, v: list[Any]) -> ca.SX:
    return ca.vertcat(ca.cos(a) * v[0] + ca.sin(a) * v[1], -ca.sin(a) * v[0] + ca.cos(a) * v[1])


def flapper_dynamics() -> ca.Function:
    """(x[8], u[1], t) -> xdot[8] for the planar flapping test system."""
    q = ca.SX.sym("q", 4)  # pitch, px, pz, tail
    qd = ca.SX.sym("qd", 4)
    nu = ca.SX.sym("nu")
    t = ca.SX.sym("t")
    qy, px, pz, qt = q[0], q[1], q[2], q[3]
    omega, amp = 2 * math.pi * 10.0, 0.35
    flap = amp * ca.sin(omega * t)
    p = ca.vertcat(px, pz)
    # point masses: body, two wings (lumped), tail; positions in the x-z plane
    wing = p + _rot(qy, [0.02, 0.0]) + ca.vertcat(0, 0.06 * ca.sin(flap))
    wing_le = wing + _rot(qy, [0.03 * ca.cos(2 * flap), 0.0])
    tail = p + _rot(qy, [-0.09, 0.0]) + _rot(qy + qt, [-0.04, 0.0])
    masses = [(0.078, p), (0.014, wing), (0.002, tail)]
    inertia = 6e-4
    x = ca.vertcat(q, qd)
    tsym = t
    energy_t = 0.5 * inertia * qd[0] ** 2
    energy_v: Any = 0
    vels = {}
    for i, (m, pos) in enumerate(masses):
        v = ca.jtimes(pos, q, qd) + ca.jacobian(pos, tsym)
        vels[i] = v
        energy_t += 0.5 * m * ca.dot(v, v)
        energy_v += m * G * pos[1]
    lag = energy_t - energy_v
    dl_dqd = ca.gradient(lag, qd)
    mass = ca.jacobian(dl_dqd, qd)
    bias = ca.jtimes(dl_dqd, q, qd) + ca.jacobian(dl_dqd, tsym) - ca.gradient(lag, q)

    def aero(pos: ca.SX, area: float, cl: float, extra_angle: Any) -> ca.SX:
        v = ca.jtimes(pos, q, qd) + ca.jacobian(pos, tsym)
        vb = _rot(qy + extra_angle, [v[0], v[1]])
        alpha = ca.atan2(-vb[1], vb[0] + 1e-9)
        speed2 = ca.dot(v, v) + 1e-6
        lift = 0.5 * RHO * speed2 * area * cl * ca.sin(2 * alpha)
        drag = 0.5 * RHO * speed2 * area * (0.1 + 1.8 * ca.sin(alpha) ** 2)
        vn = v / ca.sqrt(speed2)
        force = -drag * vn + lift * ca.vertcat(-vn[1], vn[0])
        return ca.mtimes(ca.jacobian(pos, q).T, force)

    gamma = aero(wing_le, 0.4 * 0.053, 1.6, 0.25 * ca.cos(flap)) + aero(tail, 0.012, 1.2, qt)
    rhs = gamma - bias
    # unactuated rows 0..2 with qdd[3] = nu
    m_uu, m_ua = mass[0:3, 0:3], mass[0:3, 3]
    qdd_u = ca.solve(m_uu, rhs[0:3] - m_ua * nu)
    xdot = ca.vertcat(qd, qdd_u, nu)
    return ca.Function("flapper", [x, nu, t], [xdot], ["x", "u", "t"], ["xdot"])


STATES = ["q_y", "p_x", "p_z", "q_t", "dq_y", "dp_x", "dp_z", "dq_t"]


def launch_problem(average_pitch: bool = False) -> OptimalControlProblem:
    ocp = OptimalControlProblem(
        flapper_dynamics(), STATES, ["nu_t"], t0=0.0, tf=FreeTime(1.0, 0.3, 3.0)
    )
    v0 = 9.0
    ocp.bound_states(
        lower=[-1.0, -0.1, -0.1, -0.8, -60, -20, -20, -30],
        upper=[1.2, 30.0, 5.0, 0.8, 60, 20, 20, 30],
    )
    ocp.bound_controls(lower=[-400.0], upper=[400.0])
    ocp.initial_equal("launch at rest pose", ["p_x", "p_z", "dq_y", "q_t", "dq_t"], 0.0)
    ocp.boundary(
        "launch velocity along pitch",
        lambda x0, xf, t0, tf: ca.vertcat(x0[5] - v0 * ca.cos(x0[0]), x0[6] - v0 * ca.sin(x0[0])),
        0.0,
    )
    ocp.final_near("final altitude", "p_z", 1.0, 0.05)
    ocp.final_near("final vertical speed", "dp_z", 0.0, 0.5)
    if average_pitch:
        ocp.integral_constraint(
            "pitch over the last flap",
            lambda x, u, t: x[0],
            -0.5,
            0.5,
            over=Window.last(0.1),
            average=True,
        )
    ocp.running_cost(lambda x, u, t: u[0] ** 2 * 1e-4)
    return ocp


def run(knots: int, variant: str) -> dict[str, Any]:
    opts: dict[str, Any] = {"max_iter": 500}
    kwargs: dict[str, Any] = {}
    if variant == "lbfgs":
        kwargs["hessian"] = "limited-memory"
    if variant == "jit":
        kwargs["jit"] = True
    if variant == "lifted":
        kwargs["lifted"] = True
    if variant == "lifted-jit":
        kwargs["lifted"] = True
        kwargs["jit"] = True
    if variant == "threads":
        kwargs["parallel"] = 2
    ocp = launch_problem()
    method = HermiteSimpson(knots, solver_options=opts, **kwargs)
    guess = LinearGuess(
        x0=[0.3, 0, 0, 0, 0, 9 * math.cos(0.3), 9 * math.sin(0.3), 0],
        xf=[0.3, 8.0, 1.0, 0.2, 0, 6.0, 0.0, 0],
        u=0.0,
        tf=1.0,
    )
    start = time.perf_counter()
    res = method.solve(ocp, guess)
    total = time.perf_counter() - start
    ver = verify(res, ocp)
    return {
        "variant": variant,
        "knots": knots,
        "success": res.success,
        "status": res.status,
        "iterations": res.iterations,
        "cost": res.cost,
        "tf": res.tf,
        "launch_pitch_deg": float(np.degrees(res.x[0, 0])),
        "build_seconds": round(res.build_seconds, 3),
        "solve_seconds": round(res.solve_seconds, 3),
        "total_seconds": round(total, 3),
        "max_defect": res.max_defect,
        "resim_max_deviation": ver.max_deviation,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--knots", type=int, default=101)
    parser.add_argument("--variants", default="exact,lbfgs,threads,jit")
    args = parser.parse_args()
    f = flapper_dynamics()
    out: dict[str, Any] = {
        "system": "planar flapping glider, 8 states, 1 control, free tf",
        "dynamics_sx_nodes": f.n_nodes(),
        "casadi": ca.CasadiMeta.version(),
        "runs": [run(args.knots, v) for v in args.variants.split(",")],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
