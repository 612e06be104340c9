"""The launch problem (paper section III.B, eq. 9) on the partially feedback-linearized model:
its options, bounds, launch and end conditions, the cost, the reach problem and the linear
guess. :mod:`groundstation.planning.launch` searches its final time and makes the plan.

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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.planning import limits
from groundstation.planning.longitudinal import build_model
from groundstation.planning.maneuver import DEG, option
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import CONTROL_NAMES, STATE_NAMES, reduced_dynamics
from groundstation.trajopt.collocation import LinearGuess
from groundstation.trajopt.constraints import Window
from groundstation.trajopt.ocp import FreeTime, OptimalControlProblem

AVERAGING_CYCLES = 2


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


__all__ = [
    "AVERAGING_CYCLES", "LaunchOptions", "launch_problem", "linear_guess", "reach_problem",
]  # fmt: skip
