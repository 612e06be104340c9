"""The 3D plant: the planner's 12-DoF B2 model driven by five actuators, one tick per call.

The banked turn's model (``groundstation.planning.model3d``, paper section III.D) integrated
as the HIL plant. State (23, planner frame: x forward, y left, z up; roll right wing down,
pitch nose up, yaw nose right, applied yaw-pitch-roll)::

    0..5    q_x, q_y, q_z, p_x, p_y, p_z      body attitude and CoM position
    6..11   their rates (Euler angle rates, world-frame velocity)
    12, 13  theta_L, thetad_L                 left hindlimb servo angle and rate
    14, 15  theta_R, thetad_R                 right hindlimb servo
    16, 17  L_r, Ld_r                         right wing length (fold actuator) and rate
    18, 19  L_l, Ld_l                         left wing length
    20      phi                               wingbeat phase (rad)
    21, 22  omega, omegad                     flapping angular frequency and its rate

Inputs held over a tick (``u``, 5): the two hindlimb angle commands (rad), the throttle
(0..1) and the two wing-length commands (m); ``held`` (1 in the hand: the body does not
integrate, the actuators do) and ``dt``. The actuated coordinates::

    q_FL, q_PS = alpha (a sin(phi + b) + c)          alpha = omega / omega_nominal
    q_DV = (theta_L + theta_R) / 2,  q_RO = (theta_L - theta_R) / 2    (protocols.hil)
    q_FO,r = L_r,  q_FO,l = L_l

with analytic rates and accelerations (``plant.py``'s wingbeat, ``servo.py``'s actuator
models, the fold servo being the same position loop in metres), and the body accelerations
are the unactuated rows of the 3D Euler-Lagrange equations solved for them::

    qdd_u = D_uu^-1 (Gamma_u - h_u - D_ua qdd_a)

**Physical parameters are inputs** (``p``, :data:`PARAMETERS`), not constants baked into the
compiled code, so a campaign can sweep them without recompiling: a payload at the body CoM
(added to ``D`` and ``h`` as a point mass), the flapping and pronation amplitudes (the
pronation amplitude is what sets the thrust, fitted from the load cell), the full-throttle
flapping frequency, scale factors on the wings' and the tail's aerodynamic forces, and the
time constants and rate limits of the servos, the fold actuators and the motor.
:meth:`PlantParameters.vector` at its defaults is the planner's nominal model.

The tick is an MX Function calling the RK4 substep ``substeps`` times, the substep calling the
SX derivative (common subexpressions merged) four times; compiled, the generated C holds the
model once. Same integrator as the longitudinal plant (classic RK4, 1 kHz).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import casadi as ca
import numpy as np

from groundstation.hil.plant import BodyLayout, compile_tick
from groundstation.planning.model3d import ACTUATED, UNACTUATED, Model3D, build_model3d
from groundstation.planning.params import B2Params, Motor, Servo

NX = 23
NU = 5
IDX_ROLL, IDX_PITCH, IDX_YAW, IDX_PX, IDX_PY, IDX_PZ = range(6)
IDX_ROLLD, IDX_PITCHD, IDX_YAWD, IDX_VX, IDX_VY, IDX_VZ = range(6, 12)
IDX_THL, IDX_THDL, IDX_THR, IDX_THDR = range(12, 16)
IDX_LR, IDX_LDR, IDX_LL, IDX_LDL = range(16, 20)
IDX_PHI, IDX_OMEGA, IDX_OMEGAD = range(20, 23)
#: servo rate-saturation flags per tick: left, right hindlimb, right, left fold
NSAT = 4
DEG = math.pi / 180.0
_SERVO, _MOTOR = Servo(), Motor()


@dataclass(frozen=True)
class PlantParameters:
    """The plant's physical parameters, in the order of the compiled tick's ``p`` input."""

    payload_kg: float = 0.0  # a point mass at the body CoM (mass sweeps)
    flap_amplitude_rad: float = 40.0 * DEG
    pronation_amplitude_rad: float = 30.0 * DEG  # the thrust (load-cell fit)
    omega_nominal_rads: float = 2 * math.pi * 10.0
    wing_aero_scale: float = 1.0
    tail_aero_scale: float = 1.0
    servo_rate_max_rads: float = _SERVO.rate_max_rads  # [servo]: one place for both plants
    servo_tau_pos_s: float = _SERVO.tau_pos_s
    servo_tau_vel_s: float = _SERVO.tau_vel_s
    fold_rate_max_ms: float = 0.5
    fold_tau_pos_s: float = 0.020
    fold_tau_vel_s: float = 0.002
    motor_tau_s: float = _MOTOR.tau_s

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v) or (f.name != "payload_kg" and v <= 0) or v < 0:
                raise ValueError(f"plant parameter {f.name} = {v} out of range")

    @classmethod
    def from_b2(cls, params: B2Params) -> PlantParameters:
        """The nominal values of a planner parameter set (actuators as ``servo.py``)."""
        return cls(
            flap_amplitude_rad=params.flapping.amplitude_deg * DEG,
            pronation_amplitude_rad=params.pronation.amplitude_deg * DEG,
            omega_nominal_rads=params.omega,
            servo_rate_max_rads=params.servo.rate_max_rads,
            servo_tau_pos_s=params.servo.tau_pos_s,
            servo_tau_vel_s=params.servo.tau_vel_s,
            fold_rate_max_ms=params.fold.rate_max_ms,
            motor_tau_s=params.motor.tau_s,
        )

    def vector(self) -> np.ndarray:
        return np.array(astuple(self), dtype=float)


PARAMETERS: tuple[str, ...] = tuple(f.name for f in fields(PlantParameters))
NP = len(PARAMETERS)
#: ESC dead band: below this throttle the motor is off (``[motor]``, as the longitudinal plant)
MOTOR_DEADBAND = _MOTOR.deadband


def _par(p: ca.SX, name: str) -> ca.SX:
    return p[PARAMETERS.index(name)]


def _servo(  # noqa: PLR0917
    cmd: ca.SX, pos: ca.SX, rate: ca.SX, rate_max: ca.SX, tau_pos: ca.SX, tau_vel: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """``(acceleration, rate-limited flag)`` of the position loop of ``servo.py``."""
    w = (cmd - pos) / tau_pos
    sat = ca.fabs(w) > rate_max
    w = ca.fmin(ca.fmax(w, -rate_max), rate_max)
    return (w - rate) / tau_vel, sat


def _wingbeat(  # noqa: PLR0917
    a: ca.SX,
    phase: float,
    offset: float,
    alpha: ca.SX,
    alphad: ca.SX,
    alphadd: ca.SX,
    phi: ca.SX,
    omega: ca.SX,
    omegad: ca.SX,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``alpha (a sin(phi + b) + c)`` and its first two time derivatives (phid = omega)."""
    sn, cs = ca.sin(phi + phase), ca.cos(phi + phase)
    shape = a * sn + offset
    shape_d = a * omega * cs
    shape_dd = a * (omegad * cs - omega * omega * sn)
    return (
        alpha * shape,
        alphad * shape + alpha * shape_d,
        alphadd * shape + 2 * alphad * shape_d + alpha * shape_dd,
    )


