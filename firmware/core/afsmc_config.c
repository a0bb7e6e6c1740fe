/* afsmc_config.c - the configure-time half of the core: afsmc_configure (checks, derived
 * constants, the drag bounds' bisections) and afsmc_reset. Formats: see afsmc/afsmc.h and
 * firmware/RANGES.md. Run once, before the first step, so it is written (and, on the MCU
 * targets, compiled: firmware/mcu.mk) for size, not speed; afsmc.c holds the step.
 *
 * Integer arithmetic only: 32x32->64 products, 64-bit adds and shifts, and one division
 * routine of its own (div_q32: a 64-bit dividend, a 32-bit divisor and quotient), so no
 * runtime division helper is linked. */
#include "afsmc/afsmc.h"

#include "afsmc/fixed.h"
#include "afsmc_internal.h"

#include <limits.h>
#include <stddef.h>

#define PERIOD_MAX_US 1000000u
#define US_PER_S 1000000u

/* The sign checks of the first nine parameters, in the order of afsmc_params_t and of
 * afsmc_status_t: parameter i (the int32 word at byte 4 i) below its minimum is refused with
 * AFSMC_ERR_MASS + i. The minima are 0, 1 and 2^16, stored as min_log2p1[i] = t with minimum
 * 2^t / 2 (t = 0: 0), one byte each. */
#define N_SIGN_CHECKS 9
static const uint8_t min_log2p1[N_SIGN_CHECKS] = {
    1,  /* mass_hat_q16 > 0 */
    0,  /* drag_hat_q36 >= 0 */
    17, /* mu_q16 >= 1.0 (2^16) */
    0,  /* drag_bound_q36 >= 0 */
    0,  /* delta_uN >= 0 */
    1,  /* lambda_q24 > 0 */
    0,  /* eta_q4 >= 0 */
    1,  /* phi_q4 > 0 */
    0   /* gamma_q16 >= 0 */
};
/* The table's layout, checked at compile time: parameter i at byte 4 i, its code
 * AFSMC_ERR_MASS + i. (One line each: the mutation runner, tools/mutate_c.py, leaves
 * compile-time checks alone.) */
#define AFSMC_AT_(field, i) (offsetof(afsmc_params_t, field) == 4u * (i))
#define AFSMC_CODE_(code, i) ((code) == AFSMC_ERR_MASS + (i))
typedef char afsmc_sign_0_[(AFSMC_AT_(mass_hat_q16, 0) && AFSMC_CODE_(AFSMC_ERR_MASS, 0)) ? 1 : -1];
typedef char afsmc_sign_1_[(AFSMC_AT_(drag_hat_q36, 1) && AFSMC_CODE_(AFSMC_ERR_DRAG_HAT, 1)) ? 1 : -1];
typedef char afsmc_sign_2_[(AFSMC_AT_(mu_q16, 2) && AFSMC_CODE_(AFSMC_ERR_MU, 2)) ? 1 : -1];
typedef char afsmc_sign_3_[(AFSMC_AT_(drag_bound_q36, 3) && AFSMC_CODE_(AFSMC_ERR_DRAG_BOUND, 3)) ? 1 : -1];
typedef char afsmc_sign_4_[(AFSMC_AT_(delta_uN, 4) && AFSMC_CODE_(AFSMC_ERR_DELTA, 4)) ? 1 : -1];
typedef char afsmc_sign_5_[(AFSMC_AT_(lambda_q24, 5) && AFSMC_CODE_(AFSMC_ERR_LAMBDA, 5)) ? 1 : -1];
typedef char afsmc_sign_6_[(AFSMC_AT_(eta_q4, 6) && AFSMC_CODE_(AFSMC_ERR_ETA, 6)) ? 1 : -1];
typedef char afsmc_sign_7_[(AFSMC_AT_(phi_q4, 7) && AFSMC_CODE_(AFSMC_ERR_PHI, 7)) ? 1 : -1];
typedef char afsmc_sign_8_[(AFSMC_AT_(gamma_q16, 8) && AFSMC_CODE_(AFSMC_ERR_GAMMA, 8)) ? 1 : -1];

/* floor(n / d) for (n >> 32) < d (the caller's contract: the quotient fits 32 bits), by a
 * 32-step restoring division on 32-bit words; for any other n a value of no use, never
 * undefined behaviour (unsigned arithmetic only). The remainder r stays below d; 2 r + 1
 * may reach 2^32 only when r's top bit is set, and then it is above d: the carry c takes
 * that case. The dividend's low word shifts out at the top as the quotient bits shift in. */
