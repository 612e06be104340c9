"""Re-simulation of a plan with an accurate integrator.

A plan is not done until it has been re-simulated: :func:`verify` integrates the dynamics from
the planned initial state under the planned (piecewise-linear) control with SciPy's
``solve_ivp`` and reports how far the simulated states drift from the plan, together with the
largest collocation defect and a per-interval error estimate (the dynamics residual of the
interpolant, ``|d/dt x_spline - f(x_spline, u, t)|``, integrated over each interval by Gauss
quadrature, as OptimTraj does).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import Result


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
    method: str = "DOP853",
    rtol: float = 1e-9,
    atol: float = 1e-10,
    samples: int = 20,
) -> Verification:
    """Re-simulate ``result`` under ``ocp.dynamics``; ``samples`` output points per interval.

    The control is the plan's piecewise-linear interpolant, so each interval is integrated on
    its own (continuing from the simulated state) to keep the integrator off the control's
    kinks. ``segment_error[k, i]`` is the integral over interval ``k`` of
    ``|d/dt x_spline_i - f_i(x_spline, u, t)|`` (7-point Gauss-Legendre)."""
    if result.x.shape[1] != ocp.nx or result.u.shape[1] != ocp.nu:
        raise ParameterError("the result does not belong to this problem (state/control sizes)")
    f = ocp.f

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(f(x, result.control(t), t)).ravel()

    jac_fn = ca.Function(
        "jac_x",
        [f.mx_in(0), f.mx_in(1), f.mx_in(2)],
        [ca.jacobian(f(f.mx_in(0), f.mx_in(1), f.mx_in(2)), f.mx_in(0))],
    )

    def jac(t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(jac_fn(x, result.control(t), t))

    times: list[np.ndarray] = [result.t[:1]]
    states: list[np.ndarray] = [result.x[:1]]
    x = np.array(result.x[0], dtype=float)
    for k in range(result.knots - 1):
        ta, tb = float(result.t[k]), float(result.t[k + 1])
        t_eval = np.linspace(ta, tb, samples + 1)[1:]
        kwargs: dict[str, Any] = {"jac": jac} if method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(
            rhs, (ta, tb), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol, **kwargs
        )
        if not sol.success:
            raise PlanInfeasible(
                f"re-simulation failed in interval {k} (t={ta:.4g} s): {sol.message}"
            )
        times.append(sol.t)
        states.append(sol.y.T)
        x = sol.y[:, -1]
    t_all = np.concatenate(times)
    x_sim = np.vstack(states)
    err = np.abs(x_sim - result.state(t_all))
    worst = np.argmax(err, axis=0)
    deviations = tuple(
        StateDeviation(name, float(err[worst[i], i]), float(t_all[worst[i]]))
        for i, name in enumerate(result.state_names)
    )
    return Verification(
        integrator=method,
        rtol=rtol,
        atol=atol,
        max_defect=result.max_defect,
        deviations=deviations,
        segment_error=segment_errors(result, ocp),
        t=t_all,
        x_sim=x_sim,
    )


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
