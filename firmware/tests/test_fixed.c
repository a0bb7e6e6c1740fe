/* test_fixed.c - the arithmetic of afsmc/fixed.h against exact 128-bit integer results on
 * edge values (+-max, carry boundaries, +-1/2 LSB) and random values. */
#include "ctest.h"

#include "afsmc/fixed.h"

#include <limits.h>

static const int32_t E32[] = {INT32_MIN, INT32_MIN + 1, -1073741824, -65536, -65535, -2, -1, 0,
                              1, 2, 65535, 65536, 1073741824, INT32_MAX - 1, INT32_MAX};
#define N32 (sizeof E32 / sizeof E32[0])
static const int64_t E64[] = {INT64_MIN, INT64_MIN + 1, -((int64_t)1 << 62), -((int64_t)1 << 32),
                              -4294967295LL, -3, -2, -1, 0, 1, 2, 3, 4294967295LL,
                              (int64_t)1 << 32, (int64_t)1 << 62, INT64_MAX - 1, INT64_MAX};
#define N64 (sizeof E64 / sizeof E64[0])

static i128 clamp128(i128 x, i128 lo, i128 hi) { return x < lo ? lo : (x > hi ? hi : x); }

CASE(add_sat_s64_edges_match_exact_clamp)
{
    size_t i, j;
    for (i = 0; i < N64; ++i) {
        for (j = 0; j < N64; ++j) {
            bool sat = false;
            i128 e = (i128)E64[i] + E64[j];
            i128 c = clamp128(e, INT64_MIN, INT64_MAX);
            CHECK(fx_add_sat_s64(E64[i], E64[j], &sat) == c, "%lld + %lld", (long long)E64[i],
                  (long long)E64[j]);
            CHECK(sat == (c != e), "sat flag");
        }
    }
}

CASE(sat_s64_to_s32_clamps_at_both_ends)
{
    bool sat = false;
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MAX, &sat) == INT32_MAX && !sat, "max exact");
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MAX + 1, &sat) == INT32_MAX && sat, "max+1");
    sat = false;
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MIN, &sat) == INT32_MIN && !sat, "min exact");
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MIN - 1, &sat) == INT32_MIN && sat, "min-1");
    CHECK(fx_sat_s64_to_s32(INT64_MIN, NULL) == INT32_MIN, "INT64_MIN, NULL flag pointer");
}

CASE(rshift_round_ties_away_from_zero_at_half_lsb)
{
    /* +-1/2 LSB, +-1/4, +-3/4, +-3/2 */
    CHECK(fx_rshift_round_s64(1, 1) == 1, "0.5 -> 1");
    CHECK(fx_rshift_round_s64(-1, 1) == -1, "-0.5 -> -1");
    CHECK(fx_rshift_round_s64(2, 2) == 1, "0.5 -> 1");
    CHECK(fx_rshift_round_s64(-2, 2) == -1, "-0.5 -> -1");
    CHECK(fx_rshift_round_s64(1, 2) == 0, "0.25 -> 0");
    CHECK(fx_rshift_round_s64(-1, 2) == 0, "-0.25 -> 0");
    CHECK(fx_rshift_round_s64(3, 2) == 1, "0.75 -> 1");
    CHECK(fx_rshift_round_s64(-3, 2) == -1, "-0.75 -> -1");
    CHECK(fx_rshift_round_s64(3, 1) == 2, "1.5 -> 2");
    CHECK(fx_rshift_round_s64(-3, 1) == -2, "-1.5 -> -2");
    CHECK(fx_rshift_round_s64(((int64_t)1 << 15) - 1, 16) == 0, "just below 1/2");
    CHECK(fx_rshift_round_s64((int64_t)1 << 15, 16) == 1, "exactly 1/2");
    CHECK(fx_rshift_round_s64(-((int64_t)1 << 15) + 1, 16) == 0, "just above -1/2");
}

