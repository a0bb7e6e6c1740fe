/* afsmc.c - the fixed-point AFSMC step. Formats: see afsmc/afsmc.h and firmware/RANGES.md.
 *
 * Internal force format "f16": int64, uN Q16 (LSB 1.5e-11 N), every force term clamped to
 * +-F16_MAX = (2^31 - 1) uN * 2^16 (+-2147 N) so that sums of up to eight terms cannot
 * overflow int64 (8 * 2^47 = 2^50). */
#include "afsmc/afsmc.h"

#include "afsmc/fixed.h"

#include <limits.h>
#include <stddef.h>

#define F16_MAX ((int64_t)INT32_MAX * 65536)
#define ONE_Q16 ((int32_t)65536)
#define PERIOD_MAX_US 1000000u
#define Q4_TO_Q24 ((int64_t)1 << 20)
#define S24_MAX ((int64_t)INT32_MAX * Q4_TO_Q24) /* s range: that of int32 Q4 */

static void count(afsmc_state_t *st, afsmc_sat_id_t id, bool hit)
{
    if (hit && st->sat_events[id] != UINT32_MAX) {
        st->sat_events[id] += 1u;
    }
}

static int64_t clamp_f16(int64_t x, bool *sat)
{
    return fx_clamp_s64(x, -F16_MAX, F16_MAX, sat);
}

afsmc_status_t afsmc_configure(afsmc_config_t *cfg, const afsmc_params_t *p)
{
    afsmc_config_t *c = cfg; /* written only after every check passed */
    int64_t m_mu;
    int64_t m_mu1;
    int64_t k0;
    uint64_t gdt;
    unsigned shift;
    int r;

    if (cfg == NULL || p == NULL) {
        return AFSMC_ERR_NULL;
    }
    if (p->mass_hat_q16 <= 0) {
        return AFSMC_ERR_MASS;
    }
    if (p->drag_hat_q36 < 0) {
        return AFSMC_ERR_DRAG_HAT;
    }
    if (p->mu_q16 < ONE_Q16) {
        return AFSMC_ERR_MU;
    }
    if (p->drag_bound_q36 < 0) {
        return AFSMC_ERR_DRAG_BOUND;
    }
    if (p->delta_uN < 0) {
        return AFSMC_ERR_DELTA;
    }
    if (p->lambda_q24 <= 0) {
        return AFSMC_ERR_LAMBDA;
    }
    if (p->eta_q4 < 0) {
        return AFSMC_ERR_ETA;
    }
    if (p->phi_q4 <= 0) {
        return AFSMC_ERR_PHI;
    }
    if (p->gamma_q16 < 0) {
        return AFSMC_ERR_GAMMA;
    }
    if (p->period_us == 0u || p->period_us > PERIOD_MAX_US) {
        return AFSMC_ERR_PERIOD;
    }
    for (r = 0; r < AFSMC_NSETS - 1; ++r) {
        if (p->centres_q4[r + 1] <= p->centres_q4[r]) {
            return AFSMC_ERR_CENTRES;
        }
    }
    if (p->thrust_limit_uN <= 0) {
        return AFSMC_ERR_THRUST_LIMIT;
    }
    if (p->smoothing != AFSMC_SMOOTHING_SAT) {
        return AFSMC_ERR_SMOOTHING;
    }

    /* Derived constants, integer math only. */
    m_mu = fx_rshift_round_s64(fx_mul_s32(p->mass_hat_q16, p->mu_q16), 16u); /* kg Q16 */
    if (m_mu > (int64_t)INT32_MAX) {
        return AFSMC_ERR_RANGE;
    }
    m_mu1 = fx_rshift_round_s64(fx_mul_s32(p->mass_hat_q16, p->mu_q16 - ONE_Q16), 16u);
    /* m^ mu eta: kg Q16 * um/s^2 Q4 = uN Q20 -> Q16 ; plus delta */
    k0 = fx_rshift_round_s64(fx_mul_s32((int32_t)m_mu, p->eta_q4), 4u) +
         (int64_t)p->delta_uN * 65536;
    if (k0 > F16_MAX) {
        return AFSMC_ERR_RANGE;
    }
    /* gamma dt: uN/(um/s)/s Q16 * us -> uN/(um/s) Q24 = gamma_q16 * period_us * 2^8 / 10^6 */
    gdt = fx_udiv_round_u64((uint64_t)p->gamma_q16 * (uint64_t)p->period_us * 256u, 1000000u);
    if (gdt > (uint64_t)INT32_MAX) {
        return AFSMC_ERR_RANGE;
    }

    c->mass_hat_q16 = p->mass_hat_q16;
    c->drag_hat_q36 = p->drag_hat_q36;
    c->drag_bound_q36 = p->drag_bound_q36;
    c->lambda_q24 = p->lambda_q24;
    c->m_mu1_q16 = (int32_t)m_mu1; /* m_mu1 <= m_mu <= INT32_MAX */
    c->thrust_limit_uN = p->thrust_limit_uN;
    c->k0_f16 = k0;
    c->gdt_q24 = (int32_t)gdt;
    c->phi_q4 = p->phi_q4;
    fx_reciprocal_q30((uint32_t)p->phi_q4, &c->inv_phi, &shift);
    c->inv_phi_shift = shift;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        c->centres_q4[r] = p->centres_q4[r];
    }
    for (r = 0; r < AFSMC_NSETS - 1; ++r) {
        uint32_t width = (uint32_t)((int64_t)p->centres_q4[r + 1] - (int64_t)p->centres_q4[r]);
        fx_reciprocal_q30(width, &c->inv_width[r], &shift);
        c->inv_width_shift[r] = (uint8_t)shift;
    }
    return AFSMC_OK;
}

