"""Quasi-steady flat-plate aerodynamics with Dickinson's coefficient fits (paper section II.B).

The fits take the angle of attack in DEGREES (their published form)::

    C_L(a) = 0.225 + 1.58 sin(2.13 a - 7.2)        C_D(a) = 1.92 - 1.55 cos(2.04 a - 9.82)

and are valid for ``a`` in [0, 90] deg. A flapping, pronating plate sees the air from every
direction, so :func:`plate_force` extends them to the full circle by the symmetries of a thin
flat plate:

* flow from the other face (``a -> -a``): lift changes sign, drag does not;
* flow from the trailing edge (``a -> 180 - a``): lift changes sign, drag does not.

So with the folded angle ``a_f = atan2(|sin a|, |cos a|)`` in [0, 90] deg,
``C_L,signed = sign(sin a cos a) C_L(a_f)`` and ``C_D = C_D(a_f)``. Because C_L(0) = 0.027 and
C_L(90) = 0.101 are not zero, the exact folding would make the lift jump when ``a`` crosses 0
or 90 deg. IPOPT needs smooth functions, so ``sign(x)`` is replaced by ``tanh(x / d)`` and
``|x|`` by ``x tanh(x / d)`` (exactly 0 at 0, exponentially close to ``|x|`` beyond a few
``d``), with ``d = aero.sign_epsilon`` (0.01: the lift changes sign smoothly within about
+-2 deg of 0 and 90 deg, and is the fit itself to 1e-7 outside that band). The airspeed is
``sqrt(v_c^2 + v_n^2 + eps^2)`` (``eps = aero.speed_epsilon_ms``, 1 mm/s) and the folded
angle is ``atan2(|sin a|, |cos a| + 1e-9)``, so the force and its derivatives stay finite at
zero airspeed; both are symmetric, so symmetric strokes give no net thrust.

Only the velocity in the plate's chord-normal plane counts (blade-element convention: the
spanwise component makes no force). Lift is perpendicular to that velocity, drag antiparallel
to it; both act at the quarter-chord point. For a plate moving forward at a positive angle of
attack (air from below) the lift points to the plate's +z face.

Angle of attack convention: the plate's chord axis ``x_p`` points to the leading edge, its
normal ``z_p`` "up"; with the plate's velocity through still air ``v``,
``v_c = v . x_p``, ``v_n = v . z_p`` and ``a = atan2(-v_n, v_c)`` (the paper's
``atan2(v_z, v_x)`` written with our z-up frames).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

DEG = math.pi / 180.0
ATAN2_FLOOR = 1e-9


def lift_coefficient(alpha_deg: Any) -> Any:
    """Dickinson's lift fit, angle of attack in degrees (float or CasADi expression)."""
    return 0.225 + 1.58 * ca.sin((2.13 * alpha_deg - 7.2) * DEG)


def drag_coefficient(alpha_deg: Any) -> Any:
    """Dickinson's drag fit, angle of attack in degrees (float or CasADi expression)."""
    return 1.92 - 1.55 * ca.cos((2.04 * alpha_deg - 9.82) * DEG)


def smooth_abs(x: Any, d: float) -> Any:
    """``x tanh(x / d)``: zero at zero, ``|x|`` far from it, smooth everywhere."""
    return x * ca.tanh(x / d)


def smooth_sign(x: Any, d: float) -> Any:
    """``tanh(x / d)``."""
    return ca.tanh(x / d)


def signed_coefficients(sin_a: Any, cos_a: Any, d: float) -> tuple[Any, Any, Any]:
    """``(C_L signed, C_D, folded angle in deg)`` from the sine and cosine of the angle of
    attack (any quadrant), using the flat-plate symmetries and smooth folding."""
    # + ATAN2_FLOOR keeps atan2 (and its derivatives) defined at zero airspeed, where the
    # normalized sine and cosine both vanish; it moves no angle by more than 1e-9 rad
    folded = ca.atan2(smooth_abs(sin_a, d), smooth_abs(cos_a, d) + ATAN2_FLOOR) / DEG
    cl = smooth_sign(sin_a * cos_a, d) * lift_coefficient(folded)
    cd = drag_coefficient(folded)
    return cl, cd, folded


def plate_force(
    v: ca.SX,
    x_p: ca.SX,
    z_p: ca.SX,
    *,
    area: float,
    rho: float,
    factor: float,
    speed_eps: float,
    sign_eps: float,
    lift_scale: Any = 1.0,
    drag_scale: Any = 1.0,
) -> ca.SX:
    """World-frame aerodynamic force on a plate whose quarter-chord point moves at ``v``.

    ``x_p``, ``z_p`` are the plate's chord (towards the leading edge) and normal unit vectors in
    the world frame; ``factor`` is 4/3 for a flapping wing (paper eq. 3) and 1 for the tail.
    ``lift_scale`` and ``drag_scale`` multiply the two coefficients (``[aero]``, 1 = the fits;
    floats or CasADi symbols, what ``b2gs fit-model`` estimates).
    """
    v_c = ca.dot(v, x_p)
    v_n = ca.dot(v, z_p)
    speed = ca.sqrt(v_c * v_c + v_n * v_n + speed_eps * speed_eps)
    cl, cd, _ = signed_coefficients(-v_n / speed, v_c / speed, sign_eps)
    q_s = 0.5 * rho * factor * area * speed  # times speed * unit vector below = |v|^2 e
    lift_dir = -v_n * x_p + v_c * z_p  # |v| * unit lift direction
    drag_dir = -(v_c * x_p + v_n * z_p)  # |v| * unit drag direction
    return q_s * (lift_scale * cl * lift_dir + drag_scale * cd * drag_dir)


def thrust_blend(pronated: Any, flat: Any, thrust_scale: Any) -> Any:
    """The thrust amplitude (``[aero] thrust_scale``) applied to a wing's aerodynamic force
    (or its generalized force): ``flat + k (pronated - flat)``, where ``flat`` is the same
    wing's force with no pronation. The pronation is what makes the thrust (the paper, II.C;
    a symmetric stroke makes none), so ``k`` scales the load cell's mean thrust exactly: 0 is
    a wing flapping without pronating, 1 the model as fitted. A float 1 returns ``pronated``
    itself (the model's expressions as they were)."""
    if isinstance(thrust_scale, int | float) and thrust_scale == 1.0:
        return pronated
    return flat + thrust_scale * (pronated - flat)
