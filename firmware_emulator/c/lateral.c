/*
 * lateral.py: the bank loop of a lateral reference (the banked turn). Heading error -> extra
 * bank (clamped), roll PD with D on the gyro -> the bank demand, which drives the tail
 * rotation and the fold differential per their gains. Folds are in retraction (Q16.16 m short
 * of the open wing), clamped to [0, open - fold_min].
 */
#include "b2core.h"
#include "fixedpoint.h"

int32_t b2_fold_travel(const b2_lateral_cfg *cfg) { return B2_FOLD_OPEN_Q16 - cfg->fold_min; }

void b2_lateral_step(const b2_lateral_cfg *cfg, const b2_lateral_inputs *in,
                     b2_lateral_outputs *out)
{
    const int32_t yaw_rel = b2_wrap_pi_q16(b2_qsub(in->yaw, in->yaw_zero));
    const int32_t e_yaw = b2_wrap_pi_q16(b2_qsub(in->yaw_ref, yaw_rel));
    const int32_t corr =
        b2_clamp(b2_mul_q16_sat(cfg->kp_yaw, e_yaw), -cfg->bank_corr_max, cfg->bank_corr_max);
    const int32_t e_roll = b2_qsub(b2_qadd(in->roll_ref, corr), in->roll);
    const int32_t bank = b2_qadd(b2_mul_q16_sat(cfg->kp_roll, e_roll),
                                 b2_mul_q16_sat(cfg->kd_roll, b2_qneg(in->roll_rate)));
    const int32_t d = b2_mul_q16_sat(cfg->fold_gain, bank);
    const int32_t travel = b2_fold_travel(cfg);
    out->yaw_rel = yaw_rel;
    out->roll_err = e_roll;
    out->yaw_err = e_yaw;
    out->bank = bank;
    out->tail_rot = b2_qadd(in->tail_rot_ref, b2_mul_q16_sat(cfg->rot_gain, bank));
    out->retract_r = b2_clamp(b2_qadd(in->retract_r_ref, d), 0, travel);
    out->retract_l = b2_clamp(b2_qsub(in->retract_l_ref, d), 0, travel);
}

void b2_lateral_feedforward(const b2_lateral_cfg *cfg, int32_t retract_r_ref,
                            int32_t retract_l_ref, int32_t *retract_r, int32_t *retract_l)
{
    const int32_t travel = b2_fold_travel(cfg);
    *retract_r = b2_clamp(retract_r_ref, 0, travel);
    *retract_l = b2_clamp(retract_l_ref, 0, travel);
}
