"""The plant: the B2 model driven by the flight computer's outputs, one tick per call.

State (13, planner frame: x forward, z up, pitch nose up)::

    0..2   q_y, p_x, p_z          body pitch and CoM position
    3..5   qd_y, pd_x, pd_z
    6, 7   theta_L, thetad_L      left hindlimb servo angle and rate
    8, 9   theta_R, thetad_R      right hindlimb servo
    10     phi                    wingbeat phase (rad)
    11, 12 omega, omegad          flapping angular frequency and its rate

Inputs held over a tick: the two servo angle commands (rad), the throttle (0..1) and a
``held`` flag (1 while the hand holds the vehicle: the body does not integrate, the servos
and the motor still do).

The actuated coordinates are computed from these states (``servo.py`` documents the actuator
models)::

    alpha = omega / omega_nominal                    (wingbeat amplitude fraction)
    q_FL  = alpha (a_FL sin(phi + b_FL) + c_FL)       and likewise q_PS
    q_DV  = (theta_L + theta_R) / 2                  (protocols.hil servo geometry)

with their first and second time derivatives taken analytically, and the body accelerations
come from the model (``model.py``). Integration: classic RK4 with ``substeps`` fixed steps per
tick (10 per 10 ms: 1 kHz), the whole tick unrolled into one SX Function built once, so a tick
is a single call into CasADi's virtual machine.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import casadi as ca
import numpy as np

from groundstation.hil.model import PlantModel, Sinusoid
from groundstation.hil.servo import (
    MotorParams,
    ServoParams,
    motor_accel,
    servo_accel,
    servo_saturated,
)

NX = 13
IDX_PITCH, IDX_PX, IDX_PZ, IDX_QD, IDX_VX, IDX_VZ = range(6)
IDX_THL, IDX_THDL, IDX_THR, IDX_THDR, IDX_PHI, IDX_OMEGA, IDX_OMEGAD = range(6, 13)


@dataclass(frozen=True)
class BodyLayout:
    """Where a plant keeps the body's state in ``x`` (the vehicle, the hand and the sensors
    read it through this). The lateral entries are None for the longitudinal plant."""

    pitch: int
    pitch_rate: int
    px: int
    pz: int
    vx: int
    vz: int
    omega: int
    roll: int | None = None
    yaw: int | None = None
    py: int | None = None
    vy: int | None = None
    roll_rate: int | None = None
    yaw_rate: int | None = None


def _wing_angle(  # noqa: PLR0917
    s: Sinusoid,
    alpha: ca.SX,
    alphad: ca.SX,
    alphadd: ca.SX,
    phi: ca.SX,
    omega: ca.SX,
    omegad: ca.SX,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``alpha (a sin(phi + b) + c)`` and its first two time derivatives (phid = omega)."""
    sn, cs = ca.sin(phi + s.phase_rad), ca.cos(phi + s.phase_rad)
    shape = s.amplitude_rad * sn + s.offset_rad
    shape_d = s.amplitude_rad * omega * cs
    shape_dd = s.amplitude_rad * (omegad * cs - omega * omega * sn)
    q = alpha * shape
    qd = alphad * shape + alpha * shape_d
    qdd = alphadd * shape + 2 * alphad * shape_d + alpha * shape_dd
    return q, qd, qdd


