"""Initial guesses for a transcription: linear, from arrays, or from an earlier result."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.bounds import checked_values
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import Result


@dataclass(frozen=True)
class LinearGuess:
    """States linearly interpolated from ``x0`` to ``xf``; controls constant ``u`` (scalar or
    ``nu`` values); ``tf`` defaults to the problem's guess (the paper's initial guess)."""

    x0: Sequence[float]
    xf: Sequence[float]
    u: float | Sequence[float] = 0.0
    tf: float | None = None

    def __post_init__(self) -> None:
        for name in ("x0", "xf", "u", "tf"):
            _finite(f"LinearGuess {name}", getattr(self, name))


@dataclass(frozen=True)
class ArrayGuess:
    """Samples ``t`` (M,), ``x`` (M, nx), ``u`` (M, nu) resampled linearly onto the knots. The
    samples' span ``[t[0], t[-1]]`` is stretched onto ``[t0, tf]``; ``tf`` defaults to
    ``t[-1]``."""

    t: Sequence[float] | np.ndarray
    x: Sequence[Sequence[float]] | np.ndarray
    u: Sequence[Sequence[float]] | np.ndarray
    tf: float | None = None

    def __post_init__(self) -> None:
        for name in ("t", "x", "u", "tf"):
            _finite(f"ArrayGuess {name}", getattr(self, name))


def _finite(what: str, value: object) -> None:
    """Refuse a non-numeric, NaN or infinite guess value at construction, naming it."""
    if value is None:
        return
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{what}: expected numbers, got {value!r}") from exc
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))
        first = tuple(bad[0].tolist())
        raise ParameterError(f"{what}: {float(arr[first])} at index {first}")


Guess = LinearGuess | ArrayGuess | Result


def _check_finite(
    what: str, x: np.ndarray, u: np.ndarray, tf: float, ocp: OptimalControlProblem
) -> None:
    """A NaN or inf in a guess is named here rather than left for the solver to report as an
    invalid number at its first iterate."""
    if not np.isfinite(tf):
        raise ParameterError(f"initial guess ({what}): final time {tf!r} is not finite")
    for arr, names in ((x, ocp.state_names), (u, ocp.control_names)):
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            k, i = (int(v) for v in bad[0])
            raise ParameterError(
                f"initial guess ({what}): {names[i]} is {float(arr[k, i])} at knot {k} "
                f"({len(bad)} non-finite value(s))"
            )


def _resample(s_src: np.ndarray, values: np.ndarray, s_new: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(s_new, s_src, values[:, j]) for j in range(values.shape[1])])


def knot_guess(
    ocp: OptimalControlProblem, knots: int, guess: Guess | None
) -> tuple[np.ndarray, np.ndarray, float]:
    """``(x (N, nx), u (N, nu), tf)`` for the knots of a uniform grid, clipped to the bounds."""
    nx, nu = ocp.nx, ocp.nu
    states, controls = tuple(ocp.state_names), tuple(ocp.control_names)
    s = np.linspace(0.0, 1.0, knots)
    if guess is None:
        lo, hi = ocp.state_bounds(knots)
        both = np.isfinite(lo) & np.isfinite(hi)
        x = np.zeros_like(lo)
        x[both] = 0.5 * (lo[both] + hi[both])
        u = np.zeros((knots, nu))
        tf = ocp.tf_guess
    elif isinstance(guess, LinearGuess):
        x0 = checked_values("LinearGuess x0", guess.x0, nx, states)
        xf = checked_values("LinearGuess xf", guess.xf, nx, states)
        if np.ndim(guess.x0) == 0 or np.ndim(guess.xf) == 0:
            raise ParameterError(f"LinearGuess x0 and xf need one value per state {list(states)}")
        x = x0[None, :] + s[:, None] * (xf - x0)[None, :]
        u = np.tile(checked_values("LinearGuess u", guess.u, nu, controls), (knots, 1))
        tf = ocp.tf_guess if guess.tf is None else float(guess.tf)
    elif isinstance(guess, ArrayGuess):
        t = np.asarray(guess.t, dtype=float)
        xs = np.asarray(guess.x, dtype=float)
        us = np.asarray(guess.u, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(~(np.diff(t) > 0)):
            raise ParameterError("an ArrayGuess needs at least 2 strictly increasing times")
        if nu == 0 and us.size == 0:
            us = np.zeros((t.size, 0))
        for what, arr, width in (("x", xs, nx), ("u", us, nu)):
            if arr.shape != (t.size, width):
                raise ParameterError(
                    f"ArrayGuess {what} has shape {arr.shape}; expected {(t.size, width)} "
                    f"({t.size} samples of {width} values)"
                )
        s_src = (t - t[0]) / (t[-1] - t[0])
        x = _resample(s_src, xs, s)
        u = _resample(s_src, us, s) if nu else np.zeros((knots, 0))
        tf = float(t[-1]) if guess.tf is None else float(guess.tf)
    elif isinstance(guess, Result):
        if guess.x.shape[1] != nx or guess.u.shape[1] != nu:
            raise ParameterError(
                f"warm start has {guess.x.shape[1]} states and {guess.u.shape[1]} controls; "
                f"the problem has {nx} and {nu}"
            )
        if guess.knots == knots:
            x, u = np.array(guess.x), np.array(guess.u)
        else:
            t_new = guess.t[0] + s * (guess.t[-1] - guess.t[0])
            x = np.atleast_2d(guess.state(t_new))
            u = np.atleast_2d(guess.control(t_new)) if nu else np.zeros((knots, 0))
        tf = guess.tf
    else:
        raise ParameterError(f"unsupported initial guess of type {type(guess).__name__}")
    if not ocp.free_time:
        tf = float(ocp.tf_guess)
    _check_finite(type(guess).__name__ if guess is not None else "default guess", x, u, tf, ocp)
    lo_t, hi_t = ocp.tf_bounds
    tf = float(np.clip(tf, lo_t, hi_t))
    xlo, xhi = ocp.state_bounds(knots)
    ulo, uhi = ocp.control_bounds(knots)
    return np.clip(x, xlo, xhi), np.clip(u, ulo, uhi), tf
