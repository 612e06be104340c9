"""The launch maneuver (paper section III.B, eq. 9) on the partially feedback-linearized model.

B2 leaves the hand at ``v0`` (9 m/s) from the origin along its initial pitch (the optimizer
picks the pitch), tail at 0 and at rest, and must reach the desired altitude in straight,
sustainable flight before ``t_max``, spending as little tail acceleration as possible:

    minimise   sum_k h/2 (nu_k^2 + nu_{k+1}^2) + w_t t_f            (eq. 9, plus w_t t_f)
    subject to bounds on states, nu_DV and t_f (f1-f3); Hermite-Simpson defects (g1);
      p_x0 = p_z0 = dq_y0 = q_DV0 = dq_DV0 = 0,
      dp_x0 = v0 cos q_y0, dp_z0 = v0 sin q_y0                                    (g2);
      |p_z(t_f) - h| <= eps_z, |dp_z(t_f)| <= eps_vz                  (the paper's f4);
      over the last two flap cycles W = [t_f - 2T, t_f]:
        mean altitude          |mean_W p_z - h| <= eps_mean_z
        altitude trend         |mean_W c p_z|, |mean_W s p_z| <= eps_c T / (pi sqrt 2)
        pitch trend            |mean_W c q_y|, |mean_W s q_y| <= eps_q T / (pi sqrt 2)
      and the tail at rest at the end, |dq_DV(t_f)| <= eps_tail,
    with c(t) = cos(pi t / T), s(t) = sin(pi t / T).

**Why these terminal conditions.** With only ``p_z`` and ``dp_z`` constrained at ``t_f``, the
plan is degenerate: ``nu = 0`` is feasible and the launch angle and final time follow the
initial guess. The flap ripple is large (about +-4 deg of pitch, +-6 rad/s of pitch rate and
+-0.8 m/s of climb rate at 10 Hz), so an instantaneous condition on a rate mostly picks the
flap phase at which the plan ends. Straight, sustainable flight is a statement about the
cycle-averaged motion: the averaged altitude is the target and neither the altitude nor the
pitch drifts over the last two cycles. For ``y = a + b (t - t_c) + P(t)`` with ``P`` periodic
in ``T``, the half-frequency weights ``c`` and ``s`` are orthogonal to ``a`` and to every
harmonic of ``P`` over ``W`` (any phase), and ``|(mean_W c y, mean_W s y)| = |b| T / pi``;
bounding both components bounds the cycle-averaged rate ``b`` without differentiating the
ripple. The integrands (``p_z``, ``q_y`` times smooth weights) have little ripple, so the
transcription's windowed quadrature (intervals cut by the window edge count in proportion)
stays accurate; integrating the rates themselves would not (``dq_y`` swings +-6 rad/s).

**Why a search over t_f.** In a transcription on normalised time, the flapping phase of
every knot moves with ``t_f``; a local solver cannot slide ``t_f`` across flap cycles and
stops near the guess. The cost as a function of a fixed ``t_f`` is, however, smooth and
unimodal once the terminal conditions above hold. :func:`plan_launch` therefore minimises
it over ``t_f`` with a bracketing scalar search (each evaluation a fixed-``t_f`` solve from
the paper's linear guess) and returns the best plan. ``w_t`` (``time_weight``, default 1)
makes the trade explicit; with ``w_t = 0`` (the paper's cost alone) the tail effort keeps
falling slowly with ``t_f`` and the optimum drifts towards ``t_max``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.planning.longitudinal import build_model
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import CONTROL_NAMES, STATE_NAMES, reduced_dynamics
from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess, ProgressFn
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem, Window
from groundstation.trajopt.result import Result
from groundstation.trajopt.verify import Verification, verify

DEG = math.pi / 180.0
AVERAGING_CYCLES = 2
#: a t_f evaluation starts from the primal-dual solution of the nearest earlier success
#: within this distance (else, or if that fails, from the paper's linear guess)
WARM_RANGE_S = 0.25


@dataclass(frozen=True)
class LaunchOptions:
    """What to plan and how. Bounds come from ``params.bounds``."""

    altitude_m: float = 1.0
    speed_ms: float = 9.0
    knots: int = 101
    altitude_eps_m: float = 0.05  # paper f4 on p_z(t_f)
    climb_eps_ms: float = 1.0  # paper f4 on dp_z(t_f); must exceed the +-0.8 m/s flap ripple
    mean_altitude_eps_m: float = 0.02
    mean_climb_eps_ms: float = 0.02
    mean_pitch_rate_eps_rads: float = 0.05
    tail_rate_eps_rads: float = 0.05
    time_weight: float = 1.0
    tf_guess_s: float = 1.0
    tf_tol_s: float = 0.02
    launch_guess_deg: float = 20.0
    jit: bool | str = "auto"  # compile when gcc is on PATH (jitcache.resolve_jit)
    lifted: bool = True
    jit_optimization: str = "-O0"
    max_iter: int = 150  # per t_f evaluation; feasible ones take 12-20

    def validate(self, params: B2Params) -> None:
        positive = (
            "speed_ms",
            "altitude_eps_m",
            "climb_eps_ms",
            "mean_altitude_eps_m",
            "mean_climb_eps_ms",
            "mean_pitch_rate_eps_rads",
            "tail_rate_eps_rads",
            "tf_tol_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"launch option {name} must be > 0, got {value!r}")
        if not math.isfinite(self.altitude_m):
            raise ParameterError(f"launch altitude must be finite, got {self.altitude_m!r}")
        if self.time_weight < 0:
            raise ParameterError(f"time_weight must be >= 0, got {self.time_weight}")
        if self.knots < 11:
            raise ParameterError(f"knots must be >= 11, got {self.knots}")
        b = params.bounds
        window = AVERAGING_CYCLES * params.flap_period_s
        if b.tf_max_s <= window:
            raise ParameterError(
                f"bounds.tf_max_s ({b.tf_max_s} s) leaves no room for the {window:g} s "
                "averaging window"
            )
        if not b.pz_min_m <= self.altitude_m:
            raise PlanInfeasible(
                f"constraints 'final altitude' and 'bound p_z' contradict: target "
                f"{self.altitude_m} m is below bounds.pz_min_m = {b.pz_min_m} m"
            )
        energy_height = self.speed_ms**2 / (2 * params.environment.gravity_ms2)
        if self.altitude_m > energy_height:
            raise PlanInfeasible(
                f"constraint 'final altitude' cannot be met: {self.altitude_m} m is above the "
                f"{energy_height:.2f} m a {self.speed_ms} m/s launch can reach ballistically "
                "(v0^2 / 2g), and the tail cannot add energy"
            )


@dataclass(frozen=True)
class LaunchPlan:
    """A verified launch plan: the transcription result, its re-simulation and summary."""

    result: Result
    verification: Verification
    params: B2Params
    options: LaunchOptions
    searched: tuple[tuple[float, float], ...] = field(default=())  # (t_f, objective) tried
    build_seconds: float = 0.0
    solve_seconds: float = 0.0
    iterations: int = 0

    @property
    def launch_angle_deg(self) -> float:
        return float(self.result.x[0, 0] / DEG)

    @property
    def tf(self) -> float:
        return self.result.tf

    @property
    def intervals_per_cycle(self) -> float:
        return (self.result.knots - 1) / (self.result.tf * self.params.flapping.frequency_hz)

    def summary(self) -> dict[str, Any]:
        r, v = self.result, self.verification
        x = r.x
        return {
            "launch_angle_deg": self.launch_angle_deg,
            "final_time_s": r.tf,
            "cost": r.cost,
            "tail_effort": r.cost - self.options.time_weight * r.tf,
            "final_tail_deg": float(x[-1, 3] / DEG),
            "final_speed_ms": float(math.hypot(x[-1, 5], x[-1, 6])),
            "knots": r.knots,
            "intervals_per_cycle": self.intervals_per_cycle,
            "iterations": self.iterations,
            "tf_evaluations": len(self.searched),
            "build_seconds": self.build_seconds,
            "solve_seconds": self.solve_seconds,
            "max_defect": v.max_defect,
            "max_segment_error": v.max_segment_error,
            "max_position_deviation_m": max(v.deviation("p_x").max_abs, v.deviation("p_z").max_abs),
            "max_pitch_deviation_deg": v.deviation("q_y").max_abs / DEG,
            "success": r.success,
        }


def launch_problem(
    params: B2Params, options: LaunchOptions, f: ca.Function | None = None
) -> OptimalControlProblem:
    """Eq. 9 with the terminal conditions of the module docstring, ``t_f`` free in bounds."""
    b = params.bounds
    f = reduced_dynamics(build_model(params)) if f is None else f
    v0, h = options.speed_ms, options.altitude_m
    T = params.flap_period_s
    ocp = OptimalControlProblem(
        f,
        STATE_NAMES,
        CONTROL_NAMES,
        tf=FreeTime(min(max(options.tf_guess_s, b.tf_min_s), b.tf_max_s), b.tf_min_s, b.tf_max_s),
    )
    ocp.bound_states(
        lower={
            "q_y": b.pitch_min_deg * DEG,
            "p_x": b.px_min_m,
            "p_z": b.pz_min_m,
            "q_DV": b.tail_min_deg * DEG,
            "dq_y": -b.pitch_rate_max_rads,
            "dq_DV": -b.tail_rate_max_rads,
        },
        upper={
            "q_y": b.pitch_max_deg * DEG,
            "q_DV": b.tail_max_deg * DEG,
            "dq_y": b.pitch_rate_max_rads,
            "dq_DV": b.tail_rate_max_rads,
        },
    )
    ocp.bound_controls(-b.tail_accel_max_rads2, b.tail_accel_max_rads2)
    ocp.initial_equal(
        "launch from the origin, tail at 0 and at rest, no pitch rate",
        ["p_x", "p_z", "dq_y", "q_DV", "dq_DV"],
        [0.0] * 5,
    )
    ocp.boundary(
        "launch velocity v0 along the initial pitch",
        lambda x0, xf, t0, tf: ca.vertcat(x0[5] - v0 * ca.cos(x0[0]), x0[6] - v0 * ca.sin(x0[0])),
        0.0,
    )
    ocp.final_near("final altitude", "p_z", h, options.altitude_eps_m)
    ocp.final_near("final climb rate", "dp_z", 0.0, options.climb_eps_ms)
    ocp.final_near("tail at rest at the end", "dq_DV", 0.0, options.tail_rate_eps_rads)
    window = Window.last(AVERAGING_CYCLES * T)
    om = math.pi / T
    scale = T / (math.pi * math.sqrt(2))

    def trend(i: int) -> Callable[[ca.SX, ca.SX, ca.SX], ca.SX]:
        return lambda x, u, t: ca.vertcat(ca.cos(om * t) * x[i], ca.sin(om * t) * x[i])

    ocp.integral_constraint(
        "mean altitude over the last 2 flap cycles",
        lambda x, u, t: x[2],
        h - options.mean_altitude_eps_m,
        h + options.mean_altitude_eps_m,
        over=window,
        average=True,
        quadrature="simpson",
    )
    e = options.mean_climb_eps_ms * scale
    ocp.integral_constraint(
        "mean climb rate over the last 2 flap cycles (altitude trend)",
        trend(2),
        -e,
        e,
        over=window,
        average=True,
        quadrature="simpson",
    )
    e = options.mean_pitch_rate_eps_rads * scale
    ocp.integral_constraint(
        "mean pitch rate over the last 2 flap cycles (pitch trend)",
        trend(0),
        -e,
        e,
        over=window,
        average=True,
        quadrature="simpson",
    )
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    if options.time_weight > 0:
        w_t = options.time_weight
        ocp.terminal_cost(lambda xf, tf: w_t * tf)
    return ocp


def linear_guess(params: B2Params, options: LaunchOptions, tf: float) -> LinearGuess:
    """The paper's guess: straight lines from an approximate launch to an approximate end."""
    th = options.launch_guess_deg * DEG
    v0 = options.speed_ms
    x0 = [th, 0.0, 0.0, 0.0, 0.0, v0 * math.cos(th), v0 * math.sin(th), 0.0]
    v_end = 5.0  # m/s, roughly the level-flight speed at full throttle
    xf = [5 * DEG, v_end * tf, options.altitude_m, 8 * DEG, 0.0, v_end, 0.0, 0.0]
    return LinearGuess(x0, xf, 0.0, tf)