CASE(rshift_round_s64_matches_exact_for_all_shifts)
{
    size_t i;
    unsigned n;
    int k;
    for (n = 0; n < 64; ++n) {
        for (i = 0; i < N64; ++i) {
            i128 e = exact_round_shift(E64[i], n);
            int64_t r = fx_rshift_round_s64(E64[i], n);
            CHECK(r == e, "x=%lld n=%u -> %lld expected %lld", (long long)E64[i], n, (long long)r,
                  ll(e));
        }
        /* carry boundaries: 2^n - 1, 2^n, 2^(n-1) +- 1 and negatives */
        if (n > 0 && n < 62) {
            int64_t p = (int64_t)1 << n, h = (int64_t)1 << (n - 1);
            int64_t xs[] = {p - 1, p, p + 1, h - 1, h, h + 1, -(p - 1), -p, -(h - 1), -h, -(h + 1)};
            for (i = 0; i < sizeof xs / sizeof xs[0]; ++i) {
                CHECK(fx_rshift_round_s64(xs[i], n) == exact_round_shift(xs[i], n),
                      "boundary x=%lld n=%u", (long long)xs[i], n);
            }
        }
        for (k = 0; k < 200; ++k) {
            int64_t x = (int64_t)rnd64();
            CHECK(fx_rshift_round_s64(x, n) == exact_round_shift(x, n), "random x=%lld n=%u",
                  (long long)x, n);
        }
    }
}

CASE(rshift_round_u64_does_not_overflow_at_max)
{
    CHECK(fx_rshift_round_u64(UINT64_MAX, 1) == ((uint64_t)1 << 63), "max >> 1");
    CHECK(fx_rshift_round_u64(UINT64_MAX, 63) == 2u, "max >> 63");
    CHECK(fx_rshift_round_u64(5u, 0) == 5u, "n = 0");
    CHECK(fx_rshift_round_u64(((uint64_t)1 << 62), 63) == 1u, "exactly 1/2 rounds up");
    CHECK(fx_rshift_round_u64(((uint64_t)1 << 62) - 1, 63) == 0u, "below 1/2 rounds down");
}

CASE(abs_handles_most_negative_values)
{
    CHECK(fx_abs_u32(INT32_MIN) == 2147483648u, "|INT32_MIN|");
    CHECK(fx_abs_u32(-5) == 5u && fx_abs_u32(7) == 7u, "small");
}

CASE(udiv_round_u64_matches_exact_quotient)
{
    uint64_t ns[] = {0, 1, 2, 3, 999999, 1000000, 1500000, (uint64_t)1 << 62, UINT64_MAX,
                     UINT64_MAX - 1, (uint64_t)1 << 63};
    uint64_t ds[] = {1, 2, 3, 7, 1000000, 160000, 4294967295u, (uint64_t)1 << 63, UINT64_MAX};
    size_t i, j;
    int k;
    for (i = 0; i < sizeof ns / sizeof ns[0]; ++i) {
        for (j = 0; j < sizeof ds / sizeof ds[0]; ++j) {
            u128 e = ((u128)ns[i] * 2u + ds[j]) / (2u * (u128)ds[j]);
            if (e > UINT64_MAX) {
                e = UINT64_MAX;
            }
            CHECK(fx_udiv_round_u64(ns[i], ds[j]) == (uint64_t)e, "%llu / %llu",
                  (unsigned long long)ns[i], (unsigned long long)ds[j]);
        }
    }
    for (k = 0; k < 2000; ++k) {
        uint64_t n = rnd64(), d = rnd64() >> (k % 64);
        u128 e;
        if (d == 0) {
            d = 1;
        }
        e = ((u128)n * 2u + d) / (2u * (u128)d);
        if (e > UINT64_MAX) {
            e = UINT64_MAX;
        }
        CHECK(fx_udiv_round_u64(n, d) == (uint64_t)e, "random %llu / %llu", (unsigned long long)n,
              (unsigned long long)d);
    }
    CHECK(fx_udiv_round_u64(5, 0) == UINT64_MAX, "division by zero");
    CHECK(fx_udiv_round_u64(3, 2) == 2u && fx_udiv_round_u64(5, 4) == 1u, "ties up");
}

