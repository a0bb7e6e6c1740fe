/* test_fixed_edges.c - the out-of-contract clamps and exact-boundary cases of afsmc/fixed.h
 * that test_fixed.c's edge grids do not reach: shift counts of 63 and beyond (treated as
 * 63), left shifts whose result is exactly the int64 bound, zero shifted by any count.
 * Expected values are written out by hand or computed exactly in 128 bits. */
#include "ctest.h"

#include "afsmc/fixed.h"

#include <limits.h>

CASE(rshift_round_u64_shift_counts_beyond_63_are_63)
{
    /* UINT64_MAX / 2^63 = 1.99999...: round = 2 */
    CHECK(fx_rshift_round_u64(UINT64_MAX, 63u) == 2u, "n = 63");
    CHECK(fx_rshift_round_u64(UINT64_MAX, 64u) == 2u, "n = 64");
    CHECK(fx_rshift_round_u64(UINT64_MAX, 200u) == 2u, "n = 200");
    CHECK(fx_rshift_round_u64((uint64_t)3 << 61, 64u) == 1u, "0.75 -> 1");
    CHECK(fx_rshift_round_u64((uint64_t)1 << 61, 64u) == 0u, "0.25 -> 0");
    CHECK(fx_rshift_round_s64(INT64_MIN, 64u) == -1, "-1 exactly");
    CHECK(fx_rshift_round_s64(-((int64_t)3 << 61), 99u) == -1, "-0.75 -> -1");
    CHECK(fx_rshift_round_s64(INT64_MAX, 64u) == 1, "+0.99999 -> 1");
}

CASE(mul_u64_u32_rshift_shift_counts_of_63_and_beyond)
{
    bool sat = false;
    u128 p = (u128)UINT64_MAX * UINT32_MAX;
    uint64_t e = (uint64_t)((p + ((u128)1 << 62)) >> 63);
    CHECK(fx_mul_u64_u32_rshift((uint64_t)1 << 63, 3u, 63u, &sat) == 3u, "2^63 * 3 / 2^63");
    CHECK(fx_mul_u64_u32_rshift((uint64_t)1 << 63, 4u, 64u, &sat) == 4u, "n = 64 is 63");
    CHECK(fx_mul_u64_u32_rshift(UINT64_MAX, UINT32_MAX, 63u, &sat) == e, "max product, n = 63");
    CHECK(fx_mul_u64_u32_rshift(UINT64_MAX, UINT32_MAX, 90u, &sat) == e, "max product, n = 90");
    CHECK(fx_mul_u64_u32_rshift((uint64_t)3 << 60, 1u, 63u, &sat) == 0u, "0.375 -> 0");
    CHECK(fx_mul_u64_u32_rshift((uint64_t)1 << 62, 1u, 63u, &sat) == 1u, "0.5 ties up");
    CHECK(!sat, "none saturates");
    CHECK(fx_mul_s64_s32_rshift(INT64_MIN, 3, 64u, &sat) == -3 && !sat, "signed, n = 64");
}

CASE(add_sat_s64_at_one_past_each_end)
{
    bool sat = false;
    CHECK(fx_add_sat_s64(INT64_MAX - 1, 1, &sat) == INT64_MAX && !sat, "reaches max");
    CHECK(fx_add_sat_s64(INT64_MIN + 1, -1, &sat) == INT64_MIN && !sat, "reaches min");
    CHECK(fx_add_sat_s64(INT64_MAX, 1, &sat) == INT64_MAX && sat, "max + 1");
    sat = false;
    CHECK(fx_add_sat_s64(INT64_MIN, -1, &sat) == INT64_MIN && sat, "min - 1");
    sat = false;
    CHECK(fx_add_sat_s64(INT64_MIN, 0, &sat) == INT64_MIN && !sat, "min + 0");
    CHECK(fx_add_sat_s64(INT64_MAX, 0, &sat) == INT64_MAX && !sat, "max + 0");
}

