"""The vehicle model the plant integrates, behind one small interface.

The plant needs one thing from the B2 model: the accelerations of the unactuated coordinates
``q_u = (q_y, p_x, p_z)`` when the actuated ones ``q_a = (q_FL, q_PS, q_DV)`` follow a
prescribed motion (positions, rates and accelerations given). That is the partial feedback
linearization of the paper's section III-A with ``nu = qdd_a`` supplied by the plant rather
than by the sinusoids of the plan: the plant makes the flapping follow the *motor* (which spins
up and down with the throttle) and the tail follow the *servos* (rate limit, lag).

With the Euler-Lagrange form ``D(q) qdd + h(q, qd) = B u + Gamma(q, qd)`` (eq. 2, ``B`` acting
on the actuated rows only), the unactuated rows give::

    qdd_u = D_uu^-1 (Gamma_u - h_u - D_ua qdd_a)

:class:`PlantModel` carries that map as CasADi SX expressions, so the plant can inline it into
one expanded integrator Function. Frames are the planner's: x forward, z up, pitch ``q_y``
positive nose up, ``q = (q_y, p_x, p_z, q_FL, q_PS, q_DV)``.

:func:`planning_model` builds it from the planner's longitudinal model (the same equations the
plan was optimized with); :func:`ballistic_model` is a rigid body under gravity only, the
independent reference for the plant's tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from groundstation.hil.servo import MotorParams, ServoParams

#: ``(q[6], qd[6], qdd_a[3]) -> qdd_u[3]`` as SX expressions.
AccelFn = Callable[[ca.SX, ca.SX, ca.SX], ca.SX]

G0 = 9.81


@dataclass(frozen=True)
class Sinusoid:
    """``a sin(phase + b) + c`` (rad), the shape of q_FL or q_PS over a wingbeat."""

    amplitude_rad: float
    phase_rad: float
    offset_rad: float


@dataclass(frozen=True)
class PlantModel:
    """What the plant integrates: the unactuated accelerations and the wingbeat shapes."""

    name: str
    accel: AccelFn
    flapping: Sinusoid
    pronation: Sinusoid
    omega_nominal: float  # flapping angular frequency at full throttle, rad/s
    gravity: float = G0
    #: the actuators of this parameter set (``[servo]``, ``[motor]``), a plant's defaults
    servo: ServoParams = field(default_factory=ServoParams)
    motor: MotorParams = field(default_factory=MotorParams)


def ballistic_model(
    *, omega_nominal: float = 2 * math.pi * 10.0, gravity: float = G0
) -> PlantModel:
    """A rigid body under gravity alone: ``qdd_u = (0, 0, -g)`` whatever the appendages do."""

    def accel(q: ca.SX, qd: ca.SX, qdd_a: ca.SX) -> ca.SX:
        return ca.vertcat(0.0, 0.0, -gravity) + 0 * q[:3]

    zero = Sinusoid(0.0, 0.0, 0.0)
    return PlantModel("ballistic", accel, zero, zero, omega_nominal, gravity)


def planning_model(params: Any | None = None, *, aero: bool = True) -> PlantModel:
    """The planner's longitudinal B2 model (``groundstation.planning``) as a plant model.

    ``params`` is a :class:`groundstation.planning.params.B2Params` (defaults when None);
    ``aero=False`` drops the aerodynamic forces (for the plant's free-fall tests).
    """
    # lazily: building the planner's model is only needed when a plant is made
    from groundstation.planning.longitudinal import build_model  # noqa: PLC0415
    from groundstation.planning.params import B2Params  # noqa: PLC0415

    p = params if params is not None else B2Params()
    m = build_model(p, aerodynamics=aero)
    full_accel = m.full_accel

    def accel(q: ca.SX, qd: ca.SX, qdd_a: ca.SX) -> ca.SX:
        return full_accel(q, qd, qdd_a)

    fl, ps = p.flapping, p.pronation
    rad = math.radians
    return PlantModel(
        name="b2_longitudinal" if aero else "b2_longitudinal_noaero",
        accel=accel,
        flapping=Sinusoid(rad(fl.amplitude_deg), rad(fl.phase_deg), rad(fl.offset_deg)),
        pronation=Sinusoid(rad(ps.amplitude_deg), rad(ps.phase_deg), rad(ps.offset_deg)),
        omega_nominal=p.omega,
        gravity=p.environment.gravity_ms2,
        servo=ServoParams.from_b2(p),
        motor=MotorParams.from_b2(p),
    )
