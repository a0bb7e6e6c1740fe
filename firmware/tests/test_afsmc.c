/* test_afsmc.c - configuration checks, the fuzzy partition, the step against hand-computed
 * values, adaptation (sign, small increments, gamma = 0), saturation counters. */
#include "ctest.h"

#include "afsmc/afsmc.h"

#include <limits.h>

#define ONE AFSMC_ONE_Q30

/* Paper case 1 in raw words (see firmware/RANGES.md for the scales). */
static afsmc_params_t paper(void)
{
    afsmc_params_t p;
    static const int32_t c[AFSMC_NSETS] = {-80000, -16000, -8000, 0, 8000, 16000, 80000};
    int r;
    memset(&p, 0, sizeof p);
    p.mass_hat_q16 = 50 * 65536;
    p.drag_hat_q36 = 17179869;   /* 250 N s^2/m^2 */
    p.mu_q16 = 65536;
    p.drag_bound_q36 = 0;
    p.delta_uN = 5000000;
    p.lambda_q24 = 10066330;     /* 0.6 1/s */
    p.eta_q4 = 1600000;          /* 0.1 m/s^2 */
    p.phi_q4 = 160000;           /* 0.01 m/s */
    p.gamma_q16 = 150 * 65536;
    p.period_us = 2000;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        p.centres_q4[r] = c[r];
    }
    p.thrust_limit_uN = 500000000;
    p.smoothing = AFSMC_SMOOTHING_SAT;
    return p;
}

static afsmc_input_t input(int32_t z, int32_t v, int32_t zd, int32_t zdd, int32_t zddd)
{
    afsmc_input_t in;
    in.depth_um = z;
    in.velocity_um_s = v;
    in.z_d_um = zd;
    in.z_d_dot_um_s = zdd;
    in.z_d_ddot_um_s2 = zddd;
    return in;
}

static long long iabs(long long x) { return x < 0 ? -x : x; }

CASE(configure_accepts_the_paper_parameters)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "paper case 1");
    p.mu_q16 = 72090;
    p.mass_hat_q16 = 3260416; /* 49.75 kg */
    p.drag_bound_q36 = 1717987;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "paper case 2");
    CHECK(cfg.gdt_q24 == 5033165, "gamma dt = 0.3 uN/(um/s) in Q24: %d", cfg.gdt_q24);
}

