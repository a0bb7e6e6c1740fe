/* test_fx_mul.c - the 32x32->64 products of afsmc/fixed.h in the form ARMv6-M uses
 * (FX_MUL16 = 1: four 16x16->32 products and 64-bit adds) against the exact product in 128
 * bits: every pair of an edge set (each 16-bit half at 0, 1, 0x7fff, 0x8000, 0xfffe, 0xffff
 * and a few others, so every carry out of the middle terms and every sign correction is
 * taken) and 2^22 random pairs, uniform and with biased halves; the add16 forms (a rounding
 * constant c 2^16 inside the product) likewise. The host's own product is the
 * other build (FX_MUL16 = 0) the golden vectors compare against, bit for bit, on every
 * target. */
#define FX_MUL16 1
#include "ctest.h"

#include "afsmc/fixed.h"

static const uint32_t halves[] = {0x0000u, 0x0001u, 0x0002u, 0x00ffu, 0x7ffeu, 0x7fffu,
                                  0x8000u, 0x8001u, 0xaaaau, 0x5555u, 0xfffeu, 0xffffu};
#define NH (sizeof halves / sizeof halves[0])

static int check_pair(uint32_t a, uint32_t b)
{
    int32_t sa = (int32_t)a, sb = (int32_t)b;
    u128 eu = (u128)a * b;
    i128 es = (i128)sa * sb;
    if (fx_umul(a, b) != (uint64_t)eu) {
        return 1;
    }
    if ((i128)fx_smul(sa, sb) != es) {
        return 2;
    }
    if (sb >= 0 && (i128)fx_smul_p(sa, sb) != es) {
        return 3;
    }
    /* the add16 forms at the ends of their constant's range [0, 2^16] and at the rounding
     * halves the step uses (2^13: 2^29; 8: 2^19) */
    {
        static const uint32_t cs[] = {0u, 1u, 8u, 1u << 13, 0xffffu, 1u << 16};
        unsigned i;
        for (i = 0; i < sizeof cs / sizeof cs[0]; i++) {
            if (sb >= 0 && (i128)fx_smul_p_add16(sa, sb, cs[i]) != es + ((i128)cs[i] << 16)) {
                return 5;
            }
            if (sa >= 0 && sb >= 0 && (i128)fx_smul_nn_add16(sa, sb, cs[i]) != es + ((i128)cs[i] << 16)) {
                return 6;
            }
            /* fx_umul31_add16: a <= 2^31, b < 2^31 */
            if (a <= 0x80000000u && b < 0x80000000u &&
                fx_umul31_add16(a, b, cs[i]) != (uint64_t)(eu + ((u128)cs[i] << 16))) {
                return 7;
            }
        }
    }
    return 0;
}

CASE(mul16_equals_the_exact_product_on_every_edge_pair)
{
    unsigned i, j, k, l;
    for (i = 0; i < NH; i++) {
        for (j = 0; j < NH; j++) {
            uint32_t a = (halves[i] << 16) | halves[j];
            for (k = 0; k < NH; k++) {
                for (l = 0; l < NH; l++) {
                    uint32_t b = (halves[k] << 16) | halves[l];
                    int r = check_pair(a, b);
                    CHECK(r == 0, "a = %#x, b = %#x: product %d wrong", (unsigned)a, (unsigned)b, r);
                }
            }
        }
    }
}

CASE(mul16_equals_the_exact_product_on_random_pairs)
{
    unsigned n;
    for (n = 0; n < (1u << 22); n++) {
        uint64_t r = rnd64();
        uint32_t a = (uint32_t)r, b = (uint32_t)(r >> 32);
        int e;
        if ((n & 3u) == 1u) { /* a biased half: all ones or zero above or below */
            a = (n & 4u) ? (a | 0xffff0000u) : (a & 0x0000ffffu);
            b = (n & 8u) ? (b | 0x0000ffffu) : (b & 0xffff0000u);
        }
        e = check_pair(a, b);
        CHECK(e == 0, "a = %#x, b = %#x: product %d wrong", (unsigned)a, (unsigned)b, e);
    }
}

CASE(pow2_products_are_the_shifts)
{
    int32_t xs[] = {0, 1, -1, 12345, -12345, INT32_MAX, INT32_MIN};
    unsigned i;
    for (i = 0; i < sizeof xs / sizeof xs[0]; i++) {
        CHECK(fx_smul_pow2(xs[i], 1 << 24, 24u) == (int64_t)xs[i] * (1 << 24), "s 2^24 of %d", (int)xs[i]);
        CHECK(fx_umul_pow2((uint32_t)xs[i], 1u << 16, 16u) == (uint64_t)(uint32_t)xs[i] << 16,
              "u 2^16 of %d", (int)xs[i]);
    }
}

CASE(lerp_q30_is_exact_at_the_ends_and_on_random_inputs)
{
    static const int32_t ends[] = {-(1 << 30), -(1 << 30) + 1, -1, 0, 1, (1 << 30) - 1, 1 << 30};
    static const int32_t ws[] = {0, 1, 2, 1 << 29, (1 << 30) - 1, 1 << 30};
    unsigned i, j, k, n;
    for (i = 0; i < 7; i++) {
        for (j = 0; j < 7; j++) {
            for (k = 0; k < 6; k++) {
                i128 e = (i128)ends[i] * ((1 << 30) - ws[k]) + (i128)ends[j] * ws[k];
                CHECK((i128)fx_lerp_q30_add16(ends[i], ends[j], ws[k], 0u) == e, "lo %d hi %d w %d",
                      (int)ends[i], (int)ends[j], (int)ws[k]);
                CHECK((i128)fx_lerp_q30_add16(ends[i], ends[j], ws[k], 1u << 16) == e + ((i128)1 << 32),
                      "lo %d hi %d w %d + 2^32", (int)ends[i], (int)ends[j], (int)ws[k]);
                CHECK((i128)fx_lerp_q30_add16(ends[i], ends[j], ws[k], 1u << 13) == e + ((i128)1 << 29),
                      "lo %d hi %d w %d + 2^29", (int)ends[i], (int)ends[j], (int)ws[k]);
            }
        }
    }
    for (n = 0; n < (1u << 20); n++) {
        uint64_t r = rnd64();
        int32_t lo = (int32_t)(r & 0x7fffffffu) - (1 << 30), hi = (int32_t)((r >> 31) & 0x7fffffffu) - (1 << 30);
        int32_t w = (int32_t)((r >> 62) << 28) + (int32_t)(rnd64() & 0x3fffffffu);
        if (w > (1 << 30)) {
            w = 1 << 30;
        }
        CHECK((i128)fx_lerp_q30_add16(lo, hi, w, 0u) == (i128)lo * ((1 << 30) - w) + (i128)hi * w,
              "lo %d hi %d w %d", (int)lo, (int)hi, (int)w);
        {
            uint32_t c = (n & 1u) ? (uint32_t)(rnd64() & 0xffffu) : 1u << 16; /* in [0, 2^16] */
            CHECK((i128)fx_lerp_q30_add16(lo, hi, w, c) ==
                      (i128)lo * ((1 << 30) - w) + (i128)hi * w + ((i128)c << 16),
                  "lo %d hi %d w %d + %u 2^16", (int)lo, (int)hi, (int)w, (unsigned)c);
        }
    }
}

int main(void)
{
    RUN(mul16_equals_the_exact_product_on_every_edge_pair);
    RUN(mul16_equals_the_exact_product_on_random_pairs);
    RUN(pow2_products_are_the_shifts);
    RUN(lerp_q30_is_exact_at_the_ends_and_on_random_inputs);
    return ctest_summary();
}
