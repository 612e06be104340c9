"""The parameters a fit needs: thrust amplitude, lift and drag scales, the actuators in one place.

Each scale is checked against what it means physically, not against our own numbers: the
thrust amplitude scales the load cell's mean thrust exactly; the lift scale moves only the
force perpendicular to the plate's chord-normal airflow, the drag scale only the one along it;
the 3D model agrees with the longitudinal one at the same scales; a plant built from a
parameter set moves its servo as that set's time constant says.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.hil.model import planning_model
from groundstation.hil.plant import IDX_THL, Plant
from groundstation.hil.servo import ServoParams, servo_step_response
from groundstation.planning import aero
from groundstation.planning.longitudinal import SCALES, build_model, scale_values
from groundstation.planning.model3d import COORDINATES, build_model3d
from groundstation.planning.params import B2Params, load_params
from groundstation.planning.thrust_fit import ClampedThrust

P = B2Params()
LONG_IN_3D = [COORDINATES.index(n) for n in ("q_y", "p_x", "p_z", "q_FL", "q_PS", "q_DV")]


def test_defaults_are_one_and_the_scaled_model_is_the_model_there() -> None:
    assert scale_values(P) == [1.0, 1.0, 1.0]
    m = build_model(P)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd, qa = rng.normal(size=6) * 0.4, rng.normal(size=6) * 2, rng.normal(size=3) * 50
        qd[1] += 7.0
        a = np.asarray(m.full_accel(q, qd, qa)).ravel()
        b = np.asarray(m.full_accel_scaled(q, qd, qa, [1.0, 1.0, 1.0])).ravel()
        assert np.array_equal(a, b)


def test_thrust_amplitude_scales_the_load_cell_thrust_exactly() -> None:
    """The clamped robot's mean x force (what fit-thrust fits to the load cell) is the thrust;
    a symmetric unpronated stroke makes none, so the thrust amplitude multiplies it."""
    a = P.pronation.amplitude_deg
    base = ClampedThrust(P)
    assert base.mean(6.0, a) > 0.1 and base.mean(10.0, a) > 0.5  # newtons
    for k in (0.85, 1.2):
        scaled = ClampedThrust(P.with_values(aero={"thrust_scale": k}))
        for hz in (6.0, 10.0):
            assert scaled.mean(hz, a) == pytest.approx(k * base.mean(hz, a), rel=1e-9)
    assert abs(base.mean(10.0, 0.0)) < 1e-9


def test_lift_and_drag_scales_move_their_own_directions() -> None:
    """The plate force is linear in the two scales; the lift part is perpendicular to the
    chord-normal velocity, the drag part antiparallel to it (blade-element convention)."""
    v = ca.DM([6.0, 0.3, -1.5])
    x_p, z_p = ca.DM([math.cos(0.2), 0, -math.sin(0.2)]), ca.DM([math.sin(0.2), 0, math.cos(0.2)])
    kw = {"area": 0.05, "rho": 1.2, "factor": 1.0, "speed_eps": 1e-3, "sign_eps": 0.01}

    def f(kl: float, kd: float) -> np.ndarray:
        return np.asarray(aero.plate_force(v, x_p, z_p, lift_scale=kl, drag_scale=kd, **kw)).ravel()

    base = f(1.0, 1.0)
    lift = (f(1.1, 1.0) - base) / 0.1
    drag = (f(1.0, 1.3) - base) / 0.3
    assert np.allclose(base, lift + drag, rtol=1e-9)
    xs, zs = np.asarray(x_p).ravel(), np.asarray(z_p).ravel()
    v_plane = float(v.T @ x_p) * xs + float(v.T @ z_p) * zs
    assert abs(lift @ v_plane) < 1e-9 * np.linalg.norm(lift) * np.linalg.norm(v_plane)
    cos = drag @ v_plane / (np.linalg.norm(drag) * np.linalg.norm(v_plane))
    assert cos == pytest.approx(-1.0, abs=1e-12)


def test_the_3d_model_has_the_same_scales_as_the_longitudinal_one() -> None:
    p = P.with_values(aero={"thrust_scale": 0.85, "lift_scale": 1.1, "drag_scale": 0.9})
    lon, m3 = build_model(p), build_model3d(p)
    default = build_model(P)
    rng = np.random.default_rng(5)
    for _ in range(5):
        ql, qdl = rng.normal(size=6) * 0.4, rng.normal(size=6) * 2
        qdl[1] += 8.0
        q, qd = np.zeros(12), np.zeros(12)
        q[LONG_IN_3D], qd[LONG_IN_3D] = ql, qdl
        q[10:12] = p.wing.span_m
        g3 = np.asarray(m3.gamma(q, qd)).ravel()[LONG_IN_3D]
        gl = np.asarray(lon.gamma(ql, qdl)).ravel()
        assert np.allclose(g3, gl, rtol=1e-10, atol=1e-13)
        assert not np.allclose(gl, np.asarray(default.gamma(ql, qdl)).ravel(), rtol=1e-3)
        wings, tail = (np.asarray(x).ravel() for x in m3.gamma_parts(q, qd))
        assert np.allclose(wings + tail, np.asarray(m3.gamma(q, qd)).ravel(), rtol=1e-12)
        # the model's own functions at p are the scaled function at p's values
        qa = rng.normal(size=3) * 30
        assert np.allclose(
            np.asarray(lon.full_accel(ql, qdl, qa)).ravel(),
            np.asarray(default.full_accel_scaled(ql, qdl, qa, scale_values(p))).ravel(),
            rtol=1e-10,
        )


def test_fit_bounds_come_from_the_file_and_are_checked(tmp_path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[aero]\nlift_scale = 1.1\n[fit]\nlift_scale_max = 1.05\n")
    with pytest.raises(ParameterError, match=r"aero.lift_scale \(1.1\) must be within"):
        load_params(f)
    f.write_text("[fit]\ndrag_scale_min = 2.5\n")
    with pytest.raises(ParameterError, match=r"fit\.drag_scale_min"):
        load_params(f)
    assert set(SCALES) == {"thrust_scale", "lift_scale", "drag_scale"}


def test_the_plant_moves_its_servo_as_its_parameter_set_says() -> None:
    """[servo] is the one place: a plant built from a parameter set with a slower servo
    follows that servo's analytic step response (hil.servo), not the default's."""
    p = P.with_values(servo={"tau_pos_s": 0.04})
    plant = Plant(planning_model(p, aero=False), integrator="vm")
    assert ServoParams.from_b2(p).tau_pos_s == 0.04
    plant.set_state(np.zeros(13))
    step = 0.04
    for k in range(1, 8):
        plant.step(step, step, 0.0, 0.01, True)
        expected = servo_step_response(0.01 * k, step, ServoParams.from_b2(p))
        assert plant.x[IDX_THL] == pytest.approx(expected, abs=2e-5)
    assert plant.x[IDX_THL] < servo_step_response(0.07, step, ServoParams()) - 1e-3