CASE(configure_refuses_each_bad_parameter_with_its_own_code)
{
    struct {
        const char *what;
        afsmc_status_t code;
        int field;
        int64_t value;
    } t[] = {
        {"mass 0", AFSMC_ERR_MASS, 0, 0},          {"mass -1", AFSMC_ERR_MASS, 0, -1},
        {"drag -1", AFSMC_ERR_DRAG_HAT, 1, -1},    {"mu < 1", AFSMC_ERR_MU, 2, 65535},
        {"mu 0", AFSMC_ERR_MU, 2, 0},              {"varsigma -1", AFSMC_ERR_DRAG_BOUND, 3, -1},
        {"delta -1", AFSMC_ERR_DELTA, 4, -1},      {"lambda 0", AFSMC_ERR_LAMBDA, 5, 0},
        {"lambda -1", AFSMC_ERR_LAMBDA, 5, -1},    {"eta -1", AFSMC_ERR_ETA, 6, -1},
        {"phi 0", AFSMC_ERR_PHI, 7, 0},            {"phi -5", AFSMC_ERR_PHI, 7, -5},
        {"gamma -1", AFSMC_ERR_GAMMA, 8, -1},      {"period 0", AFSMC_ERR_PERIOD, 9, 0},
        {"period 2 s", AFSMC_ERR_PERIOD, 9, 2000000},
        {"centres equal", AFSMC_ERR_CENTRES, 10, -8000},
        {"centres decreasing", AFSMC_ERR_CENTRES, 11, -20000},
        {"thrust limit 0", AFSMC_ERR_THRUST_LIMIT, 12, 0},
        {"tanh smoothing", AFSMC_ERR_SMOOTHING, 13, AFSMC_SMOOTHING_TANH},
        {"smoothing 7", AFSMC_ERR_SMOOTHING, 13, 7},
        {"m mu overflows Q16", AFSMC_ERR_RANGE, 14, 0},
        {"gamma dt overflows Q24", AFSMC_ERR_RANGE, 15, 0},
        {"last centre beyond the s range (8.39 m/s)", AFSMC_ERR_RANGE, 16, 0},
        {"first centre beyond the s range", AFSMC_ERR_RANGE, 17, 0},
        {"phi beyond the s range", AFSMC_ERR_RANGE, 7, INT32_MAX / 16 + 1},
        {"m lambda overflows Q16", AFSMC_ERR_RANGE, 18, 0},
    };
    size_t i;
    afsmc_params_t good = paper();
    afsmc_config_t cfg, before;
    CHECK(afsmc_configure(NULL, &good) == AFSMC_ERR_NULL, "NULL cfg");
    CHECK(afsmc_configure(&cfg, NULL) == AFSMC_ERR_NULL, "NULL params");
    for (i = 0; i < sizeof t / sizeof t[0]; ++i) {
        afsmc_params_t p = good;
        afsmc_status_t rc;
        switch (t[i].field) {
        case 0: p.mass_hat_q16 = (int32_t)t[i].value; break;
        case 1: p.drag_hat_q36 = (int32_t)t[i].value; break;
        case 2: p.mu_q16 = (int32_t)t[i].value; break;
        case 3: p.drag_bound_q36 = (int32_t)t[i].value; break;
        case 4: p.delta_uN = (int32_t)t[i].value; break;
        case 5: p.lambda_q24 = (int32_t)t[i].value; break;
        case 6: p.eta_q4 = (int32_t)t[i].value; break;
        case 7: p.phi_q4 = (int32_t)t[i].value; break;
        case 8: p.gamma_q16 = (int32_t)t[i].value; break;
        case 9: p.period_us = (uint32_t)t[i].value; break;
        case 10: p.centres_q4[2] = p.centres_q4[1]; break;  /* -16000, -16000 */
        case 11: p.centres_q4[2] = (int32_t)t[i].value; break;
        case 12: p.thrust_limit_uN = (int32_t)t[i].value; break;
        case 13: p.smoothing = (uint32_t)t[i].value; break;
        case 14: p.mass_hat_q16 = INT32_MAX; p.mu_q16 = 2 * 65536; break;
        case 15: p.gamma_q16 = INT32_MAX; p.period_us = 1000000; break;
        case 16: p.centres_q4[6] = INT32_MAX / 16 + 1; break;
        case 17: p.centres_q4[0] = INT32_MIN / 16 - 1; break;
        case 18: p.mass_hat_q16 = 30000 * 65536; p.lambda_q24 = 2 << 24; break;
        default: break;
        }
        memset(&cfg, 0xA5, sizeof cfg);
        before = cfg;
        rc = afsmc_configure(&cfg, &p);
        CHECK(rc == t[i].code, "%s: got %d expected %d", t[i].what, (int)rc, (int)t[i].code);
        CHECK(memcmp(&cfg, &before, sizeof cfg) == 0, "%s: cfg changed on refusal", t[i].what);
    }
}

