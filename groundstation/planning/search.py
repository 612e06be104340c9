"""The search over the final time of a maneuver whose cost is smooth in ``t_f`` only once the
rest is optimized (each evaluation a fixed-``t_f`` solve).

On a grid that scales with ``t_f`` the flapping phase of every knot moves with ``t_f``, so a
local solver cannot slide ``t_f`` across flap cycles (with ``t_f`` free in one NLP, IPOPT
stopped within 0.03 s of every guess). The optimal cost at fixed ``t_f`` is, with the
launch's terminal conditions, smooth to about 1 % and unimodal on the interval of final
times where the target can be met at all. :func:`minimize_tf`:

1. starts at the guess clipped into the feasible interval ``[lo, hi]`` (the interval comes
   from the reach profile, :mod:`groundstation.planning.reach`, not from a window around
   the guess); should that solve fail, scans outwards from it, one flap period at a time on
   alternate sides, for the first ``t_f`` that succeeds;
2. walks downhill in steps of one flap period (one period, not more: warm-started steps are
   cheap, a longer one overshoots into the steep short-flight side) until the cost rises,
   which brackets the minimum ``a < b < c``, ``J(b) < J(a), J(c)``; a bound where the cost
   still falls is the optimum;
3. narrows the bracket by Brent's method (:func:`brent`: parabolic steps through the three
   best points, safeguarded by golden sections, R. Brent, *Algorithms for Minimization
   without Derivatives*, 1973, ch. 5; what :func:`scipy.optimize.minimize_scalar` does,
   written here because importing SciPy's optimizer costs more than a whole launch solve)
   to a tolerance ``tol`` in ``t_f``.

A ``t_f`` where the solve fails counts as worse than any success (a wall the bracket keeps
away from); every evaluation is kept as a :class:`~groundstation.planning.maneuver.Trial`, so
a search where nothing succeeds says which ``t_f`` were tried and what each violated.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.planning.maneuver import Trial
from groundstation.trajopt.result import Result

#: a failed evaluation's value: above any success, and rising with its violation so that
#: among failures the search still moves towards the less violated side
FAILED = 1e6


@dataclass(frozen=True)
class SearchResult:
    best: Result | None
    trials: tuple[Trial, ...]


def violation(r: Result) -> float:
    return max((v.max_violation for v in r.violations), default=0.0)


def trial(r: Result, tf: float) -> Trial:
    worst = "; ".join(str(v) for v in r.violations[:2]) or r.message
    return Trial(r.knots, tf, r.success, r.cost, r.iterations, "" if r.success else worst)


def minimize_tf(
    solve: Callable[[float], Result],
    *,
    lo: float,
    hi: float,
    guess: float,
    step: float,
    tol: float,
    on_trial: Callable[[Trial], None] | None = None,
) -> SearchResult:
    """Minimize the cost of ``solve(tf)`` over ``[lo, hi]`` (see the module docstring)."""
    results: dict[float, Result] = {}
    trials: list[Trial] = []

    def clip(t: float) -> float:
        return round(min(max(float(t), lo), hi), 4)

    def f(t: float) -> float:
        t = clip(t)
        if t not in results:
            r = solve(t)
            results[t] = r
            trials.append(trial(r, t))
            if on_trial is not None:
                on_trial(trials[-1])
        r = results[t]
        return r.cost if r.success else FAILED + abs(r.cost) + 1e3 * violation(r)

    b = clip(guess)
    if f(b) >= FAILED:
        first = _first_success(f, b, lo=lo, hi=hi, step=step, clip=clip)
        if first is None:
            return SearchResult(None, tuple(trials))
        b = first
    down, up = clip(b - step), clip(b + step)
    bracket: tuple[float, float, float] | None = None
    if down != b and f(down) < f(b):
        c, direction = down, -step
    elif up != b and f(up) < f(b):
        c, direction = up, step
    else:
        bracket = (down, b, up)
    if bracket is None:
        a = b
        while f(c) < f(b):
            a, b = b, c
            nxt = clip(c + direction)
            if nxt == c:  # still falling at the bound: the bound is the optimum
                break
            c = nxt
        if f(c) >= f(b):
            bracket = (min(a, c), b, max(a, c))
    if bracket is not None and bracket[0] < bracket[1] < bracket[2]:
        brent(f, bracket, tol=tol)
    ok = {t: r for t, r in results.items() if r.success}
    best = ok[min(ok, key=lambda t: ok[t].cost)] if ok else None
    return SearchResult(best, tuple(trials))


def _first_success(
    f: Callable[[float], float],
    start: float,
    *,
    lo: float,
    hi: float,
    step: float,
    clip: Callable[[float], float],
) -> float | None:
    k = 1
    while start - k * step >= lo - step or start + k * step <= hi + step:
        for t in (start + k * step, start - k * step):
            if lo - step < t < hi + step and f(clip(t)) < FAILED:
                return clip(t)
        k += 1
    return None


GOLDEN = (3 - math.sqrt(5)) / 2  # 0.382: the golden section of an interval


def brent(
    f: Callable[[float], float],
    bracket: tuple[float, float, float],
    *,
    tol: float,
    maxiter: int = 12,
) -> float:
    """Brent's minimization of ``f`` inside ``a < b < c`` with ``f(b) < f(a), f(c)``: a
    parabola through the three best points gives the next point when it falls inside the
    bracket and moves less than half the step before last, else a golden section of the
    larger half; stops when the bracket around the best point is within ``2 tol``. Returns
    the best point (``f`` is expected to cache its values)."""
    a, x, c = bracket
    w = v = x
    fx = fw = fv = f(x)
    d = e = 0.0
    for _ in range(maxiter):
        m = 0.5 * (a + c)
        if abs(x - m) <= 2 * tol - 0.5 * (c - a):
            break
        parabolic = False
        if abs(e) > tol:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2 * (q - r)
            if q > 0:
                p = -p
            q = abs(q)
            if abs(p) < abs(0.5 * q * e) and q * (a - x) < p < q * (c - x):
                e, d = d, p / q
                parabolic = True
                if (x + d) - a < 2 * tol or c - (x + d) < 2 * tol:
                    d = tol if x < m else -tol
        if not parabolic:
            e = (c - x) if x < m else (a - x)
            d = GOLDEN * e
        u = x + (d if abs(d) >= tol else math.copysign(tol, d))
        fu = f(u)
        if fu <= fx:
            if u < x:
                c = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                c = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
    return x
