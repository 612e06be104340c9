"""B2's four rigid links in 3D: body, right wing, left wing, tail (paper Fig. 2).

Frames (all right-handed): world x forward, y left, z up; body frame the same when level.
The body pose is given as a rotation ``R_b`` (body -> world) and a CoM position ``p_b``, so the
longitudinal model (``R_b = R_y(-q_y)``, ``p_b = (p_x, 0, p_z)``) and the 3D banked-turn model
(roll, pitch, yaw, p_y) share this geometry.

* **Wings** are flat plates with their leading edge on the forelimb. The left wing's local frame
  sits at the left shoulder ``(s_x, +s_y, s_z)``; the plate spans local ``y`` in
  ``[0, span]`` and local ``x`` in ``[-chord, 0]`` (``x`` points to the leading edge, ``z`` is the
  normal). Flapping ``q_FL`` rotates the wing about the body's roll axis (positive = wings up,
  ``R_x(+q_FL)`` for the left wing), then pronation ``q_PS`` rotates it about its own spanwise
  axis through the leading edge (positive = leading edge down, ``R_y(+q_PS)``). The right wing is
  the mirror image through the body's x-z plane: ``R_x(-q_FL) R_y(q_PS)`` at ``(s_x, -s_y, s_z)``
  with the plate on local ``y`` in ``[-span, 0]``. Mirroring makes the two wings' lateral forces
  and lateral momenta cancel, so in the longitudinal model the motion stays in the x-z plane.
* **Tail** (hindlimbs and membrane): a plate hinged at ``(h_x, 0, h_z)`` extending backwards,
  pitched by ``q_DV`` about the body's y axis (``R_y(+q_DV)``: positive = trailing edge up,
  which pushes the tail down and the nose up).

Aerodynamic forces act at the quarter-chord points: at mid span for the wings (paper eq. 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from groundstation.planning.lagrangian import RigidBody, rot_x, rot_y
from groundstation.planning.params import B2Params


@dataclass(frozen=True)
class Plate:
    """An aerodynamic surface: where the force acts and how the plate is oriented (world)."""

    name: str
    quarter_chord: ca.SX  # 3x1 world position of the force point
    chord_axis: ca.SX  # 3x1 unit, towards the leading edge
    normal: ca.SX  # 3x1 unit
    area: float | ca.SX
    factor: float  # 4/3 for flapping wings (eq. 3), 1 for the tail


@dataclass(frozen=True)
class Geometry:
    bodies: tuple[RigidBody, ...]
    plates: tuple[Plate, ...]


def _plate_inertia(mass: float, chord: float, span: float) -> tuple[float, float, float]:
    """Uniform thin rectangle about its centroid: x along the chord, y along the span."""
    return (mass * span**2 / 12, mass * chord**2 / 12, mass * (chord**2 + span**2) / 12)


def b2_geometry(
    params: B2Params,
    R_b: ca.SX,
    p_b: ca.SX,
    *,
    flap: ca.SX,
    pronation: ca.SX,
    tail: ca.SX,
) -> Geometry:
    """Bodies (for the Lagrangian) and plates (for the aerodynamics) of B2 at a pose."""
    w, tl, bd = params.wing, params.tail, params.body
    bodies = [RigidBody("body", bd.mass_kg, (bd.ixx_kgm2, bd.iyy_kgm2, bd.izz_kgm2), R_b, p_b)]
    plates = []
    wing_inertia = _plate_inertia(w.mass_kg, w.chord_m, w.span_m)
    for side, sgn in (("right", -1.0), ("left", 1.0)):
        shoulder = ca.DM([w.shoulder_x_m, sgn * w.shoulder_y_m, w.shoulder_z_m])
        R_w = R_b @ rot_x(sgn * flap) @ rot_y(pronation)
        origin = p_b + R_b @ shoulder

        def at(x_local: float, y_local: float, R_w: ca.SX = R_w, origin: ca.SX = origin) -> ca.SX:
            return origin + R_w @ ca.DM([x_local, y_local, 0.0])

        mid = sgn * w.span_m / 2
        com = at(-w.com_chord_fraction * w.chord_m, mid)
        bodies.append(RigidBody(f"{side}_wing", w.mass_kg, wing_inertia, R_w, com))
        plates.append(
            Plate(
                f"{side}_wing",
                at(-w.chord_m / 4, mid),
                R_w[:, 0],
                R_w[:, 2],
                w.chord_m * w.span_m,
                params.aero.wing_span_factor,
            )
        )
    R_t = R_b @ rot_y(tail)
    hinge = p_b + R_b @ ca.DM([tl.hinge_x_m, 0.0, tl.hinge_z_m])
    tail_com = hinge + R_t @ ca.DM([-tl.chord_m / 2, 0.0, 0.0])
    bodies.append(
        RigidBody(
            "tail", tl.mass_kg, _plate_inertia(tl.mass_kg, tl.chord_m, tl.span_m), R_t, tail_com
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
    return Geometry(tuple(bodies), tuple(plates))
