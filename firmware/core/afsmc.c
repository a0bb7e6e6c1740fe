/* afsmc.c - the fixed-point AFSMC step. Formats: see afsmc/afsmc.h and firmware/RANGES.md.
 *
 * Internal force format "f16": int64, uN Q16 (LSB 1.5e-11 N). D^, d^ and K are clamped to
 * +-F16_MAX = (2^31 - 1) uN * 2^16 (+-2147 N), the drag terms too; m^ a_r and
 * m^ (mu-1)|a_r| are below 2^58 by construction, so no sum in the step overflows int64
 * (the largest, u before its clamp, is below 2^59). */
#include "afsmc/afsmc.h"

#include "afsmc/fixed.h"

#include <limits.h>
#include <stddef.h>

#define F16_MAX ((int64_t)INT32_MAX * 65536)
#define ONE_Q16 ((int32_t)65536)
#define ONE_Q30_U ((uint32_t)1 << 30)
#define PERIOD_MAX_US 1000000u
#define Q4_TO_Q24 ((int64_t)1 << 20)
#define S24_MAX ((int64_t)INT32_MAX * Q4_TO_Q24) /* s range: that of int32 Q4 */
#define BIT(id) ((uint32_t)1 << (unsigned)(id))

/* Ratio constants for x / d (see afsmc_config_t): inv = round(2^(31+b) / d), pre = b - 11. */
static void ratio_constants(uint32_t d, uint32_t *inv, int8_t *pre)
{
    unsigned b = fx_msb_u64((uint64_t)d);       /* 2^b <= d < 2^(b+1), b <= 31 */
    unsigned k;
    fx_reciprocal_q30(d, inv, &k);              /* inv = round(2^(30+k) / d), k = b + 1 */
    *pre = (int8_t)((int)b - 11);               /* -11..20 */
}

