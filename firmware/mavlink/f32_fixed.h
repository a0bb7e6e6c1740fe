/* Float-free conversions between IEEE-754 binary32 bit patterns (the float fields of MAVLink
 * messages: PARAM_VALUE, PARAM_SET, COMMAND_LONG, telemetry) and the board's fixed-point
 * integers. Integer operations only: no float type is used, so no FPU instruction and no
 * soft-float helper can appear on any target.
 *
 * A fixed-point format is a rational scale: raw = value * num / den * 2^exp2, with
 * 1 <= num, den <= 10^9 and -64 <= exp2 <= 64. Examples: force N -> uN {1000000, 1, 0};
 * mass kg Q16 {1, 1, 16}; drag N s^2/m^2 -> uN s^2/um^2 Q36 {1, 1000000, 36}.
 *
 *   float -> fixed: the exact value, rounded to nearest with ties away from zero (the host's
 *                   quantisation rule), saturated to int32; NaN and infinities refused.
 *   fixed -> float: the float nearest to raw * den / (num * 2^exp2), ties to even (what one
 *                   correctly rounded IEEE-754 operation gives). In the allowed scale range
 *                   the result is always a normal float (2^-94 < |value| < 2^126). */
#ifndef AFSMC_MAVLINK_F32_FIXED_H
#define AFSMC_MAVLINK_F32_FIXED_H

#include <stdint.h>

typedef enum {
    AFSMC_F32_OK = 0,
    AFSMC_F32_SATURATED = 1,  /* out of int32 range: *out holds INT32_MAX or INT32_MIN */
    AFSMC_F32_NOT_FINITE = 2, /* NaN or infinity: *out left untouched */
    AFSMC_F32_BAD_SCALE = 3   /* num, den or exp2 outside the documented range: *out untouched */
} afsmc_f32_status_t;

typedef struct {
    uint32_t num;
    uint32_t den;
    int32_t exp2;
} afsmc_fx_scale_t;

#define AFSMC_F32_SCALE_MAX 1000000000u
#define AFSMC_F32_EXP2_MIN (-64)
#define AFSMC_F32_EXP2_MAX 64

afsmc_f32_status_t afsmc_f32_to_i32(uint32_t bits, const afsmc_fx_scale_t *scale, int32_t *out);

/* Returns the binary32 bit pattern; 0 (positive zero) for raw == 0 or a bad scale. */
uint32_t afsmc_i32_to_f32(int32_t raw, const afsmc_fx_scale_t *scale);

/* Non-zero if the bit pattern is finite (not a NaN or an infinity). */
int afsmc_f32_is_finite(uint32_t bits);

#endif
