/* loop_kernel.h - the closed loop's hot path in C (issue 15): the stepper interface between
 * the loop (loop_kernel.c: plant RK4, reference, trace rows) and a controller behind it (a
 * link's lockstep exchange: transport/mavlink_kernel.c). Host code, not firmware. */
#ifndef AFSMC_LOOP_KERNEL_H
#define AFSMC_LOOP_KERNEL_H

#include <stdint.h>

/* What a controller answers for one control step (afsmc.sim's step_values tuple). */
typedef struct {
    double u_N, s_m_s, d_hat_N, K_N;
    int64_t raw;            /* the firmware's raw thrust word */
} lk_out;

/* One control step: 0 on success, else a stepper's own error code (its context says more).
 * The loop stops at the first non-zero answer. */
typedef int (*lk_step_fn)(void *ctx, double t, double z, double v, double z_d, double z_d_dot,
                          double z_d_ddot, lk_out *out);

double lk_now_s(void);                          /* CLOCK_MONOTONIC in seconds (vDSO: no system call) */
/* convert.quantise_um: 0 and the word, or -1 for NaN */
int lk_quantise_um(double x, int32_t *out);
int64_t lk_sizeof_run(void);                    /* sizeof(lk_run), for the binding's mirror */

#endif