def plan_launch(
    options: LaunchOptions | None = None,
    params: B2Params | None = None,
    *,
    progress: ProgressFn | None = None,
    log: Callable[[str], None] | None = None,
) -> LaunchPlan:
    """Plan, verify and return the launch (raises :class:`PlanInfeasible` naming the violated
    constraints when no plan meets them)."""
    params = B2Params() if params is None else params
    options = LaunchOptions() if options is None else options
    options.validate(params)
    b = params.bounds
    start = time.perf_counter()
    ocp = launch_problem(params, options)
    hs = HermiteSimpson(
        options.knots,
        jit=options.jit,
        jit_optimization=options.jit_optimization,
        lifted=options.lifted,
        progress=progress,
        solver_options={"max_iter": options.max_iter},
    )
    hs.build(ocp)
    build_seconds = time.perf_counter() - start
    tried: dict[float, Result] = {}
    iterations = 0
    solve_start = time.perf_counter()

    def objective(tf: float) -> float:
        nonlocal iterations
        tf = float(tf)
        near = [t for t, r in tried.items() if r.success and abs(t - tf) <= WARM_RANGE_S]
        r = None
        if near:  # primal-dual warm start from the nearest success (half the iterations)
            r = hs.solve(ocp, tried[min(near, key=lambda t: abs(t - tf))], warm_start=True, tf=tf)
            iterations += r.iterations
        if r is None or not r.success:
            r = hs.solve(ocp, linear_guess(params, options, tf), tf=tf)
            iterations += r.iterations
        tried[tf] = r
        if log is not None:
            state = "ok" if r.success else "failed"
            how = "warm" if near else "linear guess"
            log(f"t_f = {tf:.3f} s ({how}): {state}, cost {r.cost:.4g}, {r.iterations} iterations")
        # failed solves are worse than any success; their cost still points downhill
        return r.cost if r.success else 1e6 + r.cost + 1e3 * _violation(r)

    lo = max(b.tf_min_s, AVERAGING_CYCLES * params.flap_period_s + 0.1)
    _search(
        objective,
        lo,
        b.tf_max_s,
        guess=options.tf_guess_s,
        step=params.flap_period_s,
        tol=options.tf_tol_s,
    )
    successes = {tf: r for tf, r in tried.items() if r.success}
    solve_seconds = time.perf_counter() - solve_start
    if not successes:
        worst = min(tried.values(), key=_violation)
        raise PlanInfeasible(
            f"no launch plan meets the constraints (tried t_f in "
            f"{min(tried):.2f}..{max(tried):.2f} s):\n{worst.explain()}"
        )
    tf_best = min(successes, key=lambda t: successes[t].cost)
    best = successes[tf_best]
    v = verify(best, ocp)
    return LaunchPlan(
        result=best,
        verification=v,
        params=params,
        options=options,
        searched=tuple(sorted((t, r.cost) for t, r in tried.items())),
        build_seconds=build_seconds,  # the one transcription, reused by every t_f solve
        solve_seconds=solve_seconds,
        iterations=iterations,
    )


