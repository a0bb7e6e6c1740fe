/*
 * ms5837.h - the MS5837-30BA (Blue Robotics Bar30) pressure sensor's integer compensation,
 * its PROM CRC-4, and pressure -> depth. Freestanding C99: no float, no heap, no division
 * in the per-sample functions (the depth gain is formed once, at configure time).
 *
 * Formats and units (the datasheet's, MS5837-30BA rev C2 12/2019, p. 11-12):
 *     D1, D2        uint32 raw 24-bit ADC words (pressure, temperature), 1..2^24-1
 *     C0..C6        uint16 PROM words; C0 bits 15..12 hold the CRC-4, bits 11..5 the version
 *     TEMP          int32 0.01 degC      (2000 = 20.00 degC)
 *     P             int32 0.1 mbar       (39998 = 3999.8 mbar; the 30BA's word, 0..300000
 *                                         over its rated 0..30 bar)
 *     depth         int32 um, positive down, 0 at the surface pressure
 *
 * Rounding. Every division by 2^n in the datasheet's formulas is done as floor(x / 2^n)
 * (an arithmetic right shift, written without a signed shift: fx_floor_shr_s64). This is
 * the rule that reproduces the datasheet's worked example: TEMP = 1981 and SENS = 1145816755
 * (truncation towards zero, C's `/`, gives 1982 and 1145816756). The datasheet prints
 * OFF = 2381326464; the formula gives 2381323464 under either rule (a digit typo in the
 * datasheet: P = 39998 follows from either value).
 *
 * Overflow contract. For any D1, D2 in 0..2^24-1 and any C1..C6 in 0..65535 every
 * intermediate fits int64 (|dT| < 2^25, 3 dT^2 < 2^52; |TEMP - 2000| < 2^18, so the
 * second-order terms are < 2^40 and |OFF2|, |SENS2| < 2^38; |D1 SENS2| < 2^62, the
 * tightest), and the results
 * fit int32: |P1| < 2^23, |TEMP|, |TEMP2| < 2^18, |P2| < 2^26. The second order's P2 can
 * reach 2^26 where the first order's P cannot: its largest magnitude, -61721105 (TEMP2
 * -227368), is at C1 = C4 = 0, C2 = C3 = C5 = C6 = 65535, D1 = 2^24 - 1, D2 = 1 (found by
 * fuzzing, tests/fuzz/fuzz_sensor.c: an earlier version of this note said |P| < 2^25).
 * The functions never overflow and never saturate. Values outside the rated range are
 * reported, not clipped (MS5837_E_RANGE), so a caller can tell a broken conversion from a
 * deep dive.
 */
#ifndef AFSMC_MS5837_H
#define AFSMC_MS5837_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MS5837_PROM_WORDS 7u            /* C0 (CRC, version) .. C6 */
#define MS5837_ADC_MAX 16777215u        /* 2^24 - 1 */
#define MS5837_P_MAX_DMBAR 300000       /* 30 bar, the 30BA's rated range, 0.1 mbar */
#define MS5837_TEMP_MIN_CDEG (-4000)    /* -40.00 degC */
#define MS5837_TEMP_MAX_CDEG 8500       /*  85.00 degC */

typedef enum {
    MS5837_OK = 0,
    MS5837_E_NULL = 1,       /* a NULL pointer */
    MS5837_E_CRC = 2,        /* the PROM's CRC-4 (C0 bits 15..12) does not match its words */
    MS5837_E_ADC_ZERO = 3,   /* D1 or D2 is 0: the ADC was read before its conversion ended */
    MS5837_E_ADC_RANGE = 4,  /* D1 or D2 is above 2^24 - 1 (not a 24-bit word) */
    MS5837_E_RANGE = 5,      /* P or TEMP outside the rated range (values still filled in) */
    MS5837_E_DENSITY = 6,    /* water density outside MS5837_DENSITY_MIN..MAX */
    MS5837_E_SURFACE = 7     /* surface pressure outside 0..MS5837_P_MAX_DMBAR */
} ms5837_status_t;

