/* afsmc.c - the fixed-point AFSMC step. Formats: see afsmc/afsmc.h and firmware/RANGES.md.
 * afsmc_config.c holds the configure-time half (afsmc_configure, afsmc_reset).
 *
 * The step works on 32-bit words and 32x32->64 products (one SMULL/UMULL/SMLAL each on
 * ARMv7-M) whose result is either used whole (an int64 sum) or cut at a fixed bit position;
 * no 64x64 product, no division, no variable 64-bit shift. Internal formats:
 *   s            int32 um/s Q8 (LSB 3.9 nm/s, +-8.39 m/s, clamped: counter `s`)
 *   D^           int64 uN Q32 in [-2^62, 2^62) (+-1073.7 N, clamped: counter `dhat_adapt`)
 *   u terms      int64 uN Q16 (c^ z'|z'|, m^ a_r: clamped to +-2^47, i.e. +-2147 N) and
 *                uN Q30 (d^ and K sat(s/phi), from int32 uN times a Q30 weight)
 *   K            uint64 uN Q16, then int32 uN (clamped to 2147 N: counter `K`). */
#include "afsmc/afsmc.h"

#include "afsmc/fixed.h"
#include "afsmc_internal.h"

#include <limits.h>
#include <stddef.h>

#define D_LIM ((int64_t)1 << 62)           /* D^ in uN Q32: [-2^62, 2^62) */
/* 2^13, the rounding half 2^29 of a Q30 cut as the c of fx_*_add16 (c 2^16 = 2^29) */
#define HALF_Q30_ADD16 ((uint32_t)1 << 13)

/* AFSMC_RARE(c): c, marked as rarely true for the compiler's block layout and register
 * allocation (a clamp's branch); no effect on the value. */
#if defined(__GNUC__)
#define AFSMC_RARE(c) __builtin_expect((c) != 0, 0)
#else
#define AFSMC_RARE(c) ((c) != 0)
#endif

/* The step's partition search is written out for seven sets. */
typedef char afsmc_nsets_is_7_[(AFSMC_NSETS == 7) ? 1 : -1];

/* Clamps are written so that gcc keeps every clamped value a plain 32-bit word (an if that
 * assigns a computed value, an int32 min/max, or a mask select): a clamp constant merged into
 * a 64-bit value would turn the 32x32->64 products that follow into full 64x64 ones. */

/* x / d in Q30 from the normalised position X = (x << sh) + (E >> k), where x (um/s Q8,
 * 0 <= x <= d) is the whole part and E = e << 15 carries the Q24 fraction e (0 <= e < 2^16):
 * E >> k = floor(e 2^(sh - 16)) < 2^sh, so X < 2^32 and X is the exact position times 2^sh,
 * floored. One 32x32->64 product, its high word: with inv rounded up and the product
 * truncated, the result is within 1 LSB of X / 2^sh / d, i.e. within 1.5 LSB of the exact
 * (x + e / 2^16) / d (the floor of X costs at most 2^30 / (d 2^sh) <= 1/2 LSB); exactly 0 at
 * X = 0 and 2^30 at x = d, e = 0 (the excess X (inv - 2^(31+b)/d) / 2^32 is below 1). */
static inline uint32_t ratio_q30(uint32_t x, uint32_t efrac, const afsmc_ratio_t *rc)
{
    return (uint32_t)(fx_umul((x << rc->sh) + (efrac >> rc->k), rc->inv) >> 32);
}

/* The partition on s (um/s Q8, floored) plus its residual e (um/s Q24, 0 <= e < 2^16): a
 * search over the centres, one ratio for s and a correction for e. */
