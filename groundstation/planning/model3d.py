"""The 3D B2 model of paper section III.D: ``D(q) q'' + C q' + G = B u + Gamma`` in 12 DoF.

``q = [q_x, q_y, q_z, p_x, p_y, p_z, q_FL, q_PS, q_DV, q_RO, q_FO,r, q_FO,l]``
(:data:`COORDINATES`): roll, pitch, yaw and the body CoM position (underactuated), then
flapping, pronation, tail pitch, tail rotation and the two wing lengths (actuated,
``B = [0_6x6; I_6]``).

**Attitude.** Roll, pitch and yaw follow the aerospace convention (roll positive right wing
down, pitch positive nose up, yaw positive nose right, applied yaw-pitch-roll) expressed in the
planner's world frame (x forward, y left, z up)::

    R_b = R_z(-q_z) R_y(-q_y) R_x(q_x)

so a right bank (``q_x > 0``) turns the robot right (``q_z`` increasing, ``p_y`` decreasing),
and ``q_x = q_z = 0`` is the longitudinal model's ``R_y(-q_y)``. The links are those of
:mod:`groundstation.planning.kinematics3d` (folding wings, rotating tail); the right and left
wings get their own angle of attack, area and force, so unequal folds bank the robot.

**Lagrangian.** The body, the tail and the wings' translation go through
:func:`groundstation.planning.lagrangian.derive`. A folding wing's rotational inertia depends
on its length, which the constant-inertia Newton-Euler form there does not cover, so its
rotational part is added here: with ``w = J_w qd`` (wing frame) and diagonal ``I(q)``::

    D += J_w^T I J_w + (m/12) e_FO e_FO^T                      (stretch energy m L'^2 / 24)
    h += J_w^T (I dJ_w/dt qd + w x I w + (dI/dt) w) - 1/2 (dI/dq)^T (w * w)

(the last two terms are what a varying ``I`` adds to ``d/dt dT/dqd - dT/dq``). The
aerodynamic forces are mapped by virtual work (eq. 4), ``Gamma = sum_i J_qc,i^T F_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from groundstation.planning import aero
from groundstation.planning.kinematics import Plate
from groundstation.planning.kinematics3d import FoldingWing, b2_geometry_3d
from groundstation.planning.lagrangian import (
    RigidBody,
    body_angular_velocity,
    derive,
    rot_x,
    rot_y,
    rot_z,
)
from groundstation.planning.params import B2Params

COORDINATES: tuple[str, ...] = (
    "q_x", "q_y", "q_z", "p_x", "p_y", "p_z",
    "q_FL", "q_PS", "q_DV", "q_RO", "q_FO_r", "q_FO_l",
)  # fmt: skip
UNACTUATED: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
ACTUATED: tuple[int, ...] = (6, 7, 8, 9, 10, 11)
#: Actuated joints that follow fixed references (PFL): flapping and pronation.
PRESCRIBED: tuple[int, ...] = (6, 7)
#: Actuated joints whose accelerations are the planner's controls.
CONTROLLED: tuple[int, ...] = (8, 9, 10, 11)
N = len(COORDINATES)


def body_rotation(roll: ca.SX, pitch: ca.SX, yaw: ca.SX) -> ca.SX:
    """Body -> world rotation from aerospace-convention angles (see module docstring)."""
    return rot_z(-yaw) @ rot_y(-pitch) @ rot_x(roll)


@dataclass(frozen=True)
class Model3D:
    """Handles of the 3D model (``casadi.Function``, SX inside).

    * ``mass_matrix(q) -> D`` (12x12), ``bias(q, qd) -> C qd + G``, ``gamma(q, qd) -> Gamma``;
    * ``residual(q, qd, qdd) -> r`` (6): the unactuated rows of ``D qdd + h - Gamma``, which
      contain no joint torque; zero on consistent accelerations (the implicit dynamics);
    * ``inverse(q, qd, qdd) -> tau`` (12): ``D qdd + h - Gamma`` (actuated rows: joint torques);
    * ``energy(q, qd) -> [T, V]``; ``points(q) -> [p_qc right, left, tail, robot CoM]`` (3x4);
      ``plate_forces(q, qd) -> [F right, left, tail]`` (3x3, world frame);
    * ``gamma_parts(q, qd) -> (Gamma of both wings, Gamma of the tail)``: eq. 4 per group,
      whose sum is ``gamma`` (zero without aerodynamics), so a plant can scale each group.

    The ``[aero]`` scale factors (thrust amplitude, lift and drag) are those of ``params``,
    applied as in the longitudinal model (``aero.thrust_blend``, ``aero.plate_force``).
    """

    params: B2Params
    aerodynamics: bool
    mass_matrix: ca.Function
    bias: ca.Function
    gamma: ca.Function
    residual: ca.Function
    inverse: ca.Function
    energy: ca.Function
    points: ca.Function
    plate_forces: ca.Function
    gamma_parts: ca.Function


def _add_folding_wing(
    wing: FoldingWing, fold_index: int, q: ca.SX, qd: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(D, h, T)`` contributions of a wing's length-dependent rotation and stretch."""
    w = body_angular_velocity(wing.rotation, q, qd)
    Jw = ca.jacobian(w, qd)
    inertia = wing.inertia
    Iw = inertia * w
    D = Jw.T @ ca.diag(inertia) @ Jw
    w_bias = ca.jtimes(w, q, qd)
    i_dot = ca.jtimes(inertia, q, qd)
    h = Jw.T @ (inertia * w_bias + ca.cross(w, Iw) + i_dot * w)
    h -= 0.5 * ca.jacobian(inertia, q).T @ (w * w)
    stretch = wing.mass / 12
    D[fold_index, fold_index] += stretch
    kinetic = 0.5 * ca.dot(w, Iw) + 0.5 * stretch * qd[fold_index] ** 2
    return D, h, kinetic


