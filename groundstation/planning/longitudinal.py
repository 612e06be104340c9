"""The longitudinal B2 model of paper section II: ``D(q) q'' + C q' + G = B u + Gamma``.

``q = [q_y, p_x, p_z, q_FL, q_PS, q_DV]`` (pitch nose-up positive, body CoM position, flap,
pronation, tail), ``u = [u_FL, u_PS, u_DV]`` and ``B = [0_3x3; I_3]``. The four links
(:mod:`groundstation.planning.kinematics`) are full 3D rigid bodies including the wing and tail
masses; the two wings mirror each other so their lateral terms cancel and the body stays in
the x-z plane.

**How the flapping wings enter the longitudinal plane.** Each wing's quarter-chord point moves
in 3D (flapping swings it up and down and inwards); its full 3D velocity gives the angle of
attack and the force (:func:`groundstation.planning.aero.plate_force`). The generalized force
is the virtual-work map ``Gamma = sum_i (d p_qc,i / d q)^T F_i`` (eq. 4) with CasADi
jacobians of the 3D points with respect to the six longitudinal coordinates; the y components
of the two wings' forces are equal and opposite and do no work on any longitudinal coordinate,
so only their x-z components (and their moments about the shoulders, through q_FL and q_PS)
remain.

Everything is built once per parameter set as CasADi ``Function`` objects (SX inside), fast
enough to call at 1 kHz from Python, and reusable symbolically by the planner.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca

from groundstation.planning import aero
from groundstation.planning.kinematics import Plate, b2_geometry
from groundstation.planning.lagrangian import derive, rot_y
from groundstation.planning.params import AERO_SCALES, B2Params

COORDINATES: tuple[str, ...] = ("q_y", "p_x", "p_z", "q_FL", "q_PS", "q_DV")
UNACTUATED: tuple[int, ...] = (0, 1, 2)
ACTUATED: tuple[int, ...] = (3, 4, 5)
#: The aerodynamic scale factors (``[aero]``), in the order of ``full_accel_scaled``'s k.
SCALES = AERO_SCALES


def scale_values(params: B2Params) -> list[float]:
    """``params``' aerodynamic scale factors in :data:`SCALES` order."""
    return [float(getattr(params.aero, name)) for name in SCALES]


@dataclass(frozen=True)
class LongitudinalModel:
    """Numeric/symbolic handles of the model (all ``casadi.Function``, SX inside).

    * ``mass_matrix(q) -> D`` (6x6), ``bias(q, qd) -> C qd + G``, ``gamma(q, qd) -> Gamma``;
    * ``forward(q, qd, u) -> qdd`` (full forward dynamics with joint torques ``u``);
    * ``full_accel(q, qd, qdd_a) -> qdd_u``: the unactuated accelerations when the actuated
      joints [q_FL, q_PS, q_DV] follow a given trajectory (partial feedback linearization;
      what the HIL plant integrates at 1 kHz);
    * ``inverse(q, qd, qdd) -> u``: joint torques that produce ``qdd`` (actuated rows; the
      unactuated rows are the residual and vanish on consistent accelerations);
    * ``energy(q, qd) -> [T, V]``; ``points(q) -> [p_qc right, left, tail, CoM of the robot]``
      (3x4 world positions); ``plate_forces(q, qd) -> [F right, left, tail]`` (3x3 world);
    * ``full_accel_scaled(q, qd, qdd_a, k) -> qdd_u``: ``full_accel`` with the aerodynamic
      scale factors ``k = [thrust, lift, drag]`` (:data:`SCALES`, ``[aero]``) as an input, what
      the flight-log fit (``groundstation.fit``) estimates; every other function has them at
      the values of ``params``.
    """

    params: B2Params
    aerodynamics: bool
    mass_matrix: ca.Function
    bias: ca.Function
    gamma: ca.Function
    forward: ca.Function
    full_accel: ca.Function
    inverse: ca.Function
    energy: ca.Function
    points: ca.Function
    plate_forces: ca.Function
    full_accel_scaled: ca.Function


