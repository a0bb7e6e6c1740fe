/*
 * fixed.h - fixed-point arithmetic for the AFSMC core and the board's sensor, estimator and
 * thrust modules. Freestanding C99, one C path for every target (no intrinsics). No function
 * has signed overflow or shifts a negative value: signed values are handled through their
 * unsigned magnitude.
 *
 * Rounding rule of the out-of-line functions: round to nearest, ties AWAY FROM ZERO
 * (symmetric in sign), never truncation, so none biases an accumulator by more than the rare
 * exact tie. The control step (afsmc.c) uses the word views at the very end (fx_s32, fx_s64,
 * fx_hi32, fx_lo32, fx_shr_lo32) and fx_abs_u32: plain 32-bit words and 32x32->64 products,
 * with its roundings written out where they happen.
 *
 * Saturating functions clamp to the range of their result type; if `sat` is not NULL they
 * set *sat to true when they clamped (they never clear it), so the caller can count events.
 */
#ifndef AFSMC_FIXED_H
#define AFSMC_FIXED_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* a + b, saturated to [INT64_MIN, INT64_MAX]. Exact otherwise. */
int64_t fx_add_sat_s64(int64_t a, int64_t b, bool *sat);
/* x clamped to [INT32_MIN, INT32_MAX]. */
int32_t fx_sat_s64_to_s32(int64_t x, bool *sat);
/* x clamped to [lo, hi] (requires lo <= hi). */
int64_t fx_clamp_s64(int64_t x, int64_t lo, int64_t hi, bool *sat);

/* round(x / 2^n), ties away from zero, for n in 0..63 (n >= 64 is treated as 63).
 * Never overflows: |result| <= 2^(63-n) and the result for INT64_MIN, n = 0 is INT64_MIN.
 * Error <= 1/2 LSB of the result. */
int64_t fx_rshift_round_s64(int64_t x, unsigned n);
/* round(x / 2^n) for unsigned x, ties up (the same as away from zero), n in 0..63. */
uint64_t fx_rshift_round_u64(uint64_t x, unsigned n);

/* Full-precision product a * b (exact: |a*b| <= 2^62). */
int64_t fx_mul_s32(int32_t a, int32_t b);

/* round(x * y / 2^n), ties up, for any x, y and n in 0..63, from the exact 96-bit product;
 * saturated to UINT64_MAX. Error <= 1/2 LSB when it does not saturate. */
uint64_t fx_mul_u64_u32_rshift(uint64_t x, uint32_t y, unsigned n, bool *sat);
/* round(x * y / 2^n), ties away from zero, for any x, y and n in 0..63, from the exact 96-bit
 * product; saturated to [INT64_MIN, INT64_MAX]. Error <= 1/2 LSB when it does not saturate. */
int64_t fx_mul_s64_s32_rshift(int64_t x, int32_t y, unsigned n, bool *sat);

/* |x| as an unsigned 32-bit value (|INT32_MIN| = 2^31 exactly). */
static inline uint32_t fx_abs_u32(int32_t x)
{
    return x < 0 ? 0u - (uint32_t)x : (uint32_t)x;
}

/* floor(n / d + 1/2) (ties up) for d > 0, by shift-and-subtract (no division instruction or
 * runtime helper). d == 0 returns UINT64_MAX. For configure-time use: 64 iterations. */
uint64_t fx_udiv_round_u64(uint64_t n, uint64_t d);

/* ---------------------------------------------------------------------------------------
 * Inline primitives: an exact floor shift of an int64 (computed on the value offset by 2^63
 * in unsigned arithmetic, so no signed right shift of a negative value and no signed
 * overflow is ever evaluated), and the word views the control step uses. Each states its
 * contract.
 * --------------------------------------------------------------------------------------- */
#define FX_BIAS64 ((uint64_t)1 << 63)

/* floor(x / 2^n), exact, for any x and n in 1..63. */
static inline int64_t fx_floor_shr_s64(int64_t x, unsigned n)
{
    return (int64_t)(((uint64_t)x ^ FX_BIAS64) >> n) - (int64_t)(FX_BIAS64 >> n);
}

/* A uint32 as the int32 with the same two's-complement bits, without an implementation-
 * defined conversion (compiles to no instruction). */
static inline int32_t fx_s32(uint32_t u)
{
    return u <= (uint32_t)INT32_MAX ? (int32_t)u : -(int32_t)(~u) - 1;
}

/* A uint64 as the int64 with the same two's-complement bits (no instruction). */
static inline int64_t fx_s64(uint64_t u)
{
    return u <= (uint64_t)INT64_MAX ? (int64_t)u : -(int64_t)(~u) - 1;
}

