"""Partial feedback linearization (paper section III.A) and fast numeric stepping.

The actuated joints are assumed to track their references perfectly: flapping and pronation
follow ``q^r(t) = a sin(omega t + b) + c`` (so their accelerations are known functions of time)
and the tail's acceleration is the new control ``nu_DV = q_DV''``. The unactuated
accelerations then follow from the three unactuated rows of ``D q'' + h = B u + Gamma``, which
contain no joint torque::

    D_uu q_u'' = Gamma_u - h_u - D_ua q_a''          (a 3x3 solve)

Reduced state ``x = [q_y, p_x, p_z, q_DV, q_y', p_x', p_z', q_DV']`` (:data:`STATE_NAMES`),
control ``u = [nu_DV]``; :func:`reduced_dynamics` returns ``f(x, u, t) -> xdot`` as a
``casadi.Function`` (SX inside), usable symbolically by the transcription and numerically by
``solve_ivp``.

For a simulator that drives the actuated joints itself (servo model, throttle-dependent
flapping), :func:`plant_step` returns one RK4 step of the unactuated dynamics given the
actuated joints' position, rate and (constant over the step) acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from groundstation.planning.longitudinal import LongitudinalModel
from groundstation.planning.params import B2Params

STATE_NAMES: tuple[str, ...] = (
    "q_y",
    "p_x",
    "p_z",
    "q_DV",
    "dq_y",
    "dp_x",
    "dp_z",
    "dq_DV",
)
CONTROL_NAMES: tuple[str, ...] = ("nu_DV",)
DEG = math.pi / 180.0


def wing_references(params: B2Params, t: Any) -> tuple[Any, Any, Any, Any, Any, Any]:
    """``(q_FL, dq_FL, ddq_FL, q_PS, dq_PS, ddq_PS)`` at time ``t`` (float or SX)."""
    w = params.omega
    fl, ps = params.flapping, params.pronation
    out = []
    for amp, phase, off in (
        (fl.amplitude_deg, fl.phase_deg, fl.offset_deg),
        (ps.amplitude_deg, ps.phase_deg, ps.offset_deg),
    ):
        a, b, c = amp * DEG, phase * DEG, off * DEG
        arg = w * t + b
        out += [a * ca.sin(arg) + c, a * w * ca.cos(arg), -a * w * w * ca.sin(arg)]
    return out[0], out[1], out[2], out[3], out[4], out[5]


def full_state(params: B2Params, x: Any, t: Any) -> tuple[Any, Any]:
    """``(q, qd)`` of the 6-DoF model from the reduced state at time ``t``."""
    fl, dfl, _, ps, dps, _ = wing_references(params, t)
    q = ca.vertcat(x[0], x[1], x[2], fl, ps, x[3])
    qd = ca.vertcat(x[4], x[5], x[6], dfl, dps, x[7])
    return q, qd


def reduced_dynamics(model: LongitudinalModel) -> ca.Function:
    """``f(x[8], u[1], t) -> xdot[8]`` of the partially feedback-linearized model."""
    p = model.params
    x = ca.SX.sym("x", 8)
    u = ca.SX.sym("u", 1)
    t = ca.SX.sym("t")
    _, _, ddfl, _, _, ddps = wing_references(p, t)
    q, qd = full_state(p, x, t)
    qdd_u = model.full_accel(q, qd, ca.vertcat(ddfl, ddps, u[0]))
    xdot = ca.vertcat(x[4:8], qdd_u, u[0])
    return ca.Function("b2_reduced", [x, u, t], [xdot], ["x", "u", "t"], ["xdot"])


def numeric_rhs(f: ca.Function, control: Callable[[float], float]) -> Callable[..., np.ndarray]:
    """``rhs(t, x)`` for ``scipy.integrate.solve_ivp`` with a control law ``control(t)``."""

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(f(x, control(t), t)).ravel()

    return rhs


def plant_step(model: LongitudinalModel, substeps: int = 1) -> ca.Function:
    """One RK4 step of the unactuated coordinates with prescribed actuated motion.

    ``plant_step(xu[6], qa[3], dqa[3], ddqa[3], dt) -> (xu_next[6], qa_next[3], dqa_next[3],
    ddqu[3])`` where ``xu = [q_y, p_x, p_z, dq_y, dp_x, dp_z]``, ``qa = [q_FL, q_PS, q_DV]``
    and ``ddqa`` is held constant over ``dt`` (``substeps`` RK4 sub-steps); ``ddqu`` is the
    unactuated acceleration at the start of the step (for an accelerometer model). About
    0.1 ms per call from Python with one sub-step.
    """
    xu = ca.SX.sym("xu", 6)
    qa = ca.SX.sym("qa", 3)
    dqa = ca.SX.sym("dqa", 3)
    ddqa = ca.SX.sym("ddqa", 3)
    dt = ca.SX.sym("dt")

    def accel(s: ca.SX, xs: ca.SX) -> ca.SX:
        qa_s = qa + dqa * s + 0.5 * ddqa * s * s
        dqa_s = dqa + ddqa * s
        q = ca.vertcat(xs[0:3], qa_s)
        qd = ca.vertcat(xs[3:6], dqa_s)
        return ca.vertcat(xs[3:6], model.full_accel(q, qd, ddqa))

    h = dt / substeps
    state = xu
    for i in range(substeps):
        s0 = i * h
        k1 = accel(s0, state)
        k2 = accel(s0 + h / 2, state + h / 2 * k1)
        k3 = accel(s0 + h / 2, state + h / 2 * k2)
        k4 = accel(s0 + h, state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    ddqu0 = accel(ca.SX(0), xu)[3:6]
    return ca.Function(
        "plant_step",
        [xu, qa, dqa, ddqa, dt],
        [state, qa + dqa * dt + 0.5 * ddqa * dt * dt, dqa + ddqa * dt, ddqu0],
        ["xu", "qa", "dqa", "ddqa", "dt"],
        ["xu_next", "qa_next", "dqa_next", "ddqu"],
    )
