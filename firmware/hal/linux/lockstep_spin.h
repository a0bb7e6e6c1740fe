/*
 * lockstep_spin.h - the bounded, self-disabling busy-poll of a lockstep wait (issue 15).
 *
 * In lockstep the host and the board take strict turns: each waits for the other's one
 * datagram (or a step's frames). When the two processes run on two CPUs, a blocking wait
 * puts the waiter's CPU to sleep, and every hand-over then costs a wake-up across CPUs (on
 * these VMs an IPI and a halt exit each way): a MAVLink/UDP round trip of ~34 us unpinned
 * against ~22 us with both on one CPU. Polling the socket for a few tens of microseconds
 * before blocking keeps both CPUs awake and the sender never has to wake anyone: measured
 * here (paper case, 100 s, 5 runs), unpinned lockstep went from 52-61x to 124-145x real
 * time with both sides spinning 50 us, a round trip of ~13 us.
 *
 * The price is a CPU per side while a run lasts, and a spin is wasted when the peer is not
 * running on another CPU (pinned together, the other CPU busy, or the peer doing something
 * slower than its turn): it runs out and, if the peer shares our CPU, delays it. Without a
 * back-off, a busy loop on the other CPU took the run from 82-99x to 17x. So a spin that
 * runs out skips the spins of the next `backoff` waits and doubles the back-off (1, 2, 4 ...
 * LOCKSTEP_SPIN_SKIP_MAX), and each caught spin shortens it by one: a lone run-out on a quiet
 * machine (the host's loop returning to Python for a progress report) costs one wait's
 * spin, while a peer that keeps not answering is tried once in 257 waits (measured with a
 * busy loop on one CPU: 73-79x spinning against 82-100x never spinning). spin_us = 0: never
 * spin (the default; the host turns it on only when host and board are not pinned to one
 * CPU, host/afsmc/transport/base.py spin_us_for).
 *
 * Header-only: the board's main loop (main.c) and the host's lockstep exchange
 * (host/afsmc/transport/mavlink_kernel.c) share it. Times are microseconds of the caller's
 * monotonic clock; counters saturate.
 */
#ifndef TB_HAL_LINUX_LOCKSTEP_SPIN_H
#define TB_HAL_LINUX_LOCKSTEP_SPIN_H

#include <stdint.h>

#define LOCKSTEP_SPIN_MAX_US 10000u /* a longer spin is a mistake, refused where it is set */
#define LOCKSTEP_SPIN_SKIP_MAX 256u /* the most waits without spinning after a spin ran out */

typedef struct {
    uint32_t spin_us;   /* 0: never spin; at most LOCKSTEP_SPIN_MAX_US */
    uint32_t skip;      /* waits left without spinning */
    uint32_t backoff;   /* waits to skip after the next spin that runs out, 1..SKIP_MAX (0 = 1) */
    uint32_t pad;
    uint64_t caught;    /* spins that saw input (saturating) */
    uint64_t ran_out;   /* spins that ran out and blocked (saturating) */
} lockstep_spin_t;

/* The end of this wait's spin on the caller's clock, or 0: block at once (spinning off, or
 * skipped after a spin that ran out). now_us must be below 2^64 - LOCKSTEP_SPIN_MAX_US. */
static inline uint64_t lockstep_spin_begin(lockstep_spin_t *s, uint64_t now_us)
{
    if (s->spin_us == 0u) {
        return 0u;
    }
    if (s->skip > 0u) {
        s->skip--;
        return 0u;
    }
    return now_us + s->spin_us;
}

/* Input came while spinning: the peer runs beside us, shorten the next back-off by one. */
static inline void lockstep_spin_caught(lockstep_spin_t *s)
{
    if (s->caught != UINT64_MAX) {
        s->caught++;
    }
    s->backoff = s->backoff > 1u ? s->backoff - 1u : 1u;
}

/* The spin ran out: the peer may not be running beside us; skip the next `backoff` waits'
 * spins and double the back-off (at most LOCKSTEP_SPIN_SKIP_MAX). */
static inline void lockstep_spin_ran_out(lockstep_spin_t *s)
{
    uint32_t b = s->backoff > 0u ? s->backoff : 1u;
    if (s->ran_out != UINT64_MAX) {
        s->ran_out++;
    }
    s->skip = b;
    s->backoff = b < LOCKSTEP_SPIN_SKIP_MAX / 2u ? 2u * b : LOCKSTEP_SPIN_SKIP_MAX;
}

#endif /* TB_HAL_LINUX_LOCKSTEP_SPIN_H */