/* floor(x / 2^32): the high word of x, exact for any x. */
static inline int32_t fx_hi32(int64_t x)
{
    return fx_s32((uint32_t)((uint64_t)x >> 32));
}

/* The low word of x (x mod 2^32). */
static inline uint32_t fx_lo32(int64_t x)
{
    return (uint32_t)(uint64_t)x;
}

/* floor(x / 2^n) for n in 0..32 when that fits int32 (the caller's contract; otherwise the
 * low 32 bits of it). A logical shift of the two's-complement bits, so no negative value is
 * shifted: for n <= 32 the low 32 bits of the logical and arithmetic shifts agree. */
static inline int32_t fx_shr_lo32(int64_t x, unsigned n)
{
    return fx_s32((uint32_t)((uint64_t)x >> n));
}

/* ---------------------------------------------------------------------------------------
 * Exact 32x32->64 products. ARMv6-M (Cortex-M0/M0+) has no long multiply: gcc turns a
 * (int64_t) product into a call to __aeabi_lmul, a full 64x64 product. There (FX_MUL16 = 1,
 * chosen from the target unless defined by the build) the product is formed in portable C
 * from four 16x16->32 products and 64-bit adds; elsewhere it is the plain C product (one
 * UMULL/SMULL on ARMv7-M). Both are the exact mathematical product, so every target gives
 * the same bits (firmware/tests/test_fx_mul.c checks the 16x16 form against the plain
 * product on every edge pair and on random pairs, in both builds).
 * --------------------------------------------------------------------------------------- */
#ifndef FX_MUL16
#if defined(__ARM_ARCH_6M__) || defined(__ARM_ARCH_8M_BASE__)
#define FX_MUL16 1
#else
#define FX_MUL16 0
#endif
#endif

#if FX_MUL16
/* a * b + c 2^16 - d 2^32 (mod 2^64) for c in [0, 2^16] (the caller's contract): (ah bh - d)
 * 2^32 + (ah bl + c + al bh) 2^16 + al bl; each 16x16 product is below 2^32, ah bl + c <=
 * (2^16 - 1)^2 + 2^16 < 2^32 too (so a rounding constant costs one 32-bit add, not a 64-bit
 * one), the two middle terms are added as 64-bit values (no carry lost), and d (a sign
 * correction) is taken off the high partial product before the words are paired. */
static inline uint64_t fx_mul16_(uint32_t a, uint32_t b, uint32_t c, uint32_t d)
{
    uint32_t al = a & 0xffffu, ah = a >> 16, bl = b & 0xffffu, bh = b >> 16;
    uint64_t r = ((uint64_t)(ah * bh - d) << 32) | (uint64_t)(al * bl);
    r += (uint64_t)(ah * bl + c) << 16;
    r += (uint64_t)(al * bh) << 16;
    return r;
}
/* a * b + c 2^16 for a <= 2^31, b < 2^31 and c in [0, 2^16] (the caller's contract), exact:
 * then ah <= 2^15 and bh < 2^15, so ah bl <= 2^31 - 2^15, al bh <= 2^31 - 2^16 - 2^15 + 1 and
 * the middle sum with c is at most 2^32 - 2^16 + 1: formed in 32 bits and added once. */
static inline uint64_t fx_umul31_add16(uint32_t a, uint32_t b, uint32_t c)
{
    uint32_t al = a & 0xffffu, ah = a >> 16, bl = b & 0xffffu, bh = b >> 16;
    uint64_t r = ((uint64_t)(ah * bh) << 32) | (uint64_t)(al * bl);
    return r + ((uint64_t)(ah * bl + al * bh + c) << 16);
}
/* a * b, exact (< 2^64). */
static inline uint64_t fx_umul(uint32_t a, uint32_t b)
{
    return fx_mul16_(a, b, 0u, 0u);
}
/* a * b + c 2^16 for b >= 0 and c in [0, 2^16] (the caller's contract), exact: the unsigned
 * product of a's two's-complement bits, less b 2^32 when a < 0 (mod 2^64). */
static inline int64_t fx_smul_p_add16(int32_t a, int32_t b, uint32_t c)
{
    uint32_t m = 0u - ((uint32_t)a >> 31);
    return fx_s64(fx_mul16_((uint32_t)a, (uint32_t)b, c, (uint32_t)b & m));
}
/* a * b for b >= 0 (the caller's contract), exact. */
static inline int64_t fx_smul_p(int32_t a, int32_t b)
{
    return fx_smul_p_add16(a, b, 0u);
}
/* a * b + c 2^16 for a, b >= 0 and c in [0, 2^16] (the caller's contract), exact: the unsigned
 * product, no sign correction. */
