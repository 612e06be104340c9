"""The 100 Hz PD loop on pitch and altitude, mixed onto the two hindlimb servos.

Per tick, with every signal Q16.16 (rad, rad/s, m, m/s; gains Q16.16 in rad of tail per
unit of error)::

    e_pitch = pitch_ref - pitch                  (QSUB)
    e_alt   = alt_ref - alt                      (QSUB; alt is the filtered baro altitude)
    climb   = (alt - alt_prev) * rate_hz         (altitude differenced per tick)
    fb      = Kp_p*e_pitch + Kd_p*(pitch_rate_ref - pitch_rate)
            + Kp_a*e_alt   + Kd_a*(climb_ref - climb)
    tail    = clamp(tail_ff + tail_sign * fb, tail_min, tail_max)
    rot     = clamp(tail_rot_ref, -tail_rot_max, tail_rot_max)
    left    = tail + rot,  right = tail - rot    -> servo pulses (servo.py)

Products are ``mul_q16_sat`` (SMULL, ASR 16: floor, then SSAT 32); sums are QADD. When the
reference has no ``pitch_rate`` / ``climb`` channel the caller passes 0, so the D term is
``-Kd * measured_rate``.

The D term acts on the measured rates, not on the error's derivative: the reference may
step (a table sample to the next), and differentiating the error would turn each step into
a derivative kick on the tail servo.

Sign convention (``tail_sign``, default +1): a positive tail angle q_DV (hindlimbs' trailing
edge up) makes a nose-up pitching moment, so more tail is commanded when the vehicle is
below its pitch or altitude reference. With ``tail_sign = -1`` the feedback is negated (the
feed-forward ``tail_ff`` from the reference is never negated: it is already q_DV).
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emulator.core.fixedpoint import (
    clamp,
    mul_q16_sat,
    qadd,
    qneg,
    qsub,
    sat32,
    smull,
)
from firmware_emulator.core.servo import (
    SERVO_MAX_US,
    SERVO_MIN_US,
    angle_to_pulse_us,
    pulse_to_ccr,
)


@dataclass(frozen=True, slots=True)
class PdConfig:
    kp_pitch: int = 1 << 16  # Q16.16 rad tail per rad pitch error (1.0)
    kd_pitch: int = 3277  # Q16.16 rad tail per rad/s (0.05)
    kp_alt: int = 13107  # Q16.16 rad tail per m altitude error (0.2)
    kd_alt: int = 6554  # Q16.16 rad tail per m/s climb error (0.1)
    tail_sign: int = 1  # +1: positive tail pitches the nose up (see module doc)
    tail_min: int = -34315  # Q16.16 rad (-30 deg)
    tail_max: int = 34315  # Q16.16 rad (+30 deg)
    tail_rot_max: int = 17157  # Q16.16 rad (15 deg)
    trim_left_us: int = 0
    trim_right_us: int = 0
    servo_dir_left: int = 1  # +1 as protocols/hil.py expects; -1 for a mirrored servo
    servo_dir_right: int = 1
    servo_min_us: int = SERVO_MIN_US
    servo_max_us: int = SERVO_MAX_US
    rate_hz: int = 100  # control rate, to turn a per-tick altitude difference into m/s


@dataclass(frozen=True, slots=True)
class PdState:
    alt_prev: int = 0  # Q16.16 m, filtered altitude of the previous tick
    primed: bool = False  # alt_prev holds a real sample (else climb is 0 this tick)


@dataclass(frozen=True, slots=True)
class PdInputs:
    pitch_ref: int
    alt_ref: int
    tail_ff: int
    pitch: int
    pitch_rate: int
    alt: int
    pitch_rate_ref: int = 0
    climb_ref: int = 0
    tail_rot_ref: int = 0


@dataclass(frozen=True, slots=True)
class MixOutputs:
    tail_cmd: int  # Q16.16 rad after saturation
    tail_rot_cmd: int  # Q16.16 rad after saturation
    servo_left_us: int
    servo_right_us: int
    ccr_left: int
    ccr_right: int
    saturated: bool  # tail, rotation or a servo pulse hit a limit


@dataclass(frozen=True, slots=True)
class PdOutputs:
    pitch_err: int
    alt_err: int
    climb: int  # Q16.16 m/s, measured (differenced) climb rate
    mix: MixOutputs


def pd_init(cfg: PdConfig) -> PdState:
    if cfg.tail_sign not in (1, -1):
        raise ValueError(f"tail_sign must be +1 or -1, got {cfg.tail_sign}")
    if cfg.servo_dir_left not in (1, -1) or cfg.servo_dir_right not in (1, -1):
        raise ValueError("servo directions must be +1 or -1")
    if cfg.tail_min > cfg.tail_max:
        raise ValueError(f"tail_min {cfg.tail_min} > tail_max {cfg.tail_max}")
    if cfg.tail_rot_max < 0:
        raise ValueError(f"tail_rot_max must be >= 0, got {cfg.tail_rot_max}")
    if cfg.servo_min_us > cfg.servo_max_us:
        raise ValueError(f"servo_min_us {cfg.servo_min_us} > servo_max_us {cfg.servo_max_us}")
    if cfg.rate_hz <= 0:
        raise ValueError(f"rate_hz must be positive, got {cfg.rate_hz}")
    return PdState()


def pd_reset(cfg: PdConfig, alt: int) -> PdState:
    """Start a flight: the first climb difference is taken from ``alt`` (so it is 0)."""
    return PdState(alt, True)


def mix(cfg: PdConfig, tail: int, tail_rot: int) -> MixOutputs:
    """Saturate a tail pitch / rotation demand and turn it into two servo pulses."""
    t = clamp(tail, cfg.tail_min, cfg.tail_max)
    r = clamp(tail_rot, -cfg.tail_rot_max, cfg.tail_rot_max)
    left, sat_l = angle_to_pulse_us(
        qadd(t, r), cfg.servo_dir_left, cfg.trim_left_us, cfg.servo_min_us, cfg.servo_max_us
    )
    right, sat_r = angle_to_pulse_us(
        qsub(t, r), cfg.servo_dir_right, cfg.trim_right_us, cfg.servo_min_us, cfg.servo_max_us
    )
    sat = t != tail or r != tail_rot or sat_l or sat_r
    return MixOutputs(t, r, left, right, pulse_to_ccr(left), pulse_to_ccr(right), sat)


def pd_step(cfg: PdConfig, st: PdState, inp: PdInputs) -> tuple[PdState, PdOutputs]:
    e_p = qsub(inp.pitch_ref, inp.pitch)
    e_a = qsub(inp.alt_ref, inp.alt)
    climb = sat32(smull(qsub(inp.alt, st.alt_prev), cfg.rate_hz)) if st.primed else 0
    fb = qadd(
        qadd(
            mul_q16_sat(cfg.kp_pitch, e_p),
            mul_q16_sat(cfg.kd_pitch, qsub(inp.pitch_rate_ref, inp.pitch_rate)),
        ),
        qadd(
            mul_q16_sat(cfg.kp_alt, e_a),
            mul_q16_sat(cfg.kd_alt, qsub(inp.climb_ref, climb)),
        ),
    )
    if cfg.tail_sign < 0:
        fb = qneg(fb)
    m = mix(cfg, qadd(inp.tail_ff, fb), inp.tail_rot_ref)
    return PdState(inp.alt, True), PdOutputs(e_p, e_a, climb, m)
