/* See f32_fixed.h. Everything is done on magnitudes in uint64_t, so no signed shift and no
 * signed overflow happens (UBSan-clean). Divisions are 64-bit integer divisions (a libgcc
 * integer helper on Cortex-M0+, an instruction sequence elsewhere); they run only when a
 * parameter or a telemetry value is converted, never in the control step. */
#include "f32_fixed.h"

#include <stdint.h>

#define F32_SIGN 0x80000000u
#define F32_EXP_MASK 0xffu
#define F32_FRAC_MASK 0x7fffffu
#define F32_HIDDEN 0x800000u
#define SAT_MAG 0x100000000ull /* any magnitude >= 2^32 saturates */

static uint32_t bit_length64(uint64_t v)
{
    uint32_t n = 0u;
    while (v != 0u) {
        v >>= 1u;
        n++;
    }
    return n;
}

static int scale_ok(const afsmc_fx_scale_t *s)
{
    return s != 0 && s->num >= 1u && s->num <= AFSMC_F32_SCALE_MAX && s->den >= 1u &&
           s->den <= AFSMC_F32_SCALE_MAX && s->exp2 >= AFSMC_F32_EXP2_MIN &&
           s->exp2 <= AFSMC_F32_EXP2_MAX;
}

int afsmc_f32_is_finite(uint32_t bits)
{
    return ((bits >> 23u) & F32_EXP_MASK) != F32_EXP_MASK;
}

/* round(p * 2^shift / den), ties away from zero, for p < 2^54, den <= 10^9; any result
 * >= 2^32 is reported as SAT_MAG. */
static uint64_t scaled_round(uint64_t p, int32_t shift, uint64_t den)
{
    uint64_t q = p / den;
    uint64_t r = p % den;
    if (shift >= 0) {
        int32_t i;
        for (i = 0; i < shift; i++) { /* long division, one bit at a time */
            q <<= 1u;
            r <<= 1u;
            if (r >= den) {
                r -= den;
                q++;
            }
            if (q >= SAT_MAG) {
                return SAT_MAG;
            }
        }
        if (2u * r >= den) {
            q++; /* fraction r/den >= 1/2 */
        }
        return q;
    } else {
        /* value = (q + r/den) / 2^rs; since 2^(rs-1) is an integer and r/den < 1, the
         * fraction is >= 1/2 exactly when the dropped bits of q are >= 2^(rs-1). */
        const uint32_t rs = (uint32_t)(-shift);
        uint64_t mag;
        if (rs > 60u) {
            return 0u; /* q < 2^54: value < 2^-6 */
        }
        mag = q >> rs;
        if ((q & (((uint64_t)1u << rs) - 1u)) >= ((uint64_t)1u << (rs - 1u))) {
            mag++;
        }
        return mag;
    }
}

afsmc_f32_status_t afsmc_f32_to_i32(uint32_t bits, const afsmc_fx_scale_t *scale, int32_t *out)
{
    const int negative = (bits & F32_SIGN) != 0u;
    const uint32_t biased = (bits >> 23u) & F32_EXP_MASK;
    const uint32_t frac = bits & F32_FRAC_MASK;
    /* magnitude limit: 2^31 - 1 for positive, 2^31 for negative results */
    const uint64_t limit = negative ? 0x80000000u : 0x7fffffffu;
    uint64_t mant;
    int32_t e2;
    uint64_t mag;

    if (!scale_ok(scale)) {
        return AFSMC_F32_BAD_SCALE;
    }
    if (biased == F32_EXP_MASK) {
        return AFSMC_F32_NOT_FINITE;
    }
    if (biased == 0u) {
        mant = frac; /* zero or subnormal: frac * 2^-149 */
        e2 = -149;
    } else {
        mant = (uint64_t)(frac | F32_HIDDEN);
        e2 = (int32_t)biased - 150;
    }
    if (mant == 0u) {
        *out = 0;
        return AFSMC_F32_OK;
    }
    /* value * num / den * 2^exp2 = mant * num * 2^(e2 + exp2) / den, mant * num < 2^54 */
    mag = scaled_round(mant * (uint64_t)scale->num, e2 + scale->exp2, (uint64_t)scale->den);
    if (mag > limit) {
        *out = negative ? INT32_MIN : INT32_MAX;
        return AFSMC_F32_SATURATED;
    }
    if (negative) {
        *out = (mag == 0x80000000u) ? INT32_MIN : -(int32_t)mag;
    } else {
        *out = (int32_t)mag;
    }
    return AFSMC_F32_OK;
}

uint32_t afsmc_i32_to_f32(int32_t raw, const afsmc_fx_scale_t *scale)
{
    uint32_t sign;
    uint64_t n;
    uint32_t p;
    uint64_t q;
    uint64_t r;
    uint32_t sh;
    uint64_t mant;
    uint64_t rem;
    uint64_t half;
    int32_t e;

    if (raw == 0 || !scale_ok(scale)) {
        return 0u;
    }
    sign = raw < 0 ? F32_SIGN : 0u;
    /* value = n / (num * 2^exp2), n = |raw| * den < 2^61 */
    n = (raw < 0 ? (uint64_t)(-(int64_t)raw) : (uint64_t)raw) * (uint64_t)scale->den;
    {
        /* shift n left by p so that q = (n << p) / num >= 2^25, keeping n << p < 2^57 */
        const int32_t want = 26 + (int32_t)bit_length64(scale->num) - (int32_t)bit_length64(n);
        p = want > 0 ? (uint32_t)want : 0u;
    }
    q = (n << p) / scale->num;
    r = (n << p) % scale->num;
    /* value = (q + r/num) * 2^-(p + exp2); round q to 24 significant bits, r is sticky */
    sh = bit_length64(q) - 24u; /* >= 2 */
    mant = q >> sh;
    rem = q & (((uint64_t)1u << sh) - 1u);
    half = (uint64_t)1u << (sh - 1u);
    if (rem > half || (rem == half && (r != 0u || (mant & 1u) != 0u))) {
        mant++;
        if (mant == ((uint64_t)1u << 24u)) {
            mant >>= 1u;
            sh++;
        }
    }
    /* value = mant * 2^(sh - p - exp2), mant in [2^23, 2^24) */
    e = (int32_t)sh - (int32_t)p - scale->exp2 + 23 + 127;
    return sign | ((uint32_t)e << 23u) | ((uint32_t)mant & F32_FRAC_MASK);
}