static uint32_t div_q32(uint64_t n, uint32_t d)
{
    uint32_t r = (uint32_t)(n >> 32);
    uint32_t x = (uint32_t)n;
    int i;
    for (i = 0; i < 32; ++i) {
        uint32_t c = r >> 31;
        r = (r << 1) | (x >> 31);
        x <<= 1;
        if (c != 0u || r >= d) {
            r -= d; /* mod 2^32: the true 2 r + bit - d, below d */
            x |= 1u;
        }
    }
    return x;
}

/* Ratio constants for x / d, d > 0 (afsmc_ratio_t, ratio_q30 in afsmc.c): with d in
 * [2^b, 2^(b+1)), inv = ceil(2^(31+b) / d) in (2^30, 2^31]; returns k = b (sh = 31 - b).
 * d is normalised to dn = d 2^(31-b) in [2^31, 2^32), so inv = ceil(2^62 / dn) =
 * floor((2^62 + dn - 1) / dn): a dividend with high word 2^30 < dn, so div_q32 applies. */
static uint32_t ratio_constants(uint32_t d, uint32_t *inv)
{
    uint32_t sh = 0u;
    while (d < 0x80000000u) {
        d <<= 1;
        ++sh;
    }
    *inv = div_q32(((uint64_t)1 << 62) + (d - 1u), d);
    return 31u - sh;
}

/* AFSMC_NOINLINE: one out-of-line copy of a helper called several times (size). */
#if defined(__GNUC__)
#define AFSMC_NOINLINE __attribute__((noinline))
#else
#define AFSMC_NOINLINE
#endif

/* round(a b / 2^n) for n in 1..31, ties up, as its low word; *wide gets its bits from 2^31
 * up, so that a word that does not fit int32 (its format) is refused. x = a b + 2^(n-1) <
 * 2^64 (no overflow); its words give the low word of floor(x / 2^n) and floor(x / 2^(n+31))
 * = hi / 2^(n-1) without a 64-bit shift by a variable count. */
AFSMC_NOINLINE static uint32_t mul_round31(uint32_t a, uint32_t b, unsigned n, uint32_t *wide)
{
    uint64_t x = fx_umul(a, b) + ((uint32_t)1 << (n - 1u));
    uint32_t lo = (uint32_t)x, hi = (uint32_t)(x >> 32);
    *wide |= hi >> (n - 1u);
    return (lo >> n) | (hi << (32u - n));
}

/* The smallest |z'| = a (um/s, in [1, 2^31 + 1]; 2^31 + 1: none up to |INT32_MIN| = 2^31)
 * at which the step's drag term coef a reaches 2^47 + excl (uN Q16), coef = round(c a / 2^20)
 * (uN s/um Q16, the rounding of afsmc.c's coef_q16_free). excl = 0 for c^ at z' >= 0 and for
 * varsigma, whose terms the step clamps from 2^47 on; excl = 1 for c^ at z' < 0, clamped
 * beyond 2^47 only. By bisection (32 evaluations): coef a is nondecreasing in a and 0 at
 * a = 0. Each evaluation in 64 bits: x = c a + 2^19 < 2^62 (c < 2^31, a <= 2^31); where
 * x >= 2^51, coef >= 2^31 and a >= 2^20, so coef a >= 2^51 is beyond the bound; elsewhere
 * coef < 2^31 and coef a < 2^62 is exact. Below the bound coef fits int32 as well, so the
 * bound covers every drag clamp of the step (the coefficient's and the product's). */
static uint32_t drag_bound_av(uint32_t c_q36, uint32_t excl)
{
    uint64_t lim_f16 = (uint64_t)F16_LIM | excl; /* 2^47 + excl */
    uint32_t lo = 0u;
    uint32_t hi = 0x80000001u; /* beyond |z'| <= 2^31: taken as reaching it */
    while (hi - lo > 1u) {
        uint32_t mid = lo + ((hi - lo) >> 1);
        uint64_t x = fx_umul(c_q36, mid) + 0x80000u;
        uint32_t xh = (uint32_t)(x >> 32);
        uint32_t coef = ((uint32_t)x >> 20) | (xh << 12); /* low word of x / 2^20 */
        if ((xh >> 19) != 0u || fx_umul(coef, mid) >= lim_f16) { /* xh >> 19: x >= 2^51 */
            hi = mid;
        } else {
            lo = mid;
        }
    }
    return hi;
}

