"""The banked turn (paper section III.D) on the 3D model with implicit dynamics.

The robot is hand-launched at ``v0`` along its body axis (the optimizer picks the launch
pitch), starts banked at ``roll0`` and must end with its yaw at ``yaw`` (within
``turn.yaw_tolerance_deg``) flying along its new heading (lateral speed within
``turn.sideslip_tolerance_ms``, at least 1 m/s forward); the duration is free in
``[turn.tf_min_s, tmax]``. First the feasibility problem (``J = 0``, as in the paper),
then, warm-started from it, the control effort ``J = integral of sum_i (nu_i / nu_max_i)^2``
(each actuated acceleration normalized by its bound, so the tail's rad/s^2 and the folds'
m/s^2 weigh alike).

:func:`launch_problem_3d` states the paper's launch (eq. 9) on the same 3D model with the
lateral motion pinned (roll 0, equal folds, no tail rotation): it reproduces the longitudinal
launch, which is how the 3D model and the implicit transcription are cross-checked.

Every constraint has a name (``"final yaw"``, ``"launch velocity"``, ``"bound q_x"``, ...), so
a turn the model cannot make fails with the violated constraints spelled out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.planning.model3d import build_model3d
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import (
    ACCEL_NAMES,
    CONTROL_NAMES,
    RESIDUAL_NAMES,
    STATE_NAMES,
    TurnDynamics,
    turn_dynamics,
)
from groundstation.trajopt.collocation import ProgressFn
from groundstation.trajopt.guesses import ArrayGuess, Guess
from groundstation.trajopt.implicit import ImplicitHermiteSimpson, ImplicitProblem
from groundstation.trajopt.ocp import FreeTime
from groundstation.trajopt.result import Result, format_violations

DEG = math.pi / 180.0
DEFAULT_KNOTS = 141  # paper section III.D
#: Generous limits on the body accelerations (the flap ripple is ~400 rad/s^2 of pitch and
#: ~50 m/s^2) and speeds: they keep IPOPT's trial points physical.
ANGULAR_ACCEL_MAX = 3000.0
LINEAR_ACCEL_MAX = 400.0
SPEED_MAX = 25.0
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


@dataclass(frozen=True)
class TurnSpec:
    """What to fly. Angles in degrees; ``None`` takes the value from ``params.turn``."""

    yaw_deg: float | None = None
    roll0_deg: float | None = None
    tmax_s: float | None = None
    knots: int = DEFAULT_KNOTS
    cost: bool = True  # after the feasibility solve, minimize the control effort
    cost_weight: float = 100.0  # scales J so that it is not lost in the solver tolerances


@dataclass(frozen=True)
class TurnPlan:
    """A solved turn: the final result (effort-optimal when asked, else feasibility), the
    feasibility result it started from, and the launch the optimizer chose."""

    result: Result
    feasibility: Result
    problem: ImplicitProblem
    params: B2Params
    yaw_deg: float
    roll0_deg: float

    @property
    def launch_pitch_deg(self) -> float:
        return float(self.result.x[0, STATE_NAMES.index("q_y")]) / DEG

    @property
    def duration_s(self) -> float:
        return float(self.result.tf - self.result.t0)

    def column(self, name: str) -> np.ndarray:
        """A state or control at the knots by name."""
        if name in STATE_NAMES:
            return np.asarray(self.result.x[:, STATE_NAMES.index(name)])
        return np.asarray(self.result.u[:, CONTROL_NAMES.index(name)])


def _i(name: str) -> int:
    return STATE_NAMES.index(name)


def base_problem(params: B2Params, dynamics: TurnDynamics, tf: FreeTime) -> ImplicitProblem:
    """The 3D implicit problem with bounds (f1, f2), launch conditions (g2) and no target."""
    b, fo, tr, tu = params.bounds, params.fold, params.tail_rotation, params.turn
    span = params.wing.span_m
    ocp = ImplicitProblem(
        dynamics.explicit,
        STATE_NAMES,
        CONTROL_NAMES,
        t0=0.0,
        tf=tf,
        implicit=dynamics.implicit,
        algebraic_names=ACCEL_NAMES,
        residual_names=tuple(f"{n} equation of motion" for n in RESIDUAL_NAMES),
        algebraic_guess=dynamics.accel,
        algebraic_bounds=(
            [-ANGULAR_ACCEL_MAX] * 3 + [-LINEAR_ACCEL_MAX] * 3,
            [ANGULAR_ACCEL_MAX] * 3 + [LINEAR_ACCEL_MAX] * 3,
        ),
    )
    w, fr = tu.angular_rate_max_rads, fo.rate_max_ms
    lower = {
        "q_x": -tu.roll_max_deg * DEG, "q_y": b.pitch_min_deg * DEG, "p_z": b.pz_min_m,
        "q_DV": b.tail_min_deg * DEG, "q_RO": tr.min_deg * DEG,
        "q_FO_r": fo.min_span_fraction * span, "q_FO_l": fo.min_span_fraction * span,
        "dq_x": -w, "dq_y": -b.pitch_rate_max_rads, "dq_z": -w,
        "dq_DV": -b.tail_rate_max_rads, "dq_RO": -tr.rate_max_rads,
        "dq_FO_r": -fr, "dq_FO_l": -fr,
        "dp_x": -SPEED_MAX, "dp_y": -SPEED_MAX, "dp_z": -SPEED_MAX,
    }  # fmt: skip
    upper = {
        "q_x": tu.roll_max_deg * DEG, "q_y": b.pitch_max_deg * DEG,
        "q_DV": b.tail_max_deg * DEG, "q_RO": tr.max_deg * DEG,
        "q_FO_r": span, "q_FO_l": span,
        "dq_x": w, "dq_y": b.pitch_rate_max_rads, "dq_z": w,
        "dq_DV": b.tail_rate_max_rads, "dq_RO": tr.rate_max_rads,
        "dq_FO_r": fr, "dq_FO_l": fr,
        "dp_x": SPEED_MAX, "dp_y": SPEED_MAX, "dp_z": SPEED_MAX,
    }  # fmt: skip
    ocp.bound_states(lower=lower, upper=upper)
    # launch conditions (g2) that sit on a bound (p_z = 0, wings fully open) are fixed through
    # the first knot's bounds, not equality constraints: an equality on an active bound makes
    # the interior point's bound multipliers blow up
    fixed = {
        "p_x": 0.0, "p_y": 0.0, "p_z": 0.0, "q_z": 0.0, "dq_x": 0.0, "dq_y": 0.0, "dq_z": 0.0,
        "q_DV": 0.0, "dq_DV": 0.0, "q_RO": 0.0, "dq_RO": 0.0,
        "q_FO_r": span, "dq_FO_r": 0.0, "q_FO_l": span, "dq_FO_l": 0.0,
    }  # fmt: skip
    ocp.bound_states(lower={**lower, **fixed}, upper={**upper, **fixed}, at="initial")
    na, nf = b.tail_accel_max_rads2, fo.accel_max_ms2
    ocp.bound_controls(
        lower=[-na, -tr.accel_max_rads2, -nf, -nf], upper=[na, tr.accel_max_rads2, nf, nf]
    )
    v0 = tu.launch_speed_ms
    iy, ix, iz = _i("q_y"), _i("dp_x"), _i("dp_z")
    iv = _i("dp_y")
    # launch along the body axis: no initial angle of attack (paper, g2)
    ocp.boundary(
        "launch velocity",
        lambda x0, xf, t0, t1: ca.vertcat(
            x0[ix] - v0 * ca.cos(x0[iy]), x0[iv], x0[iz] - v0 * ca.sin(x0[iy])
        ),
        0.0,
    )
    return ocp


def turn_problem(params: B2Params, spec: TurnSpec, dynamics: TurnDynamics) -> ImplicitProblem:
    tu = params.turn
    yaw = tu.yaw_final_deg if spec.yaw_deg is None else float(spec.yaw_deg)
    roll0 = tu.roll0_deg if spec.roll0_deg is None else float(spec.roll0_deg)
    tmax = tu.tf_max_s if spec.tmax_s is None else float(spec.tmax_s)
    if not tmax > tu.tf_min_s:
        raise ParameterError(f"--tmax {tmax:g} s must exceed turn.tf_min_s ({tu.tf_min_s:g} s)")
    if abs(roll0) > tu.roll_max_deg:
        raise ParameterError(f"initial roll {roll0:g} deg exceeds turn.roll_max_deg")
    ocp = base_problem(params, dynamics, FreeTime(min(2.0, tmax), tu.tf_min_s, tmax))
    ocp.initial_equal("initial roll", ["q_x"], [roll0 * DEG])
    ocp.final_near("final yaw", ["q_z"], [yaw * DEG], [tu.yaw_tolerance_deg * DEG])
    # a turn changes the flight direction, not only the body's: at the end the horizontal
    # velocity is along the new heading (no sideslip) and forward
    iz, ix, iy = _i("q_z"), _i("dp_x"), _i("dp_y")
    eps = tu.sideslip_tolerance_ms

    def lateral(x0: ca.SX, xf: ca.SX, t0: ca.SX, t1: ca.SX) -> ca.SX:
        # world y is left; heading psi (positive right) points along (cos psi, -sin psi)
        return ca.sin(xf[iz]) * xf[ix] + ca.cos(xf[iz]) * xf[iy]

    def forward(x0: ca.SX, xf: ca.SX, t0: ca.SX, t1: ca.SX) -> ca.SX:
        return ca.cos(xf[iz]) * xf[ix] - ca.sin(xf[iz]) * xf[iy]

    ocp.boundary("final heading (no sideslip)", lateral, -eps, eps)
    ocp.boundary("final forward speed", forward, 1.0, SPEED_MAX)
    return ocp


def effort(params: B2Params) -> ca.Function:
    """``sum_i (nu_i / nu_max_i)^2`` as a running-cost integrand."""
    u = ca.SX.sym("u", len(CONTROL_NAMES))
    scale = ca.DM(
        [
            params.bounds.tail_accel_max_rads2,
            params.tail_rotation.accel_max_rads2,
            params.fold.accel_max_ms2,
            params.fold.accel_max_ms2,
        ]
    )
    return ca.Function("effort", [u], [ca.sumsqr(u / scale)])


def arc_guess(params: B2Params, yaw_deg: float, roll0_deg: float, tf: float) -> ArrayGuess:
    """A constant-speed circular arc from the launch to the final heading, wings open, level
    pitch, the bank held: the documented initial guess (positions and velocities consistent
    with the yaw; no dynamics simulated)."""
    n = 61
    s = np.linspace(0.0, 1.0, n)
    v0 = params.turn.launch_speed_ms
    psi = s * yaw_deg * DEG
    total = max(abs(yaw_deg * DEG), 1e-6)
    radius = v0 * tf / total
    sign = 1.0 if yaw_deg >= 0 else -1.0
    x = np.zeros((n, len(STATE_NAMES)))
    x[:, _i("q_x")] = roll0_deg * DEG
    x[:, _i("q_z")] = psi
    x[:, _i("p_x")] = radius * np.sin(np.abs(psi))
    x[:, _i("p_y")] = -sign * radius * (1.0 - np.cos(psi))
    x[:, _i("dp_x")] = v0 * np.cos(psi)
    x[:, _i("dp_y")] = -v0 * np.sin(psi)
    x[:, _i("dq_z")] = yaw_deg * DEG / tf
    x[:, _i("q_FO_r")] = x[:, _i("q_FO_l")] = params.wing.span_m
    return ArrayGuess(s * tf, x, np.zeros((n, len(CONTROL_NAMES))), tf=tf)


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


def plan_turn(
    params: B2Params,
    spec: TurnSpec = TurnSpec(),
    *,
    jit: bool | str = "auto",
    parallel: int = 2,
    dynamics: TurnDynamics | None = None,
    progress: ProgressFn | None = None,
) -> TurnPlan:
    """Solve the turn; raises :class:`PlanInfeasible` naming the violated constraints.

    ``progress`` is called with each IPOPT iteration of both solves (feasibility, then
    effort: the iteration count restarts), as in ``plan_launch``. ``jit``: compile the
    derivatives (``"auto"``: when gcc is on PATH; the first build of a parameter set compiles
    for ~11 s, later ones load the cached library; docs/turn.md, Benchmark).
    """
    dyn = dynamics or turn_dynamics(build_model3d(params))
    ocp = turn_problem(params, spec, dyn)
    yaw = params.turn.yaw_final_deg if spec.yaw_deg is None else float(spec.yaw_deg)
    roll0 = params.turn.roll0_deg if spec.roll0_deg is None else float(spec.roll0_deg)
    guess = arc_guess(params, yaw, roll0, ocp.tf_guess)
    feas = _solve(
        solver(spec.knots, feasibility=True, jit=jit, parallel=parallel, progress=progress),
        ocp,
        guess,
    )
    if not feas.success:
        raise PlanInfeasible(_infeasible(f"a {yaw:g} deg turn from a {roll0:g} deg bank", feas))
    result = feas
    if spec.cost:
        cost_fn = effort(params)
        ocp.running_cost(lambda x, u, t: cost_fn(u), weight=spec.cost_weight)
        method = solver(spec.knots, jit=jit, parallel=parallel, progress=progress)
        result = _solve(method, ocp, feas)
        if not result.success:
            raise PlanInfeasible(_infeasible("the minimum-effort turn", result))
    return TurnPlan(result, feas, ocp, params, yaw, roll0)
