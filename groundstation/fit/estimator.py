"""Estimate model parameters from flights: multiple shooting, generalized Gauss-Newton.

The problem (:mod:`.problem`) is Bock's: the body state at every tick is an unknown, tied to
the next by the model, so an open-loop-unstable flight never blows the iterations up. Each
iteration linearizes residuals ``r + J dw`` and constraints ``c + C dw`` and solves the
equality-constrained least squares through its KKT system (sparse LU), then backtracks on the
merit ``1/2 |r|^2 + mu |c|_1``. A bound (``[fit]``) that a step would cross becomes active:
the parameter is held there and reported so.

**Standard errors.** At the solution the covariance of the unknowns is the top-left block
``M`` of the inverse KKT matrix (``M = Z (Z^T J^T J Z)^-1 Z^T``, ``Z`` a basis of the
constraints' null space: the Gauss-Newton Hessian with the nodes eliminated), scaled by the
residuals' own variance ``s^2 = |r|^2 / dof`` (1 when the readings are as noisy as the
datasheet says). Correlations come from the same block.

**Identifiability.** A parameter is identified when three standard errors are within
``max_relative_error`` (5 %) of its value. Before iterating, the information at the first
guess is screened: the least identified parameter is dropped (held at its prior value) until
the rest pass; after the fit the same test is made with the solution's standard errors, and a
parameter failing it is dropped and the fit repeated. A dropped parameter is returned without
a number, with the reason (its relative error, its strongest correlation).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from groundstation.errors import FitError
from groundstation.fit.data import FlightData
from groundstation.fit.model import IDX_PITCH, IDX_VX, IDX_VZ, FitModel
from groundstation.fit.problem import OFFSETS, Noise, Problem
from groundstation.planning.longitudinal import SCALES

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Options:
    max_iterations: int = 40
    tolerance: float = 1e-9  # on the step, relative to each unknown's scale
    constraint_tolerance: float = 1e-9
    #: identified: three standard errors within this fraction of the value
    max_relative_error: float = 0.05


@dataclass(frozen=True)
class FlightEstimate:
    """What the fit found for one flight's own unknowns (at its first node)."""

    name: str
    launch_speed_ms: float
    launch_speed_se: float
    launch_angle_deg: float  # flight-path angle of the velocity
    launch_angle_se_deg: float
    pitch_deg: float  # the body's pitch at the first node
    offsets: dict[str, float]
    samples: int
    window_s: float
    rms: dict[str, float]  # residual RMS per reading, in units of its sigma


@dataclass(frozen=True)
class Estimate:
    """The fit's answer (:func:`estimate`)."""

    names: tuple[str, ...]  # the parameters identified (estimated, or held at a bound)
    values: np.ndarray
    prior: np.ndarray
    se: np.ndarray
    correlation: np.ndarray
    at_bound: tuple[str, ...]
    unidentified: dict[str, str]  # name -> why the flights do not identify it
    flights: tuple[FlightEstimate, ...]
    iterations: int
    cost_before: float  # 1/2 |r|^2 of the first guess (the prior, flown from the launch)
    cost: float
    s2: float  # residual variance factor (1: the readings are as noisy as documented)
    dof: int
    seconds: float
    #: each flight's node states (body, per tick) at the solution
    trajectories: tuple[np.ndarray, ...] = field(repr=False, default=())
    #: flights left out, and why (too short to say anything)
    excluded: dict[str, str] = field(default_factory=dict)

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def fitted_scales(self, base: np.ndarray) -> np.ndarray:
        """All of ``SCALES`` with the identified ones replaced by their estimates."""
        k = np.array(base, dtype=float)
        for n, v in zip(self.names, self.values, strict=True):
            k[SCALES.index(n)] = v
        return k


def _kkt(J: sp.csr_matrix, C: sp.csr_matrix) -> spla.SuperLU:
    H = (J.T @ J).tocsc()
    return spla.splu(sp.bmat([[H, C.T], [C, None]], format="csc"))


