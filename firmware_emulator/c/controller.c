/*
 * controller.py: the composite 100 Hz tick, sensors -> baro/trigger -> state machine -> PD ->
 * PWM. Same order, same conditions, same entry actions as core_step; see its docstring.
 * Integer widths where the Python's ints are unbounded: time and tick counters are 64-bit
 * (ticks, time_us, trigger time, t_ref_ms), flight_ticks 32-bit (bounded by the reference).
 * Lateral: the bank loop (lateral.c) in FLYING with a lateral reference and LAT_ENABLE; the
 * heading is zeroed at the trigger; folds fed forward otherwise, open outside FLYING/ARMED.
 */
#include "b2core.h"
#include "fixedpoint.h"

#define STALE_CAP 0xFFFF
#define COL(p, i) ((p) ? (p)[(i)] : 0)

void b2_core_init(b2_core_state *st)
{
    st->ticks = 0;
    st->trigger_time_us = 0;
    b2_trigger_init(&st->trigger);
    b2_baro_init(&st->baro);
    st->fc_state = B2_BOOT;
    st->flight_ticks = 0;
    st->stale_ticks = 0;
    st->pitch = st->pitch_rate = st->acc_x = 0;
    st->faults = 0;
    st->pd.alt_prev = 0;
    st->pd.primed = false;
    st->roll = st->roll_rate = st->yaw = st->yaw_rate = st->yaw_zero = 0;
    st->have_sensors = false;
}

static int32_t fault_of_reason(uint32_t reason)
{
    switch (reason) {
    case B2_R_PITCH_LIMIT:
        return B2_FAULT_PITCH_LIMIT;
    case B2_R_SENSOR_TIMEOUT:
        return B2_FAULT_SENSOR_TIMEOUT;
    case B2_R_DISARMED_IN_FLIGHT:
        return B2_FAULT_DISARMED_IN_FLIGHT;
    case B2_R_ROLL_LIMIT:
        return B2_FAULT_ROLL_LIMIT;
    default:
        return 0;
    }
}

