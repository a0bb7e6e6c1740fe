/* See step_time.h. */
#include "step_time.h"

#include "afsmc/afsmc.h"
#include "systick.h"

static tick_stats_t g_core;
static uint32_t g_overhead_x256;
static uint32_t g_backsteps;

/* Reads the timer back to back until 4 reloads have passed (every tick is seen: a reading
 * takes fewer instructions than two ticks), counting readings that go back or jump. */
static uint32_t timer_self_check(void)
{
    const uint32_t per_ms = systick_hz() / 1000u;
    const uint32_t start = systick_ms();
    uint32_t bad = 0u;
    uint32_t prev = systick_ticks();
    while (systick_ms() - start < 4u) {
        const uint32_t now = systick_ticks();
        const uint32_t d = now - prev; /* modulo 2^32: backwards shows as huge */
        if (d >= per_ms) {
            bad++;
        }
        prev = now;
    }
    return bad;
}

void tick_stats_init(tick_stats_t *s)
{
    uint32_t i;
    s->sum_ticks = 0u;
    s->count = 0u;
    s->max_ticks = 0u;
    s->min_ticks = 0xffffffffu;
    s->base_ticks = 0u;
    s->bin_ticks = 0u;
    for (i = 0u; i < TICK_HIST_BINS; i++) {
        s->hist[i] = 0u;
    }
}

void tick_stats_add(tick_stats_t *s, uint32_t ticks)
{
    uint32_t bin;
    if (s->bin_ticks == 0u) { /* the first span places the bins */
        s->base_ticks = ticks / 2u;
        s->bin_ticks = ticks / TICK_HIST_BINS != 0u ? ticks / TICK_HIST_BINS : 1u;
    }
    bin = ticks < s->base_ticks ? 0u : (ticks - s->base_ticks) / s->bin_ticks; /* 32-bit division: not on the step's path */
    if (bin >= TICK_HIST_BINS) {
        bin = TICK_HIST_BINS - 1u;
    }
    if (s->hist[bin] != 0xffffu) {
        s->hist[bin]++;
    }
    if (s->count != 0xffffffffu) {
        s->count++;
        s->sum_ticks += ticks; /* < 2^64 for any count below 2^32 */
    }
    if (ticks > s->max_ticks) {
        s->max_ticks = ticks;
    }
    if (ticks < s->min_ticks) {
        s->min_ticks = ticks;
    }
}

void step_time_init(void)
{
    uint32_t i, sum = 0u;
    tick_stats_init(&g_core);
    for (i = 0u; i < STEP_TIME_CALIBRATIONS; i++) {
        const uint32_t t0 = systick_ticks();
        sum += systick_ticks() - t0; /* a few ticks each: no overflow */
    }
    g_overhead_x256 = sum;
    g_backsteps = timer_self_check();
}

uint32_t step_time_timer_backsteps(void)
{
    return g_backsteps;
}

uint32_t step_time_overhead_ticks_x256(void)
{
    return g_overhead_x256;
}

const tick_stats_t *step_time_core(void)
{
    return &g_core;
}

void __real_afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                       afsmc_output_t *out);
void __wrap_afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                       afsmc_output_t *out);

void __wrap_afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                       afsmc_output_t *out)
{
    const uint32_t t0 = systick_ticks();
    __real_afsmc_step(cfg, state, in, out);
    tick_stats_add(&g_core, systick_ticks() - t0); /* modulo 2^32: a difference of readings */
}
