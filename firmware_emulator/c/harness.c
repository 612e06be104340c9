/*
 * Batch test entry points (tests/arm only; not part of the control path): each loops over an
 * array of cases written by the runner and writes an array of results, so one emu_start covers
 * thousands of cases. Buffers live in a test-only region (the F429's FMC SDRAM window at
 * 0xD0000000); the core's own data stays in SRAM.
 */
#include "b2core.h"
#include "fixedpoint.h"

#define CPY(dst, src) __builtin_memcpy(&(dst), (src), sizeof(dst))

static int64_t i64(int32_t hi, int32_t lo) { return (int64_t)(((uint64_t)(uint32_t)hi << 32) | (uint32_t)lo); }

/* in: n records (a, b, c, d) of int32; out: n int64. Op numbers: FX_OPS in tests/arm. */
void b2_t_fixedpoint(uint32_t op, uint32_t n, const int32_t *in, int64_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 4) {
        const int32_t a = in[0], b = in[1], c = in[2], d = in[3];
        int64_t r;
        switch (op) {
        case 0: r = b2_add32(a, b); break;
        case 1: r = b2_sub32(a, b); break;
        case 2: r = b2_mul32(a, b); break;
        case 3: r = b2_qadd(a, b); break;
        case 4: r = b2_qsub(a, b); break;
        case 5: r = b2_smull(a, b); break;
        case 6: r = b2_smmul(a, b); break;
        case 7: r = b2_smmulr(a, b); break;
        case 8: r = b2_mul_q16(a, b); break;
        case 9: r = b2_mul_q16_sat(a, b); break;
        case 10: r = b2_mul_q16_round_sat(a, b); break;
        case 11: r = b2_div_trunc(a, b); break;
        case 12: r = b2_mod_trunc(a, b); break;
        case 13: r = b2_asr(a, (uint32_t)b); break;
        case 14: r = b2_lsl32(a, (uint32_t)b); break;
        case 15: r = b2_ssat_var(a, (uint32_t)b); break;
        case 16: r = b2_usat_var(a, (uint32_t)b); break;
        case 17: r = B2_SSAT(a, 1); break;
        case 18: r = B2_SSAT(a, 8); break;
        case 19: r = B2_SSAT(a, 16); break;
        case 20: r = B2_SSAT(a, 31); break;
        case 21: r = B2_USAT(a, 8); break;
        case 22: r = B2_USAT(a, 16); break;
        case 23: r = B2_USAT(a, 31); break;
        case 24: r = b2_qneg(a); break;
        case 25: r = b2_clamp(a, b, c); break;
        case 26: r = b2_iabs_sat(a); break;
        case 27: r = b2_smull_asr(a, b, (uint32_t)c); break;
        case 28: r = b2_smull_asr_round(a, b, (uint32_t)c); break;
        case 29: r = b2_requantize(a, (uint32_t)b, (uint32_t)c); break;
        case 30: r = b2_sat32(i64(a, b)); break;
        case 31: r = b2_add64(i64(a, b), i64(c, d)); break;
        case 32: r = b2_sub64(i64(a, b), i64(c, d)); break;
        case 33: r = b2_div64_trunc(i64(a, b), i64(c, d)); break;
        case 34: r = b2_asr64(i64(a, b), (uint32_t)c); break;
        case 35: r = B2_SSAT(a, 32); break;
        default: r = 0; break;
        }
        out[k] = r;
    }
}

/* out: (altitude, in_range) per pressure. */
void b2_t_baro_lookup(uint32_t n, const int32_t *p, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++) {
        out[2 * k] = b2_altitude_from_pressure(p[k]);
        out[2 * k + 1] = b2_pressure_in_range(p[k]);
    }
}

/* in: (pressure, action) with action bit 1 = baro_init first, bit 0 = start zeroing first.
   out: 12 words per step; the final state (ring buffer included) is left in *st. */
void b2_t_baro_seq(const b2_baro_cfg *cfg, b2_baro_state *st, uint32_t n, const int32_t *in,
                   int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 2, out += 12) {
        if (in[1] & 2)
            b2_baro_init(st);
        if (in[1] & 1)
            b2_baro_start_zeroing(st);
        out[0] = b2_baro_step(cfg, st, in[0]);
        out[1] = st->h_filt;
        out[2] = st->h0;
        out[3] = st->h_abs;
        out[4] = st->head;
        out[5] = st->count;
        out[6] = st->zero_n;
        out[7] = st->in_range | st->zeroing << 1 | st->zeroed << 2;
        out[8] = (int32_t)(uint32_t)(uint64_t)st->total;
        out[9] = (int32_t)(st->total >> 32);
        out[10] = (int32_t)(uint32_t)(uint64_t)st->zero_sum;
        out[11] = (int32_t)(st->zero_sum >> 32);
    }
}

/* in: (acc_x, action bit 0 = trigger_init first, time lo, time hi); out: 6 words per step. */
void b2_t_trigger_seq(const b2_trigger_cfg *cfg, b2_trigger_state *st, uint32_t n,
                      const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 4, out += 6) {
        if (in[1] & 1)
            b2_trigger_init(st);
        uint64_t t = (uint64_t)i64(in[3], in[2]);
        out[0] = b2_trigger_step(cfg, st, in[0], t);
        out[1] = st->above;
        out[2] = st->fired;
        out[3] = (int32_t)(uint32_t)st->fire_time_us;
        out[4] = (int32_t)(uint32_t)(st->fire_time_us >> 32);
        out[5] = 0;
    }
}

