/* depth_est.c - the alpha-beta depth estimator (see depth_est.h). */
#include "depth_est.h"

#include "afsmc/fixed.h"

#define Z_MAX_Q16 ((int64_t)INT32_MAX * 65536)
#define Z_MIN_Q16 ((int64_t)INT32_MIN * 65536)

est_status_t est_configure(est_config_t *cfg, const est_params_t *p)
{
    uint64_t dt_q31, kv;
    if (cfg == 0 || p == 0) {
        return EST_E_NULL;
    }
    if (p->alpha_q16 <= 0 || p->alpha_q16 > EST_ALPHA_ONE_Q16) {
        return EST_E_ALPHA;
    }
    /* beta >= 0, beta <= 2 and beta < 4 - 2 alpha (in Q16: 262144 - 2 alpha) */
    if (p->beta_q16 < 0 || p->beta_q16 > 2 * EST_ALPHA_ONE_Q16 ||
        (int64_t)p->beta_q16 >= 4 * (int64_t)EST_ALPHA_ONE_Q16 - 2 * (int64_t)p->alpha_q16) {
        return EST_E_BETA;
    }
    if (p->dt_us < EST_DT_MIN_US || p->dt_us > EST_DT_MAX_US) {
        return EST_E_DT;
    }
    if (p->meas_period_us < p->dt_us || p->meas_period_us > EST_T_MAX_US) {
        return EST_E_T;
    }
    if (p->acc_lsb_q16 <= 0) {
        return EST_E_ACC_LSB;
    }
    dt_q31 = fx_udiv_round_u64((uint64_t)p->dt_us << 31, 1000000u);      /* < 2^30 */
    kv = fx_udiv_round_u64((uint64_t)(uint32_t)p->beta_q16 * 1000000u, p->meas_period_us);
    /* kv <= 2 * 2^16 * 1e6 / 100 = 1.3e9 < 2^31 (T >= dt >= 100 us) */
    cfg->alpha_q16 = p->alpha_q16;
    cfg->kv_q16 = (int32_t)kv;
    cfg->dt_q31 = (int32_t)dt_q31;
    cfg->acc_lsb_q16 = p->acc_lsb_q16;
    cfg->acc_offset_q16 = (int64_t)p->acc_offset_um_s2 * 65536;
    return EST_OK;
}

void est_reset(est_state_t *st)
{
    unsigned i;
    st->z_q16 = 0;
    st->v_q16 = 0;
    st->initialised = 0u;
    for (i = 0u; i < (unsigned)EST_SAT_COUNT; i++) {
        st->sat_events[i] = 0u;
    }
}

static void count(est_state_t *st, est_sat_id_t id, bool hit)
{
    if (hit && st->sat_events[id] != UINT32_MAX) {
        st->sat_events[id]++;
    }
}

void est_step(const est_config_t *cfg, est_state_t *st, const est_input_t *in, est_output_t *out)
{
    bool sp = false, sz = false, sv = false;
    if (st->initialised != 0u) {
        int64_t dv = 0, h;
        if (in->acc_valid != 0u) {
            /* a = raw lsb + offset, um/s^2 Q16; |raw lsb| < 2^15 2^31 */
            int64_t a = fx_add_sat_s64_i(fx_smul(in->acc_raw, cfg->acc_lsb_q16), cfg->acc_offset_q16, &sp);
            dv = fx_mul_s64_s32_rshift_i(a, cfg->dt_q31, 31u, &sp);                /* um/s Q16 */
        }
        /* z += (v + dv/2) dt = (2 v + dv) dt / 2 */
        h = fx_add_sat_s64_i(fx_add_sat_s64_i(st->v_q16, st->v_q16, &sp), dv, &sp);
        st->z_q16 = fx_clamp_s64_i(fx_add_sat_s64_i(st->z_q16, fx_mul_s64_s32_rshift_i(h, cfg->dt_q31, 32u, &sp), &sp),
                                 Z_MIN_Q16, Z_MAX_Q16, &sz);
        st->v_q16 = fx_clamp_s64_i(fx_add_sat_s64_i(st->v_q16, dv, &sp), Z_MIN_Q16, Z_MAX_Q16, &sv);
    }
    if (in->meas_valid != 0u) {
        int64_t y = (int64_t)in->meas_um * 65536;
        if (st->initialised == 0u) {
            st->z_q16 = y;
            st->v_q16 = 0;
            st->initialised = 1u;
        } else {
            int64_t r = y - st->z_q16;              /* |r| < 2^48: both in the int32 um range */
            st->z_q16 = fx_clamp_s64_i(st->z_q16 + fx_mul_s64_s32_rshift_i(r, cfg->alpha_q16, 16u, &sp),
                                     Z_MIN_Q16, Z_MAX_Q16, &sz);
            st->v_q16 = fx_clamp_s64_i(fx_add_sat_s64_i(st->v_q16, fx_mul_s64_s32_rshift_i(r, cfg->kv_q16, 16u, &sp), &sp),
                                     Z_MIN_Q16, Z_MAX_Q16, &sv);
        }
    }
    count(st, EST_SAT_PRODUCT, sp);
    count(st, EST_SAT_Z, sz);
    count(st, EST_SAT_V, sv);
    /* round Q16 -> whole units; the clamps keep the results within int32 */
    out->depth_um = fx_sat_s64_to_s32_i(fx_rshift_round_s64_i(st->z_q16, 16u), 0);
    out->velocity_um_s = fx_sat_s64_to_s32_i(fx_rshift_round_s64_i(st->v_q16, 16u), 0);
    out->valid = st->initialised;
}
