/* test_depth_est.c - the alpha-beta estimator's configure checks and its arithmetic against
 * values worked out by hand (in the comments). tests/test_estimator.py checks it against a
 * float64 reference written from the equations. */
#include "ctest.h"
#include "depth_est.h"

static est_params_t base(void)
{
    est_params_t p;
    p.alpha_q16 = 32768;          /* 0.5 */
    p.beta_q16 = 6554;            /* 0.1 */
    p.dt_us = 2000u;              /* 500 Hz */
    p.meas_period_us = 20000u;    /* 50 Hz */
    p.acc_lsb_q16 = 65536;        /* 1 um/s^2 per count */
    p.acc_offset_um_s2 = 0;
    return p;
}

static est_input_t none(void)
{
    est_input_t in = {0u, 0, 0u, 0};
    return in;
}

CASE(configure_forms_dt_in_q31_and_beta_over_t_in_q16)
{
    est_params_t p = base();
    est_config_t c;
    CHECK(est_configure(&c, &p) == EST_OK, "configure");
    /* 2000 us: 0.002 2^31 = 4294967.296 -> 4294967; 6554 1e6 / 20000 = 327700 exactly */
    CHECK(c.dt_q31 == 4294967, "dt %d", (int)c.dt_q31);
    CHECK(c.kv_q16 == 327700, "kv %d", (int)c.kv_q16);
}

CASE(first_measurement_initialises_depth_with_zero_rate)
{
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    (void)est_configure(&c, &p);
    est_reset(&s);
    est_step(&c, &s, &in, &o);
    CHECK(o.valid == 0u && o.depth_um == 0 && o.velocity_um_s == 0, "before the first");
    in.meas_valid = 1u;
    in.meas_um = 1234567;
    est_step(&c, &s, &in, &o);
    CHECK(o.valid == 1u && o.depth_um == 1234567 && o.velocity_um_s == 0, "%d %d", (int)o.depth_um, (int)o.velocity_um_s);
}

CASE(one_correction_moves_depth_by_alpha_and_rate_by_beta_over_t_of_the_residual)
{
    /* z = v = 0; residual 1000 um: z = 0.5 1000 = 500 um, v = 327700 / 2^16 1000 = 5000.305
     * um/s -> 5000 */
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    int k;
    (void)est_configure(&c, &p);
    est_reset(&s);
    in.meas_valid = 1u;
    in.meas_um = 0;
    est_step(&c, &s, &in, &o);
    in.meas_valid = 0u;
    for (k = 0; k < 9; k++) {
        est_step(&c, &s, &in, &o);
    }
    in.meas_valid = 1u;
    in.meas_um = 1000;
    est_step(&c, &s, &in, &o);
    CHECK(o.depth_um == 500 && o.velocity_um_s == 5000, "%d %d", (int)o.depth_um, (int)o.velocity_um_s);
    CHECK(s.v_q16 == 327700000, "v_q16 %lld", (long long)s.v_q16);
    /* the next step predicts z + v dt = 500 + 5000.305 0.002 = 510.0006 -> 510 */
    in.meas_valid = 0u;
    est_step(&c, &s, &in, &o);
    CHECK(o.depth_um == 510, "%d", (int)o.depth_um);
}

CASE(constant_acceleration_integrates_exactly_between_measurements)
{
    /* a = 1000 um/s^2 for 500 steps of 2 ms: v = 1000 um/s, z = a t^2 / 2 = 500 um (the
     * prediction z += (v + dv/2) dt is exact for a constant a) */
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    int k;
    (void)est_configure(&c, &p);
    est_reset(&s);
    in.meas_valid = 1u;
    est_step(&c, &s, &in, &o);
    in.meas_valid = 0u;
    in.acc_valid = 1u;
    in.acc_raw = 1000;
    for (k = 0; k < 500; k++) {
        est_step(&c, &s, &in, &o);
    }
    CHECK(o.velocity_um_s == 1000, "v %d", (int)o.velocity_um_s);
    CHECK(o.depth_um == 500, "z %d", (int)o.depth_um);
}

