"""B2's links for the 3D banked-turn model: folding wings and a rotating tail.

Same frames and plates as :mod:`groundstation.planning.kinematics` (world x forward, y left,
z up; wings hinged at the shoulders, tail at the hip), with the three extra actuated DoFs of
paper section III.D:

* **Wing folding** ``q_FO,r`` / ``q_FO,l``: each wing's current length, shoulder to tip (m).
  The plate spans local ``y`` in ``[0, L]`` (left) or ``[-L, 0]`` (right); its area is
  ``w_c L``, the quarter-chord force point sits at mid span ``L/2`` (the 4/3 strip integration
  of eq. 3 runs over the current length) and its mass is spread uniformly over ``L``: the CoM
  moves inward to ``L/2`` and the spanwise inertia shrinks to ``m L^2 / 12``. A uniformly
  stretching plate also has the stretch kinetic energy ``1/2 (m/12) L'^2`` (the points at
  ``s L`` move at ``s L'`` relative to the shoulder; the CoM part is in the translation).
* **Tail rotation** ``q_RO``: after the pitch ``q_DV`` about the body's y axis, the tail plate
  rotates about its own chordwise (x) axis, ``R_t = R_b R_y(q_DV) R_x(q_RO)``: positive = the
  left foot up and the right foot down (the two hindlimbs moving oppositely).

With ``L = span`` and ``q_RO = 0`` this is exactly :func:`kinematics.b2_geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from groundstation.planning.kinematics import Plate, _plate_inertia
from groundstation.planning.lagrangian import RigidBody, rot_x, rot_y
from groundstation.planning.params import B2Params


@dataclass(frozen=True)
class FoldingWing:
    """A wing whose inertia depends on its length: ``inertia`` is a 3x1 SX (wing frame)."""

    name: str
    mass: float
    inertia: ca.SX  # principal moments about the CoM, wing frame, functions of q
    rotation: ca.SX
    com: ca.SX
    length: ca.SX  # the fold coordinate (for the stretch kinetic energy)


@dataclass(frozen=True)
class Geometry3D:
    rigid: tuple[RigidBody, ...]  # constant inertia (body, tail)
    wings: tuple[FoldingWing, ...]  # right, left
    plates: tuple[Plate, ...]  # right wing, left wing, tail


def b2_geometry_3d(
    params: B2Params,
    R_b: ca.SX,
    p_b: ca.SX,
    *,
    flap: ca.SX,
    pronation: ca.SX,
    tail: ca.SX,
    tail_rot: ca.SX,
    fold_r: ca.SX,
    fold_l: ca.SX,
) -> Geometry3D:
    """Links and plates of B2 at a pose; fold lengths in metres, angles in radians."""
    w, tl, bd = params.wing, params.tail, params.body
    rigid = [RigidBody("body", bd.mass_kg, (bd.ixx_kgm2, bd.iyy_kgm2, bd.izz_kgm2), R_b, p_b)]
    wings = []
    plates = []
    for side, sgn, length in (("right", -1.0, fold_r), ("left", 1.0, fold_l)):
        shoulder = ca.DM([w.shoulder_x_m, sgn * w.shoulder_y_m, w.shoulder_z_m])
        R_w = R_b @ rot_x(sgn * flap) @ rot_y(pronation)
        origin = p_b + R_b @ shoulder
        mid = sgn * length / 2
        com = origin + R_w @ ca.vertcat(-w.com_chord_fraction * w.chord_m, mid, 0.0)
        inertia = ca.vertcat(
            w.mass_kg * length**2 / 12,
            w.mass_kg * w.chord_m**2 / 12,
            w.mass_kg * (w.chord_m**2 + length**2) / 12,
        )
        wings.append(FoldingWing(f"{side}_wing", w.mass_kg, inertia, R_w, com, length))
        plates.append(
            Plate(
                f"{side}_wing",
                origin + R_w @ ca.vertcat(-w.chord_m / 4, mid, 0.0),
                R_w[:, 0],
                R_w[:, 2],
                w.chord_m * length,
                params.aero.wing_span_factor,
            )
        )
    R_t = R_b @ rot_y(tail) @ rot_x(tail_rot)
    hinge = p_b + R_b @ ca.DM([tl.hinge_x_m, 0.0, tl.hinge_z_m])
    rigid.append(
        RigidBody(
            "tail",
            tl.mass_kg,
            _plate_inertia(tl.mass_kg, tl.chord_m, tl.span_m),
            R_t,
            hinge + R_t @ ca.DM([-tl.chord_m / 2, 0.0, 0.0]),
        )
    )
    plates.append(
        Plate(
            "tail",
            hinge + R_t @ ca.DM([-tl.chord_m / 4, 0.0, 0.0]),
            R_t[:, 0],
            R_t[:, 2],
            tl.chord_m * tl.span_m,
            1.0,
        )
    )
    return Geometry3D(tuple(rigid), tuple(wings), tuple(plates))