@dataclass(frozen=True)
class Plant3DModel:
    """The planner's 3D model (aerodynamic forces per plate) and its wingbeat shape."""

    name: str
    model: Model3D
    flap_phase_rad: float
    flap_offset_rad: float
    pronation_phase_rad: float
    pronation_offset_rad: float
    gravity: float
    nominal: PlantParameters

    @property
    def params(self) -> B2Params:
        return self.model.params


def planning_model_3d(params: B2Params | None = None, *, aero: bool = True) -> Plant3DModel:
    """The planner's 3D B2 model as a plant model (``aero=False``: no aerodynamic forces)."""
    p = params if params is not None else B2Params()
    fl, ps = p.flapping, p.pronation
    return Plant3DModel(
        name="b2_3d" if aero else "b2_3d_noaero",
        model=build_model3d(p, aerodynamics=aero),
        flap_phase_rad=fl.phase_deg * DEG,
        flap_offset_rad=fl.offset_deg * DEG,
        pronation_phase_rad=ps.phase_deg * DEG,
        pronation_offset_rad=ps.offset_deg * DEG,
        gravity=p.environment.gravity_ms2,
        nominal=PlantParameters.from_b2(p),
    )


def actuated(m: Plant3DModel, x: ca.SX, u: ca.SX, p: ca.SX) -> tuple[ca.SX, ...]:
    """``(q[12], qd[12], qdd_a[6], actuator state derivative[11], sat[4])``."""
    omega_nom = _par(p, "omega_nominal_rads")
    throttle = ca.if_else(u[2] > MOTOR_DEADBAND, ca.fmin(u[2], 1.0), 0.0)
    phi, omega, omegad = x[IDX_PHI], x[IDX_OMEGA], x[IDX_OMEGAD]
    tau_m = _par(p, "motor_tau_s")
    omegadd = (throttle * omega_nom - omega - 2.0 * tau_m * omegad) / (tau_m * tau_m)
    alpha, alphad, alphadd = omega / omega_nom, omegad / omega_nom, omegadd / omega_nom
    beat = (alpha, alphad, alphadd, phi, omega, omegad)
    fl = _wingbeat(_par(p, "flap_amplitude_rad"), m.flap_phase_rad, m.flap_offset_rad, *beat)
    ps = _wingbeat(
        _par(p, "pronation_amplitude_rad"), m.pronation_phase_rad, m.pronation_offset_rad, *beat
    )
    servo = (_par(p, "servo_rate_max_rads"), _par(p, "servo_tau_pos_s"),
             _par(p, "servo_tau_vel_s"))  # fmt: skip
    fold = (_par(p, "fold_rate_max_ms"), _par(p, "fold_tau_pos_s"), _par(p, "fold_tau_vel_s"))
    thl, thdl, thr, thdr = x[IDX_THL], x[IDX_THDL], x[IDX_THR], x[IDX_THDR]
    lr, ldr, ll, ldl = x[IDX_LR], x[IDX_LDR], x[IDX_LL], x[IDX_LDL]
    thddl, sat_l = _servo(u[0], thl, thdl, *servo)
    thddr, sat_r = _servo(u[1], thr, thdr, *servo)
    lddr, sat_fr = _servo(u[3], lr, ldr, *fold)
    lddl, sat_fl = _servo(u[4], ll, ldl, *fold)
    q = ca.vertcat(x[0:6], fl[0], ps[0], 0.5 * (thl + thr), 0.5 * (thl - thr), lr, ll)
    qd = ca.vertcat(x[6:12], fl[1], ps[1], 0.5 * (thdl + thdr), 0.5 * (thdl - thdr), ldr, ldl)
    qdd_a = ca.vertcat(fl[2], ps[2], 0.5 * (thddl + thddr), 0.5 * (thddl - thddr), lddr, lddl)
    act_dot = ca.vertcat(thdl, thddl, thdr, thddr, ldr, lddr, ldl, lddl, omega, omegad, omegadd)
    return q, qd, qdd_a, act_dot, ca.vertcat(sat_l, sat_r, sat_fr, sat_fl)