/* CRC-4 of the PROM (the datasheet's algorithm: C0's CRC nibble and the 8th word taken as 0,
 * 16 bytes MSB first, polynomial x^4 + x + 1). Returns 0..15. */
uint8_t ms5837_crc4(const uint16_t prom[MS5837_PROM_WORDS]);

/* MS5837_OK if C0's CRC nibble matches ms5837_crc4, else MS5837_E_CRC (MS5837_E_NULL for
 * NULL). *crc_computed (may be NULL) receives the computed CRC. */
ms5837_status_t ms5837_prom_check(const uint16_t prom[MS5837_PROM_WORDS], uint8_t *crc_computed);

/* The compensated result of one D1, D2 pair. */
typedef struct {
    int32_t d_t;             /* dT = D2 - C5 2^8, raw counts */
    int32_t temp1_cdeg;      /* first-order TEMP, 0.01 degC */
    int32_t p1_dmbar;        /* first-order P, 0.1 mbar */
    int32_t temp_cdeg;       /* second-order TEMP2, 0.01 degC */
    int32_t p_dmbar;         /* second-order P2, 0.1 mbar (what the depth uses) */
    int64_t off;             /* first-order OFF (datasheet units) */
    int64_t sens;            /* first-order SENS */
} ms5837_result_t;

/* The datasheet's first- and second-order compensation of D1 (pressure) and D2
 * (temperature) with the PROM words. Fills *out for any D1, D2 of 1..2^24-1 (see the
 * overflow contract above). Returns MS5837_E_ADC_ZERO / MS5837_E_ADC_RANGE without touching
 * *out for a bad word; MS5837_E_RANGE (with *out filled) if the second-order P is outside
 * 0..MS5837_P_MAX_DMBAR or TEMP outside -40..85 degC; MS5837_OK otherwise. It does not check
 * the CRC: call ms5837_prom_check once, when the PROM is loaded. */
ms5837_status_t ms5837_compensate(const uint16_t prom[MS5837_PROM_WORDS], uint32_t d1, uint32_t d2,
                                  ms5837_result_t *out);

/* Pressure -> depth. depth = (P - P_surface) / (rho g), g = 9.80665 m/s^2 (exact), as
 *     depth_um = round(dP_dmbar * gain_q16 / 2^16),  ties away from zero,
 * gain_q16 = round(2^16 * 10^7 / (rho g)) um per 0.1 mbar, formed once from rho in g/m^3.
 * (1 count = 0.1 mbar = 10 Pa; rho = 1025 kg/m^3 gives 994.85 um per count.) */
#define MS5837_DENSITY_MIN_G_M3 900000u   /* 900 kg/m^3 */
#define MS5837_DENSITY_MAX_G_M3 1100000u  /* 1100 kg/m^3 */
typedef struct {
    int32_t surface_dmbar;   /* P at depth 0, 0.1 mbar */
    uint32_t gain_q16;       /* um per 0.1 mbar, Q16 (about 6.5e7) */
} ms5837_depth_cfg_t;

/* Validates and fills *cfg (left untouched on refusal): density_g_m3 in
 * MS5837_DENSITY_MIN..MAX_G_M3 (else MS5837_E_DENSITY), surface_dmbar in 0..300000 (else
 * MS5837_E_SURFACE). Uses an iterative division: configure time only. */
ms5837_status_t ms5837_depth_configure(ms5837_depth_cfg_t *cfg, uint32_t density_g_m3,
                                       int32_t surface_dmbar);

/* depth in um for a pressure in 0.1 mbar. Exact to 1/2 um of the Q16 gain's product; the
 * gain's own rounding is <= 2^-17 um per count (< 3 um over 30 bar). Saturates to the int32
 * range (setting *sat when not NULL; it never clears it): |dP| < 2^26 keeps the product
 * below 2^53, and only |dP| above about 2.1e6 counts (210 bar) can reach the clamp. */
int32_t ms5837_depth_um(const ms5837_depth_cfg_t *cfg, int32_t p_dmbar, bool *sat);

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_MS5837_H */
