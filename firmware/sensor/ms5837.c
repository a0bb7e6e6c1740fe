/*
 * ms5837.c - MS5837-30BA compensation, CRC-4 and pressure -> depth (see ms5837.h for the
 * formats, the rounding rule and the overflow contract).
 */
#include "ms5837.h"

#include "afsmc/fixed.h"

uint8_t ms5837_crc4(const uint16_t prom[MS5837_PROM_WORDS])
{
    /* The datasheet's loop over 16 bytes of the 8 words, with C0's CRC nibble and word 7 as
     * zero; a 16-bit remainder register, x^4 + x + 1 placed at bits 16..12 (0x3000). */
    uint32_t rem = 0u;
    unsigned cnt;
    for (cnt = 0u; cnt < 16u; cnt++) {
        uint32_t word = 0u;
        unsigned bit;
        if ((cnt >> 1) < MS5837_PROM_WORDS) {
            word = prom[cnt >> 1];
            if ((cnt >> 1) == 0u) {
                word &= 0x0FFFu;
            }
        }
        rem ^= (cnt & 1u) ? (word & 0x00FFu) : (word >> 8);
        for (bit = 0u; bit < 8u; bit++) {
            rem = (rem & 0x8000u) ? ((rem << 1) ^ 0x3000u) : (rem << 1);
            rem &= 0xFFFFu;
        }
    }
    return (uint8_t)((rem >> 12) & 0x0Fu);
}

ms5837_status_t ms5837_prom_check(const uint16_t prom[MS5837_PROM_WORDS], uint8_t *crc_computed)
{
    uint8_t crc;
    if (prom == 0) {
        return MS5837_E_NULL;
    }
    crc = ms5837_crc4(prom);
    if (crc_computed != 0) {
        *crc_computed = crc;
    }
    return ((unsigned)prom[0] >> 12) == (unsigned)crc ? MS5837_OK : MS5837_E_CRC;
}

/* floor(x / 2^n) for n in 1..63: the datasheet's "/ 2^n" (see ms5837.h, Rounding). */
static int64_t fl(int64_t x, unsigned n)
{
    return fx_floor_shr_s64(x, n);
}

ms5837_status_t ms5837_compensate(const uint16_t prom[MS5837_PROM_WORDS], uint32_t d1, uint32_t d2,
                                  ms5837_result_t *out)
{
    int64_t d_t, temp, off, sens, ti, offi, senst, dtemp, p1, p2, off2, sens2;
    if (prom == 0 || out == 0) {
        return MS5837_E_NULL;
    }
    if (d1 == 0u || d2 == 0u) {
        return MS5837_E_ADC_ZERO;
    }
    if (d1 > MS5837_ADC_MAX || d2 > MS5837_ADC_MAX) {
        return MS5837_E_ADC_RANGE;
    }
    /* first order: |dT| < 2^25; |dT C6| < 2^41; |C4 dT| < 2^41; |D1 SENS| < 2^24 2^34
     * (the bounds of every term: ms5837.h, Overflow contract) */
    d_t = (int64_t)d2 - (int64_t)prom[5] * 256;
    temp = 2000 + fl(d_t * (int64_t)prom[6], 23u);
    off = (int64_t)prom[2] * 65536 + fl((int64_t)prom[4] * d_t, 7u);
    sens = (int64_t)prom[1] * 32768 + fl((int64_t)prom[3] * d_t, 8u);
    p1 = fl(fl((int64_t)d1 * sens, 21u) - off, 13u);

    /* second order (the 30BA's table): every term is a square, >= 0 */
    dtemp = temp - 2000;                        /* |.| < 2^18: squares < 2^36 */
    if (temp < 2000) {
        ti = fl(3 * d_t * d_t, 33u);            /* 3 dT^2 < 2^52 */
        offi = fl(3 * dtemp * dtemp, 1u);
        senst = fl(5 * dtemp * dtemp, 3u);
        if (temp < -1500) {
            int64_t dl = temp + 1500;
            offi += 7 * dl * dl;
            senst += 4 * dl * dl;
        }
    } else {
        ti = fl(2 * d_t * d_t, 37u);
        offi = fl(dtemp * dtemp, 4u);
        senst = 0;
    }
    off2 = off - offi;
    sens2 = sens - senst;                       /* |SENS2| < 2^38: |D1 SENS2| < 2^62 */
    p2 = fl(fl((int64_t)d1 * sens2, 21u) - off2, 13u);

    out->d_t = (int32_t)d_t;
    out->temp1_cdeg = (int32_t)temp;
    out->p1_dmbar = (int32_t)p1;
    out->temp_cdeg = (int32_t)(temp - ti);
    out->p_dmbar = (int32_t)p2;
    out->off = off;
    out->sens = sens;
    if (p2 < 0 || p2 > MS5837_P_MAX_DMBAR || temp - ti < MS5837_TEMP_MIN_CDEG ||
        temp - ti > MS5837_TEMP_MAX_CDEG) {
        return MS5837_E_RANGE;
    }
    return MS5837_OK;
}

ms5837_status_t ms5837_depth_configure(ms5837_depth_cfg_t *cfg, uint32_t density_g_m3,
                                       int32_t surface_dmbar)
{
    /* gain = 2^16 10^7 / (rho g) with rho = density_g_m3 / 1000, g = 980665 / 100000:
     *      = 2^16 10^15 / (density_g_m3 980665) = 2^31 5^14 / (density_g_m3 196133)
     * (10^15 = 2^15 5^15, 980665 = 5 196133): numerator 1.31e19 < 2^64, denominator < 2^38. */
    uint64_t num = ((uint64_t)6103515625u) << 31; /* 5^14 2^31 */
    uint64_t den;
    uint64_t gain;
    if (cfg == 0) {
        return MS5837_E_NULL;
    }
    if (density_g_m3 < MS5837_DENSITY_MIN_G_M3 || density_g_m3 > MS5837_DENSITY_MAX_G_M3) {
        return MS5837_E_DENSITY;
    }
    if (surface_dmbar < 0 || surface_dmbar > MS5837_P_MAX_DMBAR) {
        return MS5837_E_SURFACE;
    }
    den = (uint64_t)density_g_m3 * 196133u;
    gain = fx_udiv_round_u64(num, den);           /* 59.6e6 .. 72.9e6: fits uint32 */
    cfg->surface_dmbar = surface_dmbar;
    cfg->gain_q16 = (uint32_t)gain;
    return MS5837_OK;
}

int32_t ms5837_depth_um(const ms5837_depth_cfg_t *cfg, int32_t p_dmbar, bool *sat)
{
    /* |dP| <= 2^32, gain < 2^27: the product < 2^59, exact in int64 */
    int64_t dp = (int64_t)p_dmbar - (int64_t)cfg->surface_dmbar;
    int64_t prod = dp * (int64_t)cfg->gain_q16;
    return fx_sat_s64_to_s32_i(fx_rshift_round_s64_i(prod, 16u), sat);
}