def body_accelerations(m: Plant3DModel, q: ca.SX, qd: ca.SX, qdd_a: ca.SX, p: ca.SX) -> ca.SX:
    """``qdd_u`` (6) from the model's ``D``, ``h`` and per-plate forces, with the payload and
    the aerodynamic scale factors of ``p`` applied."""
    mod = m.model
    D = mod.mass_matrix(q)
    h = mod.bias(q, qd)
    m_p = _par(p, "payload_kg")
    # a point mass at the body CoM, whose position is q[3:6]: 1/2 m v^2 and m g p_z
    D[3:6, 3:6] += m_p * ca.SX.eye(3)
    h[5] += m_p * m.gravity
    k_w, k_t = _par(p, "wing_aero_scale"), _par(p, "tail_aero_scale")
    g_wings, g_tail = mod.gamma_parts(q, qd)
    gamma = k_w * g_wings + k_t * g_tail
    iu, ia = list(UNACTUATED), list(ACTUATED)
    return ca.solve(D[iu, iu], gamma[iu] - h[iu] - D[iu, ia] @ qdd_a)


def derivative_function(m: Plant3DModel) -> ca.Function:
    """``f(x[23], u[5], held, p) -> (xdot[23], sat[4])`` as one SX Function (cse'd)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    held, p = ca.SX.sym("held"), ca.SX.sym("p", NP)
    q, qd, qdd_a, act_dot, sat = actuated(m, x, u, p)
    free = 1 - held
    qdd_u = body_accelerations(m, q, qd, qdd_a, p) * free
    xdot = ca.cse(ca.vertcat(x[6:12] * free, qdd_u, act_dot))
    return ca.Function(
        f"{m.name}_f", [x, u, held, p], [xdot, sat], ["x", "u", "held", "p"], ["xdot", "sat"]
    )


def coordinates_function(m: Plant3DModel) -> ca.Function:
    """``(x[23], u[5], p) -> (q[12], qd[12], qdd_a[6])``: the model's generalized coordinates."""
    x, u, p = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("p", NP)
    q, qd, qdd_a, _, _ = actuated(m, x, u, p)
    return ca.Function("plant3d_coordinates", [x, u, p], [q, qd, qdd_a],
                       ["x", "u", "p"], ["q", "qd", "qdd_a"])  # fmt: skip


