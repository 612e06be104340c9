"""Re-simulation of a plan with an accurate integrator.

A plan is not done until it has been re-simulated: :func:`verify` integrates the dynamics from
the planned initial state under the planned (piecewise-linear) control and reports how far the
simulated states drift from the plan, together with the largest collocation defect and a
per-interval error estimate (the dynamics residual of the interpolant,
``|d/dt x_spline - f(x_spline, u, t)|``, integrated over each interval by Gauss quadrature, as
OptimTraj does).

The integrator is SUNDIALS CVODES through CasADi (Adams-Moulton, variable order and step,
``rtol`` 1e-9 by default) on the problem's own CasADi dynamics: the whole re-simulation is one
call into compiled code (``mapaccum`` over the intervals), not one Python call of ``f`` per
right-hand side. Each interval is integrated on its own, continuing from the simulated state,
so the integrator never steps across a kink of the control.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import Result

INTEGRATOR = "cvodes"
#: non-stiff multistep with fixed-point corrector: the plans' dynamics are smooth and not stiff
#: (same answers as BDF with Newton, half the time, no Jacobian)
CVODES_OPTIONS = {
    "linear_multistep_method": "adams",
    "nonlinear_solver_iteration": "functional",
    "max_num_steps": 200_000,
}


@dataclass(frozen=True)
class StateDeviation:
    """The largest ``|x_sim - x_plan|`` of one state over the horizon and when it happens."""

    name: str
    max_abs: float
    at_time: float


@dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify`. ``segment_error`` is (N-1, nx)."""

    integrator: str
    rtol: float
    atol: float
    max_defect: float
    deviations: tuple[StateDeviation, ...]
    segment_error: np.ndarray
    t: np.ndarray
    x_sim: np.ndarray

    @property
    def max_deviation(self) -> float:
        return max((d.max_abs for d in self.deviations), default=0.0)

    @property
    def max_segment_error(self) -> float:
        return float(np.max(self.segment_error)) if self.segment_error.size else 0.0

    def deviation(self, name: str) -> StateDeviation:
        for d in self.deviations:
            if d.name == name:
                return d
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (no trajectories)."""
        return {
            "integrator": self.integrator,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_defect": self.max_defect,
            "max_deviation": self.max_deviation,
            "max_segment_error": self.max_segment_error,
            "deviations": [
                {"name": d.name, "max_abs": d.max_abs, "at_time": d.at_time}
                for d in self.deviations
            ],
            "worst_segment": int(np.argmax(np.max(self.segment_error, axis=1)))
            if self.segment_error.size
            else None,
        }


def verify(
    result: Result,
    ocp: OptimalControlProblem,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    samples: int = 20,
) -> Verification:
    """Re-simulate ``result`` under ``ocp.dynamics``; ``samples`` output points per interval.

    ``segment_error[k, i]`` is the integral over interval ``k`` of
    ``|d/dt x_spline_i - f_i(x_spline, u, t)|`` (7-point Gauss-Legendre). Raises
    :class:`PlanInfeasible` naming the interval when the integrator fails (the plan's
    controls drive the model somewhere it cannot be integrated)."""
    if result.x.shape[1] != ocp.nx or result.u.shape[1] != ocp.nu:
        raise ParameterError("the result does not belong to this problem (state/control sizes)")
    if not (rtol > 0 and atol > 0 and samples >= 1):
        raise ParameterError(f"verify needs rtol, atol > 0 and samples >= 1, got {rtol}, {atol}, "
                             f"{samples}")  # fmt: skip
    grid = np.linspace(0.0, 1.0, samples + 1)[1:]
    sweep = _interval_sweep(ocp, grid, rtol, atol).mapaccum("sweep", result.knots - 1)
    ta, h = result.t[:-1], np.diff(result.t)
    p = np.vstack([result.u[:-1].T, result.u[1:].T, ta[None, :], h[None, :]])
    try:
        _, x_all = sweep(result.x[0], p)
    except RuntimeError as exc:
        raise PlanInfeasible(f"re-simulation failed: {str(exc).splitlines()[-1]}") from exc
    x_sim = np.vstack([result.x[:1], np.asarray(x_all).T])
    t_all = np.concatenate([result.t[:1], (ta[:, None] + h[:, None] * grid[None, :]).ravel()])
    bad = np.flatnonzero(~np.isfinite(x_sim).all(axis=1))
    if bad.size:
        k = max(0, (int(bad[0]) - 1) // samples)
        raise PlanInfeasible(
            f"re-simulation diverged in interval {k} (t={result.t[k]:.4g} s): non-finite state"
        )
    err = np.abs(x_sim - result.state(t_all))
    worst = np.argmax(err, axis=0)
    deviations = tuple(
        StateDeviation(name, float(err[worst[i], i]), float(t_all[worst[i]]))
        for i, name in enumerate(result.state_names)
    )
    return Verification(
        integrator=INTEGRATOR,
        rtol=rtol,
        atol=atol,
        max_defect=result.max_defect,
        deviations=deviations,
        segment_error=segment_errors(result, ocp),
        t=t_all,
        x_sim=x_sim,
    )


def _interval_sweep(
    ocp: OptimalControlProblem, grid: np.ndarray, rtol: float, atol: float
) -> ca.Function:
    """``(x_k, [u_k, u_k1, t_k, h]) -> (x_k1, x at the grid points)`` for one interval, time
    normalized to ``tau in [0, 1]`` (``t = t_k + tau h``, ``u`` linear in ``tau``)."""
    nx, nu = ocp.nx, ocp.nu
    x = ca.SX.sym("x", nx)
    p = ca.SX.sym("p", 2 * nu + 2)
    tau = ca.SX.sym("tau")
    ua, ub, t_k, h = p[:nu], p[nu : 2 * nu], p[2 * nu], p[2 * nu + 1]
    ode = h * ocp.f(x, ua + tau * (ub - ua), t_k + tau * h)
    opts: dict[str, Any] = {**CVODES_OPTIONS, "reltol": rtol, "abstol": atol}
    sim = ca.integrator(
        "resim", INTEGRATOR, {"x": x, "p": p, "t": tau, "ode": ode}, 0.0, grid.tolist(), opts
    )
    x0, pm = ca.MX.sym("x0", nx), ca.MX.sym("p", p.numel())
    xs = sim(x0=x0, p=pm)["xf"]
    return ca.Function("resim_interval", [x0, pm], [xs[:, -1], xs])


def segment_errors(result: Result, ocp: OptimalControlProblem, points: int = 7) -> np.ndarray:
    """``(N-1, nx)``: per interval, the integral of the interpolant's dynamics residual."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    ta, tb = result.t[:-1], result.t[1:]
    half = 0.5 * (tb - ta)
    tq = (0.5 * (ta + tb))[:, None] + half[:, None] * nodes[None, :]
    flat = tq.ravel()
    f_map = ocp.f.map(flat.size)
    fx = np.asarray(f_map(result.state(flat).T, result.control(flat).T, flat[None, :])).T
    resid = np.abs(result.state_derivative(flat) - fx).reshape(tq.shape[0], points, -1)
    return np.einsum("kpi,p->ki", resid, weights) * half[:, None]
