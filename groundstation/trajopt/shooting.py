"""A second, independent transcription: direct multiple shooting with RK4.

It exists to cross-check :class:`~groundstation.trajopt.collocation.HermiteSimpson` on the same
:class:`~groundstation.trajopt.ocp.OptimalControlProblem`: controls are the same
piecewise-linear interpolant between knots, states are integrated by ``substeps`` classical
RK4 steps per interval (the running cost as an extra quadrature state), continuity is enforced
at the knots. Bounds, path constraints (at knots), boundary constraints, running and terminal
costs are supported; integral constraints are not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.ocp import OptimalControlProblem


@dataclass(frozen=True)
class ShootingResult:
    success: bool
    status: str
    cost: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tf: float


def solve_multiple_shooting(
    ocp: OptimalControlProblem,
    knots: int,
    *,
    substeps: int = 4,
    x_guess: np.ndarray | None = None,
    u_guess: np.ndarray | None = None,
    options: dict[str, Any] | None = None,
) -> ShootingResult:
    """Solve ``ocp`` by multiple shooting on ``knots`` uniformly spaced knots."""
    if any(g.kind == "integral" for g in ocp.groups):
        raise ParameterError("multiple shooting here does not support integral constraints")
    nx, nu, n = ocp.nx, ocp.nu, knots
    opti = ca.Opti()
    xs = opti.variable(nx, n)
    us = opti.variable(nu, n)
    tf: Any = opti.variable() if ocp.free_time else float(ocp.tf_guess)
    t0 = float(ocp.t0)
    h = (tf - t0) / (n - 1)

    xa, ua, ub, ta, hh = (
        ca.SX.sym("x", nx),
        ca.SX.sym("ua", nu),
        ca.SX.sym("ub", nu),
        ca.SX.sym("t"),
        ca.SX.sym("h"),
    )

    def rhs(x: ca.SX, s: Any) -> ca.SX:
        u = ua + s * (ub - ua)
        t = ta + s * hh
        cost = ca.SX(0)
        for term in ocp.costs:
            cost += term.weight * ca.SX(term.fn(x, u, t))[0]
        return ca.vertcat(ocp.f(x, u, t), cost)

    y = ca.vertcat(xa, 0)
    ds = 1.0 / substeps
    for i in range(substeps):
        s = i * ds

        def dyn(yy: ca.SX, ss: float) -> ca.SX:
            return hh * rhs(yy[:nx], ss)

        k1 = dyn(y, s)
        k2 = dyn(y + ds / 2 * k1, s + ds / 2)
        k3 = dyn(y + ds / 2 * k2, s + ds / 2)
        k4 = dyn(y + ds * k3, s + ds)
        y = y + ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("rk4", [xa, ua, ub, ta, hh], [y[:nx], y[nx]]).map(n - 1)
    tk = t0 + h * ca.DM(np.arange(n - 1)).T
    x_next, cost_k = step(xs[:, :-1], us[:, :-1], us[:, 1:], tk, h)
    opti.subject_to(xs[:, 1:] == x_next)
    cost: Any = ca.sum2(cost_k)
    for terminal in ocp.terminal:
        cost += terminal(xs[:, -1], tf)
    opti.minimize(cost)

    xlo, xhi = ocp.state_bounds(n)
    ulo, uhi = ocp.control_bounds(n)
    for lo, hi, var in ((xlo, xhi, xs), (ulo, uhi, us)):
        for i in range(lo.shape[1]):
            if np.all(np.isfinite(lo[:, i])):
                opti.subject_to(var[i, :] >= lo[:, i].reshape(1, -1))
            if np.all(np.isfinite(hi[:, i])):
                opti.subject_to(var[i, :] <= hi[:, i].reshape(1, -1))
    if ocp.free_time:
        lo_t, hi_t = ocp.tf_bounds
        opti.subject_to(opti.bounded(lo_t, tf, hi_t))
        opti.set_initial(tf, ocp.tf_guess)
    for grp in ocp.groups:
        if grp.kind == "boundary":
            val = ca.vec(grp.fn(xs[:, 0], xs[:, -1], t0, tf))
            opti.subject_to(opti.bounded(grp.lower, val, grp.upper))
        elif grp.kind == "path":
            for k in range(n):
                val = ca.vec(grp.fn(xs[:, k], us[:, k], t0 + k * h))
                opti.subject_to(opti.bounded(grp.lower, val, grp.upper))
    if x_guess is not None:
        opti.set_initial(xs, np.asarray(x_guess).T)
    if u_guess is not None:
        opti.set_initial(us, np.asarray(u_guess).T)
    opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
    opts.update(options or {})
    opti.solver("ipopt", opts)
    try:
        sol = opti.solve()
        stats = sol.stats()
        get = sol.value
    except RuntimeError:
        stats = opti.stats()
        get = opti.debug.value
    tf_val = float(get(tf)) if ocp.free_time else float(tf)
    return ShootingResult(
        success=bool(stats.get("success", False)),
        status=str(stats.get("return_status", "unknown")),
        cost=float(get(cost)),
        t=np.linspace(t0, tf_val, n),
        x=np.asarray(get(xs)).reshape(nx, n).T,
        u=np.asarray(get(us)).reshape(nu, n).T,
        tf=tf_val,
    )