CASE(mul_u64_u32_rshift_matches_exact_96_bit_product)
{
    uint64_t xs[] = {0, 1, 2, 3, 0xffffffffu, (uint64_t)1 << 32, ((uint64_t)1 << 52) - 1,
                     (uint64_t)1 << 63, UINT64_MAX};
    uint32_t ys[] = {0, 1, 2, 3, 1u << 30, 1u << 31, 0xffffffffu, 5033165u};
    unsigned ns[] = {0, 1, 20, 31, 32, 33, 50, 52, 63};
    size_t i, j, k;
    int r;
    for (i = 0; i < sizeof xs / sizeof xs[0]; ++i) {
        for (j = 0; j < sizeof ys / sizeof ys[0]; ++j) {
            for (k = 0; k < sizeof ns / sizeof ns[0]; ++k) {
                bool sat = false;
                u128 p = (u128)xs[i] * ys[j];
                u128 e = ns[k] ? (p + ((u128)1 << (ns[k] - 1))) >> ns[k] : p;
                bool over = e > UINT64_MAX;
                uint64_t got = fx_mul_u64_u32_rshift(xs[i], ys[j], ns[k], &sat);
                CHECK(got == (over ? UINT64_MAX : (uint64_t)e), "x=%llu y=%u n=%u",
                      (unsigned long long)xs[i], ys[j], ns[k]);
                CHECK(sat == over, "flag x=%llu y=%u n=%u", (unsigned long long)xs[i], ys[j], ns[k]);
            }
        }
    }
    for (r = 0; r < 20000; ++r) {
        uint64_t x = rnd64() >> (r % 40);
        uint32_t y = (uint32_t)rnd64();
        unsigned n = (unsigned)(r % 64);
        u128 p = (u128)x * y;
        u128 e = n ? (p + ((u128)1 << (n - 1))) >> n : p;
        if (e <= UINT64_MAX) {
            CHECK(fx_mul_u64_u32_rshift(x, y, n, NULL) == (uint64_t)e, "random x=%llu y=%u n=%u",
                  (unsigned long long)x, y, n);
        }
    }
}

CASE(mul_s64_s32_rshift_ties_away_and_saturates)
{
    size_t i, j;
    unsigned ns[] = {0, 1, 16, 30, 32, 40, 63};
    size_t k;
    int r;
    for (i = 0; i < N64; ++i) {
        for (j = 0; j < N32; ++j) {
            for (k = 0; k < sizeof ns / sizeof ns[0]; ++k) {
                bool sat = false;
                i128 e = exact_round_shift((i128)E64[i] * E32[j], ns[k]);
                i128 c = clamp128(e, INT64_MIN, INT64_MAX);
                CHECK(fx_mul_s64_s32_rshift(E64[i], E32[j], ns[k], &sat) == c, "x=%lld y=%d n=%u",
                      (long long)E64[i], E32[j], ns[k]);
                CHECK(sat == (c != e), "flag x=%lld y=%d n=%u", (long long)E64[i], E32[j], ns[k]);
            }
        }
    }
    CHECK(fx_mul_s64_s32_rshift(-1, 1, 1, NULL) == -1, "-0.5 -> -1");
    CHECK(fx_mul_s64_s32_rshift(1, -1, 1, NULL) == -1, "-0.5 -> -1 (sign from y)");
    CHECK(fx_mul_s64_s32_rshift(-3, 1, 1, NULL) == -2, "-1.5 -> -2");
    for (r = 0; r < 20000; ++r) {
        int64_t x = (int64_t)rnd64();
        int32_t y = (int32_t)rnd64();
        unsigned n = 32u + (unsigned)(r % 32);
        CHECK(fx_mul_s64_s32_rshift(x, y, n, NULL) == exact_round_shift((i128)x * y, n),
              "random x=%lld y=%d n=%u", (long long)x, y, n);
    }
}