CASE(clamp_s64_and_sat_s64_to_s32_at_the_bounds)
{
    bool sat = false;
    CHECK(fx_clamp_s64(10, -3, 10, &sat) == 10 && !sat, "at hi");
    CHECK(fx_clamp_s64(-3, -3, 10, &sat) == -3 && !sat, "at lo");
    CHECK(fx_clamp_s64(11, -3, 10, &sat) == 10 && sat, "above");
    sat = false;
    CHECK(fx_clamp_s64(-4, -3, 10, &sat) == -3 && sat, "below");
    sat = false;
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MAX, &sat) == INT32_MAX && !sat, "INT32_MAX");
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MIN, &sat) == INT32_MIN && !sat, "INT32_MIN");
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MAX + 1, &sat) == INT32_MAX && sat, "+1");
    sat = false;
    CHECK(fx_sat_s64_to_s32((int64_t)INT32_MIN - 1, &sat) == INT32_MIN && sat, "-1");
    CHECK(fx_add_sat_s64(INT64_MAX, 1, NULL) == INT64_MAX, "NULL flag pointer");
}

CASE(udiv_round_at_its_edges)
{
    CHECK(fx_udiv_round_u64(5u, 2u) == 3u, "2.5 ties up");
    CHECK(fx_udiv_round_u64(7u, 2u) == 4u, "3.5 ties up");
    CHECK(fx_udiv_round_u64(4u, 3u) == 1u, "1.33");
    CHECK(fx_udiv_round_u64(5u, 3u) == 2u, "1.67");
    CHECK(fx_udiv_round_u64(UINT64_MAX, 1u) == UINT64_MAX, "/1");
    CHECK(fx_udiv_round_u64(UINT64_MAX, UINT64_MAX) == 1u, "x/x");
    CHECK(fx_udiv_round_u64(UINT64_MAX - 1u, UINT64_MAX) == 1u, "just below 1");
    CHECK(fx_udiv_round_u64(UINT64_MAX / 2u, UINT64_MAX) == 0u, "just below 1/2");
    CHECK(fx_udiv_round_u64(((uint64_t)1 << 63), UINT64_MAX) == 1u, "just above 1/2");
    CHECK(fx_udiv_round_u64(7u, 0u) == UINT64_MAX, "d = 0");
}

CASE(signed_views_of_unsigned_words_are_their_twos_complement_at_every_edge)
{
    /* fx_s32/fx_s64 at their branch point INT_MAX and on both sides of it */
    CHECK(fx_s32(0u) == 0 && fx_s32(1u) == 1, "0, 1");
    CHECK(fx_s32(0x7fffffffu) == INT32_MAX, "INT32_MAX");
    CHECK(fx_s32(0x80000000u) == INT32_MIN, "2^31 -> INT32_MIN");
    CHECK(fx_s32(0xfffffffeu) == -2 && fx_s32(0xffffffffu) == -1, "-2, -1");
    CHECK(fx_s64(0u) == 0 && fx_s64(1u) == 1, "0, 1 (64)");
    CHECK(fx_s64(0x7fffffffffffffffu) == INT64_MAX, "INT64_MAX");
    CHECK(fx_s64(0x8000000000000000u) == INT64_MIN, "2^63 -> INT64_MIN");
    CHECK(fx_s64(UINT64_MAX - 1u) == -2 && fx_s64(UINT64_MAX) == -1, "-2, -1 (64)");
}

int main(void)
{
    RUN(rshift_round_u64_shift_counts_beyond_63_are_63);
    RUN(mul_u64_u32_rshift_shift_counts_of_63_and_beyond);
    RUN(add_sat_s64_at_one_past_each_end);
    RUN(clamp_s64_and_sat_s64_to_s32_at_the_bounds);
    RUN(udiv_round_at_its_edges);
    RUN(signed_views_of_unsigned_words_are_their_twos_complement_at_every_edge);
    return ctest_summary();
}
