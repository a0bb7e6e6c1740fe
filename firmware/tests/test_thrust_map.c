/* test_thrust_map.c - the inverse thrust curve: dead band, points, interpolation, bounds,
 * monotonicity, and the refusal of every kind of bad curve. Expected commands are worked out
 * by hand from the curve (in the comments). */
#include "ctest.h"
#include "thrust_map.h"

/* A T200 at 16 V (the host's default curve, per thruster): thrust in mN at each width */
static thr_params_t t200(void)
{
    thr_params_t p = {
        {1532u, 1600u, 1680u, 1760u, 1840u, 1900u}, {0, 3455, 11991, 23941, 38738, 51500},
        {1464u, 1400u, 1320u, 1240u, 1160u, 1100u}, {0, 2491, 9117, 18487, 30134, 40200},
        2u, 0};
    return p;
}

static uint16_t map(const thr_config_t *c, int32_t u)
{
    thr_output_t o;
    thr_map(c, u, &o);
    return o.esc_us;
}

CASE(zero_force_is_neutral_and_any_other_force_jumps_the_dead_band)
{
    thr_params_t p = t200();
    thr_config_t c;
    CHECK(thr_configure(&c, &p, 0) == THR_OK, "configure");
    CHECK(map(&c, 0) == 1500u, "zero");
    CHECK(map(&c, 1) == 1532u, "+1 uN -> %u", (unsigned)map(&c, 1));
    CHECK(map(&c, -1) == 1464u, "-1 uN -> %u", (unsigned)map(&c, -1));
}

CASE(neutral_says_side_0_whatever_the_output_held)
{
    thr_params_t p = t200();
    thr_config_t c;
    thr_output_t o;
    p.f_min_uN = 1000;
    CHECK(thr_configure(&c, &p, 0) == THR_OK, "configure");
    o.esc_us = 1900u; o.saturated = 1u; o.side = 1;
    thr_map(&c, 0, &o);
    CHECK(o.esc_us == 1500u && o.side == 0 && o.saturated == 0u, "zero: %u %d %u",
          (unsigned)o.esc_us, (int)o.side, (unsigned)o.saturated);
    o.side = -1;
    thr_map(&c, -999, &o); /* inside the dead zone */
    CHECK(o.esc_us == 1500u && o.side == 0, "dead zone: %u %d", (unsigned)o.esc_us, (int)o.side);
    thr_map(&c, 1000, &o); /* at it: forward */
    CHECK(o.esc_us == 1532u && o.side == 1, "edge: %u %d", (unsigned)o.esc_us, (int)o.side);
}

CASE(a_force_on_a_curve_point_gives_its_width_for_the_thruster_count)
{
    /* two thrusters: point 2 forward is 2 x 11.991 N = 23.982 N -> 1680; reverse point 3 is
     * 2 x 18.487 N -> 1240 */
    thr_params_t p = t200();
    thr_config_t c;
    (void)thr_configure(&c, &p, 0);
    CHECK(map(&c, 23982000) == 1680u, "%u", (unsigned)map(&c, 23982000));
    CHECK(map(&c, -36974000) == 1240u, "%u", (unsigned)map(&c, -36974000));
    p.count = 1u;
    (void)thr_configure(&c, &p, 0);
    CHECK(map(&c, 11991000) == 1680u, "one thruster %u", (unsigned)map(&c, 11991000));
}