def _covariance(J: sp.csr_matrix, C: sp.csr_matrix, wanted: Sequence[int]) -> np.ndarray:
    """Rows and columns ``wanted`` of ``M`` (module doc), for unit-variance residuals."""
    lu = _kkt(J, C)
    n = J.shape[1]
    size = n + C.shape[0]
    out = np.zeros((len(wanted), len(wanted)))
    for a, i in enumerate(wanted):
        e = np.zeros(size)
        e[i] = 1.0
        out[:, a] = lu.solve(e)[:n][list(wanted)]
    return out


def _solve(prob: Problem, w: np.ndarray, opts: Options, progress: Progress) -> tuple[
    np.ndarray, int, bool, list[int]
]:  # fmt: skip
    """Generalized Gauss-Newton iterations from ``w``: ``(w, iterations, converged, indices
    of the estimated parameters held at a bound)``."""
    nk, lo, hi = prob.lay.nk, prob.lower, prob.upper
    held: list[int] = []
    r, c, J, C = prob.evaluate(w, jacobians=True)
    for it in range(1, opts.max_iterations + 1):
        assert J is not None and C is not None
        if held:  # an active bound: the parameter stays where it is
            pin = sp.csr_matrix((np.ones(len(held)), (np.arange(len(held)), held)),
                                shape=(len(held), prob.lay.n))  # fmt: skip
            C_all, c_all = sp.vstack([C, pin]).tocsr(), np.concatenate([c, np.zeros(len(held))])
        else:
            C_all, c_all = C, c
        lu = _kkt(J, C_all)
        sol = lu.solve(np.concatenate([-(J.T @ r), -c_all]))
        dw, lam = sol[: prob.lay.n], sol[prob.lay.n :]
        scale = np.maximum(np.abs(w), 1.0)
        small = float(np.max(np.abs(dw) / scale)) < opts.tolerance
        if small and float(np.max(np.abs(c))) < opts.constraint_tolerance:
            return w, it, True, held  # the step is round-off: at the solution
        k_new = w[:nk] + dw[:nk]
        crossed = [i for i in range(nk) if i not in held and not lo[i] <= k_new[i] <= hi[i]]
        if crossed:  # the bounds crossed become active; linearize again there
            for i in crossed:
                w[i] = lo[i] if k_new[i] < lo[i] else hi[i]
                held.append(i)
            r, c, J, C = prob.evaluate(w, jacobians=True)
            continue
        mu = 1.1 * float(np.max(np.abs(lam))) if lam.size else 0.0
        merit0 = 0.5 * float(r @ r) + mu * float(np.abs(c).sum())
        slope = float((J.T @ r) @ dw) - mu * float(np.abs(c).sum())
        step = 1.0
        while True:
            w_try = w + step * dw
            r_t, c_t, _, _ = prob.evaluate(w_try, jacobians=False)
            merit = 0.5 * float(r_t @ r_t) + mu * float(np.abs(c_t).sum())
            if np.isfinite(merit) and merit <= merit0 + 1e-4 * step * min(slope, 0.0):
                break
            step *= 0.5
            if step < 1e-8:
                return w, it, False, held
        w = w_try
        r, c, J, C = prob.evaluate(w, jacobians=True)
        progress(
            f"  iteration {it}: cost {0.5 * float(r @ r):.6g}, "
            f"defects {float(np.max(np.abs(c))):.1e}"
            + (f", line search {step:g}" if step < 1 else "")
        )
    return w, opts.max_iterations, False, held


def _errors(prob: Problem, w: np.ndarray, s2: float) -> tuple[np.ndarray, np.ndarray]:
    """``(standard errors, correlation)`` of the estimated parameters at ``w``."""
    _, _, J, C = prob.evaluate(w, jacobians=True)
    assert J is not None and C is not None
    cov = _covariance(J, C, list(range(prob.lay.nk))) * s2
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return se, corr


