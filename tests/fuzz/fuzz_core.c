/* fuzz_core.c - libFuzzer target: afsmc_configure on arbitrary parameter words, then
 * afsmc_step on arbitrary input words for as many steps as the input holds. Invariants:
 * configure either refuses (a documented code, cfg untouched) or accepts; every step's
 * |thrust| <= thrust_limit_uN, K >= 0, sat(s/phi) in [-2^30, 2^30], the fuzzy index in 0..5
 * and its weight in [0, 2^30] (afsmc.h, firmware/RANGES.md).
 * Input: [mode] then, mode bit 0 clear: the paper's parameters with up to 4 words replaced
 * ([field index, int32] each, so configure accepts often); set: all 18 words from the input.
 * Then 20 bytes (5 x int32: z, z', z_d, z_d', z_d'') per step. */
#include <string.h>

#include "afsmc/afsmc.h"
#include "fuzz_common.h"

#define N_WORDS 18u

static void put_word(afsmc_params_t *p, unsigned i, int32_t v)
{
    if (i < 9u) {
        int32_t *w[9] = {&p->mass_hat_q16, &p->drag_hat_q36, &p->mu_q16, &p->drag_bound_q36,
                         &p->delta_uN, &p->lambda_q24, &p->eta_q4, &p->phi_q4, &p->gamma_q16};
        *w[i] = v;
    } else if (i == 9u) {
        p->period_us = (uint32_t)v;
    } else if (i < 17u) {
        p->centres_q4[i - 10u] = v;
    } else {
        p->thrust_limit_uN = v;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* the paper's case 1 at 500 Hz (protocol/parameters.toml defaults) */
    afsmc_params_t p = {3276800, 17179869, 65536, 0, 5000000, 10066330, 1600000, 160000,
                        9830400, 2000u, {-80000, -16000, -8000, 0, 8000, 16000, 80000},
                        500000000, AFSMC_SMOOTHING_SAT};
    afsmc_config_t cfg, before;
    afsmc_state_t st;
    fuzz_in_t in = {data, size, 0u};
    uint8_t mode = fuzz_u8(&in);
    afsmc_status_t rc;
    unsigned i;
    if ((mode & 1u) != 0u) {
        for (i = 0u; i < N_WORDS; i++) {
            put_word(&p, i, fuzz_i32(&in));
        }
        p.smoothing = (mode & 2u) != 0u ? AFSMC_SMOOTHING_TANH : AFSMC_SMOOTHING_SAT;
    } else {
        unsigned n = (unsigned)(mode >> 1) % 5u;
        for (i = 0u; i < n; i++) {
            unsigned f = (unsigned)fuzz_u8(&in) % N_WORDS;
            put_word(&p, f, fuzz_i32(&in));
        }
    }
    memset(&cfg, 0xA5, sizeof(cfg));
    before = cfg;
    rc = afsmc_configure(&cfg, &p);
    if (rc != AFSMC_OK) {
        FUZZ_CHECK((unsigned)rc <= (unsigned)AFSMC_ERR_RANGE);
        FUZZ_CHECK(memcmp(&cfg, &before, sizeof(cfg)) == 0); /* refused: untouched */
        return 0;
    }
    afsmc_reset(&st);
    while (fuzz_more(&in)) {
        afsmc_input_t x;
        afsmc_output_t o;
        x.depth_um = fuzz_i32(&in);
        x.velocity_um_s = fuzz_i32(&in);
        x.z_d_um = fuzz_i32(&in);
        x.z_d_dot_um_s = fuzz_i32(&in);
        x.z_d_ddot_um_s2 = fuzz_i32(&in);
        afsmc_step(&cfg, &st, &x, &o);
        FUZZ_CHECK(o.thrust_uN <= p.thrust_limit_uN && o.thrust_uN >= -p.thrust_limit_uN);
        FUZZ_CHECK(o.k_uN >= 0);
        FUZZ_CHECK(o.sat_q30 >= -AFSMC_ONE_Q30 && o.sat_q30 <= AFSMC_ONE_Q30);
        FUZZ_CHECK(o.psi_index >= 0 && o.psi_index <= AFSMC_NSETS - 2);
        FUZZ_CHECK(o.psi_w_q30 >= 0 && o.psi_w_q30 <= AFSMC_ONE_Q30);
    }
    return 0;
}
