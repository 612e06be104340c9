/* trigger.py: x-acceleration above a threshold for `count` consecutive fresh samples; latched. */
#include "b2core.h"

void b2_trigger_init(b2_trigger_state *st)
{
    st->above = 0;
    st->fired = false;
    st->fire_time_us = 0;
}

bool b2_trigger_step(const b2_trigger_cfg *cfg, b2_trigger_state *st, int32_t acc_x,
                     uint64_t time_us)
{
    if (st->fired)
        return false;
    if (acc_x > cfg->threshold) {
        int32_t n = st->above + 1;
        st->above = n;
        if (n >= cfg->count) {
            st->fired = true;
            st->fire_time_us = time_us;
            return true;
        }
        st->fire_time_us = 0;
        return false;
    }
    if (st->above) /* Python returns the idle state; an idle state is kept as it is */
        b2_trigger_init(st);
    return false;
}
