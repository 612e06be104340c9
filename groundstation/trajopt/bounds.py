"""Simple bounds on a problem's variables, and the check of every numeric input.

:class:`SimpleBounds` holds the bounds of one set of variables (the states, or the controls)
at every knot, with overrides at the first and the last knot, as
:meth:`~groundstation.trajopt.ocp.OptimalControlProblem.bound_states` sets them.
:func:`checked_values` turns a scalar or a sequence into exactly ``size`` floats, refusing NaN
and wrong lengths by name (bounds, constraint limits, guesses).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.errors import ParameterError

BoundsLike = Sequence[float] | Mapping[str, float] | float | None


@dataclass
class SimpleBounds:
    """Bounds on the variables ``names`` at every knot, overridden at the first (``initial``)
    and last (``final``) knot when set."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    initial: tuple[np.ndarray, np.ndarray] | None = None
    final: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def unbounded(cls, names: Sequence[str]) -> SimpleBounds:
        inf = np.full(len(names), np.inf)
        return cls(tuple(names), -inf.copy(), inf.copy())

    def _vector(self, what: str, values: BoundsLike, fill: float) -> np.ndarray:
        names = self.names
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

    def set(self, method: str, *, lower: BoundsLike, upper: BoundsLike, at: str) -> None:
        """Set the bounds at every knot (``at="all"``) or the override at the first
        (``"initial"``) or last (``"final"``) knot; ``method`` names the caller in errors."""
        names = self.names
        if at not in ("all", "initial", "final"):
            raise ParameterError(f"{method}: 'at' must be 'all', 'initial' or 'final', not {at!r}")
        lo = self._vector(f"{method}(lower)", lower, -np.inf)
        hi = self._vector(f"{method}(upper)", upper, np.inf)
        bad = [names[int(i)] for i in np.flatnonzero(lo > hi)]
        if bad:
            raise ParameterError(f"{method}: lower bound above upper bound for {bad}")
        if at == "all":
            self.lower, self.upper = lo, hi
        elif at == "initial":
            self.initial = (lo, hi)
        else:
            self.final = (lo, hi)

    def per_knot(self, knots: int) -> tuple[np.ndarray, np.ndarray]:
        """The bounds as two ``(knots, len(names))`` arrays."""
        lo = np.tile(self.lower, (knots, 1))
        hi = np.tile(self.upper, (knots, 1))
        if self.initial is not None:
            lo[0], hi[0] = self.initial
        if self.final is not None:
            lo[-1], hi[-1] = self.final
        return lo, hi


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