def build_tick_function(m: Plant3DModel, substeps: int = 10) -> ca.Function:
    """``(x[23], u[5], held, dt, p[NP]) -> (x_next[23], sat[4])``: ``substeps`` RK4 steps.

    ``sat`` is the fraction of the substeps (sampled at their start) each servo was rate
    limited (left, right hindlimb; right, left fold)."""
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    f = derivative_function(m)
    xs, us = ca.MX.sym("x", NX), ca.MX.sym("u", NU)
    held, dts, ps = ca.MX.sym("held"), ca.MX.sym("dt"), ca.MX.sym("p", NP)
    xh, hh = ca.MX.sym("x", NX), ca.MX.sym("h")
    k1, s1 = f(xh, us, held, ps)
    k2, _ = f(xh + 0.5 * hh * k1, us, held, ps)
    k3, _ = f(xh + 0.5 * hh * k2, us, held, ps)
    k4, _ = f(xh + hh * k3, us, held, ps)
    sub = ca.Function(
        f"{m.name}_rk4", [xh, us, held, hh, ps],
        [xh + (hh / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4), s1],
    )  # fmt: skip
    h = dts / substeps
    x: ca.MX = xs
    sat_sum: ca.MX = ca.MX.zeros(NSAT)
    for _ in range(substeps):
        x, s = sub(x, us, held, h, ps)
        sat_sum = sat_sum + s
    return ca.Function(
        f"plant_tick_{m.name}",
        [xs, us, held, dts, ps],
        [x, sat_sum / substeps],
        ["x", "u", "held", "dt", "p"],
        ["x_next", "sat"],
    )


