"""Named constraint groups of an optimal control problem.

A :class:`ConstraintGroup` is one named set of rows ``lower <= g <= upper``: a boundary
condition on ``(x0, xf, t0, tf)``, a path constraint at every knot (and midpoint), or an
integral over a :class:`Window`. :class:`NamedConstraints` holds the methods of
:class:`~groundstation.trajopt.ocp.OptimalControlProblem` that build, check and register them
(``boundary``, ``initial_equal``, ``final_near``, ``path``, ``integral_constraint``, ...); the
names are what a failed solve reports as violated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.bounds import checked_values

#: ``(x, u, t) -> expression`` for path, integral and running-cost terms.
StageFn = Callable[[Any, Any, Any], Any]
#: ``(x0, xf, t0, tf) -> expression`` for boundary constraints.
BoundaryFn = Callable[[Any, Any, Any, Any], Any]

Quadrature = Literal["trapezoid", "simpson"]


@dataclass(frozen=True)
class Window:
    """A time window ``[ta, tb]`` over which an integral constraint is taken.

    ``kind`` is ``"between"`` (absolute times ``a, b``), ``"fraction"`` (``t0 + a (tf - t0)`` to
    ``t0 + b (tf - t0)``) or ``"last"`` (the last ``a`` seconds: ``[tf - a, tf]``). With a free
    final time the window moves with ``tf``.
    """

    kind: Literal["between", "fraction", "last"]
    a: float
    b: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            raise ParameterError(f"Window.{self.kind}: values must be finite: {self.a}, {self.b}")
        if self.kind == "last" and not self.a > 0:
            raise ParameterError(f"Window.last: the duration must be > 0, got {self.a}")
        if self.kind != "last" and not self.a < self.b:
            raise ParameterError(f"Window.{self.kind}: start {self.a} must be before stop {self.b}")

    @classmethod
    def between(cls, ta: float, tb: float) -> Window:
        return cls("between", float(ta), float(tb))

    @classmethod
    def fraction(cls, start: float, stop: float = 1.0) -> Window:
        return cls("fraction", float(start), float(stop))

    @classmethod
    def last(cls, duration: float) -> Window:
        return cls("last", float(duration))

    def bounds(self, t0: Any, tf: Any) -> tuple[Any, Any]:
        """``(ta, tb)`` as expressions of ``t0`` and ``tf`` (floats or CasADi symbols)."""
        if self.kind == "between":
            return self.a, self.b
        if self.kind == "fraction":
            return t0 + self.a * (tf - t0), t0 + self.b * (tf - t0)
        return tf - self.a, tf


@dataclass(frozen=True)
class ConstraintGroup:
    """One named group of constraints ``lower <= g <= upper`` (``size`` rows)."""

    name: str
    kind: Literal["boundary", "path", "integral"]
    fn: Callable[..., Any]
    lower: np.ndarray
    upper: np.ndarray
    midpoints: bool = False
    window: Window | None = None
    average: bool = False
    quadrature: Quadrature = "trapezoid"

    @property
    def size(self) -> int:
        return int(self.lower.size)


class NamedConstraints:
    """The constraint-group methods of :class:`~groundstation.trajopt.ocp.OptimalControlProblem`
    (a base class: it keeps the groups in the problem's ``groups`` and bumps its ``version``)."""

    state_names: Sequence[str]
    groups: list[ConstraintGroup]
    version: int

    if TYPE_CHECKING:

        @property
        def nx(self) -> int: ...

        @property
        def nu(self) -> int: ...

    def add_group(self, group: ConstraintGroup) -> None:
        """Add a constraint group as it is (for a problem built from another's groups; the
        methods below build and check a group from a function and its bounds)."""
        if any(g.name == group.name for g in self.groups):
            raise ParameterError(f"a constraint group named {group.name!r} already exists")
        if group.lower.shape != group.upper.shape or group.lower.ndim != 1:
            raise ParameterError(f"constraint {group.name!r}: lower and upper must match in size")
        if np.isnan(group.lower).any() or np.isnan(group.upper).any():
            raise ParameterError(f"constraint {group.name!r}: bounds must not be NaN")
        if np.any(group.lower > group.upper):
            raise ParameterError(f"constraint {group.name!r}: lower bound above upper bound")
        self.groups.append(group)
        self.version += 1

    def _size_of(self, name: str, kind: str, fn: Callable[..., Any]) -> int:
        x, u, t = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("t")
        if kind == "boundary":
            expr = fn(x, ca.SX.sym("xf", self.nx), t, ca.SX.sym("tf"))
        else:
            expr = fn(x, u, t)
        size = int(ca.SX(expr).numel())
        if size == 0:
            raise ParameterError(f"constraint {name!r}: the function returns no value")
        return size

    @staticmethod
    def _limits(name: str, size: int, lower: Any, upper: Any) -> tuple[np.ndarray, ...]:
        lo = checked_values(f"constraint {name!r} lower", lower, size)
        hi = checked_values(f"constraint {name!r} upper", upper, size)
        return lo, hi

    def boundary(self, name: str, fn: BoundaryFn, lower: Any, upper: Any | None = None) -> None:
        """``lower <= fn(x0, xf, t0, tf) <= upper``; an equality when ``upper`` is omitted or
        equal to ``lower``. For a slack target ``|g - target| <= eps`` pass
        ``lower=target - eps, upper=target + eps``."""
        size = self._size_of(name, "boundary", fn)
        lo, hi = self._limits(name, size, lower, lower if upper is None else upper)
        if upper is None and not np.isfinite(lo).all():
            raise ParameterError(f"constraint {name!r}: an equality needs finite values")
        self.add_group(ConstraintGroup(name, "boundary", fn, lo, hi))

    def initial_equal(
        self, name: str, states: str | Sequence[str] | Sequence[int], value: Any
    ) -> None:
        """``x0[states] == value`` (states by name or index; one value per state, or a scalar
        for all of them)."""
        idx = self._indices(name, states)
        self.boundary(name, lambda x0, xf, t0, tf: x0[idx], value)

    def final_equal(
        self, name: str, states: str | Sequence[str] | Sequence[int], value: Any
    ) -> None:
        """``xf[states] == value``."""
        idx = self._indices(name, states)
        self.boundary(name, lambda x0, xf, t0, tf: xf[idx], value)

    def final_near(
        self, name: str, states: str | Sequence[str] | Sequence[int], target: Any, tolerance: Any
    ) -> None:
        """``|xf[states] - target| <= tolerance`` (the paper's slack final conditions)."""
        idx = self._indices(name, states)
        tgt = checked_values(f"constraint {name!r} target", target, len(idx))
        tol = checked_values(f"constraint {name!r} tolerance", tolerance, len(idx))
        if not (np.isfinite(tgt).all() and np.isfinite(tol).all() and (tol >= 0).all()):
            raise ParameterError(
                f"constraint {name!r}: target and tolerance must be finite, tolerance >= 0"
            )
        self.boundary(name, lambda x0, xf, t0, tf: xf[idx], tgt - tol, tgt + tol)

    def _indices(self, name: str, states: str | Sequence[str] | Sequence[int]) -> list[int]:
        items: list[str | int] = [states] if isinstance(states, str | int) else list(states)
        if not items:
            raise ParameterError(f"constraint {name!r}: no states given")
        out = []
        for s in items:
            if isinstance(s, int) and not isinstance(s, bool):
                if not 0 <= s < self.nx:
                    raise ParameterError(f"constraint {name!r}: state index {s} out of range")
                out.append(s)
            else:
                out.append(self.state_index(name, s))
        if len(set(out)) != len(out):
            raise ParameterError(f"constraint {name!r}: a state is named twice in {items}")
        return out

    def state_index(self, name: str, state: Any) -> int:
        if state not in self.state_names:
            raise ParameterError(
                f"constraint {name!r}: unknown state {state!r}; states are {list(self.state_names)}"
            )
        return self.state_names.index(state)

    def path(
        self,
        name: str,
        fn: StageFn,
        lower: Any,
        upper: Any,
        *,
        midpoints: bool = False,
    ) -> None:
        """``lower <= fn(x, u, t) <= upper`` at every knot (and every interval midpoint, using the
        Hermite-Simpson midpoint state, when ``midpoints``)."""
        size = self._size_of(name, "path", fn)
        lo, hi = self._limits(name, size, lower, upper)
        self.add_group(ConstraintGroup(name, "path", fn, lo, hi, midpoints=midpoints))

    def integral_constraint(
        self,
        name: str,
        fn: StageFn,
        lower: Any,
        upper: Any,
        *,
        over: Window | tuple[float, float] | None = None,
        average: bool = False,
        quadrature: Quadrature = "trapezoid",
    ) -> None:
        """``lower <= integral of fn(x, u, t) over the window <= upper``; divided by the window's
        length when ``average`` (e.g. a state averaged over the last cycle:
        ``over=Window.last(period), average=True``). ``over`` is a :class:`Window`, a tuple of
        absolute times, or ``None`` (the whole horizon). Intervals cut by a window edge count
        in proportion to their overlap."""
        size = self._size_of(name, "integral", fn)
        lo, hi = self._limits(name, size, lower, upper)
        check_quadrature(f"constraint {name!r}", quadrature)
        window = Window.between(*over) if isinstance(over, tuple) else over
        self.add_group(
            ConstraintGroup(
                name,
                "integral",
                fn,
                lo,
                hi,
                window=window,
                average=average,
                quadrature=quadrature,
            )
        )


def check_quadrature(what: str, quadrature: str) -> None:
    if quadrature not in ("trapezoid", "simpson"):
        raise ParameterError(
            f"{what}: quadrature must be 'trapezoid' or 'simpson', not {quadrature!r}"
        )