static inline int64_t fx_smul_nn_add16(int32_t a, int32_t b, uint32_t c)
{
    return fx_s64(fx_umul31_add16((uint32_t)a, (uint32_t)b, c)); /* a, b < 2^31 */
}
/* a * b, exact (|.| <= 2^62): the unsigned product, less b 2^32 when a < 0 and a 2^32 when
 * b < 0 (mod 2^64). */
static inline int64_t fx_smul(int32_t a, int32_t b)
{
    uint32_t ma = 0u - ((uint32_t)a >> 31), mb = 0u - ((uint32_t)b >> 31);
    return fx_s64(fx_mul16_((uint32_t)a, (uint32_t)b, 0u, ((uint32_t)b & ma) + ((uint32_t)a & mb)));
}
/* x 2^n for n in 0..32 when the result fits int64 (the caller's contract): a shift of the
 * two's-complement bits (no multiply on ARMv6-M). */
static inline int64_t fx_smul_pow2(int32_t x, int32_t pow2, unsigned n)
{
    (void)pow2;
    return fx_s64((uint64_t)(int64_t)x << n);
}
/* x 2^n for n in 0..32, exact. */
static inline uint64_t fx_umul_pow2(uint32_t x, uint32_t pow2, unsigned n)
{
    (void)pow2;
    return (uint64_t)x << n;
}
/* lo (2^30 - w) + hi w + c 2^16, exact, for |lo|, |hi| <= 2^30, w in [0, 2^30] and c in
 * [0, 2^16] (the caller's contract; |result| <= 2^60 + 2^32), as lo 2^30 + (hi - lo) w + c 2^16
 * with one product: hi - lo lies in [-2^31, 2^31], so its word mod 2^32 times w (plus c 2^16,
 * fx_mul16_), less w 2^32 when hi < lo, is (hi - lo) w + c 2^16. */
static inline int64_t fx_lerp_q30_add16(int32_t lo, int32_t hi, int32_t w, uint32_t c)
{
    uint32_t m = 0u - (uint32_t)(hi < lo);
    uint64_t r = fx_mul16_((uint32_t)hi - (uint32_t)lo, (uint32_t)w, c, (uint32_t)w & m);
    return fx_s64(((uint64_t)(int64_t)lo << 30) + r);
}
#else
static inline uint64_t fx_umul(uint32_t a, uint32_t b) { return (uint64_t)a * b; }
static inline uint64_t fx_umul31_add16(uint32_t a, uint32_t b, uint32_t c)
{
    return (uint64_t)a * b + ((uint64_t)c << 16);
}
static inline int64_t fx_smul_p(int32_t a, int32_t b) { return (int64_t)a * b; }
static inline int64_t fx_smul_p_add16(int32_t a, int32_t b, uint32_t c)
{
    return (int64_t)a * b + (int64_t)((uint64_t)c << 16);
}
static inline int64_t fx_smul_nn_add16(int32_t a, int32_t b, uint32_t c)
{
    return (int64_t)a * b + (int64_t)((uint64_t)c << 16);
}
static inline int64_t fx_smul(int32_t a, int32_t b) { return (int64_t)a * b; }
/* x 2^n, with pow2 = 2^n held in a variable (a config word): one multiply(-accumulate)
 * on ARMv7-M, where gcc would otherwise emit a 64-bit shift-and-add sequence. */
static inline int64_t fx_smul_pow2(int32_t x, int32_t pow2, unsigned n)
{
    (void)n;
    return (int64_t)x * pow2;
}
static inline uint64_t fx_umul_pow2(uint32_t x, uint32_t pow2, unsigned n)
{
    (void)n;
    return (uint64_t)x * pow2;
}
/* lo (2^30 - w) + hi w + c 2^16, exact (two multiply-accumulates on ARMv7-M). */
static inline int64_t fx_lerp_q30_add16(int32_t lo, int32_t hi, int32_t w, uint32_t c)
{
    return (int64_t)lo * (((int32_t)1 << 30) - w) + (int64_t)hi * w + (int64_t)((uint64_t)c << 16);
}
#endif

/* ---------------------------------------------------------------------------------------
 * The inline forms of the out-of-line functions above (fx_*_i: the same contract and the same
 * result; fixed.c's functions are these). A caller with constant shift counts (the sensor
 * modules' steps) takes them so that the compiler folds the counts' branches away.
 * --------------------------------------------------------------------------------------- */
#include <limits.h>
#include <stddef.h>

static inline void fx_flag_(bool *sat)
{
    if (sat != NULL) {
        *sat = true;
    }
}