static void check_partition(const afsmc_config_t *cfg, int32_t s, const char *what)
{
    int32_t idx, w, mu[AFSMC_NSETS];
    int r, nonzero = 0;
    long long sum = 0;
    long long s16 = (long long)s * 16;
    int32_t s8 = s16 > INT32_MAX ? INT32_MAX : s16 < INT32_MIN ? INT32_MIN : (int32_t)s16;
    afsmc_partition(cfg, s, &idx, &w);
    CHECK(idx >= 0 && idx <= AFSMC_NSETS - 2, "%s s=%d: index %d", what, s, idx);
    CHECK(w >= 0 && w <= ONE, "%s s=%d: w %d", what, s, w);
    if (idx < 0 || idx > AFSMC_NSETS - 2) {
        return;
    }
    for (r = 0; r < AFSMC_NSETS; ++r) {
        mu[r] = 0;
    }
    mu[idx] = ONE - w;
    mu[idx + 1] = w;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        sum += mu[r];
        nonzero += mu[r] != 0;
    }
    CHECK(sum == ONE, "%s s=%d: memberships sum to %lld", what, s, sum);
    CHECK(nonzero >= 1 && nonzero <= 2, "%s s=%d: %d non-zero", what, s, nonzero);
    /* exact rational: w = (s - c_i) / (c_{i+1} - c_i), within 1 LSB; the centres are kept in
     * um/s Q8 (s in Q4 times 16, clamped to int32) */
    if (s8 > cfg->centres_q8[0] && s8 < cfg->centres_q8[AFSMC_NSETS - 1]) {
        i128 width = (i128)cfg->centres_q8[idx + 1] - cfg->centres_q8[idx];
        i128 num = ((i128)s8 - cfg->centres_q8[idx]) << 30;
        i128 err = (i128)w * width - num;
        CHECK(s8 >= cfg->centres_q8[idx] && s8 < cfg->centres_q8[idx + 1], "%s s=%d: wrong interval",
              what, s);
        CHECK((err < 0 ? -err : err) <= width, "%s s=%d: w=%d off by more than 1 LSB", what, s, w);
    } else if (s8 <= cfg->centres_q8[0]) {
        CHECK(idx == 0 && w == 0, "%s s=%d: left shoulder", what, s);
    } else {
        CHECK(idx == AFSMC_NSETS - 2 && w == ONE, "%s s=%d: right shoulder", what, s);
    }
}

CASE(partition_memberships_sum_to_exactly_one_with_at_most_two_nonzero)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    int32_t s;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    for (s = -100000; s <= 100000 && !ctest_failed_now; ++s) {
        check_partition(&cfg, s, "paper");
    }
    check_partition(&cfg, INT32_MIN, "paper");
    check_partition(&cfg, INT32_MAX, "paper");
}

CASE(partition_gives_full_membership_at_each_centre)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    int r;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    for (r = 0; r < AFSMC_NSETS; ++r) {
        int32_t idx, w;
        afsmc_partition(&cfg, p.centres_q4[r], &idx, &w);
        if (r < AFSMC_NSETS - 1) {
            CHECK(idx == r && w == 0, "centre %d: idx %d w %d", r, idx, w);
        } else {
            CHECK(idx == r - 1 && w == ONE, "last centre: idx %d w %d", idx, w);
        }
    }
}

CASE(partition_with_extreme_centres_does_not_overflow)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    /* the widest centres the s range (um/s Q8 in int32) takes, in Q4 */
    static const int32_t c[AFSMC_NSETS] = {INT32_MIN / 16, -100000000, -1, 0, 1, 100000000,
                                           INT32_MAX / 16};
    int r;
    for (r = 0; r < AFSMC_NSETS; ++r) {
        p.centres_q4[r] = c[r];
    }
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    for (r = 0; r < 20000 && !ctest_failed_now; ++r) {
        check_partition(&cfg, (int32_t)rnd64(), "extreme");
    }
    check_partition(&cfg, INT32_MIN + 1, "extreme");
    check_partition(&cfg, INT32_MAX - 1, "extreme");
    check_partition(&cfg, 0, "extreme");
}

CASE(step_with_zero_error_and_rest_gives_zero_thrust)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_input_t in = input(0, 0, 0, 0, 0);
    afsmc_output_t out;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(out.thrust_uN == 0 && out.s_q4 == 0 && out.d_hat_uN == 0, "u %d s %d", out.thrust_uN,
          out.s_q4);
    CHECK(out.k_uN == 10000000, "K = m eta + delta = 10 N: %d", out.k_uN);
}

