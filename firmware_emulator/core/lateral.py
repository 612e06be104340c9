"""The bank loop: roll and heading of a lateral reference (the banked turn), Q16.16 throughout.

Runs in FLYING when the active reference is lateral (has ``roll`` and ``yaw``) and the loop
is enabled (``LAT_ENABLE``). Per tick::

    yaw_rel  = wrap(yaw - yaw_zero)                 heading relative to the launch trigger's
    e_yaw    = wrap(yaw_ref - yaw_rel)              (the plan's yaw is 0 at release)
    corr     = clamp(Kp_yaw * e_yaw, +-bank_corr_max)        heading error -> extra bank
    e_roll   = (roll_ref + corr) - roll
    bank     = Kp_roll * e_roll + Kd_roll * (0 - roll_rate)  the bank demand (D on the gyro)
    rot      = tail_rot_ref + rot_gain * bank                 tail rotation (hindlimb
                                                              differential), clamped by the mix
    d        = fold_gain * bank                               fold differential, m
    retract_r = clamp(retract_r_ref + d, 0, travel)           right wing in for a right bank
    retract_l = clamp(retract_l_ref - d, 0, travel)           (travel = open - fold_min)

Products are ``mul_q16_sat`` (SMULL, ASR 16, SSAT 32), sums QADD/QSUB, angle differences
``wrap_pi_q16``. The D term is on the measured body roll rate (the gyro's x axis), not the
error's derivative, for the pitch loop's reason: the reference steps from sample to sample.
No roll-rate channel is planned, so the D term is pure damping, ``-Kd_roll * p``.

Folds are in *retraction* (m shorter than the open wing): the reference store converts the
planned wing lengths once at activation (``reference.py``), so an absent fold channel is a
column of zeros, the wing open. Gains at zero leave the planned tail rotation and folds as
pure feed-forward: the loop off, the lateral plan flown open loop.

Signs (the plant's, ``groundstation.hil.plant3d``; the planner's model3d): roll positive right
wing down, yaw positive nose right. Retracting the right wing lowers its lift (right wing
down: roll +) and its thrust (nose right: yaw +), so a positive bank demand retracts the
right wing. A tail rotation's moment scales with the tail's angle of attack (its plate turns
about its own chord), so ``rot_gain``'s sign and size depend on the tail pitch the plan flies
(docs/turn.md, HIL).
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emulator.core.fixedpoint import clamp, mul_q16_sat, qadd, qneg, qsub, wrap_pi_q16
from firmware_emulator.core.servo import FOLD_OPEN_Q16


@dataclass(frozen=True, slots=True)
class LateralConfig:
    enable: int = 1  # LAT_ENABLE: 0 = longitudinal only (a lateral reference is refused)
    kp_roll: int = 1 << 16  # Q16.16 bank demand per rad of roll error (1.0)
    kd_roll: int = 3277  # Q16.16 per rad/s of roll rate (0.05)
    kp_yaw: int = 32768  # Q16.16 rad of extra bank per rad of yaw error (0.5)
    bank_corr_max: int = 22877  # Q16.16 rad, the heading's extra bank at most (20 deg)
    rot_gain: int = 0  # Q16.16 rad of tail rotation per unit bank demand
    fold_gain: int = 6554  # Q16.16 m of fold differential per unit bank demand (0.1)
    fold_min: int = 8651  # Q16.16 m, the shortest wing commanded (0.132 m: 60 % of 0.22)


@dataclass(frozen=True, slots=True)
class LateralInputs:
    roll_ref: int
    yaw_ref: int
    tail_rot_ref: int
    retract_r_ref: int
    retract_l_ref: int
    roll: int
    roll_rate: int
    yaw: int  # as measured, [-pi, pi]
    yaw_zero: int  # the measured yaw at the launch trigger


@dataclass(frozen=True, slots=True)
class LateralOutputs:
    yaw_rel: int  # Q16.16 rad, heading since the trigger
    roll_err: int  # (roll_ref + corr) - roll
    yaw_err: int
    bank: int  # the bank demand
    tail_rot: int  # before the mix's clamp
    retract_r: int  # Q16.16 m
    retract_l: int


def lateral_check(cfg: LateralConfig) -> None:
    """ValueError naming the field for an inconsistent configuration."""
    if cfg.enable not in (0, 1):
        raise ValueError(f"lateral enable must be 0 or 1, got {cfg.enable}")
    if cfg.bank_corr_max < 0:
        raise ValueError(f"bank_corr_max must be >= 0, got {cfg.bank_corr_max}")
    if not 0 < cfg.fold_min <= FOLD_OPEN_Q16:
        raise ValueError(f"fold_min {cfg.fold_min} outside (0, {FOLD_OPEN_Q16}] (open wing)")


def fold_travel(cfg: LateralConfig) -> int:
    """The largest retraction commanded, Q16.16 m."""
    return FOLD_OPEN_Q16 - cfg.fold_min


def lateral_step(cfg: LateralConfig, inp: LateralInputs) -> LateralOutputs:
    """One tick of the bank loop (pure; see the module docstring)."""
    yaw_rel = wrap_pi_q16(qsub(inp.yaw, inp.yaw_zero))
    e_yaw = wrap_pi_q16(qsub(inp.yaw_ref, yaw_rel))
    corr = clamp(mul_q16_sat(cfg.kp_yaw, e_yaw), -cfg.bank_corr_max, cfg.bank_corr_max)
    e_roll = qsub(qadd(inp.roll_ref, corr), inp.roll)
    bank = qadd(mul_q16_sat(cfg.kp_roll, e_roll), mul_q16_sat(cfg.kd_roll, qneg(inp.roll_rate)))
    rot = qadd(inp.tail_rot_ref, mul_q16_sat(cfg.rot_gain, bank))
    d = mul_q16_sat(cfg.fold_gain, bank)
    travel = fold_travel(cfg)
    return LateralOutputs(
        yaw_rel=yaw_rel,
        roll_err=e_roll,
        yaw_err=e_yaw,
        bank=bank,
        tail_rot=rot,
        retract_r=clamp(qadd(inp.retract_r_ref, d), 0, travel),
        retract_l=clamp(qsub(inp.retract_l_ref, d), 0, travel),
    )


def feedforward(cfg: LateralConfig, retract_r_ref: int, retract_l_ref: int) -> tuple[int, int]:
    """The planned folds alone, clamped to the travel (the loop off, or not FLYING)."""
    travel = fold_travel(cfg)
    return clamp(retract_r_ref, 0, travel), clamp(retract_l_ref, 0, travel)