static inline void partition(const afsmc_config_t *cfg, int32_t s, int32_t e, int32_t *index,
                             int32_t *w)
{
    const int32_t *c = cfg->centres_q8;
    const afsmc_cell_t *cl;
    int r;
    uint32_t x, width, m;
    int32_t wf, lo;
    if (s >= c[3]) {
        if (s >= c[5]) {
            r = 5;
        } else {
            r = s >= c[4] ? 4 : 3;
        }
    } else if (s >= c[1]) {
        r = s >= c[2] ? 2 : 1;
    } else {
        r = 0;
    }
    cl = &cfg->cell[r];
    lo = cl->lo_q8;
    width = cl->width_q8;
    /* c[r] <= s < c[r+1] except on the shoulders (s < c[0] with r = 0, s >= c[6] with
     * r = 5); since e >= 0, the exact s + e / 2^16 lies in the same cell as s. x = s - c[r]
     * is exact in uint32 when s >= c[r]; x and e are 0 below c[0], and x is clamped to the
     * width above c[6]: the shoulders give w = 0 and w = 1 exactly. */
    m = 0u - (uint32_t)(s >= lo);
    x = ((uint32_t)s - (uint32_t)lo) & m;
    x = x < width ? x : width;
    /* the ratio of the whole position (x and the fraction e), as ratio_q30 with sh = 31 - k;
     * the minimum with 2^30 takes the right shoulder (x = width, e > 0) */
    wf = (int32_t)(fx_umul((x << (31u - cl->k)) + ((((uint32_t)e << 15) & m) >> cl->k), cl->inv) >>
                   32);
    *w = wf > AFSMC_ONE_Q30 ? AFSMC_ONE_Q30 : wf;
    *index = r;
}

void afsmc_partition(const afsmc_config_t *cfg, int32_t s_q4, int32_t *index, int32_t *w_q30)
{
    int32_t s = s_q4 > INT32_MAX / Q4_TO_Q8   ? INT32_MAX
                : s_q4 < INT32_MIN / Q4_TO_Q8 ? INT32_MIN
                                              : s_q4 * Q4_TO_Q8;
    partition(cfg, s, 0, index, w_q30);
}

/* Saturation counting. Each clamp sits on its own rare branch and counts its event there, so
 * the common path carries no flag word: one event on *ev, saturating at UINT32_MAX
 * (branch-free: one add of a compare, a conditional add on ARMv7-M). A variable clamped at
 * two sites in one step (D^'s two elements, the drag terms) still counts one event. */
static inline void count_event(uint32_t *ev)
{
    uint32_t n = *ev;
    *ev = n + (uint32_t)(n != UINT32_MAX);
}

/* a - b saturated to int32 (counted on *ev). The difference of the words (mod 2^32) is a - b
 * unless a and b differ in sign and the difference's sign is not a's (32-bit words only: no
 * 64-bit difference to form and test). */
static inline int32_t sub_sat32(int32_t a, int32_t b, uint32_t *ev)
{
    uint32_t ua = (uint32_t)a, ub = (uint32_t)b, r = ua - ub;
    if (AFSMC_RARE((((ua ^ ub) & (ua ^ r)) >> 31) != 0u)) { /* a - b outside int32 */
        count_event(ev);
        r = ((uint32_t)a >> 31) + 0x7fffffffu; /* INT32_MIN if a < 0, else INT32_MAX */
    }
    return fx_s32(r);
}

/* x (uN Q16) outside [-2^47, 2^47): one compare on the high word. */
static inline int f16_out(int64_t x)
{
    uint32_t hi = (uint32_t)fx_hi32(x);
    return ((hi ^ (hi << 1)) >> 16) != 0u; /* bits 15..31 of the high word not all equal */
}

/* D^ (uN Q32) outside [-2^62, 2^62). */
static inline int d_out(int64_t x)
{
    uint32_t hi = (uint32_t)fx_hi32(x);
    return ((hi ^ (hi << 1)) >> 31) != 0u; /* bits 30 and 31 of the high word differ */
}

/* D^ (uN Q32) clamped to [-2^62, 2^62). */
static inline int64_t clamp_d(int64_t x)
{
    if (d_out(x)) {
        /* -2^62 if x < 0, else 2^62 - 1: the word 2^62 - 1 less (2^63 - 1) on the sign */
        return fx_s64((uint64_t)(D_LIM - 1) - ((uint64_t)INT64_MAX & (0u - ((uint64_t)x >> 63))));
    }
    return x;
}

/* round(k a / 2^20) for k < 2^31 (a drag word, >= 0 as int32) and a below
 * afsmc_config_t.drag_free_av_um_s (the caller's contract: then k a + 2^19 < 2^51 and the
 * result is below 2^31, no clamp; a = |z'| <= 2^31 in any case, fx_umul31_add16's bound). */
static inline uint32_t coef_q16_free(uint32_t k, uint32_t a)
{
    return (uint32_t)(fx_umul31_add16(a, k, 8u) >> 20); /* + 8 2^16 = 2^19, the half */
}

typedef char afsmc_sat_count_is_8_[(AFSMC_SAT_COUNT == 8) ? 1 : -1];

/* AFSMC_HOT (a build option, off by default): gcc's hot attribute on the step, measured by
 * `make bench-mcu MCU_OPT="-O2 -DAFSMC_HOT"` (firmware/RANGES.md, cost). */
