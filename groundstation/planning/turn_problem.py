"""The banked turn's problem (paper section III.D) on the 3D model with implicit dynamics:
its options, bounds, launch and end conditions, the control effort and the arc guess.
:mod:`groundstation.planning.turn` solves it and makes the plan."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.planning import limits
from groundstation.planning.maneuver import option
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import (
    ACCEL_NAMES,
    CONTROL_NAMES,
    RESIDUAL_NAMES,
    STATE_NAMES,
    TurnDynamics,
)
from groundstation.trajopt.guesses import ArrayGuess
from groundstation.trajopt.implicit import ImplicitProblem
from groundstation.trajopt.ocp import FreeTime

DEG = math.pi / 180.0
DEFAULT_KNOTS = 141  # paper section III.D
#: Generous limits on the body accelerations (the flap ripple is ~400 rad/s^2 of pitch and
#: ~50 m/s^2) and speeds: they keep IPOPT's trial points physical.
ANGULAR_ACCEL_MAX = 3000.0
LINEAR_ACCEL_MAX = 400.0
SPEED_MAX = 25.0


@dataclass(frozen=True)
class TurnOptions:
    """What to fly. ``None`` takes the value from ``params.turn``."""

    yaw_deg: float | None = option(
        None, "final yaw, deg, positive right (default turn.yaw_final_deg)", flag="--yaw"
    )
    roll0_deg: float | None = option(
        None, "initial bank, deg, positive right wing down (default turn.roll0_deg)",
        flag="--roll0",
    )  # fmt: skip
    tmax_s: float | None = option(
        None, "longest allowed duration, s (default turn.tf_max_s)", flag="--tmax"
    )
    knots: int = option(
        DEFAULT_KNOTS, f"collocation knots (default {DEFAULT_KNOTS}, as in the paper)",
        flag="--knots",
    )  # fmt: skip
    tf_guess_s: float | None = option(
        None, "duration of the initial arc guess, s (default: the coordinated-turn estimate)",
        flag="--tf-guess",
    )  # fmt: skip
    time_weight: float | None = option(
        None, "cost per second of the turn (default turn.time_weight)", flag="--time-weight"
    )
    no_jit: bool = option(
        False, "evaluate the derivatives in CasADi's virtual machine, not compiled C "
        "(default: compile when gcc is on PATH; the first run of a parameter set compiles)",
        flag="--no-jit",
    )  # fmt: skip
    parallel: int = 2  # threads for the mapped block evaluations
    cost_weight: float = 100.0  # scales the effort so that it is not lost in the tolerances

    def resolved(self, params: B2Params) -> tuple[float, float, float, float, float]:
        """``(yaw, roll0, tmax, time weight, tf guess)`` with the parameter file's defaults
        (and the coordinated-turn estimate for the guess), checked."""
        tu = params.turn
        yaw = tu.yaw_final_deg if self.yaw_deg is None else float(self.yaw_deg)
        roll0 = tu.roll0_deg if self.roll0_deg is None else float(self.roll0_deg)
        tmax = tu.tf_max_s if self.tmax_s is None else float(self.tmax_s)
        w_t = tu.time_weight if self.time_weight is None else float(self.time_weight)
        for name, value in (("yaw", yaw), ("roll0", roll0), ("tmax", tmax), ("time weight", w_t)):
            if not math.isfinite(value):
                raise ParameterError(f"turn {name} must be finite, got {value!r}")
        if not tmax > tu.tf_min_s:
            raise ParameterError(f"--tmax {tmax:g} s must exceed turn.tf_min_s ({tu.tf_min_s:g} s)")
        if self.tf_guess_s is None:
            guess = min(max(GUESS_FACTORS[0] * coordinated_turn_s(params, yaw), tu.tf_min_s), tmax)
        else:
            guess = float(self.tf_guess_s)
            if not (math.isfinite(guess) and tu.tf_min_s <= guess <= tmax):
                raise ParameterError(
                    f"--tf-guess {guess:g} s is outside [turn.tf_min_s, tmax] = "
                    f"[{tu.tf_min_s:g}, {tmax:g}] s"
                )
        if abs(roll0) > tu.roll_max_deg:
            raise ParameterError(f"initial roll {roll0:g} deg exceeds turn.roll_max_deg")
        if abs(roll0) > limits.roll_limit_deg(params):
            raise ParameterError(
                f"initial roll {roll0:g} deg is beyond the flight computer's bank abort less its "
                f"margin ({limits.roll_limit_deg(params):g} deg): the turn would abort at once"
            )
        if w_t < 0:
            raise ParameterError(f"turn time weight must be >= 0, got {w_t:g}")
        if isinstance(self.knots, bool) or self.knots < 11:
            raise ParameterError(f"knots must be >= 11, got {self.knots}")
        return yaw, roll0, tmax, w_t, guess


#: the arc guess's duration against the coordinated-turn estimate: the first, then the next
#: when the feasibility problem fails from it (a turn too short to roll into its bank)
GUESS_FACTORS = (1.0, 1.3, 1.7, 2.2)


def coordinated_turn_s(params: B2Params, yaw_deg: float) -> float:
    """How long a coordinated turn of ``yaw_deg`` takes at the launch speed and the bank the
    flight computer allows: ``|psi| v / (g tan phi)``. The arc guess's duration when none is
    given: it depends on the problem only, so the plan does not depend on a user's guess."""
    bank = limits.roll_limit_deg(params) * DEG
    v, g = params.turn.launch_speed_ms, params.environment.gravity_ms2
    return abs(yaw_deg) * DEG * v / (g * math.tan(bank))


