"""Frozen results of a transcribed optimal control problem.

:class:`Result` carries the knot values, the method's own interpolants (cubic Hermite states
built from the knot values and the knot derivatives ``f_k`` - the Hermite-Simpson polynomial -
and piecewise-linear controls), solver statistics and the named constraint violations evaluated
on the returned point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.errors import PlanInfeasible


@dataclass(frozen=True)
class Progress:
    """One solver iteration, as given to a ``progress`` callable.

    ``inf_pr`` is the largest constraint or bound violation at the iterate; ``inf_du`` is the
    dual infeasibility when the solver exposes it live (IPOPT through CasADi does not: ``nan``).
    """

    iteration: int
    cost: float
    inf_pr: float
    inf_du: float = math.nan


@dataclass(frozen=True)
class Step:
    """A long step starting (deriving or compiling a block, a solve of a search, a grid
    refinement), as given to a ``progress`` callable: ``text`` says what and, when known,
    for how long."""

    text: str


#: what a ``progress`` callable receives: a :class:`Step` or a solver iteration
ProgressEvent = Progress | Step
ProgressFn = Callable[[ProgressEvent], Any]


@dataclass(frozen=True)
class ConstraintViolation:
    """The largest violation of one named constraint group and where it happens."""

    name: str
    max_violation: float
    where: str

    def __str__(self) -> str:
        return f"{self.name}: violated by {self.max_violation:.3g} at {self.where}"


def format_violations(violations: Sequence[ConstraintViolation], top: int = 5) -> str:
    """The ``top`` largest violations as one human-readable line each."""
    worst = sorted(violations, key=lambda v: -v.max_violation)[:top]
    if not worst:
        return "no constraint is violated"
    lines = [str(v) for v in worst]
    rest = len(violations) - len(worst)
    if rest > 0:
        lines.append(f"... and {rest} more violated group(s)")
    return "\n".join(lines)


@dataclass(frozen=True)
class Result:
    """A solved (or failed) transcription. Arrays are read-only.

    ``t`` (N,), ``x`` (N, nx), ``u`` (N, nu), ``xdot`` (N, nx) the dynamics at the knots,
    ``x_mid`` / ``u_mid`` (N-1, ·) the Hermite-Simpson midpoints (eq. 5 and the control average),
    ``defects`` (N-1,) the largest absolute collocation defect (eq. 7) per interval.
    """

    success: bool
    status: str
    message: str
    iterations: int
    cost: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    xdot: np.ndarray
    x_mid: np.ndarray
    u_mid: np.ndarray
    defects: np.ndarray
    tf: float
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    violations: tuple[ConstraintViolation, ...] = ()
    build_seconds: float = 0.0
    solve_seconds: float = 0.0
    method: str = "hermite-simpson"
    solver: str = "ipopt"
    history: tuple[Progress, ...] = field(default=(), repr=False)
    #: the solver's final ``(lam_x, lam_g)`` (bound and constraint multipliers), for a
    #: primal-dual warm start of a neighbouring solve; ``None`` when not available
    multipliers: tuple[np.ndarray, np.ndarray] | None = field(
        default=None, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        for name in ("t", "x", "u", "xdot", "x_mid", "u_mid", "defects"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # ----------------------------------------------------------------- shape
    @property
    def knots(self) -> int:
        return int(self.t.size)

    @property
    def t0(self) -> float:
        return float(self.t[0])

    @property
    def max_defect(self) -> float:
        return float(np.max(self.defects)) if self.defects.size else 0.0

    # ----------------------------------------------------------------- interpolation
    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.knots - 2)
        h = self.t[k + 1] - self.t[k]
        s = (t - self.t[k]) / h
        return k, s, h

    def state(self, t: float | np.ndarray) -> np.ndarray:
        """States at time(s) ``t`` from the Hermite-Simpson cubic of each interval (exact at
        knots, equal to ``x_mid`` at midpoints). Shape ``(nx,)`` for a scalar ``t``, else
        ``(len(t), nx)``; ``t`` is clipped to ``[t0, tf]``."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s, h = self._locate(tt)
        s = s[:, None]
        h = h[:, None]
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        out = (
            h00 * self.x[k]
            + h10 * h * self.xdot[k]
            + h01 * self.x[k + 1]
            + h11 * h * self.xdot[k + 1]
        )
        return out[0] if np.ndim(t) == 0 else out

    def state_derivative(self, t: float | np.ndarray) -> np.ndarray:
        """Time derivative of :meth:`state` (the spline's, not the dynamics')."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s, h = self._locate(tt)
        s = s[:, None]
        h = h[:, None]
        d00 = (6 * s**2 - 6 * s) / h
        d10 = 3 * s**2 - 4 * s + 1
        d01 = (-6 * s**2 + 6 * s) / h
        d11 = 3 * s**2 - 2 * s
        out = d00 * self.x[k] + d10 * self.xdot[k] + d01 * self.x[k + 1] + d11 * self.xdot[k + 1]
        return out[0] if np.ndim(t) == 0 else out

    def control(self, t: float | np.ndarray) -> np.ndarray:
        """Controls at time(s) ``t``, piecewise linear between knots."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s, _ = self._locate(tt)
        s = s[:, None]
        out = (1 - s) * self.u[k] + s * self.u[k + 1]
        return out[0] if np.ndim(t) == 0 else out

    # ----------------------------------------------------------------- status
    def raise_for_status(self) -> Result:
        """Return ``self`` when the solve succeeded, else raise :class:`PlanInfeasible` naming the
        violated constraint groups."""
        if not self.success:
            raise PlanInfeasible(self.explain())
        return self

    def explain(self) -> str:
        """A few lines: solver status and the largest named violations."""
        head = (
            f"{self.method} ({self.solver}, {self.knots} knots) ended with {self.status}"
            f" after {self.iterations} iterations: {self.message}"
        )
        return head + "\n" + format_violations(self.violations)

    def to_dict(self, arrays: bool = False) -> dict[str, Any]:
        """A JSON-ready summary; with ``arrays`` also ``t``, ``x``, ``u``."""
        out: dict[str, Any] = {
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "solver": self.solver,
            "knots": self.knots,
            "iterations": self.iterations,
            "cost": self.cost,
            "t0": self.t0,
            "tf": self.tf,
            "max_defect": self.max_defect,
            "build_seconds": self.build_seconds,
            "solve_seconds": self.solve_seconds,
            "state_names": list(self.state_names),
            "control_names": list(self.control_names),
            "violations": [
                {"name": v.name, "max_violation": v.max_violation, "where": v.where}
                for v in self.violations
            ],
        }
        if arrays:
            out["t"] = self.t.tolist()
            out["x"] = self.x.tolist()
            out["u"] = self.u.tolist()
        return out
