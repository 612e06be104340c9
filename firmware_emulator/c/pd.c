/*
 * pd.py: the 100 Hz PD loop on pitch and altitude, mixed onto the two hindlimb servos.
 * D acts on the measured rates, not the error's derivative: a reference step must not kick
 * the tail servo.
 */
#include "b2core.h"
#include "fixedpoint.h"

void b2_pd_reset(b2_pd_state *st, int32_t alt)
{
    st->alt_prev = alt;
    st->primed = true;
}

void b2_mix(const b2_pd_cfg *cfg, int32_t tail, int32_t tail_rot, b2_mix_outputs *m)
{
    int32_t t = b2_clamp(tail, cfg->tail_min, cfg->tail_max);
    int32_t r = b2_clamp(tail_rot, -cfg->tail_rot_max, cfg->tail_rot_max);
    bool sat_l, sat_r;
    int32_t left = b2_angle_to_pulse_us(b2_qadd(t, r), cfg->servo_dir_left, cfg->trim_left_us,
                                        cfg->servo_min_us, cfg->servo_max_us, &sat_l);
    int32_t right = b2_angle_to_pulse_us(b2_qsub(t, r), cfg->servo_dir_right, cfg->trim_right_us,
                                         cfg->servo_min_us, cfg->servo_max_us, &sat_r);
    m->tail_cmd = t;
    m->tail_rot_cmd = r;
    m->servo_left_us = left;
    m->servo_right_us = right;
    m->ccr_left = b2_pulse_to_ccr(left);
    m->ccr_right = b2_pulse_to_ccr(right);
    m->saturated = t != tail || r != tail_rot || sat_l || sat_r;
}

void b2_pd_step(const b2_pd_cfg *cfg, b2_pd_state *st, const b2_pd_inputs *in, b2_pd_outputs *out)
{
    int32_t e_p = b2_qsub(in->pitch_ref, in->pitch);
    int32_t e_a = b2_qsub(in->alt_ref, in->alt);
    int32_t climb = st->primed ? b2_sat32(b2_smull(b2_qsub(in->alt, st->alt_prev), cfg->rate_hz)) : 0;
    int32_t fb = b2_qadd(
        b2_qadd(b2_mul_q16_sat(cfg->kp_pitch, e_p),
                b2_mul_q16_sat(cfg->kd_pitch, b2_qsub(in->pitch_rate_ref, in->pitch_rate))),
        b2_qadd(b2_mul_q16_sat(cfg->kp_alt, e_a),
                b2_mul_q16_sat(cfg->kd_alt, b2_qsub(in->climb_ref, climb))));
    if (cfg->tail_sign < 0)
        fb = b2_qneg(fb);
    b2_mix(cfg, b2_qadd(in->tail_ff, fb), in->tail_rot_ref, &out->mix);
    out->pitch_err = e_p;
    out->alt_err = e_a;
    out->climb = climb;
    st->alt_prev = in->alt;
    st->primed = true;
}
