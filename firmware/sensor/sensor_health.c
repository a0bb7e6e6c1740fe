/* sensor_health.c - the depth sensor's plausibility and liveness checks (see sensor_health.h). */
#include "sensor_health.h"

void sh_reset(sh_state_t *st, uint32_t now_us)
{
    st->last_depth_um = 0;
    st->have_prev = false;
    st->last_used_us = now_us;
    st->lost = false;
}

static bool beyond(int32_t a, int32_t b, uint32_t gate)
{
    int64_t d = (int64_t)a - (int64_t)b;   /* |d| < 2^32 */
    return d > (int64_t)gate || -d > (int64_t)gate;
}

sh_verdict_t sh_check(sh_state_t *st, const sh_params_t *p, uint32_t d1, int32_t depth_um,
                      bool est_valid, int32_t est_depth_um)
{
    bool had_prev = st->have_prev;
    int32_t prev_um = st->last_depth_um;
    if (st->have_d1 && d1 == st->last_d1) {
        if (st->repeats != UINT32_MAX) {
            st->repeats++;
        }
    } else {
        st->repeats = 0u;
    }
    st->last_d1 = d1;
    st->have_d1 = true;
    if (p->stuck_n != 0u && st->repeats >= p->stuck_n) {
        return SH_STUCK; /* a stuck word confirms nothing: the depth before it is kept */
    }
    st->last_depth_um = depth_um;
    st->have_prev = true;
    if (p->gate_um == 0u) {
        return SH_USE;
    }
    if (est_valid) {
        return beyond(depth_um, est_depth_um, p->gate_um) ? SH_IMPLAUSIBLE : SH_USE;
    }
    if (!had_prev) {
        return SH_HELD;
    }
    return beyond(depth_um, prev_um, p->gate_um) ? SH_IMPLAUSIBLE : SH_USE;
}

bool sh_lost(sh_state_t *st, const sh_params_t *p, bool used, uint32_t now_us)
{
    uint32_t d = now_us - st->last_used_us;
    if (used || d > 0x7FFFFFFFu) {
        st->last_used_us = now_us; /* a used conversion, or time went back: count from now */
        return st->lost;
    }
    if (p->timeout_us != 0u && d > p->timeout_us) {
        st->lost = true;
    }
    return st->lost;
}