CASE(step_matches_hand_computed_terms)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_input_t in;
    afsmc_output_t out;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    /* z~ = 1 mm: s = 0.6 mm/s, sat = 0.06, u = -K sat = -0.6 N */
    afsmc_reset(&st);
    in = input(1000, 0, 0, 0, 0);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(out.s_q4 == 9600, "s %d", out.s_q4);
    /* lambda_q24 * 1 mm / phi in Q30 = 10066330 * 6.4 (lambda quantised to Q24: 0.600000024) */
    CHECK(iabs(out.sat_q30 - 64424512) <= 1, "sat %d", out.sat_q30);
    CHECK(iabs(out.thrust_uN + 600000) <= 1, "u %d", out.thrust_uN);
    CHECK(out.psi_index == 4 && iabs(out.psi_w_q30 - 214748416) <= 1 /* (s - 0.5 mm/s) / 0.5 mm/s, s = 600.0000238 um/s */, "Psi %d %d", out.psi_index,
          out.psi_w_q30);
    /* D^ <- D^ - 0.3 uN/(um/s) * 600 um/s * Psi: D4 -= 144 uN, D5 -= 36 uN */
    /* D^ is uN Q32: the same tolerance as before (66 LSB of uN Q16 = 1e-3 uN) */
    CHECK(iabs(st.d_hat_q32[4] + 144LL * 4294967296LL) <= 66LL * 65536, "D4 %lld",
          (long long)st.d_hat_q32[4]);
    CHECK(iabs(st.d_hat_q32[5] + 36LL * 4294967296LL) <= 66LL * 65536, "D5 %lld",
          (long long)st.d_hat_q32[5]);
    CHECK(st.d_hat_q32[3] == 0 && st.d_hat_q32[6] == 0, "other sets untouched");
    /* drag: z' = z_d' = 0.1 m/s: u = c^ z'|z'| = 2.5 N */
    afsmc_reset(&st);
    in = input(0, 100000, 0, 100000, 0);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(iabs(out.thrust_uN - 2500000) <= 2, "drag u %d", out.thrust_uN);
    in = input(0, -100000, 0, -100000, 0);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(iabs(out.thrust_uN + 2500000) <= 2, "drag u (reverse) %d", out.thrust_uN);
    /* mass: z_d'' = 0.1 m/s^2: u = m^ a_r = 5 N */
    afsmc_reset(&st);
    in = input(0, 0, 0, 0, 100000);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(out.thrust_uN == 5000000, "mass u %d", out.thrust_uN);
    /* deep: 1000 m depth, on the reference: the same zero output */
    afsmc_reset(&st);
    in = input(1000000000, 0, 1000000000, 0, 0);
    afsmc_step(&cfg, &st, &in, &out);
    CHECK(out.thrust_uN == 0, "at 1000 m u %d", out.thrust_uN);
}

CASE(uncertain_case_k_includes_varsigma_and_mu_terms)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_input_t in;
    afsmc_output_t out;
    long long expect;
    p.mu_q16 = 72090;            /* 1.1 (raw 1.10000610) */
    p.mass_hat_q16 = 3260416;    /* 49.75 kg */
    p.drag_bound_q36 = 1717987;  /* 25 */
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    /* z' = z_d' = 1 m/s, z_d'' = 1 m/s^2: K = m mu eta + 25 + 5 + m (mu-1) 1 */
    in = input(0, 1000000, 0, 1000000, 1000000);
    afsmc_step(&cfg, &st, &in, &out);
    expect = (long long)(49.75 * 72090.0 / 65536.0 * 0.1 * 1e6 + 25e6 + 5e6 +
                         49.75 * (72090.0 - 65536.0) / 65536.0 * 1e6);
    CHECK(iabs(out.k_uN - expect) <= 40, "K %d expected %lld", out.k_uN, expect);
}

CASE(gamma_zero_is_classical_smc_and_never_adapts)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    int k, r;
    p.gamma_q16 = 0;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    for (k = 0; k < 1000; ++k) {
        afsmc_input_t in = input((int32_t)(rnd64() % 20001) - 10000, (int32_t)(rnd64() % 2001) - 1000,
                                 0, 0, 0);
        afsmc_step(&cfg, &st, &in, &out);
        CHECK(out.d_hat_uN == 0, "d^ %d", out.d_hat_uN);
    }
    for (r = 0; r < AFSMC_NSETS; ++r) {
        CHECK(st.d_hat_q32[r] == 0, "D%d = %lld", r, (long long)st.d_hat_q32[r]);
    }
}