static void mix_out(const b2_mix_outputs *m, int32_t *o)
{
    o[0] = m->tail_cmd;
    o[1] = m->tail_rot_cmd;
    o[2] = m->servo_left_us;
    o[3] = m->servo_right_us;
    o[4] = m->ccr_left;
    o[5] = m->ccr_right;
    o[6] = m->saturated;
}

/* in: pd cfg (15), alt_prev, primed, pd inputs (9) = 26 words; out: alt_prev, primed,
   pitch_err, alt_err, climb, then the mix (7) = 12 words. */
void b2_t_pd(uint32_t n, const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 26, out += 12) {
        b2_pd_cfg cfg;
        b2_pd_inputs pin;
        b2_pd_outputs o;
        CPY(cfg, in);
        b2_pd_state st = {in[15], in[16] != 0};
        CPY(pin, in + 17);
        b2_pd_step(&cfg, &st, &pin, &o);
        out[0] = st.alt_prev;
        out[1] = st.primed;
        out[2] = o.pitch_err;
        out[3] = o.alt_err;
        out[4] = o.climb;
        mix_out(&o.mix, out + 5);
    }
}

/* in: pd cfg (15), tail, tail_rot = 17 words; out: the mix, 7 words. */
void b2_t_mix(uint32_t n, const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 17, out += 7) {
        b2_pd_cfg cfg;
        b2_mix_outputs m;
        CPY(cfg, in);
        b2_mix(&cfg, in[15], in[16], &m);
        mix_out(&m, out);
    }
}

/* op 0: angle_to_pulse_us(a, dir, trim, min, max); 1: throttle_to_pulse_us(a, max=in[1]);
   2: pulse_to_ccr(a); 3: fold_to_pulse_us(a). in: 5 words, out: (value, clamped). */
void b2_t_servo(uint32_t op, uint32_t n, const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 5, out += 2) {
        bool c = false;
        int32_t v;
        if (op == 0)
            v = b2_angle_to_pulse_us(in[0], in[1], in[2], in[3], in[4], &c);
        else if (op == 1)
            v = b2_throttle_to_pulse_us(in[0], in[1]);
        else if (op == 3)
            v = b2_fold_to_pulse_us(in[0]);
        else
            v = b2_pulse_to_ccr(in[0]);
        out[0] = v;
        out[1] = c;
    }
}

/* in: (state, mask); out: (next state, reason). */
void b2_t_next_state(uint32_t n, const uint32_t *in, uint32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 2, out += 2)
        out[0] = b2_next_state(in[0], in[1], &out[1]);
}

/* in: (flags: bit0 in_reference_loaded, bit1 reference_valid, bit2 sensors_ok,
   bit3 baro_in_range, bit4 reference_lateral, bit5 lateral_enabled; acc_x, threshold, pitch,
   launch_pitch, window, roll_limit); out: failure mask. */
void b2_t_prearm(uint32_t n, const int32_t *in, uint32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 7)
        out[k] = b2_prearm_checks(in[0] & 1, (in[0] >> 1) & 1, (in[0] >> 2) & 1,
                                  (in[0] >> 3) & 1, in[1], in[2], in[3], in[4], in[5],
                                  (in[0] >> 4) & 1, (in[0] >> 5) & 1, in[6]);
}

/* in: lateral cfg (8), lateral inputs (9) = 17 words; out: the 7 outputs. */
void b2_t_lateral(uint32_t n, const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++, in += 17, out += 7) {
        b2_lateral_cfg cfg;
        b2_lateral_inputs lin;
        b2_lateral_outputs o;
        CPY(cfg, in);
        CPY(lin, in + 8);
        b2_lateral_step(&cfg, &lin, &o);
        __builtin_memcpy(out, &o, sizeof o);
    }
}

/* in: one angle per record; out: b2_wrap_pi_q16 of it. */
void b2_t_wrap(uint32_t n, const int32_t *in, int32_t *out)
{
    for (uint32_t k = 0; k < n; k++)
        out[k] = b2_wrap_pi_q16(in[k]);
}

typedef struct {
    b2_tick_inputs in;
    uint32_t ref_present, _pad;
} b2_t_core_rec;

typedef struct {
    const b2_core_cfg *cfg;
    b2_core_state *st;
    const b2_ref *ref;
    uint32_t n;
    const b2_t_core_rec *recs;
    b2_tick_outputs *outs;
    b2_core_state *states; /* state after each tick, or NULL */
} b2_t_core_job;

_Static_assert(sizeof(b2_t_core_rec) == 56, "b2_t_core_rec layout");
_Static_assert(sizeof(b2_t_core_job) == 28, "b2_t_core_job layout");

/* A whole sequence of ticks: n calls of b2_core_step. */
void b2_t_core_seq(const b2_t_core_job *job)
{
    for (uint32_t k = 0; k < job->n; k++) {
        const b2_t_core_rec *r = &job->recs[k];
        b2_core_step(job->cfg, job->st, &r->in, r->ref_present ? job->ref : 0, &job->outs[k]);
        if (job->states)
            job->states[k] = *job->st;
    }
}