afsmc_status_t afsmc_configure(afsmc_config_t *cfg, const afsmc_params_t *p)
{
    afsmc_config_t *c = cfg; /* written only after every check passed */
    int64_t m_mu;
    int64_t m_mu1;
    int64_t k0;
    uint64_t gdt;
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
    c->gdt_q24 = (uint32_t)gdt;
    c->phi_q4 = p->phi_q4;
    ratio_constants((uint32_t)p->phi_q4, &c->inv_phi, &c->phi_pre);
    c->pad_[0] = 0u;
    c->pad_[1] = 0u;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        c->centres_q4[r] = p->centres_q4[r];
    }
    for (r = 0; r < AFSMC_NSETS - 1; ++r) {
        uint32_t width = (uint32_t)((int64_t)p->centres_q4[r + 1] - (int64_t)p->centres_q4[r]);
        ratio_constants(width, &c->inv_width[r], &c->width_pre[r]);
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

/* x / d in Q30 (x >= 0, x <= d * 2^20), clamped to 2^30: see afsmc_config_t. */
static inline uint32_t ratio_q30(uint64_t x, uint32_t inv, int pre)
{
    uint64_t xs;
    uint64_t w;
    if (pre > 0) {
        xs = (x + ((uint64_t)1 << (unsigned)(pre - 1))) >> (unsigned)pre;  /* <= 2^32 */
    } else {
        xs = x << (unsigned)(-pre);                                        /* < 2^32 */
    }
    w = (xs * (uint64_t)inv + 0x80000000u) >> 32;                          /* xs inv <= 2^63 */
    return w > (uint64_t)ONE_Q30_U ? ONE_Q30_U : (uint32_t)w;
}

/* Range checks as one unsigned compare each; the clamp itself is the rare path. */
static inline int32_t clamp32(int64_t x, uint32_t *flags, uint32_t bit)
{
    if ((uint64_t)x + 0x80000000u > 0xffffffffu) {
        *flags |= bit;
        return x < 0 ? INT32_MIN : INT32_MAX;
    }
    return (int32_t)x;
}

/* x in [-lim, lim], lim in 1..2^62 */
static inline int64_t clamp64(int64_t x, int64_t lim, uint32_t *flags, uint32_t bit)
{
    if ((uint64_t)x + (uint64_t)lim > 2u * (uint64_t)lim) {
        *flags |= bit;
        return x < 0 ? -lim : lim;
    }
    return x;
}

/* x >= 0 clamped to INT32_MAX */
static inline int32_t clamp_pos32(uint64_t x, uint32_t *flags, uint32_t bit)
{
    if (x > (uint64_t)INT32_MAX) {
        *flags |= bit;
        return INT32_MAX;
    }
    return (int32_t)x;
}

/* The partition on s (um/s Q24, |s| <= S24_MAX); s_floor = floor(s / 2^20) (um/s Q4). */
static inline void partition(const afsmc_config_t *cfg, int64_t s24, int32_t s_floor,
                             int32_t *index, uint32_t *w)
{
    int r;
    if (s_floor < cfg->centres_q4[0]) {
        *index = 0;
        *w = 0u;
        return;
    }
    if (s_floor >= cfg->centres_q4[AFSMC_NSETS - 1]) {
        *index = AFSMC_NSETS - 2;
        *w = ONE_Q30_U;
        return;
    }
    r = 0;
    while (r < AFSMC_NSETS - 2 && s_floor >= cfg->centres_q4[r + 1]) {
        ++r;
    }
    /* c[r] <= s < c[r+1]: 0 <= x < (c[r+1] - c[r]) * 2^20 < 2^52 */
    *index = r;
    *w = ratio_q30((uint64_t)(s24 - (int64_t)cfg->centres_q4[r] * Q4_TO_Q24), cfg->inv_width[r],
                   cfg->width_pre[r]);
}

void afsmc_partition(const afsmc_config_t *cfg, int32_t s_q4, int32_t *index, int32_t *w_q30)
{
    uint32_t w;
    partition(cfg, (int64_t)s_q4 * Q4_TO_Q24, s_q4, index, &w);
    *w_q30 = (int32_t)w;
}

void afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *st, const afsmc_input_t *in,
                afsmc_output_t *out)
{
    uint32_t fl = 0u;
    const int32_t v = in->velocity_um_s;
    const uint32_t av = fx_abs_u32(v);
    int32_t zt, ztd, ar, idx;
    uint32_t w, satm;
    int64_t s24, d_lo, d_hi, dhat, drag, vs, ma, m1a, k, ksat, u;

    /* z~ (um), z~' (um/s) */
    zt = clamp32((int64_t)in->depth_um - (int64_t)in->z_d_um, &fl, BIT(AFSMC_SAT_ZTILDE));
    ztd = clamp32((int64_t)v - (int64_t)in->z_d_dot_um_s, &fl, BIT(AFSMC_SAT_ZTILDE_DOT));

    /* s = z~' + lambda z~ in um/s Q24 (lambda Q24 * um: exact), |.| <= 2^62 + 2^55 */
    s24 = clamp64((int64_t)ztd * ((int64_t)1 << 24) + (int64_t)cfg->lambda_q24 * zt, S24_MAX,
                  &fl, BIT(AFSMC_SAT_S));

    /* Psi and d^ = D^ . Psi = D_i + (D_{i+1} - D_i) w */
    partition(cfg, s24, (int32_t)fx_floor_shr_s64(s24, 20u), &idx, &w);
    d_lo = st->d_hat_f16[idx];
    d_hi = st->d_hat_f16[idx + 1];
    dhat = d_lo + fx_mul_s64_w30(d_hi - d_lo, w); /* |D| <= 2^47 */

    /* a_r = z_d'' - lambda z~' : um/s^2 Q4 */
    ar = clamp32((int64_t)in->z_d_ddot_um_s2 * 16 -
                     fx_round_shr_s64((int64_t)cfg->lambda_q24 * ztd, 20u),
                 &fl, BIT(AFSMC_SAT_AR));

    /* c^ z'|z'|: c^ |z'| (uN s/um Q36 -> Q16, int32) times z' -> uN Q16 */
    drag = (int64_t)clamp_pos32(fx_round_shr_u64((uint64_t)(uint32_t)cfg->drag_hat_q36 * av, 20u),
                                &fl, BIT(AFSMC_SAT_DRAG)) * v;
    drag = clamp64(drag, F16_MAX, &fl, BIT(AFSMC_SAT_DRAG));
    vs = 0;
    if (cfg->drag_bound_q36 != 0) {
        vs = (int64_t)clamp_pos32(fx_round_shr_u64((uint64_t)(uint32_t)cfg->drag_bound_q36 * av, 20u),
                                  &fl, BIT(AFSMC_SAT_DRAG)) * (int64_t)av;
        vs = clamp64(vs, F16_MAX, &fl, BIT(AFSMC_SAT_DRAG));
    }
    /* m^ a_r and m^ (mu-1) |a_r|: kg Q16 * um/s^2 Q4 -> uN Q16; |.| < 2^58 */
    ma = fx_round_shr_s64((int64_t)cfg->mass_hat_q16 * ar, 4u);
    m1a = (int64_t)fx_round_shr_u64((uint64_t)(uint32_t)cfg->m_mu1_q16 * fx_abs_u32(ar), 4u);

    /* K (Eq. 18), recomputed every step; every term >= 0 */
    k = clamp64(cfg->k0_f16 + vs + (dhat < 0 ? -dhat : dhat) + m1a, F16_MAX, &fl, BIT(AFSMC_SAT_K));

    /* |sat(s / phi)| in Q30 without a division: min(|s|, phi) / phi */
    {
        uint64_t as = (uint64_t)(s24 < 0 ? -s24 : s24);
        uint64_t phi24 = (uint64_t)cfg->phi_q4 * (uint64_t)Q4_TO_Q24;
        satm = ratio_q30(as < phi24 ? as : phi24, cfg->inv_phi, cfg->phi_pre);
    }
    ksat = fx_mul_s64_w30(k, satm);
    if (s24 < 0) {
        ksat = -ksat;
    }

    /* u (Eq. 17), clamped to the thrust limit */
    u = clamp64(fx_round_shr_s64(drag + dhat + ma - ksat, 16u), (int64_t)cfg->thrust_limit_uN,
                &fl, BIT(AFSMC_SAT_THRUST));

    /* D^ <- D^ - gamma dt s Psi (Eq. 10, force form): gdt Q24 * s Q24 / 2^32 = uN Q16 */
    if (cfg->gdt_q24 != 0u) {
        int64_t t = -fx_mul_s64_u32_shr32(s24, cfg->gdt_q24); /* |t| <= 2^50 */
        int64_t inc_hi = fx_mul_s64_w30(t, w);               /* the two sum to t exactly */
        st->d_hat_f16[idx] = clamp64(d_lo + (t - inc_hi), F16_MAX, &fl, BIT(AFSMC_SAT_DHAT_ADAPT));
        st->d_hat_f16[idx + 1] = clamp64(d_hi + inc_hi, F16_MAX, &fl, BIT(AFSMC_SAT_DHAT_ADAPT));
    }

    if (fl != 0u) {
        unsigned i;
        for (i = 0u; i < (unsigned)AFSMC_SAT_COUNT; ++i) {
            if ((fl & BIT(i)) != 0u && st->sat_events[i] != UINT32_MAX) {
                st->sat_events[i] += 1u;
            }
        }
    }
    st->steps += 1u;

    out->thrust_uN = (int32_t)u;
    out->s_q4 = (int32_t)fx_round_shr_s64(s24, 20u);
    out->d_hat_uN = (int32_t)fx_round_shr_s64(dhat, 16u);
    out->k_uN = (int32_t)fx_round_shr_s64(k, 16u);
    out->sat_q30 = s24 < 0 ? -(int32_t)satm : (int32_t)satm;
    out->psi_index = idx;
    out->psi_w_q30 = (int32_t)w;
}

uint32_t afsmc_sizeof_params(void) { return (uint32_t)sizeof(afsmc_params_t); }
uint32_t afsmc_sizeof_config(void) { return (uint32_t)sizeof(afsmc_config_t); }
uint32_t afsmc_sizeof_state(void) { return (uint32_t)sizeof(afsmc_state_t); }
uint32_t afsmc_sizeof_input(void) { return (uint32_t)sizeof(afsmc_input_t); }
uint32_t afsmc_sizeof_output(void) { return (uint32_t)sizeof(afsmc_output_t); }
