"""Hindlimb servo and flapping motor models: what the actuators do with the commands.

**Hindlimb servo** (one per hindlimb; the tail is their mean, ``protocols.hil``). A hobby
servo is a position loop around a small DC motor. Modelled as a first-order position loop
whose speed saturates, driving a fast velocity lag::

    w_cmd  = clip((theta_cmd - theta) / tau_pos, -rate_max, rate_max)
    thetadd = (w_cmd - thetad) / tau_vel

Values (assumptions, as the paper does not name its servos), kept in one place: the
``[servo]`` and ``[motor]`` sections of the B2 parameters (``groundstation.planning.params``),
which the plants and the flight-log fit (``groundstation.fit``) both read:

* ``rate_max`` 10.47 rad/s: the usual micro-servo datasheet figure of 0.10 s per 60 degrees
  (at 4.8-6 V); the planner bounds the tail rate at 10 rad/s for the same reason.
* ``tau_pos`` 20 ms: small-signal lag of an analog micro servo (its loop reacts within one
  20 ms PWM frame).
* ``tau_vel`` 2 ms: motor/gear speed lag. It keeps the tail *rate* continuous, so the tail's
  reaction on the body (the ``D_ua qdd_a`` term) has no impulses the integrator cannot see.

Small steps (no saturation) follow the two real poles of
``tau_vel tau_pos s^2 + tau_pos s + 1`` (see :func:`servo_step_response`); large steps are
a ramp at ``rate_max``. Travel is bounded by the commands themselves: the flight computer
clamps pulses to 1000..2000 us (+-60 degrees).

**Flapping motor** (BLDC + gearbox + crank). The flapping angular frequency ``omega``
follows ``throttle * omega_nominal`` as a critically damped second-order lag with time
constant ``tau`` (assumed 30 ms: about 90 % of full speed within 0.12 s, a little over one
wingbeat; the paper gives only "roughly 10 Hz at maximum throttle"). The wingbeat amplitude
scales with ``omega / omega_nominal``: full at full throttle, zero when spun down, so cutting
the throttle winds the flapping down smoothly to rest (a simplification: a real crank keeps
its stroke at part throttle; the flight computer only ever commands 0 or full throttle).
Second order keeps ``omega_dot`` continuous, so the wing rates have no jumps either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca

from groundstation.planning.params import B2Params, Motor, Servo

_SERVO, _MOTOR = Servo(), Motor()


@dataclass(frozen=True)
class ServoParams:
    """The hindlimb servo; defaults are ``[servo]``'s (:meth:`from_b2` for a parameter set)."""

    rate_max_rads: float = _SERVO.rate_max_rads
    tau_pos_s: float = _SERVO.tau_pos_s
    tau_vel_s: float = _SERVO.tau_vel_s

    def __post_init__(self) -> None:
        for name in ("rate_max_rads", "tau_pos_s", "tau_vel_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"servo {name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def from_b2(cls, params: B2Params) -> ServoParams:
        s = params.servo
        return cls(s.rate_max_rads, s.tau_pos_s, s.tau_vel_s)


@dataclass(frozen=True)
class MotorParams:
    """The flapping motor; defaults are ``[motor]``'s (:meth:`from_b2` for a parameter set)."""

    tau_s: float = _MOTOR.tau_s
    #: below this throttle the motor is treated as off (ESC dead band), 0..1
    deadband: float = _MOTOR.deadband

    def __post_init__(self) -> None:
        if not self.tau_s > 0:
            raise ValueError(f"motor tau_s must be > 0, got {self.tau_s}")

    @classmethod
    def from_b2(cls, params: B2Params) -> MotorParams:
        return cls(params.motor.tau_s, params.motor.deadband)


def servo_rate_command(theta_cmd: Any, theta: Any, p: ServoParams) -> Any:
    """The saturated speed the servo's position loop asks for (SX or float)."""
    w = (theta_cmd - theta) / p.tau_pos_s
    return ca.fmin(ca.fmax(w, -p.rate_max_rads), p.rate_max_rads)


def servo_accel(theta_cmd: Any, theta: Any, thetad: Any, p: ServoParams) -> Any:
    return (servo_rate_command(theta_cmd, theta, p) - thetad) / p.tau_vel_s


def servo_saturated(theta_cmd: Any, theta: Any, p: ServoParams) -> Any:
    """1 where the position loop is rate limited, else 0 (SX or float)."""
    return ca.fabs(theta_cmd - theta) / p.tau_pos_s > p.rate_max_rads


def motor_accel(omega_target: Any, omega: Any, omegad: Any, p: MotorParams) -> Any:
    """Critically damped: ``tau^2 omegadd + 2 tau omegad + omega = omega_target``."""
    return (omega_target - omega - 2.0 * p.tau_s * omegad) / (p.tau_s * p.tau_s)


def servo_poles(p: ServoParams) -> tuple[float, float]:
    """Time constants (s) of the small-signal response, slow one first."""
    a, b = p.tau_vel_s * p.tau_pos_s, p.tau_pos_s
    disc = b * b - 4 * a
    if disc <= 0:
        raise ValueError("servo parameters give complex poles; small-signal form not real")
    r1 = (-b + math.sqrt(disc)) / (2 * a)
    r2 = (-b - math.sqrt(disc)) / (2 * a)
    return -1.0 / r1, -1.0 / r2


def servo_step_response(t: float, step: float, p: ServoParams) -> float:
    """Analytic angle ``t`` seconds after a small command step from rest (no saturation)."""
    t1, t2 = servo_poles(p)
    return step * (1.0 - (t1 * math.exp(-t / t1) - t2 * math.exp(-t / t2)) / (t1 - t2))


def motor_spinup(t: float, omega_target: float, p: MotorParams) -> float:
    """Analytic ``omega`` ``t`` seconds after a throttle step from rest."""
    x = t / p.tau_s
    return omega_target * (1.0 - (1.0 + x) * math.exp(-x))