CASE(adaptation_sign_is_the_force_form_minus_gamma_s_psi)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    afsmc_input_t pos = input(2000, 0, 0, 0, 0), neg = input(-2000, 0, 0, 0, 0);
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    afsmc_step(&cfg, &st, &pos, &out); /* s = +1.2 mm/s, in set 5..6 */
    CHECK(st.d_hat_q32[5] < 0 && st.d_hat_q32[6] < 0, "s > 0 lowers D^: %lld %lld",
          (long long)st.d_hat_q32[5], (long long)st.d_hat_q32[6]);
    afsmc_reset(&st);
    afsmc_step(&cfg, &st, &neg, &out);
    CHECK(st.d_hat_q32[0] > 0 && st.d_hat_q32[1] > 0, "s < 0 raises D^");
}

CASE(small_adaptation_increments_are_not_lost)
{
    /* z~ = 1 um: s = 0.6 um/s, gamma dt s = 0.18 uN per step: below 1 LSB of a Q16.16 newton
     * accumulator (15 uN), but accumulated here: 10000 steps give 1800 uN. */
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    afsmc_input_t in = input(1, 0, 0, 0, 0);
    int k;
    long long total;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    for (k = 0; k < 10000; ++k) {
        long long before = st.d_hat_q32[3] + st.d_hat_q32[4];
        afsmc_step(&cfg, &st, &in, &out);
        CHECK(st.d_hat_q32[3] + st.d_hat_q32[4] < before, "step %d changed nothing", k);
    }
    total = st.d_hat_q32[3] + st.d_hat_q32[4];
    /* exact: 10000 * lambda_q24 * gdt_q24 / 2^16 LSB of uN Q32 (s kept exact to Q24 for the
     * adaptation); the same bound as in uN Q16: 5000 LSB of Q16 */
    CHECK(iabs(total + (long long)(((i128)10000 * 10066330 * 5033165) >> 16)) <= 5000LL * 65536,
          "sum of D^ %lld (expected -1800 uN in uN Q32)", total);
}

CASE(saturation_counters_count_each_clamped_variable)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    afsmc_input_t in = input(INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN, INT32_MAX);
    int k;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    for (k = 0; k < 3; ++k) {
        afsmc_step(&cfg, &st, &in, &out);
    }
    CHECK(st.sat_events[AFSMC_SAT_ZTILDE] == 3, "ztilde %u", st.sat_events[AFSMC_SAT_ZTILDE]);
    CHECK(st.sat_events[AFSMC_SAT_ZTILDE_DOT] == 3, "ztilde_dot");
    CHECK(st.sat_events[AFSMC_SAT_S] == 3, "s");
    CHECK(st.sat_events[AFSMC_SAT_AR] == 3, "a_r");
    CHECK(st.sat_events[AFSMC_SAT_DRAG] == 3, "drag");
    CHECK(st.sat_events[AFSMC_SAT_THRUST] == 3, "thrust");
    CHECK(out.thrust_uN == p.thrust_limit_uN,
          "u clamped to the limit: %d", out.thrust_uN);
    CHECK(st.steps == 3, "steps");
    afsmc_reset(&st);
    in = input(0, 0, 0, 0, 0);
    afsmc_step(&cfg, &st, &in, &out);
    for (k = 0; k < (int)AFSMC_SAT_COUNT; ++k) {
        CHECK(st.sat_events[k] == 0, "counter %d after a normal step", k);
    }
}

CASE(random_extreme_inputs_keep_invariants)
{
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    int k;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    for (k = 0; k < 200000 && !ctest_failed_now; ++k) {
        afsmc_input_t in = input((int32_t)rnd64(), (int32_t)rnd64() >> (k % 31), (int32_t)rnd64(),
                                 (int32_t)rnd64() >> (k % 29), (int32_t)rnd64() >> (k % 23));
        afsmc_step(&cfg, &st, &in, &out);
        CHECK(out.thrust_uN >= -p.thrust_limit_uN && out.thrust_uN <= p.thrust_limit_uN, "u %d",
              out.thrust_uN);
        CHECK(out.sat_q30 >= -ONE && out.sat_q30 <= ONE, "sat %d", out.sat_q30);
        CHECK(out.k_uN >= 0, "K %d", out.k_uN);
    }
}