CASE(between_points_the_width_is_interpolated_and_rounded)
{
    /* forward segment 1-2 (2 thrusters): 6.910 .. 23.982 N over 1600 .. 1680 us. Midpoint
     * 15.446 N -> 1640. A quarter: 6.910 + 17.072/4 = 11.178 N -> 1620. 7.1234 N: 1600 +
     * 80 (0.2134 / 17.072) = 1601 exactly; 7.017 N: 1600 + 0.5014 -> 1601 (half up);
     * 7.0133 N: 1600 + 0.4840 -> 1600 */
    thr_params_t p = t200();
    thr_config_t c;
    (void)thr_configure(&c, &p, 0);
    CHECK(map(&c, 15446000) == 1640u, "mid %u", (unsigned)map(&c, 15446000));
    CHECK(map(&c, 11178000) == 1620u, "quarter %u", (unsigned)map(&c, 11178000));
    CHECK(map(&c, 7123400) == 1601u, "%u", (unsigned)map(&c, 7123400));
    CHECK(map(&c, 7017000) == 1601u, "%u", (unsigned)map(&c, 7017000));
    CHECK(map(&c, 7013300) == 1600u, "%u", (unsigned)map(&c, 7013300));
    /* reverse segment 0-1: 0 .. 4.982 N over 1464 .. 1400: 2.491 N -> 1432 */
    CHECK(map(&c, -2491000) == 1432u, "rev mid %u", (unsigned)map(&c, -2491000));
}

CASE(beyond_the_curve_the_command_stops_at_its_end_and_says_so)
{
    thr_params_t p = t200();
    thr_config_t c;
    thr_output_t o;
    (void)thr_configure(&c, &p, 0);
    thr_map(&c, 103000000, &o);
    CHECK(o.esc_us == 1900u && o.saturated == 0u, "at the end %u %u", (unsigned)o.esc_us, (unsigned)o.saturated);
    thr_map(&c, 103000001, &o);
    CHECK(o.esc_us == 1900u && o.saturated == 1u, "past the end");
    thr_map(&c, INT32_MAX, &o);
    CHECK(o.esc_us == 1900u && o.saturated == 1u, "INT32_MAX");
    thr_map(&c, INT32_MIN, &o);
    CHECK(o.esc_us == 1100u && o.saturated == 1u && o.side == -1, "INT32_MIN");
}

CASE(the_command_is_monotonic_in_the_force_and_never_inside_the_dead_band)
{
    thr_params_t p = t200();
    thr_config_t c;
    int32_t u;
    unsigned prev = 0u;
    int bad = 0;
    (void)thr_configure(&c, &p, 0);
    for (u = -110000000; u <= 110000000; u += 997) {
        unsigned us = map(&c, u);
        if (us < prev || us < 1100u || us > 1900u || (us > 1464u && us < 1532u && us != 1500u)) {
            bad++;
        }
        prev = us;
    }
    CHECK(bad == 0, "%d non-monotonic or out-of-band commands", bad);
}

CASE(a_demand_below_f_min_stays_neutral)
{
    thr_params_t p = t200();
    thr_config_t c;
    p.f_min_uN = 500000;
    (void)thr_configure(&c, &p, 0);
    CHECK(map(&c, 499999) == 1500u && map(&c, -499999) == 1500u, "inside");
    CHECK(map(&c, 500000) >= 1532u && map(&c, -500000) <= 1464u, "at f_min");
}

CASE(bad_curves_are_refused_naming_the_point)
{
    thr_params_t p;
    thr_config_t c;
    int32_t bad = 99;
    c.f_min_uN = 77;
    p = t200(); p.us_fwd[3] = 1680u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_US_ORDER && bad == 3, "fwd us order, bad %d", (int)bad);
    p = t200(); p.us_rev[4] = 1300u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_US_ORDER && bad == 6 + 4, "rev us order, bad %d", (int)bad);
    p = t200(); p.thrust_fwd_mN[2] = 3000;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_THRUST_ORDER && bad == 2, "thrust order, bad %d", (int)bad);
    p = t200(); p.thrust_rev_mN[1] = 99;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_THRUST_ORDER && bad == 7, "gap < 0.1 N, bad %d", (int)bad);
    p = t200(); p.us_fwd[0] = 1500u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_DEADBAND && bad == 0, "fwd edge at neutral");
    p = t200(); p.us_rev[0] = 1510u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_DEADBAND && bad == 6, "rev edge above neutral");
    p = t200(); p.us_fwd[5] = 1901u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_US_RANGE && bad == 5, "us > 1900");
    p = t200(); p.us_rev[5] = 1099u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_US_RANGE && bad == 11, "us < 1100");
    p = t200(); p.thrust_fwd_mN[0] = -1;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_THRUST_RANGE && bad == 0, "negative thrust");
    p = t200(); p.count = 0u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_COUNT && bad == -1, "count 0");
    p = t200(); p.count = 9u;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_COUNT, "count 9");
    p = t200(); p.f_min_uN = -1;
    CHECK(thr_configure(&c, &p, &bad) == THR_E_FMIN, "f_min < 0");
    CHECK(c.f_min_uN == 77, "config touched on refusal");
    CHECK(thr_configure(0, &p, 0) == THR_E_NULL, "null");
}

