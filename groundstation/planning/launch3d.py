"""The longitudinal launch stated on the 3D model: the cross-check of the 3D model and of the
implicit transcription.

:func:`embed_longitudinal` takes any problem on the longitudinal reduced state
(:data:`groundstation.planning.pfl.STATE_NAMES`, control ``nu_DV``), for instance
:func:`groundstation.planning.launch_problem.launch_problem`, and states it on the 3D model:
the same bounds, the same named constraint groups and costs (their functions see the
longitudinal sub-vector of the 3D state), with the lateral motion started at zero (roll, yaw,
``p_y`` and their rates) and the lateral inputs pinned (both wings fully open, no tail
rotation). The lateral states stay free: the symmetric model must keep them at zero by
itself. Solved, it must reproduce the longitudinal plan.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from groundstation.planning.params import B2Params
from groundstation.planning.pfl import STATE_NAMES as LONG_STATES
from groundstation.planning.pfl3d import STATE_NAMES, TurnDynamics
from groundstation.planning.turn_problem import base_problem
from groundstation.trajopt.constraints import ConstraintGroup
from groundstation.trajopt.ocp import CostTerm, OptimalControlProblem
from groundstation.trajopt.result import Result

#: Where each longitudinal state sits in the 3D reduced state.
LONG_INDEX: tuple[int, ...] = tuple(STATE_NAMES.index(n) for n in LONG_STATES)


def _sub(x: ca.SX) -> ca.SX:
    return ca.vertcat(*[x[i] for i in LONG_INDEX])


def embed_longitudinal(
    long_ocp: OptimalControlProblem, params: B2Params, dynamics: TurnDynamics, tf: float
) -> Any:
    """The 3D implicit problem equivalent to ``long_ocp`` with the final time fixed at ``tf``."""
    ocp = base_problem(params, dynamics, tf)
    span = params.wing.span_m
    pinned = {"q_RO": 0.0, "dq_RO": 0.0, "q_FO_r": span, "dq_FO_r": 0.0,
              "q_FO_l": span, "dq_FO_l": 0.0}  # fmt: skip
    lo3, hi3 = ocp.state_bounds(3)
    lo_l, hi_l = long_ocp.state_bounds(3)
    # the longitudinal states get the longitudinal bounds (its launch conditions are its own
    # named groups); the lateral states keep the 3D launch's fixed initial values
    for at, row in (("all", 1), ("initial", 0), ("final", 2)):
        lo, hi = lo3[row].copy(), hi3[row].copy()
        lo[list(LONG_INDEX)], hi[list(LONG_INDEX)] = lo_l[row], hi_l[row]
        lower = {n: float(v) for n, v in zip(STATE_NAMES, lo, strict=True)}
        upper = {n: float(v) for n, v in zip(STATE_NAMES, hi, strict=True)}
        ocp.bound_states(lower={**lower, **pinned}, upper={**upper, **pinned}, at=at)
    ulo, uhi = long_ocp.control_bounds(1)
    ocp.bound_controls(lower=[ulo[0, 0], 0, 0, 0], upper=[uhi[0, 0], 0, 0, 0])
    ocp.initial_equal("initial roll", ["q_x"], [0.0])
    for grp in long_ocp.groups:
        ocp.add_group(_wrap_group(grp))
    for term in long_ocp.costs:
        ocp.add_cost(CostTerm(_stage(term.fn), term.quadrature, term.weight))
    for terminal in long_ocp.terminal:
        ocp.terminal_cost(_terminal(terminal))
    return ocp


def _stage(fn: Callable[..., Any]) -> Callable[[ca.SX, ca.SX, ca.SX], Any]:
    def wrapped(x: ca.SX, u: ca.SX, t: ca.SX) -> Any:
        return fn(_sub(x), u[0], t)

    return wrapped


def _boundary(fn: Callable[..., Any]) -> Callable[[ca.SX, ca.SX, ca.SX, ca.SX], Any]:
    def wrapped(x0: ca.SX, xf: ca.SX, t0: ca.SX, t1: ca.SX) -> Any:
        return fn(_sub(x0), _sub(xf), t0, t1)

    return wrapped


def _terminal(fn: Callable[..., Any]) -> Callable[[ca.SX, ca.SX], Any]:
    def wrapped(xf: ca.SX, t1: ca.SX) -> Any:
        return fn(_sub(xf), t1)

    return wrapped


def _wrap_group(grp: ConstraintGroup) -> ConstraintGroup:
    wrapped = _boundary(grp.fn) if grp.kind == "boundary" else _stage(grp.fn)
    return ConstraintGroup(
        grp.name, grp.kind, wrapped, grp.lower, grp.upper, grp.midpoints, grp.window,
        grp.average, grp.quadrature,
    )  # fmt: skip


def longitudinal_guess(long_result: Result, params: B2Params) -> tuple[np.ndarray, np.ndarray]:
    """A 3D ``(x, u)`` at the same knots from a longitudinal result (lateral zero)."""
    x = np.zeros((long_result.knots, len(STATE_NAMES)))
    x[:, list(LONG_INDEX)] = long_result.x
    x[:, STATE_NAMES.index("q_FO_r")] = x[:, STATE_NAMES.index("q_FO_l")] = params.wing.span_m
    u = np.zeros((long_result.knots, 4))
    u[:, 0] = long_result.u[:, 0]
    return x, u