void b2_core_step(const b2_core_cfg *cfg, b2_core_state *st, const b2_tick_inputs *in,
                  const b2_ref *ref, b2_tick_outputs *out)
{
    const int32_t state = st->fc_state;
    const bool fresh = in->sensor_fresh;

    /* 1. sensors: a fresh sample replaces the held one and feeds the baro filter */
    if (fresh) {
        st->pitch = in->pitch;
        st->pitch_rate = in->pitch_rate;
        st->acc_x = in->acc_x;
        st->roll = in->roll;
        st->roll_rate = in->roll_rate;
        st->yaw = in->yaw;
        st->yaw_rate = in->yaw_rate;
        b2_baro_step(&cfg->baro, &st->baro, in->pressure);
        st->stale_ticks = 0;
        st->have_sensors = true;
    } else if (st->stale_ticks < STALE_CAP) {
        st->stale_ticks += 1;
    } else {
        st->stale_ticks = STALE_CAP;
    }
    const int32_t pitch = st->pitch, acc_x = st->acc_x, roll = st->roll;
    const int32_t alt = st->baro.alt;

    /* 2. launch trigger, in ARMED once the baro zero is taken */
    if (state == B2_ARMED && fresh && st->baro.zeroed)
        b2_trigger_step(&cfg->trigger, &st->trigger, acc_x, in->time_us);

    /* 3. conditions and the transition table */
    uint32_t mask = 0;
    if (in->boot_done)
        mask |= B2_C_BOOT_DONE;
    if (ref)
        mask |= B2_C_REFERENCE_VALID;
    if (in->disarm_request)
        mask |= B2_C_DISARM_REQUESTED;
    if (st->trigger.fired)
        mask |= B2_C_TRIGGERED;
    if (in->clear_request)
        mask |= B2_C_CLEAR_REQUESTED;
    const bool sensors_ok = st->have_sensors && st->stale_ticks < cfg->sensor_timeout_ticks;
    if (!sensors_ok)
        mask |= B2_C_SENSOR_TIMEOUT;
    if (b2_iabs_sat(pitch) > cfg->pitch_abort_limit)
        mask |= B2_C_PITCH_LIMIT;
    if (cfg->roll_abort_limit > 0 && b2_iabs_sat(roll) > cfg->roll_abort_limit)
        mask |= B2_C_ROLL_LIMIT;
    if (state == B2_FLYING && ref &&
        (uint64_t)st->flight_ticks * (uint32_t)cfg->tick_us / ref->sample_period_us >=
            ref->n_samples)
        mask |= B2_C_REFERENCE_FINISHED;
    uint32_t failures = 0;
    if (in->arm_request) {
        mask |= B2_C_ARM_REQUESTED;
        if (state != B2_ARMED && state != B2_FLYING) {
            failures = b2_prearm_checks(state == B2_REFERENCE_LOADED, ref != 0, sensors_ok,
                                        st->baro.in_range, acc_x, cfg->trigger.threshold, pitch,
                                        ref ? COL(ref->pitch, 0) : 0, cfg->prearm_pitch_window,
                                        ref && ref->lateral, cfg->lateral.enable != 0,
                                        cfg->roll_abort_limit);
            if (!failures)
                mask |= B2_C_PREARM_OK;
        }
    }

    uint32_t reason;
    const int32_t next = (int32_t)b2_next_state((uint32_t)state, mask, &reason);
    if (reason) {
        if (next == B2_ARMED) {
            b2_baro_start_zeroing(&st->baro);
            b2_trigger_init(&st->trigger);
            st->trigger_time_us = 0;
            st->flight_ticks = 0;
        } else if (next == B2_FLYING) {
            st->trigger_time_us = st->trigger.fire_time_us;
            st->flight_ticks = 0;
            b2_pd_reset(&st->pd, alt);
            st->yaw_zero = st->yaw;
        } else if (reason == B2_R_CLEARED) {
            st->faults = 0;
        }
        st->faults |= fault_of_reason(reason);
    }

    /* 4. outputs by the new state */
    int32_t pitch_ref = 0, alt_ref = 0, pitch_err = 0, alt_err = 0, climb = 0;
    uint64_t t_ref_ms = 0;
    uint32_t index = 0;
    int32_t roll_ref = 0, yaw_ref = 0, yaw_rel = 0, roll_err = 0, yaw_err = 0, bank = 0;
    int32_t retract_r = 0, retract_l = 0;
    bool active = false;
    int32_t throttle = B2_THROTTLE_OFF_US;
    b2_mix_outputs m;
    if (next == B2_FLYING && ref) {
        const uint32_t k = st->flight_ticks;
        const uint64_t t_us = (uint64_t)k * (uint32_t)cfg->tick_us;
        uint64_t idx = t_us / ref->sample_period_us;
        if (idx >= ref->n_samples)
            idx = ref->n_samples - 1;
        index = (uint32_t)idx;
        t_ref_ms = t_us / 1000u;
        pitch_ref = COL(ref->pitch, index);
        alt_ref = COL(ref->alt, index);
        int32_t rot_ref = COL(ref->tail_rot, index);
        const int32_t rr = COL(ref->retract_r, index), rl = COL(ref->retract_l, index);
        if (ref->lateral) {
            roll_ref = COL(ref->roll, index);
            yaw_ref = COL(ref->yaw, index);
        }
        if (ref->lateral && cfg->lateral.enable) {
            const b2_lateral_inputs lin = {
                roll_ref, yaw_ref, rot_ref, rr, rl, roll, st->roll_rate, st->yaw, st->yaw_zero,
            };
            b2_lateral_outputs lat;
            b2_lateral_step(&cfg->lateral, &lin, &lat);
            rot_ref = lat.tail_rot;
            retract_r = lat.retract_r;
            retract_l = lat.retract_l;
            yaw_rel = lat.yaw_rel;
            roll_err = lat.roll_err;
            yaw_err = lat.yaw_err;
            bank = lat.bank;
            active = true;
        } else {
            b2_lateral_feedforward(&cfg->lateral, rr, rl, &retract_r, &retract_l);
        }
        const b2_pd_inputs pin = {
            pitch_ref, alt_ref, COL(ref->tail, index), pitch, st->pitch_rate, alt,
            COL(ref->pitch_rate, index), COL(ref->climb, index), rot_ref,
        };
        b2_pd_outputs pdo;
        b2_pd_step(&cfg->pd, &st->pd, &pin, &pdo);
        m = pdo.mix;
        pitch_err = pdo.pitch_err;
        alt_err = pdo.alt_err;
        climb = pdo.climb;
        throttle = b2_throttle_to_pulse_us(COL(ref->throttle, index), cfg->throttle_max_us);
        st->flight_ticks = k + 1;
    } else if (next == B2_ARMED && ref) {
        pitch_ref = COL(ref->pitch, 0);
        alt_ref = COL(ref->alt, 0);
        pitch_err = b2_qsub(pitch_ref, pitch);
        alt_err = b2_qsub(alt_ref, alt);
        b2_mix(&cfg->pd, COL(ref->tail, 0), COL(ref->tail_rot, 0), &m);
        b2_lateral_feedforward(&cfg->lateral, COL(ref->retract_r, 0), COL(ref->retract_l, 0),
                               &retract_r, &retract_l);
        if (ref->lateral) {
            roll_ref = COL(ref->roll, 0);
            yaw_ref = COL(ref->yaw, 0);
        }
    } else {
        b2_mix(&cfg->pd, 0, 0, &m);
    }

    st->fc_state = next;
    st->ticks += 1;

    out->state = next;
    out->prev_state = state;
    out->reason = (int32_t)reason;
    out->faults = st->faults;
    out->prearm_failures = failures;
    out->armed = next == B2_ARMED || next == B2_FLYING;
    out->servo_left_us = m.servo_left_us;
    out->servo_right_us = m.servo_right_us;
    out->throttle_us = throttle;
    out->ccr_left = m.ccr_left;
    out->ccr_right = m.ccr_right;
    out->ccr_throttle = throttle;
    out->t_ref_ms = t_ref_ms;
    out->ref_index = index;
    out->pitch_meas = pitch;
    out->pitch_ref = pitch_ref;
    out->alt_meas = alt;
    out->alt_ref = alt_ref;
    out->pitch_err = pitch_err;
    out->alt_err = alt_err;
    out->tail_cmd = m.tail_cmd;
    out->tail_rot_cmd = m.tail_rot_cmd;
    out->saturated = m.saturated ? 1 : 0;
    out->trigger_time_us = st->trigger_time_us;
    out->trigger_time_ms = (uint32_t)(st->trigger_time_us / 1000u);
    out->climb_meas = climb;
    out->baro_zeroed = st->baro.zeroed;
    out->roll_meas = roll;
    out->roll_ref = roll_ref;
    out->yaw_meas = st->yaw;
    out->yaw_rel = yaw_rel;
    out->yaw_ref = yaw_ref;
    out->roll_err = roll_err;
    out->yaw_err = yaw_err;
    out->bank_cmd = bank;
    out->fold_r_cmd = b2_qsub(B2_FOLD_OPEN_Q16, retract_r);
    out->fold_l_cmd = b2_qsub(B2_FOLD_OPEN_Q16, retract_l);
    out->servo_fold_r_us = b2_fold_to_pulse_us(retract_r);
    out->servo_fold_l_us = b2_fold_to_pulse_us(retract_l);
    out->ccr_fold_r = b2_pulse_to_ccr(out->servo_fold_r_us);
    out->ccr_fold_l = b2_pulse_to_ccr(out->servo_fold_l_us);
    out->lateral_active = active;
}
