/*
 * depth_est.h - fixed-point alpha-beta estimator of depth and depth rate for the thruster
 * board's sensor mode. Freestanding C99: no float, no heap, no division per step.
 *
 * At every control step (period dt) it predicts, with the vertical acceleration a when an
 * accelerometer word is given (a = 0 otherwise):
 *     dv = a dt,   z <- z + (v + dv/2) dt,   v <- v + dv
 * and, at a step where a new depth measurement y arrived (the sensor's rate, period T):
 *     r = y - z,   z <- z + alpha r,   v <- v + (beta / T) r
 * The first measurement initialises z = y, v = 0; before it the output is 0 and not valid.
 * The accelerometer word is a specific force along z (positive down), f = a - g for a level
 * vehicle: a = raw * acc_lsb + acc_offset, with acc_offset = g = 9.80665 m/s^2 by default.
 *
 * Formats and units. "Qn" means value * 2^n in the stated unit.
 *     z (state)          int64 um Q16,    clamped to the int32 um range (+-2147 m)
 *     v (state)          int64 um/s Q16,  clamped to the int32 um/s range
 *     a                  int64 um/s^2 Q16 (|raw| < 2^15, acc_lsb < 2^31: |a| < 2^47)
 *     alpha              int32 Q16, 0 < alpha <= 1 (65536)
 *     beta               int32 Q16, 0 <= beta <= 2 (131072), beta < 4 - 2 alpha (the
 *                        alpha-beta filter's stability triangle)
 *     dt, T              uint32 us: dt in 100..500000, T in dt..10 s
 *     acc_lsb            int32 um/s^2 per count, Q16 (0.0005985 m/s^2 = 39226 raw)
 *     acc_offset         int32 um/s^2 (9806650 = g)
 * Derived at configure time: dt in s Q31 (exact to 2^-31 s: 1.2e-7 relative at 2 ms) and
 * beta / T in 1/s Q16.
 * Rounding: every product is rounded to nearest, ties away from zero (fx_mul_s64_s32_rshift,
 * exact 96-bit products); the outputs are rounded from Q16 to whole um and um/s.
 * Overflow contract: every product saturates instead of wrapping; the state is clamped to
 * the ranges above; each clamp counts one event in sat_events.
 */
#ifndef AFSMC_DEPTH_EST_H
#define AFSMC_DEPTH_EST_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EST_ALPHA_ONE_Q16 65536
#define EST_DT_MIN_US 100u
#define EST_DT_MAX_US 500000u
#define EST_T_MAX_US 10000000u
#define EST_G_UM_S2 9806650

typedef enum {
    EST_OK = 0,
    EST_E_NULL = 1,       /* a NULL pointer */
    EST_E_ALPHA = 2,      /* alpha outside (0, 1] */
    EST_E_BETA = 3,       /* beta outside [0, 2] or not below 4 - 2 alpha */
    EST_E_DT = 4,         /* control period outside 100..500000 us */
    EST_E_T = 5,          /* sensor period below the control period or above 10 s */
    EST_E_ACC_LSB = 6     /* accelerometer LSB <= 0 */
} est_status_t;

typedef struct {
    int32_t alpha_q16;
    int32_t beta_q16;
    uint32_t dt_us;           /* control period */
    uint32_t meas_period_us;  /* sensor period T */
    int32_t acc_lsb_q16;      /* um/s^2 per count, Q16 */
    int32_t acc_offset_um_s2; /* added to raw * lsb (g for a specific-force word) */
} est_params_t;

typedef struct {
    int32_t alpha_q16;
    int32_t kv_q16;           /* beta / T, 1/s Q16 */
    int32_t dt_q31;           /* dt, s Q31 */
    int32_t acc_lsb_q16;
    int64_t acc_offset_q16;   /* um/s^2 Q16 */
} est_config_t;

typedef enum {
    EST_SAT_Z = 0,            /* z clamped */
    EST_SAT_V,                /* v clamped */
    EST_SAT_PRODUCT,          /* a product saturated */
    EST_SAT_COUNT
} est_sat_id_t;

typedef struct {
    int64_t z_q16;            /* um Q16 */
    int64_t v_q16;            /* um/s Q16 */
    uint32_t initialised;     /* 0 until the first measurement */
    uint32_t sat_events[EST_SAT_COUNT];
} est_state_t;

typedef struct {
    uint32_t meas_valid;      /* 1: a new depth measurement arrived for this step */
    int32_t meas_um;          /* the measurement, um */
    uint32_t acc_valid;       /* 1: acc_raw holds this step's accelerometer word */
    int32_t acc_raw;          /* the accelerometer's z word, counts (int16 range) */
} est_input_t;

typedef struct {
    int32_t depth_um;
    int32_t velocity_um_s;
    uint32_t valid;           /* 0 before the first measurement */
} est_output_t;

/* Validates *p and fills *cfg (untouched on refusal). Configure time only (divisions). */
est_status_t est_configure(est_config_t *cfg, const est_params_t *p);
/* z = v = 0, not initialised, counters 0. */
void est_reset(est_state_t *st);
/* One control step: predict, then correct if in->meas_valid. cfg must be one that
 * est_configure accepted. */
void est_step(const est_config_t *cfg, est_state_t *st, const est_input_t *in, est_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_DEPTH_EST_H */