/* floor(num / 2^n) and round half up, exactly, in 128 bits */
static i128 exact_floor_shift(i128 num, unsigned n)
{
    i128 d = (i128)1 << n;
    i128 q = num / d;
    if (num % d != 0 && num < 0) {
        q -= 1;
    }
    return q;
}

CASE(inline_floor_shr_is_exact_for_all_values_and_shifts)
{
    size_t i;
    unsigned n;
    int k;
    for (n = 1; n < 64; ++n) {
        for (i = 0; i < N64; ++i) {
            CHECK(fx_floor_shr_s64(E64[i], n) == exact_floor_shift(E64[i], n), "x=%lld n=%u",
                  (long long)E64[i], n);
        }
        for (k = 0; k < 100; ++k) {
            int64_t x = (int64_t)rnd64();
            CHECK(fx_floor_shr_s64(x, n) == exact_floor_shift(x, n), "x=%lld n=%u", (long long)x, n);
        }
    }
}

CASE(inline_word_views_match_twos_complement_and_exact_floor_shifts)
{
    static const int64_t edge[] = {0, 1, -1, INT32_MAX, INT32_MIN, (int64_t)INT32_MAX + 1,
                                   (int64_t)INT32_MIN - 1, INT64_MAX, INT64_MIN,
                                   (int64_t)1 << 47, -((int64_t)1 << 47), 0x123456789abcdefLL};
    size_t i;
    int k;
    CHECK(fx_s32(0u) == 0 && fx_s32(0x7fffffffu) == INT32_MAX, "s32 positive");
    CHECK(fx_s32(0x80000000u) == INT32_MIN && fx_s32(0xffffffffu) == -1, "s32 negative");
    CHECK(fx_s64(0x8000000000000000u) == INT64_MIN && fx_s64(UINT64_MAX) == -1, "s64");
    for (k = 0; k < 20000 + (int)(sizeof edge / sizeof edge[0]) && !ctest_failed_now; ++k) {
        int64_t x = k < (int)(sizeof edge / sizeof edge[0]) ? edge[k] : (int64_t)rnd64();
        unsigned n;
        /* high word = floor(x / 2^32), low word = x mod 2^32 */
        CHECK(fx_hi32(x) == (int32_t)(((i128)x - (((i128)x % 4294967296 + 4294967296) % 4294967296)) / 4294967296),
              "hi32 %lld", (long long)x);
        CHECK((i128)fx_hi32(x) * 4294967296 + fx_lo32(x) == (i128)x, "hi/lo %lld", (long long)x);
        for (n = 0; n <= 32u; ++n) {
            i128 fl = (i128)x >> n; /* the compiler's arithmetic shift: floor for i128 */
            if (fl >= INT32_MIN && fl <= INT32_MAX) {
                CHECK(fx_shr_lo32(x, n) == (int32_t)fl, "shr_lo32 %lld >> %u", (long long)x, n);
            }
        }
    }
    for (i = 0; i < 32; ++i) {
        int64_t x = ((int64_t)1 << 40) * (int64_t)i - ((int64_t)1 << 44); /* floor of negatives */
        CHECK(fx_shr_lo32(x - 1, 16u) == (int32_t)(((i128)x - 1) >> 16), "shr_lo32 floor");
    }
}

int main(void)
{
    RUN(add_sat_s64_edges_match_exact_clamp);
    RUN(sat_s64_to_s32_clamps_at_both_ends);
    RUN(rshift_round_ties_away_from_zero_at_half_lsb);
    RUN(rshift_round_s64_matches_exact_for_all_shifts);
    RUN(rshift_round_u64_does_not_overflow_at_max);
    RUN(abs_handles_most_negative_values);
    RUN(udiv_round_u64_matches_exact_quotient);
    RUN(mul_u64_u32_rshift_matches_exact_96_bit_product);
    RUN(mul_s64_s32_rshift_ties_away_and_saturates);
    RUN(inline_floor_shr_is_exact_for_all_values_and_shifts);
    RUN(inline_word_views_match_twos_complement_and_exact_floor_shifts);
    return ctest_summary();
}
