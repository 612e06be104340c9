"""The launch maneuver (paper section III.B, eq. 9): B2 leaves the hand and must reach the
desired altitude in straight, sustainable flight. The problem, its terminal conditions and
why they are what they are: :mod:`groundstation.planning.launch_problem`.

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
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.errors import PlanInfeasible
from groundstation.planning import limits
from groundstation.planning.launch_problem import (
    LaunchOptions,
    launch_problem,
    linear_guess,
    reach_problem,
)
from groundstation.planning.maneuver import (
    DEG,
    Accuracy,
    Check,
    Maneuver,
    Plan,
    PlanInaccurate,
    Trial,
)
from groundstation.planning.params import B2Params
from groundstation.planning.reach import Reach, launch_reach
from groundstation.planning.search import minimize_tf
from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import ProgressFn, Result, Step
from groundstation.trajopt.verify import Verification, verify

#: a t_f evaluation starts from the primal-dual solution of the nearest earlier success
#: within this distance (else, or if that fails, from the paper's linear guess)
WARM_RANGE_S = 0.25
#: grid refinements (each warm-started from the last plan) before a plan is refused
REFINEMENTS = 3
CHANNELS: tuple[tuple[str, str | float], ...] = (
    ("pitch", "q_y"), ("pitch_rate", "dq_y"), ("alt", "p_z"), ("climb", "dp_z"),
    ("tail", "q_DV"), ("throttle", 1.0),
)  # fmt: skip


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

__all__ = ["MANEUVER", "knots_for", "plan_launch", "reach"]