void afsmc_reset(afsmc_state_t *st)
{
    int r;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        st->d_hat_f16[r] = 0;
    }
    for (r = 0; r < (int)AFSMC_SAT_COUNT; ++r) {
        st->sat_events[r] = 0u;
    }
    st->steps = 0u;
}

/* The partition on s in um/s Q24 (int64, |s| <= S24_MAX). */
static void partition_q24(const afsmc_config_t *cfg, int64_t s_q24, int32_t *index, int32_t *w_q30)
{
    int r;
    if (s_q24 <= (int64_t)cfg->centres_q4[0] * Q4_TO_Q24) {
        *index = 0;
        *w_q30 = 0;
        return;
    }
    if (s_q24 >= (int64_t)cfg->centres_q4[AFSMC_NSETS - 1] * Q4_TO_Q24) {
        *index = AFSMC_NSETS - 2;
        *w_q30 = AFSMC_ONE_Q30;
        return;
    }
    for (r = 0; r < AFSMC_NSETS - 2; ++r) {
        if (s_q24 < (int64_t)cfg->centres_q4[r + 1] * Q4_TO_Q24) {
            break;
        }
    }
    /* c[r] <= s < c[r+1]: w = (s - c[r]) / (c[r+1] - c[r]) in Q30; x < 2^52 */
    {
        uint64_t x = (uint64_t)(s_q24 - (int64_t)cfg->centres_q4[r] * Q4_TO_Q24);
        uint64_t w = fx_mul_u64_u32_rshift(x, cfg->inv_width[r],
                                           (unsigned)cfg->inv_width_shift[r] + 20u, NULL);
        if (w > (uint64_t)AFSMC_ONE_Q30) {
            w = (uint64_t)AFSMC_ONE_Q30;
        }
        *index = r;
        *w_q30 = (int32_t)w;
    }
}

void afsmc_partition(const afsmc_config_t *cfg, int32_t s_q4, int32_t *index, int32_t *w_q30)
{
    partition_q24(cfg, (int64_t)s_q4 * Q4_TO_Q24, index, w_q30);
}

/* c * v|v| (or c * v^2 when square): c uN s^2/um^2 Q36, v um/s -> uN Q16, clamped. */
static int64_t quad_term(int32_t c_q36, int32_t v, bool square, bool *sat)
{
    uint32_t av = fx_abs_u32(v);
    /* c * |v|: Q36 uN s/um, |.| <= 2^62 -> Q16 */
    int64_t t = fx_rshift_round_s64((int64_t)c_q36 * (int64_t)av, 20u);
    int32_t t32 = fx_sat_s64_to_s32(t, sat);
    int64_t f = square ? (int64_t)t32 * (int64_t)av : (int64_t)t32 * (int64_t)v;
    return clamp_f16(f, sat);
}

void afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *st, const afsmc_input_t *in,
                afsmc_output_t *out)
{
    bool sat_zt = false, sat_ztd = false, sat_s = false, sat_ar = false, sat_drag = false;
    bool sat_mass = false, sat_k = false, sat_d = false, sat_u = false;
    int32_t zt, ztd, s, ar, idx, w, satq;
    int64_t s24;
    int64_t d_lo, d_hi, dhat, drag, vs, ma, m1a, k, ksat, u, u_uN;
    const int32_t v = in->velocity_um_s;

    /* z~ (um), z~' (um/s) */
    zt = fx_sub_sat_s32(in->depth_um, in->z_d_um, &sat_zt);
    ztd = fx_sub_sat_s32(v, in->z_d_dot_um_s, &sat_ztd);

    /* s = z~' + lambda z~ : um/s Q24 internally (lambda Q24 * um = um/s Q24, exact),
     * clamped to the int32 Q4 range; the output word is s in Q4. */
    s24 = fx_clamp_s64((int64_t)ztd * ((int64_t)1 << 24) + fx_mul_s32(cfg->lambda_q24, zt),
                       -S24_MAX, S24_MAX, &sat_s);
    s = (int32_t)fx_rshift_round_s64(s24, 20u);

    /* Psi and d^ = D^ . Psi = D_i + (D_{i+1} - D_i) w */
    partition_q24(cfg, s24, &idx, &w);
    d_lo = st->d_hat_f16[idx];
    d_hi = st->d_hat_f16[idx + 1];
    dhat = d_lo + fx_mul_s64_q30(d_hi - d_lo, w); /* |D| <= 2^47: no overflow */

    /* a_r = z_d'' - lambda z~' : um/s^2 Q4 */
    ar = fx_sat_s64_to_s32((int64_t)in->z_d_ddot_um_s2 * 16 -
                               fx_rshift_round_s64(fx_mul_s32(cfg->lambda_q24, ztd), 20u),
                           &sat_ar);

    /* force terms, uN Q16 */
    drag = quad_term(cfg->drag_hat_q36, v, false, &sat_drag);
    vs = quad_term(cfg->drag_bound_q36, v, true, &sat_drag);
    ma = clamp_f16(fx_rshift_round_s64(fx_mul_s32(cfg->mass_hat_q16, ar), 4u), &sat_mass);
    m1a = clamp_f16(fx_rshift_round_s64((int64_t)cfg->m_mu1_q16 * (int64_t)fx_abs_u32(ar), 4u),
                    &sat_mass);

    /* K (Eq. 18), recomputed every step */
    k = clamp_f16(cfg->k0_f16 + vs + (dhat < 0 ? -dhat : dhat) + m1a, &sat_k);

    /* sat(s / phi) in Q30 without a division: clamp s to +-phi, times 1/phi */
    {
        int64_t phi24 = (int64_t)cfg->phi_q4 * Q4_TO_Q24;
        int64_t sc = s24 > phi24 ? phi24 : (s24 < -phi24 ? -phi24 : s24);
        uint64_t q = fx_mul_u64_u32_rshift((uint64_t)(sc < 0 ? -sc : sc), cfg->inv_phi,
                                           (unsigned)cfg->inv_phi_shift + 20u, NULL);
        if (q > (uint64_t)AFSMC_ONE_Q30) {
            q = (uint64_t)AFSMC_ONE_Q30;
        }
        satq = sc < 0 ? -(int32_t)q : (int32_t)q;
    }
    ksat = fx_mul_s64_q30(k, satq);

    /* u (Eq. 17) */
    u = drag + dhat + ma - ksat; /* each |.| <= 2^47 */
    u_uN = fx_clamp_s64(fx_rshift_round_s64(u, 16u), -(int64_t)cfg->thrust_limit_uN,
                        (int64_t)cfg->thrust_limit_uN, &sat_u);

    /* D^ <- D^ - gamma dt s Psi (Eq. 10, force form). gdt Q24 * s Q24 = uN Q48 -> Q16 */
    if (cfg->gdt_q24 != 0) {
        int64_t t = -fx_mul_s64_s32_rshift(s24, cfg->gdt_q24, 32u, NULL); /* |t| < 2^51 */
        int64_t inc_hi = fx_mul_s64_q30(t, w);
        int64_t inc_lo = t - inc_hi; /* the two increments sum to t exactly */
        st->d_hat_f16[idx] = clamp_f16(d_lo + inc_lo, &sat_d);
        st->d_hat_f16[idx + 1] = clamp_f16(d_hi + inc_hi, &sat_d);
    }

    count(st, AFSMC_SAT_ZTILDE, sat_zt);
    count(st, AFSMC_SAT_ZTILDE_DOT, sat_ztd);
    count(st, AFSMC_SAT_S, sat_s);
    count(st, AFSMC_SAT_AR, sat_ar);
    count(st, AFSMC_SAT_DRAG, sat_drag);
    count(st, AFSMC_SAT_MASS_TERM, sat_mass);
    count(st, AFSMC_SAT_K, sat_k);
    count(st, AFSMC_SAT_DHAT_ADAPT, sat_d);
    count(st, AFSMC_SAT_THRUST, sat_u);
    st->steps += 1u;

    out->thrust_uN = (int32_t)u_uN;
    out->s_q4 = s;
    out->d_hat_uN = (int32_t)fx_rshift_round_s64(dhat, 16u);
    out->k_uN = (int32_t)fx_rshift_round_s64(k, 16u);
    out->sat_q30 = satq;
    out->psi_index = idx;
    out->psi_w_q30 = w;
}

uint32_t afsmc_sizeof_params(void) { return (uint32_t)sizeof(afsmc_params_t); }
uint32_t afsmc_sizeof_config(void) { return (uint32_t)sizeof(afsmc_config_t); }
uint32_t afsmc_sizeof_state(void) { return (uint32_t)sizeof(afsmc_state_t); }
uint32_t afsmc_sizeof_input(void) { return (uint32_t)sizeof(afsmc_input_t); }
uint32_t afsmc_sizeof_output(void) { return (uint32_t)sizeof(afsmc_output_t); }