#if defined(AFSMC_HOT) && defined(__GNUC__)
__attribute__((hot))
#endif
void afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *st, const afsmc_input_t *in,
                afsmc_output_t *out)
{
    uint32_t *ev = st->sat_events;
    int32_t v, zdd, zt, ztd, s, e, idx, w, rlo, rhi, dhat, sat, u;
    uint32_t av, kq, k_uN;
    int64_t acc, d_lo, d_hi, dq30h, f16, u30p, u30h, *dp;
    uint64_t k, kb;

    st->steps += 1u;

    /* The order below keeps few values live at once (fewer register spills on Cortex-M). */
    /* z~ (um), z~' (um/s), saturated to int32 */
    zt = sub_sat32(in->depth_um, in->z_d_um, &ev[AFSMC_SAT_ZTILDE]);
    ztd = sub_sat32(in->velocity_um_s, in->z_d_dot_um_s, &ev[AFSMC_SAT_ZTILDE_DOT]);

    /* s = z~' + lambda z~: exact in um/s Q24 (|.| < 2^63), split as s (um/s Q8, the floor,
     * clamped to int32) and e (the dropped fraction, um/s Q24 in [0, 2^16), 0 when clamped):
     * s + e / 2^16 is exact, and sign(s + e / 2^16) = sign(s). The partition, sat, the
     * adaptation and the Q4 output use both. */
    acc = fx_smul_p(zt, cfg->lambda_q24) + fx_smul_pow2(ztd, cfg->one_q24, 24u); /* one_q24 = 2^24 */
    {
        uint32_t hi = (uint32_t)fx_hi32(acc);
        if (AFSMC_RARE(((hi ^ (hi << 1)) >> 16) != 0u)) { /* s outside int32 (bits 15..31 of hi not all equal): INT32_MIN if acc < 0, else INT32_MAX */
            count_event(&ev[AFSMC_SAT_S]);
            s = fx_s32((hi >> 31) + 0x7fffffffu);
            e = 0;
            /* round(s / 16), ties up: 2^27 for INT32_MAX (2^27 - 1/16 rounds up), -2^27 for
             * INT32_MIN (exact) */
            out->s_q4 = fx_s32(0x8000000u - ((hi >> 31) << 28));
            /* sat(s / phi) = sign(s): |s| >= 2^31 - 1 > phi (phi_q8 <= 2^31 - 16), e = 0, and
             * the ratio of phi itself is exactly 2^30 */
            sat = fx_s32(0x40000000u - ((hi >> 31) << 31));
        } else {
            s = fx_shr_lo32(acc, 16u);
            e = (int32_t)(fx_lo32(acc) & 0xffffu);
            /* s in um/s Q4: round((s + e / 2^16) / 16), ties up: floor((acc + 2^19) / 2^20),
             * which fits int32 (|acc| < 2^47), as floor(acc / 2^20) plus bit 19 of acc (no
             * 64-bit add) */
            out->s_q4 = fx_shr_lo32(acc, 20u) + (int32_t)((fx_lo32(acc) >> 19) & 1u);
            /* sat(s / phi) in Q30 without a division: sign(s) min(|s|, phi) / phi. |s + e /
             * 2^16| is split the same way (as, ea: floor and fraction; for s < 0, as = -s -
             * (e != 0), ea = -e mod 2^16), both in the ratio as in the partition, the
             * magnitude capped at 2^30 */
            {
                uint32_t neg = 0u - ((uint32_t)s >> 31);                           /* s < 0 */
                uint32_t as = ((uint32_t)s ^ neg) + (neg & (uint32_t)(e == 0));
                uint32_t ea = (((uint32_t)e ^ neg) - neg) & 0xffffu;
                int32_t sf = (int32_t)ratio_q30(as < cfg->phi_q8 ? as : cfg->phi_q8, ea << 15, &cfg->phi);
                sf = sf > AFSMC_ONE_Q30 ? AFSMC_ONE_Q30 : sf;
                sat = fx_s32(((uint32_t)sf ^ neg) - neg);
            }
        }
    }

    /* Psi and d^ = D^ . Psi = (1 - w) D_i + w D_{i+1}, from D^ rounded to int32 uN */
    partition(cfg, s, e, &idx, &w);
    dp = &st->d_hat_q32[idx];
    d_lo = dp[0];
    d_hi = dp[1];
    rlo = fx_hi32(d_lo) + (int32_t)(fx_lo32(d_lo) >> 31); /* round(D / 2^32), |.| <= 2^30 */
    rhi = fx_hi32(d_hi) + (int32_t)(fx_lo32(d_hi) >> 31);
    /* d^ in uN Q30 plus the rounding half 2^29 (|.| <= 2^60 + 2^29): d^ in uN is its floor,
     * and u below takes the half from it */
    dq30h = fx_lerp_q30_add16(rlo, rhi, w, HALF_Q30_ADD16);
    dhat = fx_shr_lo32(dq30h, 30u);                                /* uN */
    out->d_hat_uN = dhat;
    out->psi_index = idx;

    /* D^ <- D^ - gamma dt (s + e) Psi (Eq. 10, force form) in uN Q32: gdt Q24 * s Q8, plus
     * gdt e / 2^16 for the residual. s is split as s w + (s - s w), and e alike, so the two
     * increments sum to gamma dt (s + e) exactly. (u below uses the D^ of before the update,
     * as the float reference does.) Both elements clamped to [-2^62, 2^62): one event. */
    if (cfg->gdt_q24 != 0) {
        const int32_t g = cfg->gdt_q24;
        int32_t sw = fx_shr_lo32(fx_smul_p_add16(s, w, HALF_Q30_ADD16), 30u);
        int32_t ce = (int32_t)(fx_umul((uint32_t)g, (uint32_t)e) >> 16); /* [0, 2^31) */
        int32_t cw = fx_shr_lo32(fx_smul_nn_add16(ce, w, HALF_Q30_ADD16), 30u); /* ce, w >= 0 */
        int64_t n_lo = d_lo - (fx_smul_p(s - sw, g) + (ce - cw));
        int64_t n_hi = d_hi - (fx_smul_p(sw, g) + cw);
        if (AFSMC_RARE(d_out(n_lo) | d_out(n_hi))) { /* rare */
            count_event(&ev[AFSMC_SAT_DHAT_ADAPT]);
            n_lo = clamp_d(n_lo);
            n_hi = clamp_d(n_hi);
        }
        dp[0] = n_lo;
        dp[1] = n_hi;
    }
    out->psi_w_q30 = w; /* stored here, not with d^: w then lives in a register across the
                         * adaptation, where ARMv6-M needs it (M0+ -6.4 a step, M4/M3 +6) */

    v = in->velocity_um_s;
    zdd = in->z_d_ddot_um_s2;
    av = fx_abs_u32(v);
    /* K (Eq. 18) in uN Q16, every term >= 0 (the sum stays below 2^64): m^ mu eta + delta
     * (+ 1/2 uN for the rounding below), m^ (mu - 1) |a_r| (here, while z_d'' and z~' are at
     * hand), varsigma z'^2 (kb, after the drag terms); |d^| (a whole number of uN) comes
     * later, so the rounding to uN is taken there: kq = floor(k / 2^16), capped at 2^31 (K
     * clamps from there whatever |d^|). (Computed whatever the parameters: mu = 1 or
     * varsigma = 0 give 0, and every step takes the same path.) */
    {
        int64_t m1a = fx_smul_p(zdd, cfg->m_mu1_q16) + fx_smul(ztd, cfg->neg_m_mu1_lambda_q16);
        k = (uint64_t)cfg->k0r_f16;
        if (m1a < 0) { /* k + |m1a| */
            k -= (uint64_t)m1a;
        } else {
            k += (uint64_t)m1a;
        }
    }
    /* m^ a_r = m^ z_d'' - m^ lambda z~' (uN Q16, |.| < 2^63), clamped to +-2^47 */
    f16 = fx_smul_p(zdd, cfg->mass_hat_q16) + fx_smul(ztd, cfg->neg_m_lambda_q16);
    if (AFSMC_RARE(f16_out(f16))) {
        count_event(&ev[AFSMC_SAT_AR]);
        /* -2^47 if f16 < 0, else 2^47 - 1: the word 2^47 - 1 less (2^48 - 1) on the sign */
        f16 = fx_s64((uint64_t)(F16_LIM - 1) - ((uint64_t)0xffffffffffffu & (0u - ((uint64_t)f16 >> 63))));
    }
    /* + c^ z'|z'| (uN Q16): c^ |z'| in uN s/um Q16 times z', clamped to +-2^47; and varsigma
     * z'^2 (uN Q16, for K), likewise. Below drag_free_av_um_s (afsmc_configure: the smallest
     * |z'| at which any of the four clamps acts) none can act and the step skips them. */
    if (!AFSMC_RARE(av >= cfg->drag_free_av_um_s)) {
        f16 += fx_smul_p(v, fx_s32(coef_q16_free(cfg->drag_hat_q36, av)));
        kb = fx_umul31_add16(av, coef_q16_free(cfg->drag_bound_q36, av), 0u); /* |z'| <= 2^31, coef < 2^31 */
    } else { /* rare: at or above one of the clamps' bounds (afsmc_configure) */
        uint32_t th = av >= (v < 0 ? cfg->drag_hat_neg_av_um_s : cfg->drag_hat_pos_av_um_s);
        uint32_t tb = av >= cfg->drag_bound_av_um_s;
        if (th != 0u) { /* c^ z'|z'| clamped: -2^47 below, 2^47 - 1 above */
            f16 += v < 0 ? -F16_LIM : F16_LIM - 1;
        } else {
            f16 += fx_smul_p(v, fx_s32(coef_q16_free(cfg->drag_hat_q36, av)));
        }
        kb = tb != 0u ? (uint64_t)F16_LIM - 1u : fx_umul31_add16(av, coef_q16_free(cfg->drag_bound_q36, av), 0u);
        /* th | tb: for z' >= 0 always (|z'| >= drag_free_av_um_s, the smaller bound), for
         * z' < 0 from drag_free_neg_av_um_s on */
        if (v >= 0 || av >= cfg->drag_free_neg_av_um_s) {
            count_event(&ev[AFSMC_SAT_DRAG]);
        }
    }
    /* u's force terms and d^ (with its half) summed here, uN Q30 (|.| < 2^62 + 2^60 + 2^29):
     * one 64-bit value lives across K instead of two (f16 and dq30h) */
    u30p = fx_s64(((uint64_t)f16 << 14) + (uint64_t)dq30h);

    k += kb;
    kq = (k >> 47) != 0u ? 0x80000000u : (uint32_t)(k >> 16);

    /* K = kq + |d^| in uN (< 2^32: no wrap), clamped to INT32_MAX: the sum, or all ones with
     * the sign bit flipped (a mask select, so that gcc does not learn the sign bit is clear:
     * it would then widen K sat as unsigned x signed, a 64x64 multiply) */
    {
        uint32_t kr = kq + fx_abs_u32(dhat);
        uint32_t m = 0u - (kr >> 31);
        if (AFSMC_RARE(m != 0u)) {
            count_event(&ev[AFSMC_SAT_K]);
        }
        k_uN = (kr | m) ^ (m & 0x80000000u);
    }

    /* u (Eq. 17) = c^ z'|z'| + m^ a_r + d^ - K sat in uN Q30, clamped to the thrust limit:
     * (drag + m^ a_r) 2^14 < 2^62, d^ + 1/2 <= 2^60 + 2^29 (their sum u30p), K sat < 2^61:
     * the sum fits int64. Rounded once: u30h carries the half (from dq30h), so round(u) =
     * floor(u30h / 2^30) and the limits are on u30h (afsmc_configure). */
    u30h = u30p + fx_smul_p(-sat, fx_s32(k_uN)); /* -sat: |.| <= 2^30 */
    if (AFSMC_RARE(u30h >= cfg->thrust_hi_f30)) {        /* round(u) > limit */
        count_event(&ev[AFSMC_SAT_THRUST]);
        u = cfg->thrust_limit_uN;
    } else if (AFSMC_RARE(u30h < cfg->thrust_lo_f30)) {  /* round(u) < -limit */
        count_event(&ev[AFSMC_SAT_THRUST]);
        u = -cfg->thrust_limit_uN;
    } else {
        u = fx_shr_lo32(u30h, 30u);
    }

    out->thrust_uN = u;
    out->k_uN = (int32_t)k_uN;
    out->sat_q30 = sat;
}

uint32_t afsmc_sizeof_params(void) { return (uint32_t)sizeof(afsmc_params_t); }
uint32_t afsmc_sizeof_config(void) { return (uint32_t)sizeof(afsmc_config_t); }
uint32_t afsmc_sizeof_state(void) { return (uint32_t)sizeof(afsmc_state_t); }
uint32_t afsmc_sizeof_input(void) { return (uint32_t)sizeof(afsmc_input_t); }
uint32_t afsmc_sizeof_output(void) { return (uint32_t)sizeof(afsmc_output_t); }
