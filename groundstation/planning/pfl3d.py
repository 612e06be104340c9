"""Partial feedback linearization of the 3D model: reduced state, implicit and explicit forms.

As in the longitudinal planner (:mod:`groundstation.planning.pfl`), flapping and pronation
track their sinusoids exactly (their accelerations are known functions of time) and the other
actuated joints' accelerations are the new controls::

    x = [q_x, q_y, q_z, p_x, p_y, p_z, q_DV, q_RO, q_FO,r, q_FO,l,  their rates]   (20)
    u = [nu_DV, nu_RO, nu_FO,r, nu_FO,l]                                             (4)
    a = [q_x'', q_y'', q_z'', p_x'', p_y'', p_z'']                                   (6)

The **implicit** form (what the planner collocates) is ``xdot = [x_rates, a, u]`` with the six
unactuated rows of ``D q'' + C q' + G - Gamma = 0`` (no joint torque in them) as the residual,
``q'' = [a, q_FL''(t), q_PS''(t), u]``, each row divided by the nominal diagonal of
``D_uu`` (so it reads as an acceleration error). The **explicit** form solves those rows for
``a`` (``D_uu a = Gamma_u - h_u - D_ua q_a''``, a 6x6 solve); it is used only to re-simulate a plan
and to start ``a`` consistently from a state guess.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from groundstation.planning.model3d import CONTROLLED, UNACTUATED, Model3D
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import wing_references

POSITIONS: tuple[str, ...] = (
    "q_x", "q_y", "q_z", "p_x", "p_y", "p_z", "q_DV", "q_RO", "q_FO_r", "q_FO_l",
)  # fmt: skip
STATE_NAMES: tuple[str, ...] = POSITIONS + tuple(f"d{n}" for n in POSITIONS)
CONTROL_NAMES: tuple[str, ...] = ("nu_DV", "nu_RO", "nu_FO_r", "nu_FO_l")
ACCEL_NAMES: tuple[str, ...] = ("dd_q_x", "dd_q_y", "dd_q_z", "dd_p_x", "dd_p_y", "dd_p_z")
RESIDUAL_NAMES: tuple[str, ...] = (
    "roll", "pitch", "yaw", "force x", "force y", "force z",
)  # fmt: skip
NP = len(POSITIONS)


def full_state(params: B2Params, x: Any, t: Any) -> tuple[ca.SX, ca.SX]:
    """``(q, qd)`` of the 12-DoF model from the reduced state at time ``t``."""
    fl, dfl, _, ps, dps, _ = wing_references(params, t)
    q = ca.vertcat(x[0:6], fl, ps, x[6:10])
    qd = ca.vertcat(x[10:16], dfl, dps, x[16:20])
    return q, qd


def full_accel(params: B2Params, a: Any, u: Any, t: Any) -> ca.SX:
    """``q''`` of the 12-DoF model from the unactuated accelerations and the controls."""
    _, _, ddfl, _, _, ddps = wing_references(params, t)
    return ca.vertcat(a, ddfl, ddps, u)


@dataclass(frozen=True)
class TurnDynamics:
    """``implicit(x, u, a, t) -> (xdot, r)``, ``explicit(x, u, t) -> xdot`` and
    ``accel(x, u, t) -> a`` (the explicit solve), all ``casadi.Function`` with SX inside."""

    implicit: ca.Function
    explicit: ca.Function
    accel: ca.Function


def turn_dynamics(model: Model3D) -> TurnDynamics:
    p = model.params
    x = ca.SX.sym("x", 2 * NP)
    u = ca.SX.sym("u", len(CONTROL_NAMES))
    a = ca.SX.sym("a", len(ACCEL_NAMES))
    t = ca.SX.sym("t")
    q, qd = full_state(p, x, t)
    # rows divided by the nominal diagonal of D_uu: the residual is then an acceleration error
    # (m/s^2, rad/s^2) and the rotational rows (inertias ~1e-4) are not drowned by the forces
    q_nom = np.zeros(12)
    q_nom[10:12] = p.wing.span_m
    scale = np.diag(np.asarray(model.mass_matrix(q_nom)))[list(UNACTUATED)]
    # common subexpression elimination: the Lagrangian's terms repeat the same products of
    # sines and cosines; merged, the residual is ~40% fewer operations, and so are the exact
    # Jacobian and Hessian derived from it (docs/turn.md, Benchmark)
    r = ca.cse(model.residual(q, qd, full_accel(p, a, u, t)) / ca.DM(scale))
    xdot = ca.vertcat(x[NP:], a, u)
    implicit = ca.Function(
        "turn_implicit", [x, u, a, t], [xdot, r], ["x", "u", "a", "t"], ["xdot", "r"]
    )
    # explicit: r is affine in a, r = D_uu a + r(a = 0)
    r0 = ca.substitute(r, a, ca.SX.zeros(a.numel()))
    D_uu = ca.jacobian(r, a)
    a_sol = ca.solve(D_uu, -r0)
    accel = ca.Function("turn_accel", [x, u, t], [a_sol], ["x", "u", "t"], ["a"])
    explicit = ca.Function(
        "turn_explicit", [x, u, t], [ca.vertcat(x[NP:], a_sol, u)], ["x", "u", "t"], ["xdot"]
    )
    return TurnDynamics(implicit, explicit, accel)


__all__ = [
    "ACCEL_NAMES",
    "CONTROLLED",
    "CONTROL_NAMES",
    "RESIDUAL_NAMES",
    "STATE_NAMES",
    "UNACTUATED",
    "TurnDynamics",
    "full_accel",
    "full_state",
    "turn_dynamics",
]  # fmt: skip
