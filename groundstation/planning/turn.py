"""The banked turn (paper section III.D) on the 3D model with implicit dynamics.

The robot is hand-launched at ``v0`` along its body axis (the optimizer picks the launch
pitch), starts banked at ``roll0`` and must end with its yaw at ``yaw`` (within
``turn.yaw_tolerance_deg``) flying along its new heading (lateral speed within
``turn.sideslip_tolerance_ms``, at least 1 m/s forward), inside an altitude band about the
release point (``turn.altitude_min_m..altitude_max_m``, -1 to +1.5 m: a flight arena) and
the flight computer's pitch and bank aborts with their margins
(:mod:`groundstation.planning.limits`). The duration is free in ``[turn.tf_min_s, tmax]``.

First the feasibility problem (``J = 0``, as in the paper) from the arc guess, then,
warm-started from it, ``J = 100 integral of sum_i (nu_i / nu_max_i)^2 + w_t t_f``: the
control effort (each actuated acceleration normalized by its bound, so the tail's rad/s^2
and the folds' m/s^2 weigh alike) and a stated time cost (``turn.time_weight``, per second,
as the launch has), so that the duration is a result of the problem: without it, longer
turns cost less and the effort optimum sits at ``tmax``.

The turn's accuracy bounds are its own (``[turn_accuracy]``): the transcription's local
accuracy at planning time, and the closed-loop flight's (final yaw and position against the
plan) checked by a closed-loop verifier. Its open-loop re-simulation diverges by nature (the
plan is unstable in pitch and the flight computer closes the loop), so the launch's
open-loop bounds do not apply; the gap is reported, not bounded.

Every constraint has a name (``"final yaw"``, ``"launch velocity"``, ``"bound q_x"``, ...), so
a turn the model cannot make fails with the violated constraints spelled out.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.errors import PlanInfeasible
from groundstation.planning import limits
from groundstation.planning.maneuver import Accuracy, Check, Maneuver, Plan, PlanInaccurate
from groundstation.planning.model3d import build_model3d
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import STATE_NAMES, TurnDynamics, turn_dynamics
from groundstation.planning.turn_problem import (
    DEFAULT_KNOTS,
    DEG,
    GUESS_FACTORS,
    TurnOptions,
    arc_guess,
    base_problem,
    coordinated_turn_s,
    effort,
    turn_problem,
)
from groundstation.trajopt.guesses import Guess
from groundstation.trajopt.implicit import ImplicitHermiteSimpson, ImplicitProblem
from groundstation.trajopt.result import ProgressFn, Result, Step, format_violations
from groundstation.trajopt.verify import verify

#: The minimum-effort solve. ``mu_strategy adaptive`` (with :data:`MUMPS_OPTIONS`): 30-43
#: iterations from the feasibility point instead of 60, and a lower cost (the optimum is flat
#: and not unique; docs/turn.md, Benchmark). ``constr_viol_tol`` 1e-6 (IPOPT's default is
#: 1e-4) and ``tol`` 1e-7: the residual rows have large gradients, IPOPT's gradient-based
#: scaling divides them by up to 1e3, and with the defaults it stopped with equations of
#: motion violated by 1e-5.
IPOPT_OPTIONS = {
    "max_iter": 400, "tol": 1e-7, "constr_viol_tol": 1e-6, "acceptable_tol": 1e-4,
    "mu_strategy": "adaptive",
}  # fmt: skip
#: The feasibility problem (J = 0) is solved when the constraints hold: with no cost, every
#: feasible point is optimal, so IPOPT stops at the first iterate whose violation is below
#: 1e-8 (reported as "solved to an acceptable level") instead of driving the barrier
#: parameter to zero along a degenerate manifold.
#: A feasible turn takes 25-35 iterations from the arc guess; 150 leaves room for harder
#: specs while an impossible one is refused in seconds rather than after 400 iterations.
FEASIBILITY_OPTIONS = {
    "max_iter": 150, "acceptable_iter": 1, "acceptable_tol": 1e20,
    "acceptable_constr_viol_tol": 1e-8, "acceptable_dual_inf_tol": 1e20,
    "acceptable_compl_inf_tol": 1e20, "acceptable_obj_change_tol": 1e20,
}  # fmt: skip


#: MUMPS without its own row/column scaling (``mumps_scaling`` 0, ``mumps_permuting_scaling``
#: 0) and with the AMF ordering (``mumps_pivot_order`` 2). With MUMPS's automatic scaling the
#: minimum-effort solve crept along (112 iterations, stopped at the 1e-4 "acceptable" level at
#: a cost 200x above the optimum); with these it converges to ``tol`` in 50-60 iterations,
#: and each factorization is ~2x cheaper (docs/turn.md, Benchmark). Effort phase only: the
#: feasibility solve gains little (29 instead of 30 iterations), and an impossible turn's 150
#: iterations took 55 s instead of 33 s at 141 knots (slower factorizations far from feasible).
MUMPS_OPTIONS = {"mumps_scaling": 0, "mumps_permuting_scaling": 0, "mumps_pivot_order": 2}


def solver(knots: int, *, feasibility: bool = False, **options: object) -> ImplicitHermiteSimpson:
    opts: dict[str, object] = dict(FEASIBILITY_OPTIONS if feasibility else IPOPT_OPTIONS)
    if not feasibility:
        opts.update(MUMPS_OPTIONS)
    opts.update(options.pop("solver_options", {}) or {})  # type: ignore[call-overload]
    return ImplicitHermiteSimpson(knots, solver_options=opts, **options)


#: A guard, not a workaround: the "invalid number" stops of earlier versions came from a
#: sparse gradient vector handed to IPOPT (fixed in sparse_nlp.assemble; iterates are now
#: deterministic and jit and SX agree). Should a trial point still produce NaN, restarting
#: from the last iterate continues the solve.
RESTARTS = 1


def _solve(method: ImplicitHermiteSimpson, ocp: ImplicitProblem, guess: Guess) -> Result:
    result = method.solve(ocp, guess)
    for _ in range(RESTARTS):
        if result.status != "Invalid_Number_Detected":
            break
        result = method.solve(ocp, result)
    return result


#: violated rows of the transcription itself (the model's motion), as opposed to the
#: maneuver's own constraints (targets, launch conditions, bounds)
_MOTION = ("dynamics (", "implicit dynamics (")


def _infeasible(what: str, r: Result) -> str:
    """The violated constraints, the maneuver's own before the equations of motion (worst
    first in each), then the solver's words."""
    tail = f"(IPOPT stopped after {r.iterations} iterations: {r.message.split(';')[0]})"
    if not r.violations:
        return f"{what} was not found {tail}"
    motion = [v for v in r.violations if v.name.startswith(_MOTION)]
    own = [v for v in r.violations if not v.name.startswith(_MOTION)]
    parts = []
    if own:
        parts.append(f"violated constraints of the maneuver:\n{format_violations(own)}")
    if motion:
        lead = (
            "and the equations of motion"
            if own
            else "the maneuver's constraints are met only by violating the equations of motion"
        )
        parts.append(f"{lead}:\n{format_violations(motion, top=3)}")
    return f"{what} cannot be planned in {r.knots} knots; " + "\n".join(parts) + f"\n{tail}"