CASE(accelerometer_offset_cancels_gravity_in_a_specific_force_word)
{
    /* 1 mm/s^2 per count, offset g = 9806650 um/s^2: raw -9807 -> a = -350 um/s^2;
     * after 1000 steps (2 s) v = -700 um/s */
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    int k;
    p.acc_lsb_q16 = 65536000;
    p.acc_offset_um_s2 = EST_G_UM_S2;
    (void)est_configure(&c, &p);
    est_reset(&s);
    in.meas_valid = 1u;
    est_step(&c, &s, &in, &o);
    in.meas_valid = 0u;
    in.acc_valid = 1u;
    in.acc_raw = -9807;
    for (k = 0; k < 1000; k++) {
        est_step(&c, &s, &in, &o);
    }
    CHECK(o.velocity_um_s == -700, "v %d", (int)o.velocity_um_s);
}

CASE(a_ramp_is_tracked_with_no_lag_once_settled)
{
    /* alpha-beta is a type-2 tracker: a 0.25 m/s ramp (5000 um per 20 ms) gives no steady
     * error; after 40 s: |z - ramp| <= 1 um, |v - 250000| <= 1 um/s */
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    int k;
    (void)est_configure(&c, &p);
    est_reset(&s);
    for (k = 0; k <= 20000; k++) {
        in.meas_valid = (k % 10 == 0) ? 1u : 0u;
        in.meas_um = k * 500;
        est_step(&c, &s, &in, &o);
    }
    CHECK(o.depth_um >= 20000 * 500 - 1 && o.depth_um <= 20000 * 500 + 1, "z %d", (int)o.depth_um);
    CHECK(o.velocity_um_s >= 249999 && o.velocity_um_s <= 250001, "v %d", (int)o.velocity_um_s);
    CHECK(s.sat_events[EST_SAT_Z] == 0u && s.sat_events[EST_SAT_PRODUCT] == 0u, "saturated");
}

CASE(depth_clamps_at_the_int32_range_and_counts)
{
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    int k;
    p.acc_lsb_q16 = INT32_MAX;
    (void)est_configure(&c, &p);
    est_reset(&s);
    in.meas_valid = 1u;
    in.meas_um = INT32_MAX - 10;
    est_step(&c, &s, &in, &o);
    in.meas_valid = 0u;
    in.acc_valid = 1u;
    in.acc_raw = 32767; /* a = 32767 32767 um/s^2 (1074 m/s^2): dv = 2.15 m/s per step */
    for (k = 0; k < 1100; k++) {
        est_step(&c, &s, &in, &o);
    }
    CHECK(o.depth_um == INT32_MAX, "z %d", (int)o.depth_um);
    CHECK(o.velocity_um_s == INT32_MAX, "v %d", (int)o.velocity_um_s);
    CHECK(s.sat_events[EST_SAT_Z] > 0u && s.sat_events[EST_SAT_V] > 0u, "not counted");
    in.acc_raw = -32768;
    for (k = 0; k < 3000; k++) {
        est_step(&c, &s, &in, &o);
    }
    CHECK(o.depth_um == INT32_MIN && o.velocity_um_s == INT32_MIN, "low %d %d", (int)o.depth_um, (int)o.velocity_um_s);
}

CASE(bad_gains_and_periods_are_refused_each_with_its_code)
{
    est_params_t p;
    est_config_t c;
    c.kv_q16 = 77;
    p = base(); p.alpha_q16 = 0;            CHECK(est_configure(&c, &p) == EST_E_ALPHA, "alpha 0");
    p = base(); p.alpha_q16 = 65537;        CHECK(est_configure(&c, &p) == EST_E_ALPHA, "alpha > 1");
    p = base(); p.beta_q16 = -1;            CHECK(est_configure(&c, &p) == EST_E_BETA, "beta < 0");
    p = base(); p.beta_q16 = 131073;        CHECK(est_configure(&c, &p) == EST_E_BETA, "beta > 2");
    /* alpha = 1: the triangle needs beta < 4 - 2 = 2 */
    p = base(); p.alpha_q16 = 65536; p.beta_q16 = 131072; CHECK(est_configure(&c, &p) == EST_E_BETA, "triangle");
    p = base(); p.alpha_q16 = 65536; p.beta_q16 = 131071; CHECK(est_configure(&c, &p) == EST_OK, "inside");
    c.kv_q16 = 77;
    p = base(); p.dt_us = 99u;              CHECK(est_configure(&c, &p) == EST_E_DT, "dt low");
    p = base(); p.dt_us = 500001u; p.meas_period_us = 600000u; CHECK(est_configure(&c, &p) == EST_E_DT, "dt high");
    p = base(); p.meas_period_us = 1999u;   CHECK(est_configure(&c, &p) == EST_E_T, "T < dt");
    p = base(); p.meas_period_us = 10000001u; CHECK(est_configure(&c, &p) == EST_E_T, "T > 10 s");
    p = base(); p.acc_lsb_q16 = 0;          CHECK(est_configure(&c, &p) == EST_E_ACC_LSB, "lsb");
    CHECK(c.kv_q16 == 77, "config touched on refusal");
    CHECK(est_configure(0, &p) == EST_E_NULL && est_configure(&c, 0) == EST_E_NULL, "null");
}

