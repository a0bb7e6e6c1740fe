/* fixed.c - see afsmc/fixed.h for the formats, rounding rule and overflow contracts.
 * Signed arithmetic is done on unsigned magnitudes where it could overflow; conversions from
 * unsigned back to signed are only made for values known to be in range. */
#include "afsmc/fixed.h"

#include <limits.h>
#include <stddef.h>

#define AFSMC_FX_ONE_Q30_ ((int32_t)1 << 30)

static void flag(bool *sat)
{
    if (sat != NULL) {
        *sat = true;
    }
}

/* |x| of an int64 as uint64 (|INT64_MIN| = 2^63). */
static uint64_t mag_u64(int64_t x)
{
    uint64_t ux = (uint64_t)x;
    return x < 0 ? (uint64_t)0 - ux : ux;
}

/* sign * m for m <= 2^63 (m == 2^63 only with neg). */
static int64_t from_mag(uint64_t m, bool neg)
{
    if (neg) {
        if (m == ((uint64_t)1 << 63)) {
            return INT64_MIN;
        }
        return -(int64_t)m;
    }
    return (int64_t)m;
}

int64_t fx_add_sat_s64(int64_t a, int64_t b, bool *sat)
{
    if (b > 0 && a > INT64_MAX - b) {
        flag(sat);
        return INT64_MAX;
    }
    if (b < 0 && a < INT64_MIN - b) {
        flag(sat);
        return INT64_MIN;
    }
    return a + b;
}

int32_t fx_sat_s64_to_s32(int64_t x, bool *sat)
{
    if (x > (int64_t)INT32_MAX) {
        flag(sat);
        return INT32_MAX;
    }
    if (x < (int64_t)INT32_MIN) {
        flag(sat);
        return INT32_MIN;
    }
    return (int32_t)x;
}

int64_t fx_clamp_s64(int64_t x, int64_t lo, int64_t hi, bool *sat)
{
    if (x > hi) {
        flag(sat);
        return hi;
    }
    if (x < lo) {
        flag(sat);
        return lo;
    }
    return x;
}

uint64_t fx_rshift_round_u64(uint64_t x, unsigned n)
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

int64_t fx_rshift_round_s64(int64_t x, unsigned n)
{
    if (n == 0u) {
        return x;
    }
    return from_mag(fx_rshift_round_u64(mag_u64(x), n), x < 0);
}

int64_t fx_mul_s32(int32_t a, int32_t b)
{
    return (int64_t)a * (int64_t)b; /* |a*b| <= 2^62: no overflow */
}

uint64_t fx_mul_u64_u32_rshift(uint64_t x, uint32_t y, unsigned n, bool *sat)
{
    /* x * y = mid * 2^32 + lo, mid < 2^64 (a <= (2^32-1)^2, (b >> 32) < 2^32 - 1) */
    uint64_t a = (x >> 32) * (uint64_t)y;
    uint64_t b = (x & 0xffffffffu) * (uint64_t)y;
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
            flag(sat);
            return UINT64_MAX;
        }
        if (n == 0u) {
            if ((mid >> 32) != 0u) {
                flag(sat);
                return UINT64_MAX;
            }
            return (mid << 32) | lo;
        }
        q = (mid << (32u - n)) | (lo >> n);
        rb = (lo >> (n - 1u)) & 1u;
    }
    if (rb != 0u) {
        if (q == UINT64_MAX) {
            flag(sat);
            return UINT64_MAX;
        }
        q += 1u;
    }
    return q;
}

int64_t fx_mul_s64_s32_rshift(int64_t x, int32_t y, unsigned n, bool *sat)
{
    bool neg = (x < 0) != (y < 0);
    bool s2 = false;
    uint64_t m = fx_mul_u64_u32_rshift(mag_u64(x), fx_abs_u32(y), n, &s2);
    uint64_t lim = neg ? ((uint64_t)1 << 63) : (uint64_t)INT64_MAX;
    if (s2 || m > lim) {
        flag(sat);
        return neg ? INT64_MIN : INT64_MAX;
    }
    return from_mag(m, neg && m != 0u);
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