def build_model3d(params: B2Params, *, aerodynamics: bool = True) -> Model3D:
    """Derive the 3D Euler-Lagrange equations and the aerodynamic map for ``params``."""
    q = ca.SX.sym("q", N)
    qd = ca.SX.sym("qd", N)
    R_b = body_rotation(q[0], q[1], q[2])
    p_b = q[3:6]
    geo = b2_geometry_3d(
        params, R_b, p_b, flap=q[6], pronation=q[7], tail=q[8], tail_rot=q[9],
        fold_r=q[10], fold_l=q[11],
    )  # fmt: skip
    # translation of the wings through derive (zero inertia), their rotation added below
    point_wings = [
        RigidBody(wg.name, wg.mass, (0.0, 0.0, 0.0), wg.rotation, wg.com) for wg in geo.wings
    ]
    el = derive([*geo.rigid, *point_wings], q, qd, params.environment.gravity_ms2)
    D, h, kinetic = el.D, el.h, el.kinetic
    for wing, idx in zip(geo.wings, (10, 11), strict=True):
        dD, dh, dT = _add_folding_wing(wing, idx, q, qd)
        D, h, kinetic = D + dD, h + dh, kinetic + dT
    D = 0.5 * (D + D.T)

    flat = b2_geometry_3d(
        params, R_b, p_b, flap=q[6], pronation=ca.SX(0.0), tail=q[8], tail_rot=q[9],
        fold_r=q[10], fold_l=q[11],
    ).plates  # fmt: skip

    def force(plate: Plate) -> tuple[ca.SX, ca.SX]:
        J = ca.jacobian(plate.quarter_chord, q)
        unit = aero.plate_force(
            J @ qd,
            plate.chord_axis,
            plate.normal,
            area=1.0,
            rho=params.environment.rho_kgm3,
            factor=plate.factor,
            speed_eps=params.aero.speed_epsilon_ms,
            sign_eps=params.aero.sign_epsilon,
            lift_scale=params.aero.lift_scale,
            drag_scale=params.aero.drag_scale,
        )
        return J, plate.area * unit  # the force is linear in the (fold-dependent) area

    forces = []
    gamma_wings = ca.SX.zeros(N)
    gamma_tail = ca.SX.zeros(N)
    thrust = params.aero.thrust_scale
    for plate, plate_flat in zip(geo.plates, flat, strict=True):
        J, F = force(plate)
        if plate.name == "tail":
            forces.append(F)
            gamma_tail += J.T @ F
            continue
        g = J.T @ F
        if thrust != 1.0:  # the thrust amplitude (aero.thrust_blend), as the 2D model has it
            J0, F0 = force(plate_flat)
            g = aero.thrust_blend(g, J0.T @ F0, thrust)
            F = aero.thrust_blend(F, F0, thrust)
        forces.append(F)
        gamma_wings += g
    if not aerodynamics:
        gamma_wings = ca.SX.zeros(N)
        gamma_tail = ca.SX.zeros(N)
    gamma = gamma_wings + gamma_tail

    qdd = ca.SX.sym("qdd", N)
    tau = D @ qdd + h - gamma
    iu = list(UNACTUATED)
    resid = D[iu, :] @ qdd + h[iu] - gamma[iu]

    bodies_mass = [(b.mass, b.com) for b in geo.rigid] + [(wg.mass, wg.com) for wg in geo.wings]
    total = sum(m for m, _ in bodies_mass)
    com = sum((m * c for m, c in bodies_mass), ca.SX.zeros(3)) / total
    points = ca.horzcat(*[p.quarter_chord for p in geo.plates], com)

    def fn(
        name: str, ins: list[ca.SX], outs: list[ca.SX], i: list[str], o: list[str]
    ) -> ca.Function:
        return ca.Function(name, ins, outs, i, o)

    return Model3D(
        params=params,
        aerodynamics=aerodynamics,
        mass_matrix=fn("mass_matrix3d", [q], [D], ["q"], ["D"]),
        bias=fn("bias3d", [q, qd], [h], ["q", "qd"], ["h"]),
        gamma=fn("gamma3d", [q, qd], [gamma], ["q", "qd"], ["gamma"]),
        residual=fn("residual3d", [q, qd, qdd], [resid], ["q", "qd", "qdd"], ["r"]),
        inverse=fn("inverse3d", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"]),
        energy=fn("energy3d", [q, qd], [ca.vertcat(kinetic, el.potential)], ["q", "qd"], ["TV"]),
        points=fn("points3d", [q], [points], ["q"], ["points"]),
        plate_forces=fn("plate_forces3d", [q, qd], [ca.horzcat(*forces)], ["q", "qd"], ["F"]),
        gamma_parts=ca.Function(
            "gamma_parts3d", [q, qd], [gamma_wings, gamma_tail], ["q", "qd"], ["wings", "tail"]
        ),
    )