CASE(inside_the_first_segment_the_width_rises_from_the_dead_bands_edge)
{
    /* forward point 0 is (1532 us, 0 N), point 1 (1600 us, 2 x 3.455 N = 6.91 N): half of
     * 6.91 N is 1532 + 68 / 2 = 1566 us; all of it 1600; reverse: (1464, 0), (1400, 4.982 N) */
    thr_params_t p = t200();
    thr_config_t c;
    (void)thr_configure(&c, &p, 0);
    CHECK(map(&c, 3455000) == 1566u, "%u", (unsigned)map(&c, 3455000));
    CHECK(map(&c, 6910000) == 1600u, "%u", (unsigned)map(&c, 6910000));
    CHECK(map(&c, -2491000) == 1432u, "%u", (unsigned)map(&c, -2491000));
}

CASE(a_point_at_exactly_the_plausibility_bound_is_accepted)
{
    thr_params_t p = t200();
    thr_config_t c;
    p.thrust_fwd_mN[5] = THR_THRUST_MAX_MN;         /* 1 kN: the bound itself */
    CHECK(thr_configure(&c, &p, 0) == THR_OK, "1 kN");
    p.thrust_fwd_mN[5] = THR_THRUST_MAX_MN + 1;
    CHECK(thr_configure(&c, &p, 0) == THR_E_THRUST_RANGE, "1 kN + 1 mN");
}

CASE(a_curve_that_starts_above_zero_thrust_jumps_to_its_first_width_up_to_that_thrust)
{
    /* forward point 0 at 2 x 0.5 N = 1 N: any force up to it gets 1532 us, the first width;
     * beyond, the segment to (1600, 6.91 N): 1 N + half of 5.91 N -> 1532 + 34 = 1566 us */
    thr_params_t p = t200();
    thr_config_t c;
    p.thrust_fwd_mN[0] = 500;
    CHECK(thr_configure(&c, &p, 0) == THR_OK, "configure");
    CHECK(map(&c, 1) == 1532u && map(&c, 999999) == 1532u && map(&c, 1000000) == 1532u, "%u %u",
          (unsigned)map(&c, 999999), (unsigned)map(&c, 1000000));
    CHECK(map(&c, 3955000) == 1566u, "%u", (unsigned)map(&c, 3955000));
}

int main(void)
{
    RUN(zero_force_is_neutral_and_any_other_force_jumps_the_dead_band);
    RUN(neutral_says_side_0_whatever_the_output_held);
    RUN(a_force_on_a_curve_point_gives_its_width_for_the_thruster_count);
    RUN(between_points_the_width_is_interpolated_and_rounded);
    RUN(inside_the_first_segment_the_width_rises_from_the_dead_bands_edge);
    RUN(a_point_at_exactly_the_plausibility_bound_is_accepted);
    RUN(a_curve_that_starts_above_zero_thrust_jumps_to_its_first_width_up_to_that_thrust);
    RUN(beyond_the_curve_the_command_stops_at_its_end_and_says_so);
    RUN(the_command_is_monotonic_in_the_force_and_never_inside_the_dead_band);
    RUN(a_demand_below_f_min_stays_neutral);
    RUN(bad_curves_are_refused_naming_the_point);
    return ctest_summary();
}
