/* thrust_map.c - the inverse thrust curve (see thrust_map.h). */
#include "thrust_map.h"

#include <stdbool.h>

#include "afsmc/fixed.h"

static thr_status_t check_side(const uint16_t *us, const int32_t *f, int dir, int32_t *bad)
{
    int i;
    for (i = 0; i < THR_NPTS; i++) {
        if (us[i] < THR_US_MIN || us[i] > THR_US_MAX) {
            *bad = i;
            return THR_E_US_RANGE;
        }
        if (f[i] < 0 || f[i] > THR_THRUST_MAX_MN) {
            *bad = i;
            return THR_E_THRUST_RANGE;
        }
    }
    if ((dir > 0 && us[0] <= THR_US_NEUTRAL) || (dir < 0 && us[0] >= THR_US_NEUTRAL)) {
        *bad = 0;
        return THR_E_DEADBAND;
    }
    for (i = 1; i < THR_NPTS; i++) {
        if ((dir > 0 && us[i] <= us[i - 1]) || (dir < 0 && us[i] >= us[i - 1])) {
            *bad = i;
            return THR_E_US_ORDER;
        }
        if ((int64_t)f[i] - (int64_t)f[i - 1] < THR_MIN_GAP_MN) {
            *bad = i;
            return THR_E_THRUST_ORDER;
        }
    }
    return THR_OK;
}

thr_status_t thr_configure(thr_config_t *cfg, const thr_params_t *p, int32_t *bad_index)
{
    int32_t bad = -1;
    thr_status_t rc;
    thr_config_t c;
    int s, i;
    if (bad_index != 0) {
        *bad_index = -1;
    }
    if (cfg == 0 || p == 0) {
        return THR_E_NULL;
    }
    if (p->count < 1u || p->count > THR_COUNT_MAX) {
        return THR_E_COUNT;
    }
    if (p->f_min_uN < 0) {
        return THR_E_FMIN;
    }
    rc = check_side(p->us_fwd, p->thrust_fwd_mN, +1, &bad);
    if (rc == THR_OK) {
        rc = check_side(p->us_rev, p->thrust_rev_mN, -1, &bad);
        if (rc != THR_OK) {
            bad += THR_NPTS; /* reverse points are numbered after the forward ones */
        }
    }
    if (rc != THR_OK) {
        if (bad_index != 0) {
            *bad_index = bad;
        }
        return rc;
    }
    for (s = 0; s < 2; s++) {
        const uint16_t *us = s == 0 ? p->us_fwd : p->us_rev;
        const int32_t *f = s == 0 ? p->thrust_fwd_mN : p->thrust_rev_mN;
        for (i = 0; i < THR_NPTS; i++) {
            c.f_uN[s][i] = (int64_t)f[i] * 1000 * (int64_t)p->count;   /* < 2^33 */
            c.us[s][i] = us[i];
        }
        for (i = 0; i + 1 < THR_NPTS; i++) {
            uint32_t dus = s == 0 ? (uint32_t)us[i + 1] - us[i] : (uint32_t)us[i] - us[i + 1];
            uint64_t df = (uint64_t)(c.f_uN[s][i + 1] - c.f_uN[s][i]);  /* >= 1e5 */
            c.slope_q32[s][i] = (uint32_t)fx_udiv_round_u64((uint64_t)dus << 32, df);
        }
    }
    c.f_min_uN = p->f_min_uN;
    *cfg = c;
    return THR_OK;
}

void thr_map(const thr_config_t *cfg, int32_t u_uN, thr_output_t *out)
{
    uint32_t mag = fx_abs_u32(u_uN);
    int s, i;
    uint32_t off;
    out->saturated = 0u;
    if (mag < (uint32_t)cfg->f_min_uN || u_uN == 0) {
        out->esc_us = THR_US_NEUTRAL;
        out->side = 0;
        return;
    }
    s = u_uN > 0 ? 0 : 1;
    out->side = s == 0 ? 1 : -1;
    if ((int64_t)mag <= cfg->f_uN[s][0]) {
        out->esc_us = cfg->us[s][0];             /* the dead-band jump */
        return;
    }
    if ((int64_t)mag >= cfg->f_uN[s][THR_NPTS - 1]) {
        out->esc_us = cfg->us[s][THR_NPTS - 1];
        out->saturated = (int64_t)mag > cfg->f_uN[s][THR_NPTS - 1] ? 1u : 0u;
        return;
    }
    for (i = 0; i + 2 < THR_NPTS && (int64_t)mag > cfg->f_uN[s][i + 1]; i++) {
    }
    /* mag in (F[i], F[i+1]]: offset from us[i], rounded half up (away from neutral) */
    off = (uint32_t)fx_mul_u64_u32_rshift_i((uint64_t)((int64_t)mag - cfg->f_uN[s][i]),
                                          cfg->slope_q32[s][i], 32u, 0);
    {
        /* the slope's rounding can carry the offset past the segment by dF 2^-33 us: clamp */
        uint32_t dus = s == 0 ? (uint32_t)cfg->us[s][i + 1] - cfg->us[s][i]
                              : (uint32_t)cfg->us[s][i] - cfg->us[s][i + 1];
        off = off > dus ? dus : off;
    }
    out->esc_us = (uint16_t)(s == 0 ? cfg->us[s][i] + off : cfg->us[s][i] - off);
}
