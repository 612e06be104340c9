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
      the tail at rest at the end, |dq_DV(t_f)| <= eps_tail,
      and the flight computer's pitch abort with its margins, |q_y| <= pitch limit,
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
ripple.

**What a launch plan promises** (:func:`plan_launch`): the target is checked against the
reach before any solve (:mod:`groundstation.planning.reach`); ``t_f`` is found by a bracketing
search over the final times where the target can be met (:mod:`groundstation.planning.search`);
the grid is chosen, and refined until the plan meets ``[launch_accuracy]`` (intervals per
flap cycle, segment error, open-loop drift of position and pitch), unless the user gave one,
which is then refused with the figures if it cannot meet them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.planning import limits
from groundstation.planning.longitudinal import build_model
from groundstation.planning.maneuver import (
    DEG,
    Accuracy,
    Check,
    Maneuver,
    Plan,
    PlanInaccurate,
    Trial,
    option,
)
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import CONTROL_NAMES, STATE_NAMES, reduced_dynamics
from groundstation.planning.reach import Reach, launch_reach
from groundstation.planning.search import minimize_tf
from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess
from groundstation.trajopt.constraints import Window
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem
from groundstation.trajopt.result import ProgressFn, Result, Step
from groundstation.trajopt.verify import Verification, verify

AVERAGING_CYCLES = 2
#: a t_f evaluation starts from the primal-dual solution of the nearest earlier success
#: within this distance (else, or if that fails, from the paper's linear guess)
WARM_RANGE_S = 0.25
#: grid refinements (each warm-started from the last plan) before a plan is refused
REFINEMENTS = 3
CHANNELS: tuple[tuple[str, str | float], ...] = (
    ("pitch", "q_y"), ("pitch_rate", "dq_y"), ("alt", "p_z"), ("climb", "dp_z"),
    ("tail", "q_DV"), ("throttle", 1.0),
)  # fmt: skip