/* |x| of an int64 as uint64 (|INT64_MIN| = 2^63). */
static inline uint64_t fx_mag_u64_(int64_t x)
{
    uint64_t ux = (uint64_t)x;
    return x < 0 ? (uint64_t)0 - ux : ux;
}

/* sign * m for m <= 2^63 (m == 2^63 only with neg). */
static inline int64_t fx_from_mag_(uint64_t m, bool neg)
{
    if (neg) {
        if (m == ((uint64_t)1 << 63)) {
            return INT64_MIN;
        }
        return -(int64_t)m;
    }
    return (int64_t)m;
}

/* The sum of the two's-complement words (mod 2^64) is a + b unless a and b have the same
 * sign and the sum's sign differs: then a + b is beyond the bound on a's side. */
static inline int64_t fx_add_sat_s64_i(int64_t a, int64_t b, bool *sat)
{
    uint64_t ua = (uint64_t)a, ub = (uint64_t)b, r = ua + ub;
    if ((((ua ^ r) & (ub ^ r)) >> 63) != 0u) {
        fx_flag_(sat);
        return (ua >> 63) != 0u ? INT64_MIN : INT64_MAX;
    }
    return fx_s64(r);
}

static inline int32_t fx_sat_s64_to_s32_i(int64_t x, bool *sat)
{
    if (x > (int64_t)INT32_MAX) {
        fx_flag_(sat);
        return INT32_MAX;
    }
    if (x < (int64_t)INT32_MIN) {
        fx_flag_(sat);
        return INT32_MIN;
    }
    return (int32_t)x;
}

static inline int64_t fx_clamp_s64_i(int64_t x, int64_t lo, int64_t hi, bool *sat)
{
    if (x > hi) {
        fx_flag_(sat);
        return hi;
    }
    if (x < lo) {
        fx_flag_(sat);
        return lo;
    }
    return x;
}

static inline uint64_t fx_rshift_round_u64_i(uint64_t x, unsigned n)
{
    if (n == 0u) {
        return x;
    }
    if (n > 63u) {
        n = 63u;
    }
    /* floor(x / 2^n) + the bit just below the cut: never overflows. */
    return (x >> n) + ((x >> (n - 1u)) & 1u);
}

static inline int64_t fx_rshift_round_s64_i(int64_t x, unsigned n)
{
    if (n == 0u) {
        return x;
    }
    return fx_from_mag_(fx_rshift_round_u64_i(fx_mag_u64_(x), n), x < 0);
}


static inline uint64_t fx_mul_u64_u32_rshift_i(uint64_t x, uint32_t y, unsigned n, bool *sat)
{
    /* x * y = mid * 2^32 + lo, mid < 2^64 (a <= (2^32-1)^2, (b >> 32) < 2^32 - 1) */
    uint64_t a = fx_umul((uint32_t)(x >> 32), y);
    uint64_t b = fx_umul((uint32_t)x, y);
    uint64_t mid = a + (b >> 32);
    uint64_t lo = b & 0xffffffffu;
    uint64_t q;
    uint64_t rb;
    if (n > 63u) {
        n = 63u;
    }
    if (n >= 32u) {
        unsigned k = n - 32u;
        q = mid >> k;
        rb = k > 0u ? (mid >> (k - 1u)) & 1u : (lo >> 31) & 1u;
    } else {
        if (n > 0u && (mid >> (32u + n - 1u) >> 1) != 0u) {
            fx_flag_(sat);
            return UINT64_MAX;
        }
        if (n == 0u) {
            if ((mid >> 32) != 0u) {
                fx_flag_(sat);
                return UINT64_MAX;
            }
            return (mid << 32) | lo;
        }
        q = (mid << (32u - n)) | (lo >> n);
        rb = (lo >> (n - 1u)) & 1u;
    }
    if (rb != 0u) {
        if (q == UINT64_MAX) {
            fx_flag_(sat);
            return UINT64_MAX;
        }
        q += 1u;
    }
    return q;
}

static inline int64_t fx_mul_s64_s32_rshift_i(int64_t x, int32_t y, unsigned n, bool *sat)
{
    bool neg = (x < 0) != (y < 0);
    bool s2 = false;
    uint64_t m = fx_mul_u64_u32_rshift_i(fx_mag_u64_(x), fx_abs_u32(y), n, &s2);
    uint64_t lim = neg ? ((uint64_t)1 << 63) : (uint64_t)INT64_MAX;
    if (s2 || m > lim) {
        fx_flag_(sat);
        return neg ? INT64_MIN : INT64_MAX;
    }
    return fx_from_mag_(m, neg && m != 0u);
}

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_FIXED_H */
