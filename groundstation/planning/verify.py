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

import numpy as np

from groundstation.planning.ocp import OptimalControlProblem
from groundstation.planning.result import Result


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
        raise NotImplementedError


def verify(
    result: Result,
    ocp: OptimalControlProblem,
    *,
    method: str = "DOP853",
    rtol: float = 1e-9,
    atol: float = 1e-10,
    samples: int = 20,
) -> Verification:
    """Re-simulate ``result`` under ``ocp.dynamics``; ``samples`` output points per interval."""
    raise NotImplementedError