@dataclass(frozen=True)
class LaunchOptions:
    """What to plan and how. Bounds come from ``params.bounds``, accuracy bounds from
    ``params.launch_accuracy``."""

    altitude_m: float = option(1.0, "target altitude above the release point, m", flag="--altitude")
    speed_ms: float = option(9.0, "launch speed along the initial pitch, m/s", flag="--speed")
    knots: int | None = option(
        None, "collocation knots (default: chosen and refined by the planner)", flag="--knots"
    )
    tf_guess_s: float = option(1.0, "where the t_f search starts, s", flag="--tf-guess")
    time_weight: float = option(
        1.0, "cost per second of flight added to the tail effort", flag="--time-weight"
    )
    launch_guess_deg: float = option(
        20.0, "launch angle of the linear initial guess, deg", flag="--launch-guess"
    )
    no_jit: bool = option(
        False, "evaluate the derivatives in CasADi's virtual machine, not compiled C",
        flag="--no-jit",
    )  # fmt: skip
    jit_optimization: str = option(
        "-O0", "C optimization of the compiled derivatives (write --jit-opt=-O1)",
        flag="--jit-opt", choices=["-O0", "-O1", "-O2"],
    )  # fmt: skip
    altitude_eps_m: float = 0.05  # paper f4 on p_z(t_f)
    climb_eps_ms: float = 1.0  # paper f4 on dp_z(t_f); must exceed the +-0.8 m/s flap ripple
    mean_altitude_eps_m: float = 0.02
    mean_climb_eps_ms: float = 0.02
    mean_pitch_rate_eps_rads: float = 0.05
    tail_rate_eps_rads: float = 0.05
    tf_tol_s: float = 0.02
    lifted: bool = True
    max_iter: int = 150  # per t_f evaluation; feasible ones take 12-20

    def validate(self, params: B2Params) -> None:
        """Everything that can be refused without a solve, naming the option or field."""
        positive = (
            "speed_ms", "tf_guess_s", "altitude_eps_m", "climb_eps_ms", "mean_altitude_eps_m",
            "mean_climb_eps_ms", "mean_pitch_rate_eps_rads", "tail_rate_eps_rads", "tf_tol_s",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"launch option {name} must be > 0, got {value!r}")
        for name in ("altitude_m", "launch_guess_deg", "time_weight"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(f"launch option {name} must be finite, got "
                                     f"{getattr(self, name)!r}")  # fmt: skip
        if self.time_weight < 0:
            raise ParameterError(f"time_weight must be >= 0, got {self.time_weight}")
        if self.knots is not None and (isinstance(self.knots, bool) or self.knots < 11):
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
        limits.check_servo_travel(params)


def _tf_range(params: B2Params) -> tuple[float, float]:
    b = params.bounds
    return max(b.tf_min_s, AVERAGING_CYCLES * params.flap_period_s + 0.1), b.tf_max_s


def _constrain(
    ocp: OptimalControlProblem,
    params: B2Params,
    options: LaunchOptions,
    target: Callable[[Any], Any],
) -> None:
    """Bounds, launch conditions and end conditions on ``ocp`` (the launch problem's and the
    reach problem's); ``target(x)`` is the altitude the end must reach."""
    b = params.bounds
    v0 = options.speed_ms
    T = params.flap_period_s
    ocp.bound_states(
        lower={
            "q_y": b.pitch_min_deg * DEG, "p_x": b.px_min_m, "p_z": b.pz_min_m,
            "q_DV": b.tail_min_deg * DEG, "dq_y": -b.pitch_rate_max_rads,
            "dq_DV": -b.tail_rate_max_rads,
        },
        upper={
            "q_y": b.pitch_max_deg * DEG, "q_DV": b.tail_max_deg * DEG,
            "dq_y": b.pitch_rate_max_rads, "dq_DV": b.tail_rate_max_rads,
        },
    )  # fmt: skip
    ocp.bound_controls(-b.tail_accel_max_rads2, b.tail_accel_max_rads2)
    limits.pitch_limit(ocp, params, STATE_NAMES.index("q_y"))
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
    eps = options.altitude_eps_m
    ocp.boundary("final altitude", lambda x0, xf, t0, tf: xf[2] - target(xf), -eps, eps)
    ocp.final_near("final climb rate", "dp_z", 0.0, options.climb_eps_ms)
    ocp.final_near("tail at rest at the end", "dq_DV", 0.0, options.tail_rate_eps_rads)
    window = Window.last(AVERAGING_CYCLES * T)
    om = math.pi / T
    scale = T / (math.pi * math.sqrt(2))

    def trend(i: int) -> Callable[[ca.SX, ca.SX, ca.SX], ca.SX]:
        return lambda x, u, t: ca.vertcat(ca.cos(om * t) * x[i], ca.sin(om * t) * x[i])

    e = options.mean_altitude_eps_m
    ocp.integral_constraint(
        "mean altitude over the last 2 flap cycles", lambda x, u, t: x[2] - target(x), -e, e,
        over=window, average=True, quadrature="simpson",
    )  # fmt: skip
    e = options.mean_climb_eps_ms * scale
    ocp.integral_constraint(
        "mean climb rate over the last 2 flap cycles (altitude trend)", trend(2), -e, e,
        over=window, average=True, quadrature="simpson",
    )  # fmt: skip
    e = options.mean_pitch_rate_eps_rads * scale
    ocp.integral_constraint(
        "mean pitch rate over the last 2 flap cycles (pitch trend)", trend(0), -e, e,
        over=window, average=True, quadrature="simpson",
    )  # fmt: skip


def launch_problem(
    params: B2Params, options: LaunchOptions, f: ca.Function | None = None
) -> OptimalControlProblem:
    """Eq. 9 with the terminal conditions of the module docstring, ``t_f`` free in bounds."""
    f = reduced_dynamics(build_model(params)) if f is None else f
    lo, hi = _tf_range(params)
    ocp = OptimalControlProblem(
        f, STATE_NAMES, CONTROL_NAMES, tf=FreeTime(min(max(options.tf_guess_s, lo), hi), lo, hi)
    )
    h = options.altitude_m
    _constrain(ocp, params, options, lambda x: h)
    ocp.running_cost(lambda x, u, t: u[0] ** 2)
    if options.time_weight > 0:
        w_t = options.time_weight
        ocp.terminal_cost(lambda xf, tf: w_t * tf)
    return ocp


def reach_problem(params: B2Params, options: LaunchOptions) -> OptimalControlProblem:
    """The launch problem with the target a decision variable ``h`` (a ninth state, ``h' = 0``)
    and the cost ``-h`` (plus a 1e-4 tail effort that makes the optimum unique)."""
    f8 = reduced_dynamics(build_model(params))
    x, u, t = ca.SX.sym("x", 9), ca.SX.sym("u", 1), ca.SX.sym("t")
    f9 = ca.Function("b2_reach", [x, u, t], [ca.vertcat(f8(x[:8], u, t), 0)])
    lo, hi = _tf_range(params)
    ocp = OptimalControlProblem(f9, (*STATE_NAMES, "h"), CONTROL_NAMES, tf=FreeTime(hi, lo, hi))
    _constrain(ocp, params, options, lambda x: x[8])
    ocp.running_cost(lambda x, u, t: 1e-4 * u[0] ** 2)
    ocp.terminal_cost(lambda xf, tf: -xf[8])
    return ocp


def linear_guess(params: B2Params, options: LaunchOptions, tf: float) -> LinearGuess:
    """The paper's guess: straight lines from an approximate launch to an approximate end."""
    th = options.launch_guess_deg * DEG
    v0 = options.speed_ms
    x0 = [th, 0.0, 0.0, 0.0, 0.0, v0 * math.cos(th), v0 * math.sin(th), 0.0]
    v_end = 5.0  # m/s, roughly the level-flight speed at full throttle
    xf = [5 * DEG, v_end * tf, options.altitude_m, 8 * DEG, 0.0, v_end, 0.0, 0.0]
    return LinearGuess(x0, xf, 0.0, tf)


def knots_for(params: B2Params, tf: float) -> int:
    """The fewest knots that give ``launch_accuracy.intervals_per_cycle_min`` at ``tf``."""
    ipc = params.launch_accuracy.intervals_per_cycle_min
    return max(11, math.ceil(ipc * params.flapping.frequency_hz * tf - 1e-9) + 1)


def _method(options: LaunchOptions, knots: int, progress: ProgressFn | None) -> HermiteSimpson:
    return HermiteSimpson(
        knots,
        jit=False if options.no_jit else "auto",
        jit_optimization=options.jit_optimization,
        lifted=options.lifted,
        progress=progress,
        solver_options={"max_iter": options.max_iter},
    )


def reach(
    params: B2Params, options: LaunchOptions | None = None, *, progress: ProgressFn | None = None
) -> Reach:
    """The highest target a launch can meet with these parameters (cached per parameter set)."""
    options = LaunchOptions() if options is None else options

    def build() -> tuple[OptimalControlProblem, HermiteSimpson, Callable[[float], LinearGuess]]:
        ocp = reach_problem(params, options)
        n = knots_for(params, ocp.tf_bounds[1])

        def guess(tf: float) -> LinearGuess:
            g = linear_guess(params, options, tf)
            return LinearGuess([*g.x0, 1.0], [*g.xf, 1.0], 0.0, tf)

        return ocp, _method(options, n, progress), guess

    return launch_reach(params, options, build, progress=progress)


def _accuracy(plan: Result, v: Verification, params: B2Params) -> Accuracy:
    a = params.launch_accuracy
    ipc = (plan.knots - 1) / ((plan.tf - plan.t0) * params.flapping.frequency_hz)
    drift = max(v.deviation("p_x").max_abs, v.deviation("p_z").max_abs)
    pitch = v.deviation("q_y").max_abs / DEG
    return Accuracy(
        (
            Check("intervals per flap cycle", ipc, a.intervals_per_cycle_min, ">="),
            Check("segment error", v.max_segment_error, a.segment_error_max, "<="),
            Check("re-simulation drift (position)", drift, a.drift_position_max_m, "<=", "m"),
            Check("re-simulation drift (pitch)", pitch, a.drift_pitch_max_deg, "<=", "deg"),
        )
    )


def plan_launch(
    options: LaunchOptions | None = None,
    params: B2Params | None = None,
    *,
    progress: ProgressFn | None = None,
) -> Plan:
    """Plan, verify and return the launch. Raises :class:`PlanInfeasible` naming the violated
    constraints (every ``t_f`` tried, and what it violated) when no plan meets them, and
    :class:`PlanInaccurate` with the figures when a plan cannot meet its accuracy bounds."""
    params = B2Params() if params is None else params
    options = LaunchOptions() if options is None else options
    options.validate(params)

    def say(text: str) -> None:
        if progress is not None:
            progress(Step(text))

    h = options.altitude_m
    top = reach(params, options, progress=progress)
    if h > top.altitude_m:
        raise PlanInfeasible(top.refusal(h))
    lo, hi = top.feasible_tf(h)
    start = time.perf_counter()
    ocp = launch_problem(params, options)
    guess_tf = min(max(options.tf_guess_s, lo), hi)
    knots = options.knots if options.knots is not None else knots_for(params, guess_tf)
    build_seconds = time.perf_counter() - start  # the model and the problem
    solve_seconds = 0.0
    trials: list[Trial] = []
    solves: list[Result] = []
    warm: Result | None = None
    for attempt in range(REFINEMENTS + 1):
        t = time.perf_counter()
        hs = _method(options, knots, progress)
        hs.build(ocp)
        build_seconds += time.perf_counter() - t
        say(f"t_f search on {knots} knots over [{lo:.2f}, {hi:.2f}] s from {guess_tf:.3f} s")
        t = time.perf_counter()
        found = _search(hs, ocp, params, options, warm, lo=lo, hi=hi, guess=guess_tf, say=say)
        solve_seconds += time.perf_counter() - t
        trials += found.trials
        if found.best is None:
            raise PlanInfeasible(_no_plan(h, knots, found.trials))
        best = found.best
        solves.append(best)
        say("verifying: re-simulation of the plan (CVODES)")
        v = verify(best, ocp)
        accuracy = _accuracy(best, v, params)
        if accuracy.ok:
            break
        if options.knots is not None or attempt == REFINEMENTS:
            raise PlanInaccurate(_inaccurate(best, accuracy, params, options.knots is not None))
        knots = max(knots_for(params, best.tf * 1.02), math.ceil(1.5 * (knots - 1)) + 1)
        say(f"refining the grid to {knots} knots: " + "; ".join(map(str, accuracy.failures)))
        guess_tf, warm = best.tf, best
    details = {
        "target_altitude_m": h,
        "reach_m": top.altitude_m,
        "launch_angle_deg": float(best.x[0, 0] / DEG),
        "final_time_s": best.tf,
        "tail_effort": best.cost - options.time_weight * best.tf,
        "final_tail_deg": float(best.x[-1, 3] / DEG),
        "final_speed_ms": float(math.hypot(best.x[-1, 5], best.x[-1, 6])),
        "max_pitch_deg": float(np.max(np.abs(best.x[:, 0])) / DEG),
        "pitch_limit_deg": limits.pitch_limit_deg(params),
        "tf_evaluations": len(trials),
        "max_position_deviation_m": max(v.deviation("p_x").max_abs, v.deviation("p_z").max_abs),
        "max_pitch_deviation_deg": v.deviation("q_y").max_abs / DEG,
    }
    return Plan(
        "launch", best, ocp, v, accuracy, params, CHANNELS, details, tuple(solves),
        build_seconds, solve_seconds, tuple(trials),
    )  # fmt: skip


def _search(
    hs: HermiteSimpson,
    ocp: OptimalControlProblem,
    params: B2Params,
    options: LaunchOptions,
    warm: Result | None,
    *,
    lo: float,
    hi: float,
    guess: float,
    say: Callable[[str], None],
) -> Any:
    tried: dict[float, Result] = {}

    def solve(tf: float) -> Result:
        near = [t for t, r in tried.items() if r.success and abs(t - tf) <= WARM_RANGE_S]
        r = None
        if near:  # primal-dual warm start from the nearest success (half the iterations)
            r = hs.solve(ocp, tried[min(near, key=lambda t: abs(t - tf))], warm_start=True, tf=tf)
        elif warm is not None:  # a coarser grid's plan, resampled onto this one
            r = hs.solve(ocp, replace(warm, tf=tf), tf=tf)
        if r is None or not r.success:
            r = hs.solve(ocp, linear_guess(params, options, tf), tf=tf)
        tried[tf] = r
        return r

    return minimize_tf(
        solve, lo=lo, hi=hi, guess=guess, step=params.flap_period_s, tol=options.tf_tol_s,
        on_trial=lambda tr: say(str(tr)),
    )  # fmt: skip


def _no_plan(h: float, knots: int, trials: tuple[Trial, ...]) -> str:
    lines = "\n".join(f"  {t}" for t in sorted(trials, key=lambda t: t.tf))
    return f"no launch plan to {h:g} m meets the constraints on {knots} knots; tried:\n{lines}"


def _inaccurate(r: Result, accuracy: Accuracy, params: B2Params, given: bool) -> str:
    figures = "\n".join(f"  {c}" for c in accuracy.checks)
    if given:
        need = knots_for(params, r.tf)
        hint = f"give at least {need} knots, or none (the planner then chooses and refines)"
    else:
        hint = f"refined {REFINEMENTS} times"
    return f"the launch plan on {r.knots} knots breaks its accuracy bounds ({hint}):\n{figures}"


def plot_launch(plan: Plan, path: Path) -> None:
    """Fig. 4: body CoM position (p_x, p_z) and tail angle q_DV against time (PNG)."""
    import matplotlib  # noqa: PLC0415 (slow import, only for plots)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    r = plan.result
    t = np.linspace(r.t0, r.tf, 600)
    x = np.atleast_2d(r.state(t))
    idx = {n: i for i, n in enumerate(r.state_names)}
    fig, axes = plt.subplots(3, 1, figsize=(5, 6), sharex=True)
    for ax, name, scale, unit in (
        (axes[0], "p_x", 1.0, "m"), (axes[1], "p_z", 1.0, "m"), (axes[2], "q_DV", DEG, "deg"),
    ):  # fmt: skip
        ax.plot(t, x[:, idx[name]] / scale, color="tab:blue")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, alpha=0.3)
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"launch: q_y0 = {plan.launch_pitch_deg:.1f} deg, t_f = {r.tf:.2f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


MANEUVER = Maneuver(
    name="launch",
    label="launch",
    help="launch to an altitude (paper eq. 9)",
    options=LaunchOptions,
    plan=lambda options, params, *, progress=None: plan_launch(options, params, progress=progress),
    plot=plot_launch,
)

__all__ = [
    "MANEUVER", "LaunchOptions", "knots_for", "launch_problem", "linear_guess", "plan_launch",
    "reach", "reach_problem",
]  # fmt: skip