def build_model(params: B2Params, *, aerodynamics: bool = True) -> LongitudinalModel:
    """Derive the Euler-Lagrange equations and the aerodynamic map for ``params``."""
    q = ca.SX.sym("q", 6)
    qd = ca.SX.sym("qd", 6)
    R_b = rot_y(-q[0])  # nose-up pitch is a negative rotation about +y (y points left)
    p_b = ca.vertcat(q[1], 0, q[2])
    geo = b2_geometry(params, R_b, p_b, flap=q[3], pronation=q[4], tail=q[5])
    el = derive(geo.bodies, q, qd, params.environment.gravity_ms2)

    # flat (unpronated) wings: what the thrust amplitude blends from (aero.thrust_blend)
    flat = b2_geometry(params, R_b, p_b, flap=q[3], pronation=ca.SX(0.0), tail=q[5]).plates

    def aerodynamic(scales: Sequence[Any]) -> tuple[ca.SX, list[ca.SX]]:
        """``(Gamma, [F right, left, tail])`` with the scale factors ``[thrust, lift, drag]``
        (floats: the model's own; symbols: the fit's)."""
        thrust, lift, drag = scales

        def force(plate: Plate) -> tuple[ca.SX, ca.SX]:
            J = ca.jacobian(plate.quarter_chord, q)
            F = aero.plate_force(
                J @ qd,
                plate.chord_axis,
                plate.normal,
                area=float(plate.area),
                rho=params.environment.rho_kgm3,
                factor=plate.factor,
                speed_eps=params.aero.speed_epsilon_ms,
                sign_eps=params.aero.sign_epsilon,
                lift_scale=lift,
                drag_scale=drag,
            )
            return J, F

        gamma = ca.SX.zeros(6)
        forces = []
        for plate, plate_flat in zip(geo.plates, flat, strict=True):
            J, F = force(plate)
            g = J.T @ F
            if plate.name != "tail":
                J0, F0 = force(plate_flat)
                g = aero.thrust_blend(g, J0.T @ F0, thrust)
                F = aero.thrust_blend(F, F0, thrust)
            forces.append(F)
            if aerodynamics:
                gamma += g
        return gamma, forces

    gamma, forces = aerodynamic(scale_values(params))
    D, h = el.D, el.h
    ia, iu = list(ACTUATED), list(UNACTUATED)
    qdd_a = ca.SX.sym("qdd_a", 3)
    k = ca.SX.sym("k", len(SCALES))
    gamma_k, _ = aerodynamic([k[i] for i in range(len(SCALES))])
    qdd_u_k = ca.solve(D[iu, iu], gamma_k[iu] - h[iu] - D[iu, ia] @ qdd_a)
    full_accel_scaled = ca.Function(
        "full_accel_scaled", [q, qd, qdd_a, k], [qdd_u_k], ["q", "qd", "qdd_a", "k"], ["qdd_u"]
    )

    u = ca.SX.sym("u", 3)
    B = ca.vertcat(ca.DM.zeros(3, 3), ca.DM.eye(3))
    qdd = ca.solve(D, B @ u + gamma - h)
    rhs = gamma[iu] - h[iu] - D[iu, ia] @ qdd_a
    qdd_u = ca.solve(D[iu, iu], rhs)
    qdd_full = ca.SX.sym("qdd", 6)
    tau = D @ qdd_full + h - gamma

    total_mass = sum(b.mass for b in geo.bodies)
    com = sum((b.mass * b.com for b in geo.bodies), ca.SX.zeros(3)) / total_mass
    points = ca.horzcat(*[p.quarter_chord for p in geo.plates], com)

    def fn(
        name: str, ins: list[ca.SX], outs: list[ca.SX], i: list[str], o: list[str]
    ) -> ca.Function:
        return ca.Function(name, ins, outs, i, o)

    return LongitudinalModel(
        params=params,
        aerodynamics=aerodynamics,
        mass_matrix=fn("mass_matrix", [q], [D], ["q"], ["D"]),
        bias=fn("bias", [q, qd], [h], ["q", "qd"], ["h"]),
        gamma=fn("gamma", [q, qd], [gamma], ["q", "qd"], ["gamma"]),
        forward=fn("forward", [q, qd, u], [qdd], ["q", "qd", "u"], ["qdd"]),
        full_accel=fn("full_accel", [q, qd, qdd_a], [qdd_u], ["q", "qd", "qdd_a"], ["qdd_u"]),
        inverse=fn("inverse", [q, qd, qdd_full], [tau], ["q", "qd", "qdd"], ["u"]),
        energy=fn("energy", [q, qd], [ca.vertcat(el.kinetic, el.potential)], ["q", "qd"], ["TV"]),
        points=fn("points", [q], [points], ["q"], ["points"]),
        plate_forces=fn("plate_forces", [q, qd], [ca.horzcat(*forces)], ["q", "qd"], ["F"]),
        full_accel_scaled=full_accel_scaled,
    )
