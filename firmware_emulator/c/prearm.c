/* prearm.py: every failed pre-arm check, as a mask (bit code - 1, enum order). */
#include "b2core.h"
#include "fixedpoint.h"

uint32_t b2_prearm_checks(bool in_reference_loaded, bool reference_valid, bool sensors_ok,
                          bool baro_in_range, int32_t acc_x, int32_t trigger_threshold,
                          int32_t pitch, int32_t launch_pitch, int32_t pitch_window,
                          bool reference_lateral, bool lateral_enabled, int32_t roll_limit)
{
    uint32_t out = 0;
    if (!reference_valid)
        out |= B2_PF_NO_REFERENCE;
    if (!sensors_ok)
        out |= B2_PF_SENSORS_STALE;
    if (sensors_ok && !baro_in_range)
        out |= B2_PF_BARO_OUT_OF_RANGE;
    if (sensors_ok && acc_x > trigger_threshold)
        out |= B2_PF_ACCEL_ABOVE_TRIGGER;
    if (sensors_ok && reference_valid && pitch_window > 0 &&
        b2_iabs_sat(b2_qsub(pitch, launch_pitch)) > pitch_window)
        out |= B2_PF_PITCH_OUTSIDE_LAUNCH_WINDOW;
    if (!in_reference_loaded)
        out |= B2_PF_NOT_READY;
    if (reference_valid && reference_lateral && !lateral_enabled)
        out |= B2_PF_LATERAL_OFF;
    if (reference_valid && reference_lateral && roll_limit <= 0)
        out |= B2_PF_NO_ROLL_LIMIT;
    return out;
}