CASE(every_bound_of_the_configuration_is_itself_accepted)
{
    est_params_t p;
    est_config_t c;
    /* dt and T at their least: beta/T at its greatest, 131071 1e6 / 100 = 1310710000 exactly */
    p = base(); p.dt_us = 100u; p.meas_period_us = 100u; p.alpha_q16 = 1; p.beta_q16 = 131071;
    CHECK(est_configure(&c, &p) == EST_OK, "dt = T = 100 us");
    CHECK(c.kv_q16 == 1310710000, "kv %d", (int)c.kv_q16);
    /* 100 us: 1e-4 2^31 = 214748.3648 -> 214748 */
    CHECK(c.dt_q31 == 214748, "dt %d", (int)c.dt_q31);
    p = base(); p.dt_us = 500000u; p.meas_period_us = 500000u;
    CHECK(est_configure(&c, &p) == EST_OK, "dt = T = 0.5 s");
    CHECK(c.dt_q31 == 1073741824, "dt %d", (int)c.dt_q31); /* 0.5 2^31 exactly */
    p = base(); p.meas_period_us = 10000000u;
    CHECK(est_configure(&c, &p) == EST_OK, "T = 10 s");
    /* 6554 1e6 / 1e7 = 655.4 -> 655 */
    CHECK(c.kv_q16 == 655, "kv %d", (int)c.kv_q16);
    p = base(); p.alpha_q16 = 65536; CHECK(est_configure(&c, &p) == EST_OK, "alpha = 1");
    p = base(); p.beta_q16 = 0;      CHECK(est_configure(&c, &p) == EST_OK, "beta = 0");
    p = base(); p.acc_lsb_q16 = 1;   CHECK(est_configure(&c, &p) == EST_OK, "lsb = 1");
}

CASE(depth_clamps_at_exactly_the_least_int32_um_and_counts_once)
{
    est_params_t p = base();
    est_config_t c;
    est_state_t s;
    est_output_t o;
    est_input_t in = none();
    (void)est_configure(&c, &p);
    est_reset(&s);
    /* at the least depth, sinking at 1 mm/s: the prediction (-2 um) is clamped back to
     * INT32_MIN um exactly, Q16, and counted once; the rate is within range */
    s.initialised = 1u;
    s.z_q16 = (int64_t)INT32_MIN * 65536;
    s.v_q16 = -1000 * 65536;
    est_step(&c, &s, &in, &o);
    CHECK(s.z_q16 == (int64_t)INT32_MIN * 65536, "z_q16 %lld", (long long)s.z_q16);
    CHECK(o.depth_um == INT32_MIN && o.velocity_um_s == -1000, "%d %d", (int)o.depth_um, (int)o.velocity_um_s);
    CHECK(s.sat_events[EST_SAT_Z] == 1u && s.sat_events[EST_SAT_V] == 0u, "counts %u %u",
          (unsigned)s.sat_events[EST_SAT_Z], (unsigned)s.sat_events[EST_SAT_V]);
}

int main(void)
{
    RUN(configure_forms_dt_in_q31_and_beta_over_t_in_q16);
    RUN(first_measurement_initialises_depth_with_zero_rate);
    RUN(one_correction_moves_depth_by_alpha_and_rate_by_beta_over_t_of_the_residual);
    RUN(constant_acceleration_integrates_exactly_between_measurements);
    RUN(accelerometer_offset_cancels_gravity_in_a_specific_force_word);
    RUN(a_ramp_is_tracked_with_no_lag_once_settled);
    RUN(depth_clamps_at_the_int32_range_and_counts);
    RUN(bad_gains_and_periods_are_refused_each_with_its_code);
    RUN(every_bound_of_the_configuration_is_itself_accepted);
    RUN(depth_clamps_at_exactly_the_least_int32_um_and_counts_once);
    return ctest_summary();
}
