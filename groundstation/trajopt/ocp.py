"""Optimal control problems, independent of any transcription.

An :class:`OptimalControlProblem` holds the dynamics ``xdot = f(x, u, t)``, the time horizon
(fixed, or free with :class:`FreeTime`), bounds, named constraint groups and the cost. It knows
nothing about knots or solvers: a method such as
:class:`groundstation.trajopt.collocation.HermiteSimpson` transcribes it. Nothing here is
specific to any vehicle.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError

#: ``(x, u, t) -> expression`` for path, integral and running-cost terms.
StageFn = Callable[[Any, Any, Any], Any]
#: ``(x0, xf, t0, tf) -> expression`` for boundary constraints.
BoundaryFn = Callable[[Any, Any, Any, Any], Any]
#: ``(xf, tf) -> expression`` for the terminal cost.
TerminalFn = Callable[[Any, Any], Any]

Quadrature = Literal["trapezoid", "simpson"]
BoundsLike = Sequence[float] | Mapping[str, float] | float | None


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


@dataclass(frozen=True)
class CostTerm:
    """A running cost ``weight * integral of fn(x, u, t) dt`` with its quadrature rule."""

    fn: StageFn
    quadrature: Quadrature = "trapezoid"
    weight: float = 1.0


@dataclass
class _Bounds:
    lower: np.ndarray
    upper: np.ndarray
    initial: tuple[np.ndarray, np.ndarray] | None = None
    final: tuple[np.ndarray, np.ndarray] | None = None


@dataclass
class OptimalControlProblem:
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
        inf = np.full(self.nx, np.inf)
        self._xb = _Bounds(-inf.copy(), inf.copy())
        infu = np.full(self.nu, np.inf)
        self._ub = _Bounds(-infu.copy(), infu.copy())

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
    def _vector(
        self, what: str, values: BoundsLike, names: Sequence[str], fill: float
    ) -> np.ndarray:
        n = len(names)
        if values is None:
            return np.full(n, fill)
        if isinstance(values, Mapping):
            out = np.full(n, fill)
            for key, val in values.items():
                if key not in names:
                    raise ParameterError(f"{what}: unknown name {key!r}; known: {list(names)}")
                out[list(names).index(key)] = checked_values(f"{what}[{key!r}]", val, 1)[0]
            return out
        return checked_values(what, values, n, names)

    def _set_bounds(
        self,
        method: str,
        *,
        target: _Bounds,
        names: Sequence[str],
        lower: BoundsLike,
        upper: BoundsLike,
        at: str,
    ) -> None:
        if at not in ("all", "initial", "final"):
            raise ParameterError(f"{method}: 'at' must be 'all', 'initial' or 'final', not {at!r}")
        lo = self._vector(f"{method}(lower)", lower, names, -np.inf)
        hi = self._vector(f"{method}(upper)", upper, names, np.inf)
        bad = [names[int(i)] for i in np.flatnonzero(lo > hi)]
        if bad:
            raise ParameterError(f"{method}: lower bound above upper bound for {bad}")
        if at == "all":
            target.lower, target.upper = lo, hi
        elif at == "initial":
            target.initial = (lo, hi)
        else:
            target.final = (lo, hi)
        self.version += 1

    def bound_states(
        self, lower: BoundsLike = None, upper: BoundsLike = None, *, at: str = "all"
    ) -> None:
        """Simple bounds on the states at every knot (``at="all"``), or an override at the first
        (``"initial"``) or last (``"final"``) knot. ``lower``/``upper`` are a sequence of ``nx``
        values, a scalar, or a mapping ``{state name: value}`` (others unbounded); ``+-inf``
        allowed. Violations are reported as ``"bound <state name>"``."""
        self._set_bounds(
            "bound_states", target=self._xb, names=self.state_names, lower=lower, upper=upper, at=at
        )

    def bound_controls(
        self, lower: BoundsLike = None, upper: BoundsLike = None, *, at: str = "all"
    ) -> None:
        """Simple bounds on the controls; same conventions as :meth:`bound_states`."""
        self._set_bounds(
            "bound_controls",
            target=self._ub,
            names=self.control_names,
            lower=lower,
            upper=upper,
            at=at,
        )

    def state_bounds(self, knots: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-knot state bounds as two ``(knots, nx)`` arrays."""
        return self._per_knot(self._xb, knots)

    def control_bounds(self, knots: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-knot control bounds as two ``(knots, nu)`` arrays."""
        return self._per_knot(self._ub, knots)

    @staticmethod
    def _per_knot(b: _Bounds, knots: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.tile(b.lower, (knots, 1))
        hi = np.tile(b.upper, (knots, 1))
        if b.initial is not None:
            lo[0], hi[0] = b.initial
        if b.final is not None:
            lo[-1], hi[-1] = b.final
        return lo, hi

    # ----------------------------------------------------------------- constraint groups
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
        _check_quadrature(f"constraint {name!r}", quadrature)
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

    # ----------------------------------------------------------------- cost
    def running_cost(
        self, fn: StageFn, *, quadrature: Quadrature = "trapezoid", weight: float = 1.0
    ) -> None:
        """Add ``weight * integral of fn(x, u, t) dt``: by the trapezoid rule on the knots
        (the paper's eq. 9) or by Simpson's rule using the Hermite-Simpson midpoints."""
        _check_quadrature("running cost", quadrature)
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


def _check_quadrature(what: str, quadrature: str) -> None:
    if quadrature not in ("trapezoid", "simpson"):
        raise ParameterError(
            f"{what}: quadrature must be 'trapezoid' or 'simpson', not {quadrature!r}"
        )


def checked_values(
    what: str, values: Any, size: int, labels: Sequence[str] | None = None
) -> np.ndarray:
    """``values`` as ``size`` floats: one scalar (the same value for all) or exactly ``size``
    values. A sequence of another length (one value for two states, say) is refused rather
    than broadcast, and so is NaN (infinite values mean "unbounded"), naming ``what``."""
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{what}: expected numbers, got {values!r}") from exc
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    elif arr.ndim != 1 or arr.size != size:
        per = f" ({', '.join(labels)})" if labels else ""
        raise ParameterError(
            f"{what}: {arr.size} value(s) of shape {arr.shape} for {size} entries{per}; give "
            f"exactly {size} or one scalar"
        )
    nan = np.flatnonzero(np.isnan(arr))
    if nan.size:
        where = labels[int(nan[0])] if labels else f"entry {int(nan[0])}"
        raise ParameterError(f"{what}: NaN for {where}")
    return arr