def _i(name: str) -> int:
    return STATE_NAMES.index(name)


def base_problem(
    params: B2Params,
    dynamics: TurnDynamics,
    tf: float | FreeTime,
    altitude: tuple[float, float] | None = None,
) -> ImplicitProblem:
    """The 3D implicit problem with bounds (f1, f2), launch conditions (g2) and no target;
    ``altitude`` bounds ``p_z`` (default ``[bounds.pz_min_m, inf)``, the launch's)."""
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
    z_lo, z_hi = (b.pz_min_m, math.inf) if altitude is None else altitude
    lower = {
        "q_x": -tu.roll_max_deg * DEG, "q_y": b.pitch_min_deg * DEG, "p_z": z_lo,
        "q_DV": b.tail_min_deg * DEG, "q_RO": tr.min_deg * DEG,
        "q_FO_r": fo.min_span_fraction * span, "q_FO_l": fo.min_span_fraction * span,
        "dq_x": -w, "dq_y": -b.pitch_rate_max_rads, "dq_z": -w,
        "dq_DV": -b.tail_rate_max_rads, "dq_RO": -tr.rate_max_rads,
        "dq_FO_r": -fr, "dq_FO_l": -fr,
        "dp_x": -SPEED_MAX, "dp_y": -SPEED_MAX, "dp_z": -SPEED_MAX,
    }  # fmt: skip
    upper = {
        "q_x": tu.roll_max_deg * DEG, "q_y": b.pitch_max_deg * DEG, "p_z": z_hi,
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


def turn_problem(params: B2Params, options: TurnOptions, dynamics: TurnDynamics) -> ImplicitProblem:
    """The turn of the module docstring without its cost (the feasibility problem)."""
    tu = params.turn
    yaw, roll0, tmax, _, guess = options.resolved(params)
    limits.check_servo_travel(params, rotation=True)
    ocp = base_problem(
        params, dynamics, FreeTime(guess, tu.tf_min_s, tmax),
        (tu.altitude_min_m, tu.altitude_max_m),
    )  # fmt: skip
    limits.pitch_limit(ocp, params, _i("q_y"))
    limits.roll_limit(ocp, params, _i("q_x"))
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