def _worst(prob: Problem, w: np.ndarray, se: np.ndarray, opts: Options) -> int | None:
    """The estimated parameter least identified, when it fails the test (module doc)."""
    rel = 3.0 * se / np.maximum(np.abs(w[: prob.lay.nk]), 1e-12)
    i = int(np.argmax(rel))
    return i if rel[i] > opts.max_relative_error else None


def _too_short(model: FitModel, flights: Sequence[FlightData]) -> dict[str, str]:
    """Flights whose free flight is shorter than one wingbeat: the model's periodic forcing
    is not seen once, so they cannot tell the parameters apart (a few ticks still give
    small standard errors, of a biased answer)."""
    period = model.params.flap_period_s
    return {
        f.name: f"too short: {(f.nodes - 1) * f.dt_s:.2f} s of free flight after the release, "
        f"less than one wingbeat ({period:g} s)"
        for f in flights
        if (f.nodes - 1) * f.dt_s < period - 1e-9
    }


def _why(prob: Problem, w: np.ndarray, i: int, se: np.ndarray, corr: np.ndarray) -> str:
    """Why parameter ``i`` of ``prob`` is not identified, in words."""
    if se[i] >= 0.9 * prob.prior_sd[i]:
        return "these flights carry no information on it (its error is its weak prior's)"
    text = f"3 standard errors would be {300 * se[i] / abs(w[i]):.3g} % of its value"
    others = [j for j in range(prob.lay.nk) if j != i]
    if others:
        j = max(others, key=lambda j: abs(corr[i, j]))
        if abs(corr[i, j]) > 0.9:
            text += f" (correlation {corr[i, j]:+.3f} with {SCALES[prob.free[j]]})"
    return text


def _screen(  # noqa: PLR0917
    model: FitModel,
    flights: Sequence[FlightData],
    free: list[int],
    noise: Noise,
    acts: list[np.ndarray],
    opts: Options,
    unidentified: dict[str, str],
) -> list[int]:
    """The parameters identifiable at the first guess (documented noise); the others get
    their reason in ``unidentified``."""
    free = list(free)
    while free:
        prob = Problem(model, flights, free, noise, acts)
        w = prob.initial()
        se, corr = _errors(prob, w, 1.0)
        worst = _worst(prob, w, se, opts)
        if worst is None:
            break
        unidentified[SCALES[free[worst]]] = _why(prob, w, worst, se, corr)
        free.pop(worst)
    return free


def estimate(
    model: FitModel,
    flights: Sequence[FlightData],
    names: Sequence[str],
    *,
    noise: Noise | None = None,
    options: Options | None = None,
    progress: Progress = lambda _s: None,
) -> Estimate:
    """Estimate the scale factors ``names`` (a subset of ``SCALES``) from ``flights``; the
    others keep the parameter set's values. Raises :class:`FitError` when the iterations do
    not converge or no parameter is identifiable (nothing is returned then)."""
    t0 = time.perf_counter()
    noise = noise or Noise.vn100()
    opts = options or Options()
    unknown = [n for n in names if n not in SCALES]
    if unknown:
        raise FitError(f"cannot fit {unknown[0]!r}: the model's parameters are {list(SCALES)}")
    if not flights:
        raise FitError("no flights to fit")
    excluded = _too_short(model, flights)
    flights = [f for f in flights if f.name not in excluded]
    if not flights:
        raise FitError("; ".join(f"{n}: {why}" for n, why in excluded.items()))
    acts = [model.actuators(f.u, f.dt_s) for f in flights]
    unidentified: dict[str, str] = {}
    free = _screen(model, flights, [SCALES.index(n) for n in names], noise, acts, opts,
                   unidentified)  # fmt: skip
    iterations = 0
    while True:
        if not free:
            reasons = "; ".join(f"{n}: {why}" for n, why in unidentified.items())
            raise FitError(f"no parameter is identifiable from these flights ({reasons})")
        prob = Problem(model, flights, free, noise, acts)
        w = prob.initial()
        r0, _, _, _ = prob.evaluate(w, jacobians=False)
        progress(f"fitting {', '.join(SCALES[i] for i in free)} to {len(flights)} flight(s)")
        w, its, converged, held = _solve(prob, w, opts, progress)
        iterations += its
        if not converged:
            raise FitError(
                f"the fit did not converge in {its} iterations (nothing written): "
                "the model cannot follow these flights from any launch"
            )
        r, _, J, C = prob.evaluate(w, jacobians=True)
        assert J is not None and C is not None
        dof = max(r.size - (prob.lay.n - C.shape[0]), 1)
        s2 = float(r @ r) / dof
        se, corr = _errors(prob, w, s2)
        worst = _worst(prob, w, se, opts)
        if worst is None:
            break
        unidentified[SCALES[free[worst]]] = _why(prob, w, worst, se, corr)
        free.pop(worst)
    est = _result(prob, w, r, J, C, s2, dof, held, unidentified, iterations, r0, t0)
    return replace(est, excluded=excluded)


