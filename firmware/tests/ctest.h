/* ctest.h - a minimal test harness for the core's C unit tests (host only, hosted C99).
 * Every case prints exactly one line, "ok <name>" or "FAIL <name>: <file>:<line>: <what>",
 * then the program prints "summary: passed=<n> failed=<m>" and exits 1 if any failed.
 * tests/test_core_c.py reads these lines and checks every CASE() of the source appears. */
#ifndef CTEST_H
#define CTEST_H

#include <stdint.h>
#include <stdio.h>
#include <string.h>

__extension__ typedef __int128 i128;
__extension__ typedef unsigned __int128 u128;

static int ctest_failed_now;
static int ctest_passed;
static int ctest_failed;
static const char *ctest_name;

#define CASE(name) static void case_##name(void)
#define RUN(name)                                                                              \
    do {                                                                                       \
        ctest_failed_now = 0;                                                                  \
        ctest_name = #name;                                                                    \
        case_##name();                                                                         \
        if (ctest_failed_now) {                                                                \
            ctest_failed++;                                                                    \
        } else {                                                                               \
            ctest_passed++;                                                                    \
            printf("ok %s\n", #name);                                                          \
        }                                                                                      \
    } while (0)

#define CHECK(cond, ...)                                                                       \
    do {                                                                                       \
        if (!(cond) && !ctest_failed_now) {                                                    \
            ctest_failed_now = 1;                                                              \
            printf("FAIL %s: %s:%d: ", ctest_name, __FILE__, __LINE__);                        \
            printf(__VA_ARGS__);                                                               \
            printf("\n");                                                                      \
        }                                                                                      \
    } while (0)

static inline int ctest_summary(void)
{
    printf("summary: passed=%d failed=%d\n", ctest_passed, ctest_failed);
    return ctest_failed ? 1 : 0;
}

/* deterministic xorshift64* */
static uint64_t ctest_rng = 0x9E3779B97F4A7C15u;
static inline uint64_t rnd64(void)
{
    ctest_rng ^= ctest_rng >> 12;
    ctest_rng ^= ctest_rng << 25;
    ctest_rng ^= ctest_rng >> 27;
    return ctest_rng * 2685821657736338717u;
}

/* round(num / 2^n), ties away from zero, exactly, in 128 bits */
static inline i128 exact_round_shift(i128 num, unsigned n)
{
    i128 m = num < 0 ? -num : num;
    i128 q;
    if (n == 0) {
        return num;
    }
    q = (m + ((i128)1 << (n - 1))) >> n;
    return num < 0 ? -q : q;
}

static inline long long ll(i128 x) { return (long long)x; }

#endif