def _search(
    fn: Callable[[float], float], lo: float, hi: float, *, guess: float, step: float, tol: float
) -> float:
    """Minimise ``fn`` on ``[lo, hi]`` from ``guess``: walk downhill in steps of one flap
    period (first towards shorter flights, which the time weight favours) until the value
    rises (a bracket ``a < b < c`` with ``fn(b)`` lowest), bisect a bracket wider than about
    two periods, then up to three parabolic steps through the three best points (the cost
    rises much faster towards short flights, so a parabola is only trusted on a narrow
    bracket). The cost is smooth only to about 1 % (the end's flap phase still matters a
    little: between neighbouring t_f 5 ms apart the optimal cost jitters by ~0.5 % and the
    launch angle by ~0.2 deg), so a finer search buys nothing. Each step is one period, not
    more: the steps are cheap when warm-started from the previous one, and a longer step
    overshoots into the steep short-flight side."""
    cache: dict[float, float] = {}

    def f(t: float) -> float:
        t = round(min(max(float(t), lo), hi), 4)
        if t not in cache:
            cache[t] = fn(t)
        return cache[t]

    def clip(t: float) -> float:
        return round(min(max(t, lo), hi), 4)

    width = 2.5 * step
    b = clip(guess)
    down, up = clip(b - step), clip(b + step)
    f(b)  # the guess first, from the linear guess; the neighbours warm-start from it
    if down != b and f(down) < f(b):
        c, step = down, -step
    elif up != b and f(up) < f(b):
        c = up
    else:
        return _refine(f, (down, b, up), tol, cache)
    a = b
    while f(c) < f(b):
        a, b = b, c
        nxt = clip(c + step)
        if nxt == c:  # the bound is the best point
            return min(cache, key=cache.__getitem__)
        c = nxt
    a, c = min(a, c), max(a, c)
    while c - a > width:  # wider than about two flap periods: bisect
        x = 0.5 * (a + b) if b - a >= c - b else 0.5 * (b + c)
        if f(x) < f(b):
            a, b, c = (a, x, b) if x < b else (b, x, c)
        else:
            a, c = (x, c) if x < b else (a, x)
    return _refine(f, (a, b, c), tol, cache)


def _refine(
    f: Callable[[float], float],
    bracket: tuple[float, float, float],
    tol: float,
    cache: dict[float, float],
) -> float:
    a, b, c = bracket
    for _ in range(3):
        fa, fb, fc = f(a), f(b), f(c)
        den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
        if den == 0:
            break
        x = b - 0.5 * ((b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)) / den
        x = min(max(x, a + tol / 2), c - tol / 2)
        if abs(x - b) < tol:
            f(x)
            break
        fx = f(x)
        if fx < fb:
            a, b, c = (b, x, c) if x > b else (a, x, b)
        else:
            a, c = (a, x) if x > b else (x, c)
    return min(cache, key=cache.__getitem__)


def _violation(r: Result) -> float:
    return max((v.max_violation for v in r.violations), default=0.0)


__all__ = ["LaunchOptions", "LaunchPlan", "launch_problem", "linear_guess", "plan_launch"]