CHANNELS: tuple[tuple[str, str | float], ...] = (
    ("pitch", "q_y"), ("pitch_rate", "dq_y"), ("alt", "p_z"), ("climb", "dp_z"),
    ("tail", "q_DV"), ("throttle", 1.0), ("roll", "q_x"), ("yaw", "q_z"),
    ("fold_r", "q_FO_r"), ("fold_l", "q_FO_l"), ("tail_rot", "q_RO"),
    ("px", "p_x"), ("py", "p_y"),  # the planned path, for Fig. 5 (ignored on board)
)  # fmt: skip


def _accuracy(r: Result, params: B2Params, segment_error: float) -> Accuracy:
    a = params.turn_accuracy
    ipc = (r.knots - 1) / ((r.tf - r.t0) * params.flapping.frequency_hz)
    return Accuracy(
        (
            Check("intervals per flap cycle", ipc, a.intervals_per_cycle_min, ">="),
            Check("segment error", segment_error, a.segment_error_max, "<="),
        ),
        closed_loop=(
            "pending: no closed-loop verifier is registered yet (the HIL turn flight); its "
            f"bounds: final yaw within {a.closed_loop_yaw_error_max_deg:g} deg and final "
            f"position within {a.closed_loop_position_error_max_m:g} m of the plan"
        ),
    )


