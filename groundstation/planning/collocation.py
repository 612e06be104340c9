"""Hermite-Simpson direct collocation (the paper's eq. 5-7), generic in the dynamics.

States and controls live at ``N`` uniformly spaced knots (``h = (tf - t0) / (N - 1)``, ``tf``
a decision variable when free). Per interval, the midpoint state is eq. 5, the midpoint control
the average, and the defect eq. 7 ``zeta = f_mid - xdot_mid`` must vanish. The per-interval
functions are built once in SX and ``map``-ped over the intervals; see :class:`HermiteSimpson`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.planning.ocp import OptimalControlProblem
from groundstation.planning.result import Progress, Result


@dataclass(frozen=True)
class LinearGuess:
    """Initial guess by linear interpolation from ``x0`` to ``xf``; controls constant ``u``
    (scalar or ``nu`` values); ``tf`` defaults to the problem's guess."""

    x0: Sequence[float]
    xf: Sequence[float]
    u: float | Sequence[float] = 0.0
    tf: float | None = None


@dataclass(frozen=True)
class ArrayGuess:
    """Initial guess from samples: ``t`` (M,), ``x`` (M, nx), ``u`` (M, nu), resampled linearly
    onto the knots (``t`` is rescaled to the new horizon when ``tf`` differs)."""

    t: Sequence[float] | np.ndarray
    x: Sequence[Sequence[float]] | np.ndarray
    u: Sequence[Sequence[float]] | np.ndarray
    tf: float | None = None


Guess = LinearGuess | ArrayGuess | Result
ProgressFn = Callable[[Progress], Any]


class HermiteSimpson:
    """Hermite-Simpson transcription and solve.

    ``knots``: number of knots N (N-1 intervals). ``solver``: ``"ipopt"`` (default) or
    ``"fatrop"``. ``solver_options``: passed to the solver plugin (IPOPT options without the
    ``ipopt.`` prefix, e.g. ``{"max_iter": 500, "tol": 1e-8}``). ``hessian``: ``"exact"`` or
    ``"limited-memory"``. ``jit``: compile the per-interval functions with the system C compiler
    (cached under ``~/.cache/b2gs/jit`` keyed by a hash of the generated code).
    ``progress``: called with a :class:`Progress` each iteration. ``violation_tol``: a group is
    reported as violated when it exceeds this.
    """

    def __init__(
        self,
        knots: int = 101,
        *,
        solver: str = "ipopt",
        solver_options: Mapping[str, Any] | None = None,
        hessian: str = "exact",
        jit: bool = False,
        progress: ProgressFn | None = None,
        violation_tol: float = 1e-6,
    ) -> None:
        self.knots = knots
        self.solver = solver
        self.solver_options = dict(solver_options or {})
        self.hessian = hessian
        self.jit = jit
        self.progress = progress
        self.violation_tol = violation_tol

    def solve(
        self, ocp: OptimalControlProblem, guess: Guess | None = None, *, check: bool = False
    ) -> Result:
        """Transcribe (or reuse the cached transcription of) ``ocp`` and solve from ``guess``
        (a :class:`LinearGuess`, an :class:`ArrayGuess`, an earlier :class:`Result` as a warm
        start, or ``None``: states at the midpoint of their bounds or 0, controls 0).
        With ``check``, a failed solve raises :class:`groundstation.errors.PlanInfeasible`."""
        raise NotImplementedError