/* The exact s of an input in um/s Q24: z~' 2^24 + lambda_q24 z~ (z~, z~' in range). */
static i128 exact_s24(const afsmc_params_t *p, const afsmc_input_t *in)
{
    return ((i128)in->velocity_um_s - in->z_d_dot_um_s) * 16777216 +
           (i128)p->lambda_q24 * ((i128)in->depth_um - in->z_d_um);
}

CASE(step_uses_s_exact_to_q24_for_the_q4_output_sat_and_partition)
{
    /* s = z~' + lambda z~ has a Q24 fraction below the Q8 word; the Q4 output is one rounding
     * of the exact value (ties up), sat and the weight are within 1.5 LSB of the exact ratio
     * (truncated ratio: [0, 1) LSB, plus the rounded residual term: 1/2 LSB) */
    afsmc_params_t p = paper();
    afsmc_config_t cfg;
    afsmc_state_t st;
    afsmc_output_t out;
    int k;
    CHECK(afsmc_configure(&cfg, &p) == AFSMC_OK, "configure");
    afsmc_reset(&st);
    for (k = 0; k < 200000 && !ctest_failed_now; ++k) {
        /* |s| up to about 20 mm/s: every cell, both shoulders, inside and beyond phi */
        afsmc_input_t in = input((int32_t)(rnd64() % 40001) - 20000, (int32_t)(rnd64() % 20001) - 10000,
                                 0, (int32_t)(rnd64() % 201) - 100, 0);
        i128 s24 = exact_s24(&p, &in);
        i128 as24 = s24 < 0 ? -s24 : s24;
        i128 phi24 = (i128)p.phi_q4 * 1048576;
        i128 sat_exact_num, err;
        afsmc_step(&cfg, &st, &in, &out);
        /* Q4: floor(s24 / 2^20 + 1/2) */
        {
            i128 q = s24 + ((i128)1 << 19);
            i128 fl = q >= 0 ? q / ((i128)1 << 20) : -((-q + ((i128)1 << 20) - 1) / ((i128)1 << 20));
            CHECK(out.s_q4 == (int32_t)fl, "s_q4 %d expected %lld", out.s_q4, (long long)fl);
        }
        /* sat: sign(s) min(|s|, phi) / phi in Q30 */
        sat_exact_num = (as24 < phi24 ? as24 : phi24) << 30; /* / phi24 */
        err = (i128)(out.sat_q30 < 0 ? -out.sat_q30 : out.sat_q30) * phi24 - sat_exact_num;
        err = err < 0 ? -err : err;
        CHECK(err * 2 <= 3 * phi24, "sat %d off by more than 1.5 LSB (s24 %lld)", out.sat_q30,
              (long long)s24);
        CHECK(s24 == 0 || (out.sat_q30 < 0) == (s24 < 0), "sat sign");
        CHECK(as24 < phi24 || out.sat_q30 == (s24 < 0 ? -ONE : ONE), "sat beyond phi is exactly 1");
        /* the weight of the cell, against the exact position (centres in Q4 -> Q24) */
        {
            i128 c0 = (i128)p.centres_q4[0] * 1048576, c6 = (i128)p.centres_q4[AFSMC_NSETS - 1] * 1048576;
            if (s24 < c0) {
                CHECK(out.psi_index == 0 && out.psi_w_q30 == 0, "left shoulder exact: %d %d",
                      out.psi_index, out.psi_w_q30);
            } else if (s24 >= c6) {
                CHECK(out.psi_index == AFSMC_NSETS - 2 && out.psi_w_q30 == ONE,
                      "right shoulder exact: %d %d", out.psi_index, out.psi_w_q30);
            } else {
                i128 lo = (i128)p.centres_q4[out.psi_index] * 1048576;
                i128 hi = (i128)p.centres_q4[out.psi_index + 1] * 1048576;
                i128 werr = (i128)out.psi_w_q30 * (hi - lo) - ((s24 - lo) << 30);
                werr = werr < 0 ? -werr : werr;
                CHECK(s24 >= lo && s24 < hi, "cell of s24 %lld", (long long)s24);
                CHECK(werr * 2 <= 3 * (hi - lo), "w %d off by more than 1.5 LSB", out.psi_w_q30);
            }
        }
    }
}

