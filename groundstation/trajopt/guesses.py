"""Initial guesses for a transcription: linear, from arrays, or from an earlier result."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.errors import ParameterError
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


@dataclass(frozen=True)
class ArrayGuess:
    """Samples ``t`` (M,), ``x`` (M, nx), ``u`` (M, nu) resampled linearly onto the knots. The
    samples' span ``[t[0], t[-1]]`` is stretched onto ``[t0, tf]``; ``tf`` defaults to
    ``t[-1]``."""

    t: Sequence[float] | np.ndarray
    x: Sequence[Sequence[float]] | np.ndarray
    u: Sequence[Sequence[float]] | np.ndarray
    tf: float | None = None


Guess = LinearGuess | ArrayGuess | Result


def _resample(s_src: np.ndarray, values: np.ndarray, s_new: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(s_new, s_src, values[:, j]) for j in range(values.shape[1])])


def knot_guess(
    ocp: OptimalControlProblem, knots: int, guess: Guess | None
) -> tuple[np.ndarray, np.ndarray, float]:
    """``(x (N, nx), u (N, nu), tf)`` for the knots of a uniform grid, clipped to the bounds."""
    nx, nu = ocp.nx, ocp.nu
    s = np.linspace(0.0, 1.0, knots)
    if guess is None:
        lo, hi = ocp.state_bounds(knots)
        both = np.isfinite(lo) & np.isfinite(hi)
        x = np.zeros_like(lo)
        x[both] = 0.5 * (lo[both] + hi[both])
        u = np.zeros((knots, nu))
        tf = ocp.tf_guess
    elif isinstance(guess, LinearGuess):
        x0 = np.broadcast_to(np.asarray(guess.x0, dtype=float), (nx,))
        xf = np.broadcast_to(np.asarray(guess.xf, dtype=float), (nx,))
        x = x0[None, :] + s[:, None] * (xf - x0)[None, :]
        u = np.tile(np.broadcast_to(np.asarray(guess.u, dtype=float), (nu,)), (knots, 1))
        tf = ocp.tf_guess if guess.tf is None else float(guess.tf)
    elif isinstance(guess, ArrayGuess):
        t = np.asarray(guess.t, dtype=float)
        xs = np.asarray(guess.x, dtype=float).reshape(t.size, nx)
        us = np.asarray(guess.u, dtype=float).reshape(t.size, nu)
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise ParameterError("an ArrayGuess needs at least 2 strictly increasing times")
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
    lo_t, hi_t = ocp.tf_bounds
    tf = float(np.clip(tf, lo_t, hi_t))
    xlo, xhi = ocp.state_bounds(knots)
    ulo, uhi = ocp.control_bounds(knots)
    return np.clip(x, xlo, xhi), np.clip(u, ulo, uhi), tf
