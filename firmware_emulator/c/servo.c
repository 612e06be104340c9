/* servo.py: hindlimb angle -> pulse width -> TIM3 compare value; throttle -> ESC pulse;
   wing retraction -> fold servo pulse (TIM4). */
#include "b2core.h"
#include "fixedpoint.h"

int32_t b2_angle_to_pulse_us(int32_t angle, int32_t direction, int32_t trim_us, int32_t min_us,
                             int32_t max_us, bool *clamped)
{
    /* 64-bit sum: Python's is exact for any int32 trim, so is this. */
    int64_t raw = (int64_t)B2_SERVO_NEUTRAL_US +
                  (int64_t)direction * b2_smmulr(angle, B2_SERVO_US_PER_RAD_Q16) + trim_us;
    int64_t pulse = b2_clamp64(raw, min_us, max_us);
    *clamped = pulse != raw;
    return (int32_t)pulse;
}

int32_t b2_throttle_to_pulse_us(int32_t throttle, int32_t max_us)
{
    int32_t t = b2_clamp(throttle, 0, B2_Q16_ONE);
    return b2_clamp(B2_THROTTLE_OFF_US + b2_smmulr(t, B2_THROTTLE_US_PER_UNIT_Q16),
                    B2_THROTTLE_OFF_US, max_us);
}

int32_t b2_pulse_to_ccr(int32_t pulse_us) { return b2_clamp(pulse_us, 0, B2_TIM3_ARR + 1); }

int32_t b2_fold_to_pulse_us(int32_t retraction)
{
    return b2_clamp(B2_FOLD_OPEN_US - b2_smmulr(retraction, B2_FOLD_US_PER_M_Q16),
                    B2_SERVO_MIN_US, B2_FOLD_OPEN_US);
}
