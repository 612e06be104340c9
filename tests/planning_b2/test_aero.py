"""Dickinson's fits and their extension to every angle of attack."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from groundstation.planning import aero


@pytest.mark.parametrize(
    ("alpha", "cl", "cd"), [(0.0, 0.027, 0.393), (45.0, 1.805, 1.704), (90.0, 0.101, 3.461)]
)
def test_dickinson_values(alpha: float, cl: float, cd: float) -> None:
    assert aero.lift_coefficient(alpha) == pytest.approx(cl, abs=6e-4)
    assert aero.drag_coefficient(alpha) == pytest.approx(cd, abs=6e-4)


def _coeffs(alpha_deg: float, d: float = 0.01) -> tuple[float, float]:
    a = math.radians(alpha_deg)
    cl, cd, _ = aero.signed_coefficients(math.sin(a), math.cos(a), d)
    return float(cl), float(cd)


@pytest.mark.parametrize("alpha", [5.0, 20.0, 45.0, 70.0, 85.0])
def test_flat_plate_symmetries(alpha: float) -> None:
    cl, cd = _coeffs(alpha)
    # away from the folds the signed coefficients are the fits themselves
    assert cl == pytest.approx(float(aero.lift_coefficient(alpha)), rel=2e-3)
    assert cd == pytest.approx(float(aero.drag_coefficient(alpha)), rel=2e-3)
    # the other face (-a) or the trailing edge first (180 - a): lift coefficient flips sign
    for mirrored in (-alpha, 180.0 - alpha):
        cl_m, cd_m = _coeffs(mirrored)
        assert cl_m == pytest.approx(-cl, rel=1e-9, abs=1e-12)
        assert cd_m == pytest.approx(cd, rel=1e-9)
    # both at once (the plate turned half a turn): the same coefficients
    assert _coeffs(alpha - 180.0) == pytest.approx((cl, cd), rel=1e-9)


def test_coefficients_are_smooth_through_the_folds() -> None:
    # a fine sweep over the whole circle: no jumps between neighbouring samples
    alphas = np.linspace(-180, 180, 36001)
    cl = np.array([_coeffs(a)[0] for a in alphas[::10]])
    cd = np.array([_coeffs(a)[1] for a in alphas[::10]])
    assert np.max(np.abs(np.diff(cl))) < 0.02  # 0.1 deg steps; the fit's own slope is 0.006
    assert np.max(np.abs(np.diff(cd))) < 0.02
    # the folded lift crosses zero at 0 deg instead of jumping by 2 x 0.027
    assert abs(_coeffs(0.0)[0]) < 1e-9


def test_force_geometry_and_zero_speed() -> None:
    v = ca.SX.sym("v", 3)
    F = ca.Function(
        "F",
        [v],
        [
            aero.plate_force(
                v,
                ca.SX(ca.DM([1, 0, 0])),
                ca.SX(ca.DM([0, 0, 1])),
                area=0.05,
                rho=1.2,
                factor=1.0,
                speed_eps=1e-3,
                sign_eps=0.01,
            )
        ],
    )
    # moving forward and slightly down (air from below, alpha = +10 deg)
    a = math.radians(10)
    vel = 5 * np.array([math.cos(a), 0, -math.sin(a)])
    f = np.asarray(F(vel)).ravel()
    unit_v = vel / np.linalg.norm(vel)
    drag = -f @ unit_v
    lift_vec = f + drag * unit_v
    q = 0.5 * 1.2 * 25 * 0.05
    assert drag == pytest.approx(q * float(aero.drag_coefficient(10.0)), rel=1e-3)
    assert np.linalg.norm(lift_vec) == pytest.approx(
        q * float(aero.lift_coefficient(10.0)), rel=2e-3
    )
    assert lift_vec[2] > 0 and abs(f[1]) < 1e-12  # lift up, nothing spanwise
    # finite and tiny at rest, and the Jacobian exists there
    assert np.linalg.norm(np.asarray(F(np.zeros(3)))) < 1e-6
    J = ca.Function("J", [v], [ca.jacobian(F(v), v)])
    assert np.all(np.isfinite(np.asarray(J(np.zeros(3)))))