def _actuated(
    model: PlantModel, servo: ServoParams, motor: MotorParams, x: ca.SX, u: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(q[6], qd[6], qdd_a[3], actuator state derivatives[7])`` from state and inputs."""
    throttle = ca.if_else(u[2] > motor.deadband, ca.fmin(u[2], 1.0), 0.0)
    omega_t = throttle * model.omega_nominal
    phi, omega, omegad = x[IDX_PHI], x[IDX_OMEGA], x[IDX_OMEGAD]
    omegadd = motor_accel(omega_t, omega, omegad, motor)
    inv = 1.0 / model.omega_nominal
    alpha, alphad, alphadd = omega * inv, omegad * inv, omegadd * inv
    fl = _wing_angle(model.flapping, alpha, alphad, alphadd, phi, omega, omegad)
    ps = _wing_angle(model.pronation, alpha, alphad, alphadd, phi, omega, omegad)
    thl, thdl, thr, thdr = x[IDX_THL], x[IDX_THDL], x[IDX_THR], x[IDX_THDR]
    thddl = servo_accel(u[0], thl, thdl, servo)
    thddr = servo_accel(u[1], thr, thdr, servo)
    dv = (0.5 * (thl + thr), 0.5 * (thdl + thdr), 0.5 * (thddl + thddr))
    q = ca.vertcat(x[IDX_PITCH], x[IDX_PX], x[IDX_PZ], fl[0], ps[0], dv[0])
    qd = ca.vertcat(x[IDX_QD], x[IDX_VX], x[IDX_VZ], fl[1], ps[1], dv[1])
    qdd_a = ca.vertcat(fl[2], ps[2], dv[2])
    act_dot = ca.vertcat(thdl, thddl, thdr, thddr, omega, omegad, omegadd)
    return q, qd, qdd_a, act_dot


def derivative_expr(  # noqa: PLR0917
    model: PlantModel, servo: ServoParams, motor: MotorParams, x: ca.SX, u: ca.SX, held: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """State derivative and the servos' rate-saturation flags (2) as SX expressions."""
    q, qd, qdd_a, act_dot = _actuated(model, servo, motor, x, u)
    qdd_u = model.accel(q, qd, qdd_a) * (1 - held)
    qd_u = x[IDX_QD : IDX_VZ + 1] * (1 - held)
    xdot = ca.vertcat(qd_u, qdd_u, act_dot)
    sat = ca.vertcat(
        servo_saturated(u[0], x[IDX_THL], servo), servo_saturated(u[1], x[IDX_THR], servo)
    )
    return xdot, sat


def coordinates_function(
    model: PlantModel, servo: ServoParams | None = None, motor: MotorParams | None = None
) -> ca.Function:
    """``(x[13], u[3]) -> (q[6], qd[6], qdd_a[3])``: the model's generalized coordinates."""
    xs, us = ca.SX.sym("x", NX), ca.SX.sym("u", 3)
    q, qd, qdd_a, _ = _actuated(model, servo or model.servo, motor or model.motor, xs, us)
    return ca.Function(
        "plant_coordinates", [xs, us], [q, qd, qdd_a], ["x", "u"], ["q", "qd", "qdd_a"]
    )


def build_substep_function(
    model: PlantModel, servo: ServoParams | None = None, motor: MotorParams | None = None
) -> ca.Function:
    """One classic RK4 step: ``(x[13], u[3], held, h) -> (x_next[13], sat[2])`` (SX inside).

    ``sat`` flags which servo is rate limited at the start of the step.
    """
    servo = servo or model.servo
    motor = motor or model.motor
    xs, us = ca.SX.sym("x", NX), ca.SX.sym("u", 3)
    held, h = ca.SX.sym("held"), ca.SX.sym("h")
    xdot, sat = derivative_expr(model, servo, motor, xs, us, held)
    f = ca.Function("f", [xs, us, held], [xdot, sat])
    k1, _ = f(xs, us, held)
    k2, _ = f(xs + 0.5 * h * k1, us, held)
    k3, _ = f(xs + 0.5 * h * k2, us, held)
    k4, _ = f(xs + h * k3, us, held)
    x_next = xs + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(
        "plant_substep",
        [xs, us, held, h],
        [x_next, sat],
        ["x", "u", "held", "h"],
        ["x_next", "sat"],
    ).expand()


def build_tick_function(
    model: PlantModel,
    servo: ServoParams | None = None,
    motor: MotorParams | None = None,
    substeps: int = 10,
) -> ca.Function:
    """``(x[13], u[3], held, dt) -> (x_next[13], sat[2])``: ``substeps`` RK4 steps over ``dt``.

    ``sat`` is the fraction of the substeps (sampled at their start) in which each servo was
    rate limited. The tick is an MX Function calling the SX substep ``substeps`` times, so its
    generated C holds the model once (compiles in about a second) and loops over it.
    """
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    sub = build_substep_function(model, servo, motor)
    xs, us = ca.MX.sym("x", NX), ca.MX.sym("u", 3)
    held, dts = ca.MX.sym("held"), ca.MX.sym("dt")
    h = dts / substeps
    x = xs
    sat_sum: ca.MX = ca.MX.zeros(2)
    for _ in range(substeps):
        x, s = sub(x, us, held, h)
        sat_sum = sat_sum + s
    return ca.Function(
        f"plant_tick_{model.name}",
        [xs, us, held, dts],
        [x, sat_sum / substeps],
        ["x", "u", "held", "dt"],
        ["x_next", "sat"],
    )


#: The tick is small (the model once plus a loop), so it is compiled optimized: about 2 s
#: once (then cached), and 5x faster per call than -O0.
OPTIMIZATION = "-O2"


def compile_tick(tick: ca.Function, mode: str = "auto") -> tuple[ca.Function, str]:
    """The tick compiled to C (cached shared library) when possible: ``(function, how)``.

    ``mode``: ``"auto"`` compiles when a C compiler is on PATH and falls back to CasADi's
    virtual machine otherwise; ``"jit"`` insists; ``"vm"`` never compiles. ``how`` is
    ``"jit"`` or ``"vm"``.
    """
    if mode not in ("auto", "jit", "vm"):
        raise ValueError(f"integrator mode must be auto, jit or vm, got {mode!r}")
    if mode == "vm" or (mode == "auto" and shutil.which("gcc") is None):
        return tick, "vm"
    from groundstation.trajopt.jitcache import compile_functions  # noqa: PLC0415

    (compiled,) = compile_functions([tick], optimization=OPTIMIZATION)
    return compiled, "jit"


@dataclass(frozen=True)
class Truth:
    """What the vehicle really does at one instant (planner frame, SI). The lateral fields
    are 0 for the longitudinal plant (no lateral motion, wings at full span)."""

    t_s: float
    pitch: float
    pitch_rate: float
    px: float
    pz: float
    vx: float
    vz: float
    #: world-frame acceleration averaged over the tick that ended at ``t_s``
    ax_mean: float
    az_mean: float
    tail: float
    tail_rate: float
    omega: float
    held: bool
    #: fraction of the last tick either servo was rate limited
    servo_rate_sat: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    roll_rate: float = 0.0  # Euler angle rates (the model's coordinates), rad/s
    yaw_rate: float = 0.0
    py: float = 0.0
    vy: float = 0.0
    ay_mean: float = 0.0
    tail_rot: float = 0.0
    fold_r: float = 0.0  # wing lengths, m (0: not modelled)
    fold_l: float = 0.0


class Plant:
    """Numeric wrapper: owns the state vector and evaluates the tick Function in place.

    Evaluation goes through ``Function.buffer()`` (memoryviews on preallocated numpy arrays),
    which skips the per-call argument conversion of ``Function.__call__`` (about 30 us).
    The longitudinal model has no fold actuators and no lateral motion: ``lateral`` is
    False, and ``step`` takes no fold commands (the 3D plant, ``plant3d.Plant3D``, does).
    """

    lateral = False
    layout = BodyLayout(
        pitch=IDX_PITCH, pitch_rate=IDX_QD, px=IDX_PX, pz=IDX_PZ, vx=IDX_VX, vz=IDX_VZ,
        omega=IDX_OMEGA,
    )  # fmt: skip

    def __init__(
        self,
        model: PlantModel,
        tick_fn: ca.Function | None = None,
        *,
        servo: ServoParams | None = None,
        motor: MotorParams | None = None,
        substeps: int = 10,
        integrator: str = "auto",
    ) -> None:
        self.model = model
        if tick_fn is None:
            tick = build_tick_function(model, servo, motor, substeps)
            tick_fn, self.integrator = compile_tick(tick, integrator)
        else:
            self.integrator = "given"
        self.tick_fn = tick_fn
        self.x = np.zeros(NX)
        self._u = np.zeros(3)
        self._held = np.zeros(1)
        self._dt = np.zeros(1)
        self._x_out = np.zeros(NX)
        self._sat = np.zeros(2)
        buf, self._eval = tick_fn.buffer()
        for i, arr in enumerate((self.x, self._u, self._held, self._dt)):
            buf.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
        buf.set_res(0, memoryview(self._x_out))  # type: ignore[call-arg, arg-type]
        buf.set_res(1, memoryview(self._sat))  # type: ignore[call-arg, arg-type]
        self._buf = buf  # keep alive: the evaluator refers to it

    def step(
        self, cmd_left: float, cmd_right: float, throttle: float, dt: float, held: bool
    ) -> float:
        """Advance ``dt`` seconds; returns the servo rate-saturation fraction (max of both)."""
        u = self._u
        u[0], u[1], u[2] = cmd_left, cmd_right, throttle
        self._held[0] = 1.0 if held else 0.0
        self._dt[0] = dt
        self._eval()
        out = self._x_out
        if not np.isfinite(out).all():
            raise FloatingPointError(
                f"plant state is not finite after a step from x = {self.x.tolist()}: "
                "the model diverged"
            )
        self.x[:] = out  # in place: the buffer reads self.x
        s = self._sat
        return float(s[0] if s[0] > s[1] else s[1])

    def set_state(self, x: np.ndarray) -> None:
        self.x[:] = x

    def rest_state(self) -> np.ndarray:
        return np.zeros(NX)

    @property
    def gravity(self) -> float:
        return self.model.gravity

    @property
    def omega_nominal(self) -> float:
        return self.model.omega_nominal

    @property
    def tail(self) -> tuple[float, float]:
        x = self.x
        return 0.5 * (x[IDX_THL] + x[IDX_THR]), 0.5 * (x[IDX_THDL] + x[IDX_THDR])
