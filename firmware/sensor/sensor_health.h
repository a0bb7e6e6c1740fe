/*
 * sensor_health.h - what the board can tell about its depth sensor from the words it gets
 * (sensor mode, issue 12): a conversion is used only if it is plausible, and a sensor that
 * gives nothing usable for too long is lost. Freestanding C99, no float, no heap.
 *
 * The verdict on a conversion (D1, D2 compensated without error into a depth in um):
 *   SH_STUCK        D1 has repeated the previous conversion's word `stuck_n` times running.
 *                   The Bar30's pressure word moves by tens of counts of noise at any OSR
 *                   (one count is about 0.07 mm of water): the same word 25 times in a row
 *                   (0.5 s at 50 Hz, stuck_n = 24) is a stuck bus or a frozen driver.
 *   SH_IMPLAUSIBLE  it lies more than `gate_um` from the estimator's depth; before the
 *                   estimator has one (after ARM), more than `gate_um` from the conversion
 *                   before it: a glitch, garbled words. A vehicle moves a few cm between two
 *                   conversions; the default gate is 0.5 m.
 *   SH_HELD         the first conversion after sh_reset while the gate is on: kept only to
 *                   confirm the next one (two conversions must agree before the estimator
 *                   starts from one), so a garbled first word never initialises the depth.
 *   SH_USE          otherwise: the estimator takes it.
 * The sensor is LOST when no conversion has been used for more than `timeout_us` of board
 * time (counted from sh_reset); it stays lost until the next sh_reset. A parameter of 0
 * turns its check off (gate 0: no gate and no confirmation, the first conversion is used).
 * The caller counts the verdicts (board.c: board_counters_t) and acts on a loss (FAILSAFE).
 *
 * Overflow contract: depth differences are formed in int64 (two int32 depths: |d| < 2^32);
 * times are uint32 differences, a time before the last used one (wrap or a new time base)
 * restarts the timeout; the repeat count saturates at UINT32_MAX.
 */
#ifndef AFSMC_SENSOR_HEALTH_H
#define AFSMC_SENSOR_HEALTH_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint32_t timeout_us;   /* LOST after this long without a used conversion; 0: never */
    uint32_t gate_um;      /* IMPLAUSIBLE beyond this distance; 0: no gate, no confirmation */
    uint32_t stuck_n;      /* STUCK at this many repeats of D1 running; 0: never */
} sh_params_t;

typedef enum {
    SH_USE = 0,
    SH_STUCK = 1,
    SH_IMPLAUSIBLE = 2,
    SH_HELD = 3
} sh_verdict_t;

typedef struct {
    uint32_t last_d1;      /* the previous conversion's D1 (valid if have_d1) */
    uint32_t repeats;      /* times running that D1 repeated the word before it */
    bool have_d1;          /* kept by sh_reset: a word stuck before ARM is stuck after it */
    int32_t last_depth_um; /* the depth of the last conversion not stuck (if have_prev) */
    bool have_prev;        /* since sh_reset */
    uint32_t last_used_us; /* board time of the last used conversion (or of the reset) */
    bool lost;             /* latched until sh_reset */
} sh_state_t;

/* A fresh start at board time now_us (the first step after ARM): the timeout counted from
 * now, the next conversion held for confirmation, not lost. The run of repeated pressure
 * words is kept (the sensor's, not the arming's): a stuck word stays refused after a re-ARM.
 * The first call needs a zeroed state (board_init zeroes the board). */
void sh_reset(sh_state_t *st, uint32_t now_us);

/* The verdict on one conversion: d1 its pressure word, depth_um its depth; est_valid and
 * est_depth_um the estimator's depth before this conversion. */
sh_verdict_t sh_check(sh_state_t *st, const sh_params_t *p, uint32_t d1, int32_t depth_um,
                      bool est_valid, int32_t est_depth_um);

/* Once per step, after the verdict: used (a conversion was used in this step) restarts the
 * timeout. True once the sensor is LOST (latched), at board time now_us. */
bool sh_lost(sh_state_t *st, const sh_params_t *p, bool used, uint32_t now_us);

#ifdef __cplusplus
}
#endif

#endif