/* A Q4 word (phi or a centre, um/s Q4) whose Q8 word (x 16) leaves int32: outside
 * [-2^27, 2^27), i.e. below INT32_MIN / 16 or above INT32_MAX / 16. */
static uint32_t q8_out(int32_t x_q4)
{
    return ((uint32_t)x_q4 + 0x08000000u) >> 28;
}

afsmc_status_t afsmc_configure(afsmc_config_t *cfg, const afsmc_params_t *p)
{
    const int32_t *c4;
    uint64_t k0h_q20, gdt_n;
    uint64_t lim_f30;
    uint32_t wide, m_mu, m_mu1, m_l, m1_l;
    int r;

    if (cfg == NULL || p == NULL) {
        return AFSMC_ERR_NULL;
    }
    /* The nine sign checks, each its own code, in the order of the fields. (The word at byte
     * 4 r of *p is the int32 parameter r: the compile-time checks above.) */
    for (r = 0; r < N_SIGN_CHECKS; ++r) {
        if (*(const int32_t *)(const void *)((const unsigned char *)p + 4u * (unsigned)r) <
            (int32_t)(((uint32_t)1 << min_log2p1[r]) >> 1)) {
            return (afsmc_status_t)(AFSMC_ERR_MASS + r);
        }
    }
    if (p->period_us - 1u >= PERIOD_MAX_US) { /* 0 (wraps to UINT32_MAX) or > 10^6 */
        return AFSMC_ERR_PERIOD;
    }
    /* The centres strictly increasing. phi and every centre must fit Q8 (AFSMC_ERR_RANGE,
     * below): wide collects any that does not (all seven checked, which for increasing
     * centres is c[0] and c[6]). */
    c4 = p->centres_q4;
    wide = q8_out(p->phi_q4) | q8_out(c4[AFSMC_NSETS - 1]);
    for (r = 0; r < AFSMC_NSETS - 1; ++r) {
        if (c4[r + 1] <= c4[r]) {
            return AFSMC_ERR_CENTRES;
        }
        wide |= q8_out(c4[r]);
    }
    if (p->thrust_limit_uN <= 0) {
        return AFSMC_ERR_THRUST_LIMIT;
    }
    if (p->smoothing != AFSMC_SMOOTHING_SAT) {
        return AFSMC_ERR_SMOOTHING;
    }

    /* Derived constants, integer math only (every operand >= 0 after the checks); cfg is
     * written only once every check has passed. Each must fit its format, else
     * AFSMC_ERR_RANGE: wide collects the bits beyond. m_mu1 <= m_mu; where m_mu does not fit,
     * the words below built from it are of no use, and the refusal follows. */
    m_mu = mul_round31((uint32_t)p->mass_hat_q16, (uint32_t)p->mu_q16, 16u, &wide); /* kg Q16 */
    /* m^ (mu - 1) = round(m^ (mu_q16 - 2^16) / 2^16) = round(m^ mu_q16 / 2^16) - m^: the
     * whole number m^ (kg Q16) comes out of the rounding. <= m_mu, and >= 0 as mu >= 1. */
    m_mu1 = m_mu - (uint32_t)p->mass_hat_q16;
    /* m^ mu eta + delta in uN Q20 (kg Q16 * um/s^2 Q4 < 2^63; delta 2^20 < 2^51) plus 8,
     * half a Q16 LSB: below 2^64. k0 = floor(k0h_q20 / 16) = round(m^ mu eta / 16) + delta
     * 2^16 (uN Q16) must stay below 2^47 (2147 N): k0h_q20 below 2^51. */
    k0h_q20 = fx_umul(m_mu, (uint32_t)p->eta_q4) + (((uint64_t)(uint32_t)p->delta_uN << 20) | 8u);
    wide |= (uint32_t)(k0h_q20 >> 32) >> 19;
    /* m^ lambda and m^ (mu - 1) lambda: kg/s Q16 (a_r = z_d'' - lambda z~' is folded in) */
    m_l = mul_round31((uint32_t)p->mass_hat_q16, (uint32_t)p->lambda_q24, 24u, &wide);
    m1_l = mul_round31(m_mu1, (uint32_t)p->lambda_q24, 24u, &wide);
    /* gamma dt: uN/(um/s)/s Q16 * us -> uN/(um/s) Q24 = round(gamma_q16 * period_us * 2^8 /
     * 10^6), ties up: floor((n + 10^6 / 2) / 10^6) with n < 2^59 (period_us 2^8 < 2^28). It
     * fits int32 iff that dividend is below 10^6 2^31 = (10^6 / 2) 2^32, i.e. its high word
     * is below 10^6 / 2; then div_q32's contract holds. */
    gdt_n = fx_umul((uint32_t)p->gamma_q16, p->period_us << 8) + US_PER_S / 2u;
    wide |= (uint32_t)((uint32_t)(gdt_n >> 32) >= US_PER_S / 2u);
    if (wide != 0u) {
        return AFSMC_ERR_RANGE;
    }

    cfg->lambda_q24 = p->lambda_q24;
    cfg->one_q24 = (int32_t)1 << 24;
    cfg->one_q16 = (int32_t)1 << 16;
    cfg->mass_hat_q16 = p->mass_hat_q16;
    cfg->neg_m_lambda_q16 = -(int32_t)m_l;
    cfg->m_mu1_q16 = (int32_t)m_mu1;
    cfg->neg_m_mu1_lambda_q16 = -(int32_t)m1_l;
    cfg->drag_hat_q36 = (uint32_t)p->drag_hat_q36;
    cfg->drag_bound_q36 = (uint32_t)p->drag_bound_q36;
    cfg->thrust_limit_uN = p->thrust_limit_uN;
    /* on u30h = u30 + 2^29 (the step's sum with the rounding half in it): round(u30 / 2^30)
     * = floor(u30h / 2^30) > L  <=>  u30h >= (L + 1) 2^30 ; < -L  <=>  u30h < -L 2^30 */
    lim_f30 = (uint64_t)(uint32_t)p->thrust_limit_uN << 30; /* L > 0: L 2^30 < 2^61 */
    cfg->thrust_hi_f30 = (int64_t)(lim_f30 + ((uint64_t)1 << 30));
    cfg->thrust_lo_f30 = -(int64_t)lim_f30;
    cfg->k0r_f16 = (int64_t)(k0h_q20 >> 4) + 0x8000; /* + 1/2 uN: K's rounding */
    cfg->gdt_q24 = (int32_t)div_q32(gdt_n, US_PER_S);
    cfg->phi_q8 = (uint32_t)p->phi_q4 * Q4_TO_Q8;
    cfg->phi.k = ratio_constants(cfg->phi_q8, &cfg->phi.inv);
    cfg->phi.sh = 31u - cfg->phi.k;
    cfg->centres_q8[0] = c4[0] * Q4_TO_Q8;
    for (r = 0; r < AFSMC_NSETS - 1; ++r) {
        /* cell r: c[r] and its width, in (0, 2^32): the unsigned difference is exact */
        afsmc_cell_t *cl = &cfg->cell[r];
        cfg->centres_q8[r + 1] = c4[r + 1] * Q4_TO_Q8;
        cl->lo_q8 = cfg->centres_q8[r];
        cl->width_q8 = (uint32_t)cfg->centres_q8[r + 1] - (uint32_t)cl->lo_q8;
        cl->k = ratio_constants(cl->width_q8, &cl->inv); /* sh = 31 - k */
    }
    /* The drag clamps' bounds on |z'| (see afsmc_config_t): c^ z'|z'| clamps at z' >= 0 when
     * the product reaches 2^47 (to 2^47 - 1), at z' < 0 when it exceeds 2^47 (to -2^47: at
     * exactly 2^47 the word is the bound itself, no clamp); varsigma z'^2 when it reaches
     * 2^47. */
    cfg->drag_hat_pos_av_um_s = drag_bound_av(cfg->drag_hat_q36, 0u);
    cfg->drag_hat_neg_av_um_s = drag_bound_av(cfg->drag_hat_q36, 1u);
    cfg->drag_bound_av_um_s = drag_bound_av(cfg->drag_bound_q36, 0u);
    cfg->drag_free_av_um_s = cfg->drag_hat_pos_av_um_s < cfg->drag_bound_av_um_s
                                 ? cfg->drag_hat_pos_av_um_s
                                 : cfg->drag_bound_av_um_s;
    cfg->drag_free_neg_av_um_s = cfg->drag_hat_neg_av_um_s < cfg->drag_bound_av_um_s
                                     ? cfg->drag_hat_neg_av_um_s
                                     : cfg->drag_bound_av_um_s;
    return AFSMC_OK;
}

/* Every byte of the state to 0: D^, the counters and steps are integers, whose all-zero
 * bits are the value 0 (C99 6.2.6.2). */
void afsmc_reset(afsmc_state_t *st)
{
    unsigned char *b = (unsigned char *)st;
    size_t i;
    for (i = 0u; i < sizeof *st; ++i) {
        b[i] = 0u;
    }
}
