/* test_lockstep_spin.c - the lockstep busy-poll's schedule (firmware/hal/linux/lockstep_spin.h,
 * shared by the Linux board and the host's MAVLink exchange): off means never, on means a
 * deadline spin_us ahead; a spin that ran out skips the next `backoff` waits' spins and
 * doubles the back-off up to LOCKSTEP_SPIN_SKIP_MAX, a caught spin shortens it by one; the counters
 * saturate. */
#include "ctest.h"
#include "../hal/linux/lockstep_spin.h"

static lockstep_spin_t spin(uint32_t spin_us)
{
    lockstep_spin_t s = {0u, 0u, 1u, 0u, 0u, 0u};
    s.spin_us = spin_us;
    return s;
}

/* How many begin() calls from now on return 0 before one returns a deadline. */
static uint32_t waits_skipped(lockstep_spin_t *s)
{
    uint32_t n = 0u;
    while (lockstep_spin_begin(s, 1000u) == 0u && n < 100000u) {
        n++;
    }
    return n;
}

CASE(a_zero_spin_never_spins_and_counts_nothing)
{
    lockstep_spin_t s = spin(0u);
    int i;
    for (i = 0; i < 1000; i++) {
        CHECK(lockstep_spin_begin(&s, 1000u + (uint64_t)i) == 0u, "wait %d spun", i);
    }
    CHECK(s.caught == 0u && s.ran_out == 0u && s.skip == 0u, "counters moved");
}

CASE(a_spin_ends_spin_us_after_now)
{
    lockstep_spin_t s = spin(50u);
    CHECK(lockstep_spin_begin(&s, 1000u) == 1050u, "end %llu",
          (unsigned long long)lockstep_spin_begin(&s, 1000u));
    CHECK(lockstep_spin_begin(&s, 123456789012ull) == 123456789062ull, "large now");
}

CASE(caught_spins_keep_spinning_every_wait)
{
    lockstep_spin_t s = spin(30u);
    int i;
    for (i = 0; i < 600; i++) {
        uint64_t end = lockstep_spin_begin(&s, 10u * (uint64_t)i);
        CHECK(end == 10u * (uint64_t)i + 30u, "wait %d: end %llu", i, (unsigned long long)end);
        lockstep_spin_caught(&s);
    }
    CHECK(s.caught == 600u && s.ran_out == 0u, "caught %llu ran out %llu",
          (unsigned long long)s.caught, (unsigned long long)s.ran_out);
}

CASE(spins_that_keep_running_out_back_off_1_2_4_up_to_256_waits)
{
    /* a peer that never runs beside us (pinned together, or the other CPU busy) */
    static const uint32_t want[] = {1u, 2u, 4u, 8u, 16u, 32u, 64u, 128u, 256u, 256u, 256u};
    lockstep_spin_t s = spin(50u);
    unsigned i;
    CHECK(lockstep_spin_begin(&s, 0u) == 50u, "the first wait spins");
    for (i = 0u; i < sizeof want / sizeof want[0]; i++) {
        uint32_t n;
        lockstep_spin_ran_out(&s);
        n = waits_skipped(&s);
        CHECK(n == want[i], "run-out %u: %u waits skipped, want %u", i + 1u, (unsigned)n,
              (unsigned)want[i]);
    }
    CHECK(s.ran_out == 11u && s.caught == 0u, "ran out %llu", (unsigned long long)s.ran_out);
}

CASE(a_lone_run_out_among_caught_spins_skips_one_wait_and_is_forgotten)
{
    /* a quiet machine: the host's loop returns to Python now and then (a progress report),
     * so one of the board's spins runs out; that must not cost the next 256 waits */
    lockstep_spin_t s = spin(50u);
    int round;
    for (round = 0; round < 5; round++) {
        int i;
        for (i = 0; i < 20; i++) {
            CHECK(lockstep_spin_begin(&s, 0u) != 0u, "round %d wait %d did not spin", round, i);
            lockstep_spin_caught(&s);
        }
        CHECK(lockstep_spin_begin(&s, 0u) != 0u, "round %d", round);
        lockstep_spin_ran_out(&s);
        CHECK(waits_skipped(&s) == 1u, "round %d: a lone run-out skipped more than one wait",
              round);
        lockstep_spin_caught(&s);
    }
    CHECK(s.backoff == 1u, "back-off %u", (unsigned)s.backoff);
}

CASE(a_caught_spin_shortens_the_back_off_by_one_only)
{
    /* a loaded machine catches a spin now and then: that must not undo the back-off */
    lockstep_spin_t s = spin(50u);
    s.backoff = LOCKSTEP_SPIN_SKIP_MAX;
    lockstep_spin_caught(&s);
    CHECK(s.backoff == 255u, "back-off %u", (unsigned)s.backoff);
    lockstep_spin_ran_out(&s);
    CHECK(waits_skipped(&s) == 255u, "skip after one catch");
    CHECK(s.backoff == 256u, "back-off %u", (unsigned)s.backoff);
}

CASE(the_counters_saturate_instead_of_wrapping)
{
    lockstep_spin_t s = spin(50u);
    s.caught = UINT64_MAX - 1u;
    s.ran_out = UINT64_MAX;
    lockstep_spin_caught(&s);
    lockstep_spin_caught(&s);
    lockstep_spin_ran_out(&s);
    CHECK(s.caught == UINT64_MAX, "caught wrapped: %llu", (unsigned long long)s.caught);
    CHECK(s.ran_out == UINT64_MAX, "ran out wrapped: %llu", (unsigned long long)s.ran_out);
    CHECK(s.skip == 1u, "a saturated ran-out count still backs off");
}

CASE(a_zeroed_state_backs_off_as_if_it_were_one)
{
    /* the host's exchange state is zeroed by ctypes: backoff 0 must mean 1, not 0 forever */
    lockstep_spin_t s = {50u, 0u, 0u, 0u, 0u, 0u};
    lockstep_spin_ran_out(&s);
    CHECK(s.skip == 1u && s.backoff == 2u, "skip %u back-off %u", (unsigned)s.skip,
          (unsigned)s.backoff);
}

int main(void)
{
    RUN(a_zero_spin_never_spins_and_counts_nothing);
    RUN(a_spin_ends_spin_us_after_now);
    RUN(caught_spins_keep_spinning_every_wait);
    RUN(spins_that_keep_running_out_back_off_1_2_4_up_to_256_waits);
    RUN(a_lone_run_out_among_caught_spins_skips_one_wait_and_is_forgotten);
    RUN(a_caught_spin_shortens_the_back_off_by_one_only);
    RUN(the_counters_saturate_instead_of_wrapping);
    RUN(a_zeroed_state_backs_off_as_if_it_were_one);
    return ctest_summary();
}
