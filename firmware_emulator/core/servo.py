"""Servo and ESC outputs: angle to pulse width to timer compare value.

Timer: TIM3 on the STM32F429. With SYSCLK 180 MHz and APB1 at 45 MHz, the APB1 timer clock
is 90 MHz; prescaler PSC = 89 gives a 1 MHz counter (1 us per tick) and ARR = 19999 a
20 ms frame (50 Hz, the usual analog servo / ESC rate). PWM mode 1: the output is high
while CNT < CCR, so CCR equals the pulse width in microseconds. Channels: CH1 left
hindlimb servo, CH2 right hindlimb servo, CH3 flapping-motor ESC.

Angle to pulse: ``pulse = SERVO_NEUTRAL_US + dir * round(angle * SERVO_US_PER_RAD) + trim``
with ``angle`` Q16.16 rad. The product is one ``SMMULR`` (rounding high word of a
Q16.16 x Q16.16 product is an integer number of microseconds) by
:data:`SERVO_US_PER_RAD_Q16` = round(protocols.hil.SERVO_US_PER_RAD * 2**16) = 31_291_135
(477.4648 us/rad = 500 us per 60 degrees). In C it is a ``#define``; a test checks it
against ``protocols.hil``.
"""

from __future__ import annotations

from firmware_emulator.core.fixedpoint import clamp, smmulr

TIMER_CLOCK_HZ = 90_000_000
TIM3_PSC = 89
TIM3_ARR = 19_999
TIMER_TICK_HZ = TIMER_CLOCK_HZ // (TIM3_PSC + 1)  # 1_000_000: CCR unit is 1 us
PWM_FRAME_HZ = TIMER_TICK_HZ // (TIM3_ARR + 1)  # 50

SERVO_NEUTRAL_US = 1500
SERVO_MIN_US = 1000
SERVO_MAX_US = 2000
THROTTLE_OFF_US = 1000
THROTTLE_FULL_US = 2000
#: round(500 / (pi / 3) * 65536): servo microseconds per radian, Q16.16.
SERVO_US_PER_RAD_Q16 = 31_291_135
#: 1000 us of ESC travel per unit throttle, as a Q16.16 factor for SMMULR (1000 << 16).
THROTTLE_US_PER_UNIT_Q16 = 1000 << 16
Q16_ONE = 1 << 16


def angle_to_pulse_us(
    angle: int, direction: int, trim_us: int, min_us: int, max_us: int
) -> tuple[int, bool]:
    """Q16.16 rad hindlimb angle to a clamped pulse width in us; also whether it clamped."""
    raw = SERVO_NEUTRAL_US + direction * smmulr(angle, SERVO_US_PER_RAD_Q16) + trim_us
    pulse = clamp(raw, min_us, max_us)
    return pulse, pulse != raw


def throttle_to_pulse_us(throttle: int, max_us: int) -> int:
    """Q16.16 throttle (0..1) to an ESC pulse in [THROTTLE_OFF_US, max_us]."""
    t = clamp(throttle, 0, Q16_ONE)
    return clamp(THROTTLE_OFF_US + smmulr(t, THROTTLE_US_PER_UNIT_Q16), THROTTLE_OFF_US, max_us)


def pulse_to_ccr(pulse_us: int) -> int:
    """TIM3 compare value for a pulse width: 1 tick = 1 us, clamped to the 20 ms frame."""
    return clamp(pulse_us, 0, TIM3_ARR + 1)


#: Fold servos (TIM4 CH1 right wing, CH2 left wing; same 50 Hz frame as TIM3). A fold
#: servo holds its wing fully open at FOLD_OPEN_US and FOLD_US_PER_M microseconds shorter per
#: metre of retraction (protocols.hil, fold geometry): pulse = FOLD_OPEN_US -
#: SMMULR(retraction, FOLD_US_PER_M_Q16), retraction in Q16.16 m.
FOLD_OPEN_US = 2000
#: round(protocols.hil.FOLD_US_PER_M * 2**16) = round(1000 / 0.088 * 65536)
FOLD_US_PER_M_Q16 = 744_727_273
#: round(protocols.hil.FOLD_OPEN_M * 2**16): the open wing's length, Q16.16 m
FOLD_OPEN_Q16 = 14_418


def fold_to_pulse_us(retraction: int) -> int:
    """Q16.16 m of wing retraction (0 = open) to a fold-servo pulse in [1000, 2000] us."""
    return clamp(FOLD_OPEN_US - smmulr(retraction, FOLD_US_PER_M_Q16), SERVO_MIN_US, FOLD_OPEN_US)
