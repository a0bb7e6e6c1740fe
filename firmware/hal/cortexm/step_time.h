/* Timing of the control step on the target, in SysTick ticks (systick.h; under QEMU
 * -icount shift=0 a tick is a fixed number of instructions): count, sum, min, max and a
 * histogram of 16 bins placed by the first span timed: from half of it, a sixteenth of it
 * wide (so they span 0.5 to 1.5 times it; shorter spans count in the first bin, longer ones
 * in the last). Two series: the whole step (a sample frame in, its thrust reply
 * out, pil_main.c) and the core alone (afsmc_step, timed by linking with
 * -Wl,--wrap=afsmc_step: the board layer calls __wrap_afsmc_step, which calls the real one;
 * the board's sources are not changed). */
#ifndef AFSMC_HAL_CORTEXM_STEP_TIME_H
#define AFSMC_HAL_CORTEXM_STEP_TIME_H

#include <stdint.h>

#define TICK_HIST_BINS 16u

typedef struct {
    uint64_t sum_ticks;
    uint32_t count;
    uint32_t max_ticks;
    uint32_t min_ticks;
    uint32_t base_ticks;
    uint32_t bin_ticks;            /* 0 until the first span places the bins */
    uint16_t hist[TICK_HIST_BINS]; /* saturating */
} tick_stats_t;

void tick_stats_init(tick_stats_t *s);
void tick_stats_add(tick_stats_t *s, uint32_t ticks);

/* The core's series (filled by __wrap_afsmc_step). */
const tick_stats_t *step_time_core(void);
void step_time_init(void);
/* The cost of the timing itself: the sum of STEP_TIME_CALIBRATIONS differences of two
 * back-to-back systick_ticks() readings (measured by step_time_init). A timed span includes
 * about one such difference; its mean is this sum / STEP_TIME_CALIBRATIONS. */
#define STEP_TIME_CALIBRATIONS 256u
uint32_t step_time_overhead_ticks_x256(void);
/* Self-check of the timer (run by step_time_init): back-to-back readings over 4 reloads that
 * went backwards or forward by a millisecond or more. 0 on a correct timer. */
uint32_t step_time_timer_backsteps(void);

#endif