CASE(step_n_gives_each_controller_the_words_of_its_own_step)
{
    /* three controllers with different gains and inputs stepped together, against the same
     * three stepped alone: every output word and every state word equal, in every step */
    enum { N = 3 };
    afsmc_params_t p[N];
    afsmc_config_t cfg[N];
    afsmc_state_t st[N], alone[N];
    afsmc_input_t in[N];
    afsmc_output_t out[N], one;
    int i, k;
    for (i = 0; i < N; ++i) {
        p[i] = paper();
        p[i].lambda_q24 += (int32_t)i * 1000000;
        p[i].gamma_q16 = i == 2 ? 0 : p[i].gamma_q16;   /* one SMC among them */
        CHECK(afsmc_configure(&cfg[i], &p[i]) == AFSMC_OK, "configure %d", i);
        afsmc_reset(&st[i]);
        afsmc_reset(&alone[i]);
    }
    for (k = 0; k < 20000 && !ctest_failed_now; ++k) {
        for (i = 0; i < N; ++i) {
            in[i] = input((int32_t)(rnd64() % 40001) - 20000, (int32_t)(rnd64() % 20001) - 10000,
                          0, (int32_t)(rnd64() % 201) - 100, (int32_t)(rnd64() % 2001) - 1000);
        }
        afsmc_step_n(cfg, st, in, out, N);
        for (i = 0; i < N; ++i) {
            afsmc_step(&cfg[i], &alone[i], &in[i], &one);
            CHECK(memcmp(&one, &out[i], sizeof one) == 0, "output of controller %d, step %d", i, k);
            /* field by field: the struct's tail padding is not part of the state */
            CHECK(memcmp(alone[i].d_hat_q32, st[i].d_hat_q32, sizeof st[i].d_hat_q32) == 0 &&
                      memcmp(alone[i].sat_events, st[i].sat_events, sizeof st[i].sat_events) == 0 &&
                      alone[i].steps == st[i].steps,
                  "state of controller %d", i);
        }
    }
    afsmc_step_n(cfg, st, in, out, 0u);                  /* n = 0 touches nothing */
    CHECK(alone[0].steps == st[0].steps && alone[0].d_hat_q32[3] == st[0].d_hat_q32[3],
          "n = 0 changed a state");
}

CASE(state_is_smaller_than_128_bytes)
{
    CHECK(sizeof(afsmc_state_t) < 128, "sizeof state %u", (unsigned)sizeof(afsmc_state_t));
    CHECK(afsmc_sizeof_state() == sizeof(afsmc_state_t), "helper");
}

int main(void)
{
    RUN(configure_accepts_the_paper_parameters);
    RUN(configure_refuses_each_bad_parameter_with_its_own_code);
    RUN(partition_memberships_sum_to_exactly_one_with_at_most_two_nonzero);
    RUN(partition_gives_full_membership_at_each_centre);
    RUN(partition_with_extreme_centres_does_not_overflow);
    RUN(step_with_zero_error_and_rest_gives_zero_thrust);
    RUN(step_matches_hand_computed_terms);
    RUN(uncertain_case_k_includes_varsigma_and_mu_terms);
    RUN(gamma_zero_is_classical_smc_and_never_adapts);
    RUN(adaptation_sign_is_the_force_form_minus_gamma_s_psi);
    RUN(small_adaptation_increments_are_not_lost);
    RUN(saturation_counters_count_each_clamped_variable);
    RUN(random_extreme_inputs_keep_invariants);
    RUN(step_uses_s_exact_to_q24_for_the_q4_output_sat_and_partition);
    RUN(step_n_gives_each_controller_the_words_of_its_own_step);
    RUN(state_is_smaller_than_128_bytes);
    return ctest_summary();
}