def plan_turn(
    options: TurnOptions | None = None,
    params: B2Params | None = None,
    *,
    progress: ProgressFn | None = None,
    dynamics: TurnDynamics | None = None,
) -> Plan:
    """Plan the turn; raises :class:`PlanInfeasible` naming the violated constraints and
    :class:`PlanInaccurate` with the figures when the plan breaks its accuracy bounds.

    ``progress`` hears each long step (deriving and compiling the blocks on a first build of
    a parameter set, ~11 s; each solve) and each IPOPT iteration of both solves (feasibility,
    then effort: the iteration count restarts)."""
    params = B2Params() if params is None else params
    options = TurnOptions() if options is None else options
    yaw, roll0, tmax, w_t, tf_guess = options.resolved(params)

    def say(text: str) -> None:
        if progress is not None:
            progress(Step(text))

    start = time.perf_counter()
    dyn = dynamics or turn_dynamics(build_model3d(params))
    ocp = turn_problem(params, options, dyn)
    model_seconds = time.perf_counter() - start
    jit = False if options.no_jit else "auto"
    method = solver(options.knots, feasibility=True, jit=jit, parallel=options.parallel,
                    progress=progress)  # fmt: skip
    # without a user's guess, longer arcs are tried when one is too short to be feasible
    estimate = coordinated_turn_s(params, yaw)
    durations = [tf_guess]
    if options.tf_guess_s is None:
        durations += [min(f * estimate, tmax) for f in GUESS_FACTORS[1:] if f * estimate > tf_guess]
    for duration in durations:
        say(f"feasibility solve (J = 0) on {options.knots} knots from a {duration:.2f} s arc")
        feas = _solve(method, ocp, arc_guess(params, yaw, roll0, duration))
        if feas.success:
            break
    if not feas.success:
        raise PlanInfeasible(_infeasible(f"a {yaw:g} deg turn from a {roll0:g} deg bank", feas))
    cost_fn = effort(params)
    ocp.running_cost(lambda x, u, t: cost_fn(u), weight=options.cost_weight)
    if w_t > 0:
        ocp.terminal_cost(lambda xf, tf: w_t * tf)
    method = solver(options.knots, jit=jit, parallel=options.parallel, progress=progress)
    say(f"minimum effort + {w_t:g}/s time solve, warm-started from the feasible turn")
    result = _solve(method, ocp, feas)
    if not result.success:
        raise PlanInfeasible(_infeasible("the minimum-effort turn", result))
    say("verifying: re-simulation of the plan (CVODES) and its segment errors")
    check = verify(result, ocp, rtol=1e-8, atol=1e-9, samples=5)
    accuracy = _accuracy(result, params, check.max_segment_error)
    if not accuracy.ok:
        figures = "\n".join(f"  {c}" for c in accuracy.checks)
        raise PlanInaccurate(
            f"the turn plan on {result.knots} knots breaks its accuracy bounds:\n{figures}"
        )
    details = _details(result, params, yaw, roll0, w_t)
    details["open_loop_gap_m"] = max(check.deviation(n).max_abs for n in ("p_x", "p_y", "p_z"))
    solves = (feas, result)
    return Plan(
        "turn", result, ocp, check, accuracy, params, CHANNELS, details, solves,
        model_seconds + sum(r.build_seconds for r in solves), sum(r.solve_seconds for r in solves),
    )  # fmt: skip


def _details(r: Result, params: B2Params, yaw: float, roll0: float, w_t: float) -> dict[str, Any]:
    def col(name: str) -> np.ndarray:
        return np.asarray(r.x[:, STATE_NAMES.index(name)])

    return {
        "yaw_deg": yaw,
        "roll0_deg": roll0,
        "time_weight": w_t,
        "launch_pitch_deg": float(col("q_y")[0] / DEG),
        "launch_speed_ms": params.turn.launch_speed_ms,
        "final_yaw_deg": float(col("q_z")[-1] / DEG),
        "max_roll_deg": float(np.max(np.abs(col("q_x"))) / DEG),
        "max_pitch_deg": float(np.max(np.abs(col("q_y"))) / DEG),
        "pitch_limit_deg": limits.pitch_limit_deg(params),
        "roll_limit_deg": limits.roll_limit_deg(params),
        "altitude_band_m": [params.turn.altitude_min_m, params.turn.altitude_max_m],
        "altitude_range_m": [float(col("p_z").min()), float(col("p_z").max())],
        "min_fold_m": {"right": float(col("q_FO_r").min()), "left": float(col("q_FO_l").min())},
        "tail_rot_range_deg": [float(v / DEG) for v in (col("q_RO").min(), col("q_RO").max())],
        "final_position_m": [float(col(n)[-1]) for n in ("p_x", "p_y", "p_z")],
    }


def plot_turn(plan: Plan, path: Path) -> None:
    """Fig. 5 of the paper: the CoM trajectory in 3D and its projection on the xy plane."""
    import matplotlib  # noqa: PLC0415 (only this function needs matplotlib)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    r = plan.result
    t = np.linspace(r.t0, r.tf, 800)
    x = np.atleast_2d(r.state(t))
    px, py, pz = (x[:, STATE_NAMES.index(n)] for n in ("p_x", "p_y", "p_z"))
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    floor = float(min(pz.min(), 0.0))
    ax.plot(px, py, np.full_like(pz, floor), color="0.6", label="xy projection")
    ax.plot(px, py, pz, color="tab:blue", label="body CoM")
    ax.scatter([px[0]], [py[0]], [pz[0]], color="tab:green", label="launch")
    ax.set_xlabel("p_x (m)")
    ax.set_ylabel("p_y (m, left)")
    ax.set_zlabel("p_z (m)")
    d = plan.details
    ax.set_title(
        f"banked turn: yaw {d['yaw_deg']:g} deg, roll0 {d['roll0_deg']:g} deg, "
        f"launch {plan.launch_pitch_deg:.1f} deg, {plan.duration_s:.2f} s"
    )
    ax.legend(loc="upper left")
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)


MANEUVER = Maneuver(
    name="turn",
    label="banked turn",
    help="the banked turn (paper section III.D, 3D model)",
    options=TurnOptions,
    plan=lambda options, params, *, progress=None: plan_turn(options, params, progress=progress),
    plot=plot_turn,
)

__all__ = [
    "DEFAULT_KNOTS", "MANEUVER", "TurnOptions", "arc_guess", "base_problem", "effort",
    "plan_turn", "solver", "turn_problem",
]  # fmt: skip
