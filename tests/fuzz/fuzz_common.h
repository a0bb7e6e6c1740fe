/* fuzz_common.h - what the libFuzzer harnesses share (tests/fuzz/, built by firmware/fuzz.mk
 * with clang -fsanitize=fuzzer,address,undefined). A broken invariant aborts: libFuzzer
 * records the input as a finding. */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define FUZZ_CHECK(cond)                                                                  \
    do {                                                                                  \
        if (!(cond)) {                                                                    \
            fprintf(stderr, "%s:%d: invariant broken: %s\n", __FILE__, __LINE__, #cond);  \
            abort();                                                                      \
        }                                                                                 \
    } while (0)

/* A cursor over the fuzzer's bytes: reads past the end give zeros. */
typedef struct {
    const uint8_t *p;
    size_t n;
    size_t i;
} fuzz_in_t;

static inline int fuzz_more(const fuzz_in_t *f) { return f->i < f->n; }

static inline uint8_t fuzz_u8(fuzz_in_t *f)
{
    return f->i < f->n ? f->p[f->i++] : (uint8_t)0u;
}

static inline uint32_t fuzz_u32(fuzz_in_t *f)
{
    uint32_t v = 0u;
    unsigned k;
    for (k = 0u; k < 4u; k++) {
        v |= (uint32_t)fuzz_u8(f) << (8u * k);
    }
    return v;
}

/* int32 from its two's-complement bits, without an implementation-defined conversion. */
static inline int32_t fuzz_i32(fuzz_in_t *f)
{
    uint32_t u = fuzz_u32(f);
    return u <= 0x7FFFFFFFu ? (int32_t)u : (int32_t)(u - 0x80000000u) - 0x7FFFFFFF - 1;
}

#endif
