"""The 3D model: inertia, energy, agreement with the longitudinal model, symmetry, banking."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from groundstation.planning.longitudinal import build_model
from groundstation.planning.model3d import COORDINATES, build_model3d
from groundstation.planning.params import B2Params

P = B2Params()
SPAN = P.wing.span_m
LONG_IN_3D = [COORDINATES.index(n) for n in ("q_y", "p_x", "p_z", "q_FL", "q_PS", "q_DV")]
LATERAL = [COORDINATES.index(n) for n in ("q_x", "q_z", "p_y")]


@pytest.fixture(scope="module")
def model():
    return build_model3d(P)


@pytest.fixture(scope="module")
def model_no_aero():
    return build_model3d(P, aerodynamics=False)


def _random_config(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = rng.normal(size=12) * 0.4
    q[10:12] = rng.uniform(0.6 * SPAN, SPAN, size=2)
    qd = rng.normal(size=12)
    qd[10:12] *= 0.2
    return q, qd


def test_mass_matrix_symmetric_positive_definite(model) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, _ = _random_config(rng)
        D = np.asarray(model.mass_matrix(q))
        assert np.allclose(D, D.T, atol=1e-15)
        assert np.linalg.eigvalsh(D).min() > 1e-7
        # the translational block is the total mass times the identity
        assert np.allclose(D[3:6, 3:6], P.total_mass_kg * np.eye(3), atol=1e-12)


def test_reduces_to_the_longitudinal_model_in_the_plane(model) -> None:
    """Roll = yaw = p_y = 0, wings open, no tail rotation: D, C q' + G and Gamma restricted to
    the longitudinal coordinates equal the longitudinal model's (an independent derivation
    through kinematics.b2_geometry with constant inertia)."""
    lon = build_model(P)
    rng = np.random.default_rng(7)
    for _ in range(10):
        ql, qdl = rng.normal(size=6) * 0.5, rng.normal(size=6) * 2
        ql[4] *= 0.5
        qdl[1] += 8.0  # flying forward, so the aerodynamics matter
        q, qd = np.zeros(12), np.zeros(12)
        q[LONG_IN_3D], qd[LONG_IN_3D] = ql, qdl
        q[10:12] = SPAN
        D = np.asarray(model.mass_matrix(q))[np.ix_(LONG_IN_3D, LONG_IN_3D)]
        assert np.allclose(D, np.asarray(lon.mass_matrix(ql)), rtol=1e-12, atol=1e-15)
        h3 = np.asarray(model.bias(q, qd)).ravel()[LONG_IN_3D]
        assert np.allclose(h3, np.asarray(lon.bias(ql, qdl)).ravel(), rtol=1e-10, atol=1e-14)
        g3 = np.asarray(model.gamma(q, qd)).ravel()
        gl = np.asarray(lon.gamma(ql, qdl)).ravel()
        assert np.abs(gl).max() > 0.1
        assert np.allclose(g3[LONG_IN_3D], gl, rtol=1e-10, atol=1e-13)
        # symmetric configuration: no lateral force, roll or yaw moment
        assert np.abs(g3[LATERAL]).max() < 1e-12


def test_energy_is_conserved_with_aerodynamics_off(model_no_aero) -> None:
    """Free 12-DoF motion (no torques) with the wings folding and unfolding: T + V is constant.
    The folding wings' length-dependent inertia terms are what this checks (drop the
    ``dI/dt w`` term and the drift is ~1e-5 J)."""
    m = model_no_aero
    q0, qd0 = _random_config(np.random.default_rng(1))
    qd0[10], qd0[11] = 0.3, -0.2

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:12], y[12:]
        D = np.asarray(m.mass_matrix(q))
        h = np.asarray(m.bias(q, qd)).ravel()
        return np.concatenate([qd, np.linalg.solve(D, -h)])

    sol = solve_ivp(rhs, (0.0, 0.3), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-11, atol=1e-12)  # fmt: skip
    assert sol.success
    assert abs(sol.y[10, -1] - q0[10]) > 0.05  # the folds really moved
    energy = [float(np.sum(np.asarray(m.energy(y[:12], y[12:])))) for y in sol.y.T]
    assert max(energy) - min(energy) < 1e-10 * max(1.0, abs(energy[0]))


def _glide(model, fold_r: float, fold_l: float, tail_rot: float = 0.0) -> np.ndarray:
    """Generalized aerodynamic forces in a level glide at 9 m/s, 8 deg nose up."""
    q = np.zeros(12)
    q[COORDINATES.index("q_y")] = math.radians(8.0)
    q[10], q[11] = fold_r, fold_l
    q[COORDINATES.index("q_RO")] = tail_rot
    qd = np.zeros(12)
    qd[COORDINATES.index("p_x")] = 9.0
    return np.asarray(model.gamma(q, qd)).ravel()


def test_asymmetric_fold_rolls_towards_the_folded_wing(model) -> None:
    """Retracting the right wing loses lift on the right: a positive roll moment (right wing
    down, the aerospace convention of q_x) and less total lift. Mirror for the left."""
    iq, iz = COORDINATES.index("q_x"), COORDINATES.index("p_z")
    sym = _glide(model, SPAN, SPAN)
    right = _glide(model, 0.7 * SPAN, SPAN)
    left = _glide(model, SPAN, 0.7 * SPAN)
    assert abs(sym[iq]) < 1e-12
    assert right[iq] > 0.01  # N m
    assert left[iq] == pytest.approx(-right[iq], rel=1e-9)
    assert right[iz] < sym[iz]
    # shorter span, smaller lift: the lost lift is about 30% of one wing's
    assert (sym[iz] - right[iz]) == pytest.approx(0.3 * sym[iz] / 2, rel=0.25)


def test_tail_rotation_makes_a_side_force_and_a_yaw_moment(model) -> None:
    iy, iyaw = COORDINATES.index("p_y"), COORDINATES.index("q_z")
    sym = _glide(model, SPAN, SPAN)
    rot = _glide(model, SPAN, SPAN, math.radians(20.0))
    assert abs(sym[iy]) < 1e-12 and abs(sym[iyaw]) < 1e-12
    assert abs(rot[iy]) > 1e-3
    assert abs(rot[iyaw]) > 1e-4
    opposite = _glide(model, SPAN, SPAN, math.radians(-20.0))
    assert opposite[iy] == pytest.approx(-rot[iy], rel=1e-9)