def _result(  # noqa: PLR0917
    prob: Problem,
    w: np.ndarray,
    r: np.ndarray,
    J: sp.csr_matrix,
    C: sp.csr_matrix,
    s2: float,
    dof: int,
    held: list[int],
    unidentified: dict[str, str],
    iterations: int,
    r0: np.ndarray,
    t0: float,
) -> Estimate:
    nk = prob.lay.nk
    launch = []
    for f in range(len(prob.flights)):
        launch += [prob.lay.node(f, 0, IDX_VX), prob.lay.node(f, 0, IDX_VZ)]
    cov = _covariance(J, C, list(range(nk)) + launch) * s2
    se = np.sqrt(np.maximum(np.diag(cov[:nk, :nk]), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[:nk, :nk] / np.outer(se, se)
    rms = prob.rms(r)
    flights = []
    for f, fl in enumerate(prob.flights):
        X = prob.nodes(w, f)
        vx, vz = X[0, IDX_VX], X[0, IDX_VZ]
        speed = math.hypot(vx, vz)
        g_speed = np.array([vx, vz]) / speed
        g_angle = np.array([-vz, vx]) / speed**2
        block = cov[nk + 2 * f : nk + 2 * f + 2, nk + 2 * f : nk + 2 * f + 2]
        flights.append(
            FlightEstimate(
                name=fl.name,
                launch_speed_ms=speed,
                launch_speed_se=float(np.sqrt(max(g_speed @ block @ g_speed, 0.0))),
                launch_angle_deg=math.degrees(math.atan2(vz, vx)),
                launch_angle_se_deg=math.degrees(math.sqrt(max(g_angle @ block @ g_angle, 0.0))),
                pitch_deg=math.degrees(X[0, IDX_PITCH]),
                offsets=dict(zip(OFFSETS, (float(v) for v in prob.offsets(w, f)), strict=True)),
                samples=fl.nodes,
                window_s=(fl.nodes - 1) * fl.dt_s,
                rms=rms[f],
            )
        )
    return Estimate(
        names=tuple(SCALES[i] for i in prob.free),
        values=w[:nk].copy(),
        prior=prob.prior[prob.free],
        se=se,
        correlation=corr,
        at_bound=tuple(SCALES[prob.free[i]] for i in held),
        unidentified=dict(unidentified),
        flights=tuple(flights),
        iterations=iterations,
        cost_before=0.5 * float(r0 @ r0),
        cost=0.5 * float(r @ r),
        s2=s2,
        dof=dof,
        seconds=time.perf_counter() - t0,
        trajectories=tuple(prob.nodes(w, f).copy() for f in range(len(prob.flights))),
    )
