/* fixed.c - see afsmc/fixed.h for the formats, rounding rule and overflow contracts.
 * Signed arithmetic is done on unsigned magnitudes where it could overflow; conversions from
 * unsigned back to signed are only made for values known to be in range. */
#include "afsmc/fixed.h"

#include <limits.h>
#include <stddef.h>

/* The out-of-line functions of fixed.h: each is its inline form (fx_*_i, in fixed.h), so a
 * caller may take either with the same result. */
int64_t fx_add_sat_s64(int64_t a, int64_t b, bool *sat) { return fx_add_sat_s64_i(a, b, sat); }
int32_t fx_sat_s64_to_s32(int64_t x, bool *sat) { return fx_sat_s64_to_s32_i(x, sat); }
int64_t fx_clamp_s64(int64_t x, int64_t lo, int64_t hi, bool *sat)
{
    return fx_clamp_s64_i(x, lo, hi, sat);
}
uint64_t fx_rshift_round_u64(uint64_t x, unsigned n) { return fx_rshift_round_u64_i(x, n); }
int64_t fx_rshift_round_s64(int64_t x, unsigned n) { return fx_rshift_round_s64_i(x, n); }
int64_t fx_mul_s32(int32_t a, int32_t b)
{
    return (int64_t)a * (int64_t)b; /* |a*b| <= 2^62: no overflow */
}
uint64_t fx_mul_u64_u32_rshift(uint64_t x, uint32_t y, unsigned n, bool *sat)
{
    return fx_mul_u64_u32_rshift_i(x, y, n, sat);
}
int64_t fx_mul_s64_s32_rshift(int64_t x, int32_t y, unsigned n, bool *sat)
{
    return fx_mul_s64_s32_rshift_i(x, y, n, sat);
}

uint64_t fx_udiv_round_u64(uint64_t n, uint64_t d)
{
    uint64_t q = 0u;
    uint64_t r = 0u;
    uint64_t half;
    int i;
    if (d == 0u) {
        return UINT64_MAX;
    }
    for (i = 63; i >= 0; --i) {
        /* r < d always; r*2 + bit may exceed 2^64 only if d > 2^63: handle via carry. */
        bool carry = (r >> 63) != 0u;
        r = (r << 1) | ((n >> (unsigned)i) & 1u);
        if (carry || r >= d) {
            r -= d;
            q |= (uint64_t)1 << (unsigned)i;
        }
    }
    /* round: add one when the remainder is at least d/2 (ties up). 2r >= d <=> r >= d - r. */
    half = d - r;
    if (r >= half && q != UINT64_MAX) {
        q += 1u;
    }
    return q;
}