class Plant3D:
    """Numeric wrapper of the compiled 3D tick: owns the state and the parameter vector.

    Same interface as :class:`groundstation.hil.plant.Plant` (``x``, ``step``,
    ``set_state``, ``tail``, ``model.gravity``, ``layout``) plus the fold commands and
    :attr:`parameters`, which a campaign may change between flights without recompiling.
    """

    lateral = True
    layout = BodyLayout(
        pitch=IDX_PITCH, pitch_rate=IDX_PITCHD, px=IDX_PX, pz=IDX_PZ, vx=IDX_VX, vz=IDX_VZ,
        omega=IDX_OMEGA, roll=IDX_ROLL, yaw=IDX_YAW, py=IDX_PY, vy=IDX_VY, roll_rate=IDX_ROLLD,
        yaw_rate=IDX_YAWD,
    )  # fmt: skip

    def __init__(
        self,
        model: Plant3DModel,
        tick_fn: ca.Function | None = None,
        *,
        substeps: int = 10,
        integrator: str = "auto",
        parameters: PlantParameters | None = None,
    ) -> None:
        self.model = model
        if tick_fn is None:
            tick_fn, self.integrator = compile_tick(
                build_tick_function(model, substeps), integrator
            )
        else:
            self.integrator = "given"
        self.tick_fn = tick_fn
        self.parameters = parameters or model.nominal
        self.x = np.zeros(NX)
        self._u = np.zeros(NU)
        self._held = np.zeros(1)
        self._dt = np.zeros(1)
        self._p = self.parameters.vector()
        self._x_out = np.zeros(NX)
        self._sat = np.zeros(NSAT)
        buf, self._eval = tick_fn.buffer()
        for i, arr in enumerate((self.x, self._u, self._held, self._dt, self._p)):
            buf.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
        buf.set_res(0, memoryview(self._x_out))  # type: ignore[call-arg, arg-type]
        buf.set_res(1, memoryview(self._sat))  # type: ignore[call-arg, arg-type]
        self._buf = buf  # keep alive: the evaluator refers to it

    @property
    def gravity(self) -> float:
        return self.model.gravity

    @property
    def omega_nominal(self) -> float:
        return self.parameters.omega_nominal_rads

    def set_parameters(self, parameters: PlantParameters) -> None:
        self.parameters = parameters
        self._p[:] = parameters.vector()  # in place: the buffer reads it

    def rest_state(self) -> np.ndarray:
        """All zero but the wings, open at full span (the folds' rest position)."""
        x = np.zeros(NX)
        x[IDX_LR] = x[IDX_LL] = self.model.params.wing.span_m
        return x

    def step(  # noqa: PLR0917
        self,
        cmd_left: float,
        cmd_right: float,
        throttle: float,
        dt: float,
        held: bool,
        folds: tuple[float, float] | None = None,
    ) -> float:
        """Advance ``dt`` seconds; ``folds`` = (right, left) wing-length commands in m (None:
        open). Returns the largest servo rate-saturation fraction (hindlimbs and folds)."""
        u = self._u
        u[0], u[1], u[2] = cmd_left, cmd_right, throttle
        span = self.model.params.wing.span_m
        if folds is None:
            u[3] = u[4] = span
        else:  # the fold actuators' mechanical travel
            lo = self.model.params.fold.min_span_fraction * span
            u[3], u[4] = (min(max(f, lo), span) for f in folds)
        self._held[0] = 1.0 if held else 0.0
        self._dt[0] = dt
        self._eval()
        out = self._x_out
        if not np.isfinite(out).all():
            raise FloatingPointError(
                f"plant state is not finite after a step from x = {self.x.tolist()}: "
                "the model diverged"
            )
        self.x[:] = out
        return float(self._sat.max())

    def set_state(self, x: np.ndarray) -> None:
        self.x[:] = x

    @property
    def tail(self) -> tuple[float, float]:
        x = self.x
        return 0.5 * (x[IDX_THL] + x[IDX_THR]), 0.5 * (x[IDX_THDL] + x[IDX_THDR])

    @property
    def tail_rotation(self) -> float:
        return 0.5 * (self.x[IDX_THL] - self.x[IDX_THR])

    @property
    def folds(self) -> tuple[float, float]:
        return float(self.x[IDX_LR]), float(self.x[IDX_LL])
