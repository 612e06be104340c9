/*
 * baro.py: table lookup (Q12.20 hPa -> Q16.16 m), zeroing after arming, moving average.
 * The table is generated at build time from baro_table.py (build dir, never committed).
 */
#include "b2core.h"
#include "baro_table.h"
#include "fixedpoint.h"

const int32_t b2_baro_table[B2_BARO_TABLE_LEN] = {B2_BARO_TABLE_VALUES};
const uint32_t b2_baro_table_len = B2_BARO_TABLE_LEN;

#define P_MIN_RAW ((int32_t)B2_BARO_P_MIN_HPA << B2_PRESSURE_FRAC_BITS)
#define P_MAX_RAW ((int32_t)B2_BARO_P_MAX_HPA << B2_PRESSURE_FRAC_BITS)
#define FRAC_MASK ((1 << B2_PRESSURE_FRAC_BITS) - 1)
#define LAST (B2_BARO_TABLE_LEN - 1)

bool b2_pressure_in_range(int32_t p) { return P_MIN_RAW <= p && p <= P_MAX_RAW; }

int32_t b2_altitude_from_pressure(int32_t p)
{
    if (p <= P_MIN_RAW)
        return b2_baro_table[0];
    if (p >= P_MAX_RAW)
        return b2_baro_table[LAST];
    int32_t off = p - P_MIN_RAW;
    int32_t i = off >> B2_PRESSURE_FRAC_BITS;
    int32_t h0 = b2_baro_table[i];
    return h0 + (int32_t)b2_smull_asr_round(b2_baro_table[i + 1] - h0, off & FRAC_MASK,
                                            B2_PRESSURE_FRAC_BITS);
}

void b2_baro_init(b2_baro_state *st)
{
    st->total = 0;
    st->zero_sum = 0;
    st->head = st->count = st->h_abs = st->h_filt = st->zero_n = st->h0 = st->alt = 0;
    st->in_range = st->zeroing = st->zeroed = false;
    for (int i = 0; i < B2_BARO_MAX_WINDOW; i++)
        st->buf[i] = 0;
}

void b2_baro_start_zeroing(b2_baro_state *st)
{
    st->zero_sum = 0;
    st->zero_n = 0;
    st->zeroing = true;
    st->zeroed = false;
}

int32_t b2_baro_step(const b2_baro_cfg *cfg, b2_baro_state *st, int32_t pressure)
{
    int32_t h = b2_altitude_from_pressure(pressure);
    int32_t w = cfg->window;
    int32_t head = st->head;
    if (st->count == w) {
        st->total = b2_add64(b2_sub64(st->total, st->buf[head]), h);
    } else {
        st->total = b2_add64(st->total, h);
        st->count += 1;
    }
    st->buf[head] = h;
    st->head = head + 1 < w ? head + 1 : 0;
    st->h_filt = (int32_t)b2_div64_trunc(st->total, st->count);
    if (st->zeroing) {
        st->zero_sum = b2_add64(st->zero_sum, h);
        st->zero_n += 1;
        if (st->zero_n >= cfg->zero_samples) {
            st->h0 = (int32_t)b2_div64_trunc(st->zero_sum, st->zero_n);
            st->zeroing = false;
            st->zeroed = true;
        }
    }
    st->h_abs = h;
    st->in_range = b2_pressure_in_range(pressure);
    st->alt = b2_qsub(st->h_filt, st->h0);
    return st->alt;
}
