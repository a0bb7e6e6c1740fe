/*
 * thrust_map.h - the AFSMC's heave force -> the ESC command of the vertical thrusters, through
 * an inverse thrust curve held as parameters. Freestanding C99: no float, no heap, no
 * division per step (the segment slopes are formed at configure time).
 *
 * The curve of ONE thruster, per side, as THR_NPTS points (pulse width, thrust):
 *     forward: us_fwd[0] < us_fwd[1] < ... (us_fwd[0] > 1500: the upper edge of the dead
 *              band), thrust_fwd_mN[0] < thrust_fwd_mN[1] < ... (>= 0)
 *     reverse: us_rev[0] > us_rev[1] > ... (us_rev[0] < 1500: the lower edge of the dead
 *              band), thrust_rev_mN[0] < thrust_rev_mN[1] < ... (magnitudes, >= 0)
 * `count` thrusters share the heave force equally, so the total force of point i is
 * count * thrust[i]. For a force u (uN, positive down as the core's u):
 *     |u| <  f_min              -> 1500 us (neutral; a dead zone on the demand)
 *     u  >= f_min               -> the forward curve inverted: piecewise linear between its
 *                                  points, us_fwd[0] for u at or below its first thrust (the
 *                                  dead-band jump), us_fwd[last] above its last (saturated)
 *     u  <= -f_min              -> the reverse curve, likewise
 * Formats: u int32 uN; thrust points int32 mN per thruster; pulse widths uint16 us in
 * 1100..1900 (neutral 1500); slopes uint32 us per uN Q32 (|slope| <= 800 / 1e5 us/uN < 2^25
 * raw, because neighbouring thrust points must be >= THR_MIN_GAP_MN apart).
 * Rounding: us = round(us[i] + (u - F[i]) slope[i]) with ties away from neutral, from the
 * exact 96-bit product (fx_mul_u64_u32_rshift); the slope's own rounding is <= 2^-33 us/uN,
 * i.e. <= dF 2^-33 us over a segment of dF uN (0.002 us for a 20 N segment), and the offset
 * is clamped to its segment, so the command never leaves [us[i], us[i+1]].
 * Overflow contract: none possible (|u - F[i]| < 2^33, slope < 2^25: product < 2^58); above
 * the curve's last point the command is clamped to its end and counted (saturated = 1).
 */
#ifndef AFSMC_THRUST_MAP_H
#define AFSMC_THRUST_MAP_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define THR_NPTS 6
#define THR_US_MIN 1100
#define THR_US_MAX 1900
#define THR_US_NEUTRAL 1500
#define THR_MIN_GAP_MN 100       /* neighbouring thrust points at least 0.1 N apart */
#define THR_COUNT_MAX 8u
#define THR_THRUST_MAX_MN 1000000 /* 1 kN per thruster: the curve's plausibility bound */

typedef enum {
    THR_OK = 0,
    THR_E_NULL = 1,          /* a NULL pointer */
    THR_E_COUNT = 2,         /* count outside 1..THR_COUNT_MAX */
    THR_E_US_RANGE = 3,      /* a pulse width outside 1100..1900 */
    THR_E_DEADBAND = 4,      /* us_fwd[0] <= 1500 or us_rev[0] >= 1500 */
    THR_E_US_ORDER = 5,      /* pulse widths not strictly monotonic away from neutral */
    THR_E_THRUST_ORDER = 6,  /* thrusts not strictly increasing by >= THR_MIN_GAP_MN */
    THR_E_THRUST_RANGE = 7,  /* a thrust below 0 or above THR_THRUST_MAX_MN */
    THR_E_FMIN = 8           /* f_min_uN < 0 */
} thr_status_t;

typedef struct {
    uint16_t us_fwd[THR_NPTS];
    int32_t thrust_fwd_mN[THR_NPTS];
    uint16_t us_rev[THR_NPTS];
    int32_t thrust_rev_mN[THR_NPTS];
    uint32_t count;              /* vertical thrusters sharing the force */
    int32_t f_min_uN;            /* dead zone on |u| (0: none) */
} thr_params_t;

typedef struct {
    int64_t f_uN[2][THR_NPTS];   /* total force of each point, uN: [0] forward, [1] reverse */
    uint16_t us[2][THR_NPTS];
    uint32_t slope_q32[2][THR_NPTS - 1]; /* |d us / d u| of each segment, us/uN Q32 */
    int32_t f_min_uN;
} thr_config_t;

typedef struct {
    uint16_t esc_us;             /* the ESC command, 1100..1900 */
    uint16_t saturated;          /* 1: u beyond the curve's last point (clamped) */
    int32_t side;                /* +1 forward, -1 reverse, 0 neutral */
} thr_output_t;

/* Validates *p (each refusal its own code; *bad_index, if not NULL, gets the index of the
 * offending point, or -1) and fills *cfg (untouched on refusal). Configure time only. */
thr_status_t thr_configure(thr_config_t *cfg, const thr_params_t *p, int32_t *bad_index);
/* The command for a total heave force u_uN. cfg must be one thr_configure accepted. */
void thr_map(const thr_config_t *cfg, int32_t u_uN, thr_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_THRUST_MAP_H */
