"""Euler-Lagrange equations of a tree of rigid bodies, derived symbolically in CasADi (SX).

Each body is given by its mass, its principal inertia about its CoM (in its own frame), its
rotation matrix ``R(q)`` (body frame -> world) and its CoM position ``p(q)`` in the world frame,
all as SX expressions of the generalized coordinates. Nothing here is specific to B2 or to
planar motion: the longitudinal model and the 3D banked-turn model use the same code.

With ``v = J_p(q) qd`` and the body-frame angular velocity ``w = vee(R^T dR/dt) = J_w(q) qd``::

    T = sum 1/2 m v.v + 1/2 w.I w = 1/2 qd^T D(q) qd,   D = sum m J_p^T J_p + J_w^T I J_w
    V = sum m g p_z
    D(q) qdd + C(q, qd) qd + G(q) = tau,  C qd = (dD/dt) qd - dT/dq,  G = dV/dq.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class RigidBody:
    name: str
    mass: float
    inertia: tuple[float, float, float]  # principal moments about the CoM, body frame
    rotation: ca.SX  # 3x3, body -> world
    com: ca.SX  # 3x1, world frame


@dataclass(frozen=True)
class EulerLagrange:
    """Symbolic terms of ``D qdd + h = tau`` with ``h = C qd + G``."""

    q: ca.SX
    qd: ca.SX
    D: ca.SX
    h: ca.SX  # C(q, qd) qd + G(q)
    kinetic: ca.SX
    potential: ca.SX


def rot_x(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a: ca.SX) -> ca.SX:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def time_derivative(expr: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """d/dt of an expression of ``q`` along ``qd`` (same shape as ``expr``)."""
    flat = ca.vec(expr)
    return ca.reshape(ca.jtimes(flat, q, qd), expr.size1(), expr.size2())


def body_angular_velocity(rotation: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """``vee(R^T dR/dt)``: angular velocity in the body's own frame."""
    w_hat = rotation.T @ time_derivative(rotation, q, qd)
    return ca.vertcat(w_hat[2, 1], w_hat[0, 2], w_hat[1, 0])


def derive(bodies: Sequence[RigidBody], q: ca.SX, qd: ca.SX, gravity: float) -> EulerLagrange:
    """Mass matrix, Coriolis/centrifugal + gravity vector and energies of ``bodies``.

    ``C qd`` is assembled body by body (Newton-Euler projected on the coordinates) rather than
    by differentiating ``D``: ``sum m J_p^T (dJ_p/dt qd) + J_w^T (I dJ_w/dt qd + w x I w)``.
    It is the same vector as ``(dD/dt) qd - dT/dq`` but a much smaller expression, which is
    what the planner's exact Hessians pay for.
    """
    n = q.numel()
    D = ca.SX.zeros(n, n)
    h = ca.SX.zeros(n)
    kinetic = ca.SX(0)
    potential = ca.SX(0)
    for b in bodies:
        Jp = ca.jacobian(b.com, q)
        v = Jp @ qd
        w = body_angular_velocity(b.rotation, q, qd)
        Jw = ca.jacobian(w, qd)  # w is linear in qd
        inertia = ca.diag(ca.DM(list(b.inertia)))
        D += b.mass * (Jp.T @ Jp) + Jw.T @ inertia @ Jw
        a_bias = ca.jtimes(v, q, qd)  # (dJ_p/dt) qd
        w_bias = ca.jtimes(w, q, qd)  # (dJ_w/dt) qd
        Iw = inertia @ w
        h += b.mass * (Jp.T @ a_bias) + Jw.T @ (inertia @ w_bias + ca.cross(w, Iw))
        kinetic += 0.5 * b.mass * ca.dot(v, v) + 0.5 * ca.dot(w, Iw)
        potential += b.mass * gravity * b.com[2]
    D = 0.5 * (D + D.T)  # exactly symmetric despite round-off in the sums
    h += ca.gradient(potential, q)
    return EulerLagrange(q, qd, D, h, kinetic, potential)
