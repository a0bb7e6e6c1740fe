/*
 * fixed.h - fixed-point arithmetic for the AFSMC core. Freestanding C99, one C path for every
 * target (no intrinsics). No function has signed overflow or shifts a negative value: signed
 * values are handled through their unsigned magnitude.
 *
 * Rounding rule of the out-of-line functions: round to nearest, ties AWAY FROM ZERO
 * (symmetric in sign). The inline primitives at the end round to nearest with ties TOWARDS
 * +INFINITY; neither rule truncates, so neither biases an accumulator by more than the rare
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

/* a + b, saturated to [INT32_MIN, INT32_MAX]. Exact otherwise. */
int32_t fx_add_sat_s32(int32_t a, int32_t b, bool *sat);
/* a - b, saturated to [INT32_MIN, INT32_MAX]. Exact otherwise. */
int32_t fx_sub_sat_s32(int32_t a, int32_t b, bool *sat);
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
/* x * 2^n saturated to the int64 range, n in 0..63. Exact when it does not saturate. */
int64_t fx_lshift_sat_s64(int64_t x, unsigned n, bool *sat);

/* Full-precision product a * b (exact: |a*b| <= 2^62). */
int64_t fx_mul_s32(int32_t a, int32_t b);
/* round(a * b / 2^n), ties away from zero, saturated to int32; n in 0..63.
 * Error <= 1/2 LSB when it does not saturate. */
int32_t fx_mul_q_s32(int32_t a, int32_t b, unsigned n, bool *sat);

/* round(x * w / 2^30), ties away from zero, for w in [-2^30, 2^30] (a Q30 weight) and
 * |x| < 2^62. Exact to 1/2 LSB (the 96-bit product is formed from two 32x32 products).
 * Outside that contract x is clamped to +-(2^62 - 1) and w to +-2^30 first. */
int64_t fx_mul_s64_q30(int64_t x, int32_t w);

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
/* |x| for int64, saturated: |INT64_MIN| -> INT64_MAX. */
int64_t fx_abs_sat_s64(int64_t x, bool *sat);

/* floor(n / d + 1/2) (ties up) for d > 0, by shift-and-subtract (no division instruction or
 * runtime helper). d == 0 returns UINT64_MAX. For configure-time use: 64 iterations. */
uint64_t fx_udiv_round_u64(uint64_t n, uint64_t d);
/* Position of the highest set bit (0..63); x == 0 returns 0. */
unsigned fx_msb_u64(uint64_t x);

/* A normalised reciprocal: for d in 1..2^32-1 finds inv, shift with
 * inv = round(2^(30+shift) / d), 2^30 <= inv <= 2^31, shift in 1..32, so that for
 * 0 <= x <= d: round(x * inv / 2^shift) = x / d in Q30 with relative error <= 2^-30. */
void fx_reciprocal_q30(uint32_t d, uint32_t *inv, unsigned *shift);

/* ---------------------------------------------------------------------------------------
 * Fast inline 64-bit primitives (the step used them before it moved to 32-bit words; kept,
 * tested, for other callers). Branch-free; the rounding rule of these
 * is round to nearest, ties TOWARDS +INFINITY (floor(x + 1/2)), computed on the value
 * offset by 2^63 in unsigned arithmetic, so no signed right shift of a negative value and no
 * signed overflow is ever evaluated. Each states its overflow contract.
 * --------------------------------------------------------------------------------------- */
#define FX_BIAS64 ((uint64_t)1 << 63)

/* floor(x / 2^n), exact, for any x and n in 1..63. */
static inline int64_t fx_floor_shr_s64(int64_t x, unsigned n)
{
    return (int64_t)(((uint64_t)x ^ FX_BIAS64) >> n) - (int64_t)(FX_BIAS64 >> n);
}

/* round(x / 2^n), ties towards +inf, for n in 1..62 and |x| <= 2^62. Error <= 1/2 LSB. */
static inline int64_t fx_round_shr_s64(int64_t x, unsigned n)
{
    return (int64_t)((((uint64_t)x ^ FX_BIAS64) + ((uint64_t)1 << (n - 1u))) >> n) -
           (int64_t)(FX_BIAS64 >> n);
}

/* round(x / 2^n), ties up, unsigned, n in 1..63, x <= 2^63. */
static inline uint64_t fx_round_shr_u64(uint64_t x, unsigned n)
{
    return (x + ((uint64_t)1 << (n - 1u))) >> n;
}

/* round(x * y / 2^32), ties towards +inf, exact (from a signed and an unsigned 32x32->64
 * product: SMULL + UMULL), for |x| <= 2^62 and 0 <= y <= 2^31 - 1. */
static inline int64_t fx_mul_s64_u32_shr32(int64_t x, uint32_t y)
{
    int32_t hi = (int32_t)fx_floor_shr_s64(x, 32u);    /* [-2^30, 2^30] */
    uint32_t lo = (uint32_t)((uint64_t)x & 0xffffffffu);
    return (int64_t)hi * (int64_t)(int32_t)y + (int64_t)(((uint64_t)lo * y + 0x80000000u) >> 32);
}

/* round(x * w / 2^30), ties towards +inf, for a weight w in [0, 2^30] and |x| <= 2^60
 * (exact: x * w / 2^30 = (4 x) * w / 2^32; w = 2^30 gives x). */
static inline int64_t fx_mul_s64_w30(int64_t x, uint32_t w)
{
    return fx_mul_s64_u32_shr32(x * 4, w);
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

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_FIXED_H */
