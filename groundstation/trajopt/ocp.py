"""Optimal control problems, independent of any transcription.

An :class:`OptimalControlProblem` holds the dynamics ``xdot = f(x, u, t)``, the time horizon
(fixed, or free with :class:`FreeTime`), bounds, named constraint groups and the cost. It knows
nothing about knots or solvers: a method such as
:class:`groundstation.trajopt.collocation.HermiteSimpson` transcribes it. Nothing here is
specific to any vehicle. The constraint groups and their methods are
:mod:`groundstation.trajopt.constraints`, the simple bounds :mod:`groundstation.trajopt.bounds`.

User callables receive CasADi ``SX`` column vectors (``x`` of length ``nx``, ``u`` of length
``nu``, ``t`` scalar) and return an expression; use :meth:`OptimalControlProblem.index` to find
a state by name::

    ocp = OptimalControlProblem(f, ["p", "v"], ["a"], t0=0.0, tf=FreeTime(1.0, 0.1, 10.0))
    ocp.bound_controls(lower=[-1.0], upper=[1.0])
    ocp.initial_equal("start at rest", ["p", "v"], [0.0, 0.0])
    ocp.final_equal("stop at 1 m", ["p", "v"], [1.0, 0.0])
    ocp.terminal_cost(lambda xf, tf: tf)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.bounds import BoundsLike, SimpleBounds
from groundstation.trajopt.constraints import (
    ConstraintGroup,
    NamedConstraints,
    Quadrature,
    StageFn,
    check_quadrature,
)

#: ``(xf, tf) -> expression`` for the terminal cost.
TerminalFn = Callable[[Any, Any], Any]


@dataclass(frozen=True)
class FreeTime:
    """A free final time: a decision variable with an initial guess and bounds (seconds)."""

    guess: float
    lower: float = 0.0
    upper: float = math.inf

    def __post_init__(self) -> None:
        if not math.isfinite(self.guess):
            raise ParameterError(f"FreeTime guess must be finite, got {self.guess!r}")
        if math.isnan(self.lower) or math.isnan(self.upper):
            raise ParameterError(f"FreeTime bounds must not be NaN: [{self.lower}, {self.upper}]")
        if not self.lower <= self.guess <= self.upper:
            raise ParameterError(
                f"FreeTime guess {self.guess} is outside its bounds [{self.lower}, {self.upper}]"
            )


@dataclass(frozen=True)
class CostTerm:
    """A running cost ``weight * integral of fn(x, u, t) dt`` with its quadrature rule."""

    fn: StageFn
    quadrature: Quadrature = "trapezoid"
    weight: float = 1.0


@dataclass
class OptimalControlProblem(NamedConstraints):
    """``min  sum(running costs) + terminal cost``  subject to ``xdot = f(x, u, t)`` and groups.

    ``dynamics`` is a ``casadi.Function`` ``(x[nx], u[nu], t[1]) -> xdot[nx]`` (SX or MX inside;
    an MX function is expanded to SX when possible) or a Python callable taking SX symbols.
    ``tf`` is a float (fixed final time) or a :class:`FreeTime`.
    """

    dynamics: ca.Function | Callable[[ca.SX, ca.SX, ca.SX], Any]
    state_names: Sequence[str]
    control_names: Sequence[str]
    t0: float = 0.0
    tf: float | FreeTime = 1.0
    groups: list[ConstraintGroup] = field(default_factory=list, init=False)
    costs: list[CostTerm] = field(default_factory=list, init=False)
    terminal: list[TerminalFn] = field(default_factory=list, init=False)
    version: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.state_names = tuple(self.state_names)
        self.control_names = tuple(self.control_names)
        if len(set(self.state_names)) != len(self.state_names):
            raise ParameterError(f"duplicate state names in {self.state_names}")
        if len(set(self.control_names)) != len(self.control_names):
            raise ParameterError(f"duplicate control names in {self.control_names}")
        if self.nx == 0:
            raise ParameterError("an optimal control problem needs at least one state")
        if not math.isfinite(self.t0):
            raise ParameterError(f"t0 must be finite, got {self.t0!r}")
        if isinstance(self.tf, FreeTime):
            if self.tf.lower < self.t0:
                raise ParameterError(f"FreeTime lower bound {self.tf.lower} is before t0={self.t0}")
        elif not (math.isfinite(self.tf) and self.tf > self.t0):
            raise ParameterError(f"final time {self.tf} must be finite and after t0={self.t0}")
        self.f = self._dynamics_function()
        self._xb = SimpleBounds.unbounded(self.state_names)
        self._ub = SimpleBounds.unbounded(self.control_names)

    # ----------------------------------------------------------------- structure
    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def free_time(self) -> bool:
        return isinstance(self.tf, FreeTime)

    @property
    def tf_guess(self) -> float:
        return self.tf.guess if isinstance(self.tf, FreeTime) else float(self.tf)

    @property
    def tf_bounds(self) -> tuple[float, float]:
        if isinstance(self.tf, FreeTime):
            return self.tf.lower, self.tf.upper
        return float(self.tf), float(self.tf)

    def index(self, name: str) -> int:
        """Index of a state (or, failing that, a control) by name (controls are indexed in
        ``u``)."""
        if name in self.state_names:
            return self.state_names.index(name)
        if name in self.control_names:
            return self.control_names.index(name)
        raise ParameterError(
            f"unknown state or control {name!r}; states are {list(self.state_names)}, "
            f"controls are {list(self.control_names)}"
        )

    def _dynamics_function(self) -> ca.Function:
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        t = ca.SX.sym("t")
        dyn = self.dynamics
        if isinstance(dyn, ca.Function):
            if dyn.n_in() != 3 or dyn.n_out() < 1:
                raise ParameterError(
                    f"dynamics {dyn.name()!r} must take (x, u, t); it takes {dyn.n_in()} inputs"
                )
            sizes = (dyn.numel_in(0), dyn.numel_in(1), dyn.numel_in(2), dyn.numel_out(0))
            if sizes != (self.nx, self.nu, 1, self.nx):
                raise ParameterError(
                    f"dynamics {dyn.name()!r} has (x, u, t) -> xdot sizes {sizes}; "
                    f"expected {(self.nx, self.nu, 1, self.nx)}"
                )
            if dyn.is_a("MXFunction"):
                try:
                    dyn = dyn.expand()
                except RuntimeError as exc:
                    raise ParameterError(
                        f"dynamics {dyn.name()!r} is an MX function that cannot be expanded to "
                        f"SX (build it from SX symbols instead): {str(exc).splitlines()[-1]}"
                    ) from exc
            xdot = dyn(x, u, t)
        else:
            xdot = ca.vec(ca.SX(dyn(x, u, t)))
            if xdot.numel() != self.nx:
                raise ParameterError(
                    f"dynamics returned {xdot.numel()} derivatives for {self.nx} states"
                )
        return ca.Function("f", [x, u, t], [ca.vec(xdot)], ["x", "u", "t"], ["xdot"])

    # ----------------------------------------------------------------- bounds
    def bound_states(
        self, lower: BoundsLike = None, upper: BoundsLike = None, *, at: str = "all"
    ) -> None:
        """Simple bounds on the states at every knot (``at="all"``), or an override at the first
        (``"initial"``) or last (``"final"``) knot. ``lower``/``upper`` are a sequence of ``nx``
        values, a scalar, or a mapping ``{state name: value}`` (others unbounded); ``+-inf``
        allowed. Violations are reported as ``"bound <state name>"``."""
        self._xb.set("bound_states", lower=lower, upper=upper, at=at)
        self.version += 1

    def bound_controls(
        self, lower: BoundsLike = None, upper: BoundsLike = None, *, at: str = "all"
    ) -> None:
        """Simple bounds on the controls; same conventions as :meth:`bound_states`."""
        self._ub.set("bound_controls", lower=lower, upper=upper, at=at)
        self.version += 1

    def state_bounds(self, knots: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-knot state bounds as two ``(knots, nx)`` arrays."""
        return self._xb.per_knot(knots)

    def control_bounds(self, knots: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-knot control bounds as two ``(knots, nu)`` arrays."""
        return self._ub.per_knot(knots)

    # ----------------------------------------------------------------- cost
    def running_cost(
        self, fn: StageFn, *, quadrature: Quadrature = "trapezoid", weight: float = 1.0
    ) -> None:
        """Add ``weight * integral of fn(x, u, t) dt``: by the trapezoid rule on the knots
        (the paper's eq. 9) or by Simpson's rule using the Hermite-Simpson midpoints."""
        check_quadrature("running cost", quadrature)
        if not math.isfinite(weight):
            raise ParameterError(f"running cost: weight must be finite, got {weight!r}")
        if self._size_of("running cost", "path", fn) != 1:
            raise ParameterError("a running cost must return a scalar")
        self.add_cost(CostTerm(fn, quadrature, float(weight)))

    def add_cost(self, term: CostTerm) -> None:
        """Add a running-cost term as it is."""
        self.costs.append(term)
        self.version += 1

    def terminal_cost(self, fn: TerminalFn) -> None:
        """Add ``fn(xf, tf)`` (scalar) to the cost."""
        expr = ca.SX(fn(ca.SX.sym("xf", self.nx), ca.SX.sym("tf")))
        if expr.numel() != 1:
            raise ParameterError(f"terminal cost must be scalar, got {expr.numel()} values")
        self.terminal.append(fn)
        self.version += 1
