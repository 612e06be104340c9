"""The model a flight is fitted with: the planner's B2 model driven by the logged commands.

What flew is the planner's longitudinal model (``groundstation.planning.longitudinal``) with
the hindlimb servos and the flapping motor of ``[servo]`` / ``[motor]``
(``groundstation.hil.servo``): the same equations, actuator models and integrator as the
HIL plant (``groundstation.hil.plant``: classic RK4, ``substeps`` steps per 10 ms control
tick, the tick's commands held), with the aerodynamic scale factors
``k = [thrust, lift, drag]`` (``longitudinal.SCALES``) as an input instead of constants.

State, the plant's 13 (``hil.plant``): the body ``[q_y, p_x, p_z, dq_y, dp_x, dp_z]`` and
the actuators ``[theta_L, dtheta_L, theta_R, dtheta_R, phi, omega, domega]``. The actuators
do not depend on the body, so a flight's actuator trajectory is computed once from the
logged commands (:meth:`FitModel.actuators`); only the body is estimated.

Compiled functions (cached on disk like the plant's tick, ``hil.plant.compile_tick``):

* ``tick(xb[6], xa[7], u[3], k[3], dt) -> x_next[13]``;
* ``tick_jac(...) -> (x_next[13], d body_next / d xb [6x6], d body_next / d k [6x3])``,
  evaluated for every tick of every flight at once (``Function.map``);
* ``act_tick(xa[7], u[3], dt) -> xa_next[7]``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from groundstation.hil.model import planning_model
from groundstation.hil.plant import NX, compile_tick, derivative_expr
from groundstation.planning.longitudinal import SCALES, build_model, scale_values
from groundstation.planning.params import B2Params
from protocols.hil import SERVO_NEUTRAL_US, SERVO_US_PER_RAD, THROTTLE_OFF_US

NB = 6  # body states
NA = NX - NB  # actuator states
NK = len(SCALES)
BODY_NAMES = ("pitch", "px", "pz", "pitch_rate", "vx", "vz")
IDX_PITCH, IDX_PX, IDX_PZ, IDX_Q, IDX_VX, IDX_VZ = range(NB)


def commands(left_us: np.ndarray, right_us: np.ndarray, throttle_us: np.ndarray) -> np.ndarray:
    """The plant's inputs ``[left rad, right rad, throttle 0..1]`` (3 x N) from the pulse
    widths the flight computer wrote (``protocols.hil`` servo geometry)."""
    return np.vstack(
        [
            (np.asarray(left_us, float) - SERVO_NEUTRAL_US) / SERVO_US_PER_RAD,
            (np.asarray(right_us, float) - SERVO_NEUTRAL_US) / SERVO_US_PER_RAD,
            (np.asarray(throttle_us, float) - THROTTLE_OFF_US) / 1000.0,
        ]
    )


def _rk4(f: ca.Function, x: ca.MX, u: ca.MX, k: ca.MX, dt: ca.MX, substeps: int) -> ca.MX:  # noqa: PLR0917
    """``substeps`` classic RK4 steps of ``f(x, u, k)`` over ``dt`` (the plant's integrator)."""
    xh, uh = ca.MX.sym("x", x.shape[0]), ca.MX.sym("u", 3)
    kh, hh = ca.MX.sym("k", NK), ca.MX.sym("h")
    k1 = f(xh, uh, kh)
    k2 = f(xh + 0.5 * hh * k1, uh, kh)
    k3 = f(xh + 0.5 * hh * k2, uh, kh)
    k4 = f(xh + hh * k3, uh, kh)
    step = ca.Function("rk4", [xh, uh, kh, hh], [xh + (hh / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)])
    h = dt / substeps
    for _ in range(substeps):
        x = step(x, u, k, h)
    return x


@dataclass(frozen=True)
class FitModel:
    """The compiled functions of the fit's model for one parameter set (see module doc)."""

    params: B2Params
    substeps: int
    tick: ca.Function
    tick_jac: ca.Function
    act_tick: ca.Function
    integrator: str

    @property
    def scales(self) -> np.ndarray:
        """The parameter set's own scale factors (the fit's prior)."""
        return np.array(scale_values(self.params))

    def actuators(self, u: np.ndarray, dt: float) -> np.ndarray:
        """The actuator states (7 x N+1) over a flight's commands ``u`` (3 x N), from rest
        at the first command (servos settled where it holds them, motor stopped)."""
        n = u.shape[1]
        xa = np.zeros((NA, n + 1))
        xa[0, 0] = u[0, 0]  # theta_L
        xa[2, 0] = u[1, 0]  # theta_R
        mapped = self.act_tick
        for i in range(n):
            xa[:, i + 1] = np.asarray(mapped(xa[:, i], u[:, i], dt)).ravel()
        return xa


def build_fit_model(params: B2Params, *, substeps: int = 10, integrator: str = "auto") -> FitModel:
    """The fit's model for ``params`` (compiled when a C compiler is there, cached)."""
    plant_model = planning_model(params)
    lon = build_model(params)
    k_sym = ca.SX.sym("k", NK)

    def accel(q: ca.SX, qd: ca.SX, qdd_a: ca.SX) -> ca.SX:
        return lon.full_accel_scaled(q, qd, qdd_a, k_sym)

    model = replace(plant_model, name="fit", accel=accel)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", 3)
    xdot, _ = derivative_expr(model, plant_model.servo, plant_model.motor, x, u, ca.SX(0.0))
    f = ca.Function("fit_f", [x, u, k_sym], [ca.cse(xdot)])
    xb, xa = ca.MX.sym("xb", NB), ca.MX.sym("xa", NA)
    um, km, dt = ca.MX.sym("u", 3), ca.MX.sym("k", NK), ca.MX.sym("dt")
    x_next = _rk4(f, ca.vertcat(xb, xa), um, km, dt, substeps)
    body = x_next[:NB]
    tick = ca.Function("fit_tick", [xb, xa, um, km, dt], [x_next])
    tick_jac = ca.Function(
        "fit_tick_jac",
        [xb, xa, um, km, dt],
        [x_next, ca.jacobian(body, xb), ca.jacobian(body, km)],
    )
    # the actuators alone (their rows of f do not depend on the body or on k)
    xa_s = ca.SX.sym("xa", NA)
    xfull = ca.vertcat(ca.SX.zeros(NB), xa_s)
    fa = ca.Function("fit_fa", [xa_s, u, k_sym], [ca.substitute(xdot[NB:], x, xfull)])
    xam = ca.MX.sym("xa", NA)
    act = ca.Function(
        "fit_act_tick", [xam, um, dt], [_rk4(fa, xam, um, ca.MX.zeros(NK), dt, substeps)]
    )
    (tick_c, how), (jac_c, _), (act_c, _) = (
        compile_tick(tick, integrator),
        compile_tick(tick_jac, integrator),
        compile_tick(act, integrator),
    )
    return FitModel(params, substeps, tick_c, jac_c, act_c, how)
