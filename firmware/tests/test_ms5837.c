/* test_ms5837.c - the MS5837-30BA module against the datasheet's worked example (MS5837-30BA
 * rev C2 12/2019, p. 11) and against values worked out by hand (Python big integers, floor
 * division, in the comments) for the second-order branches and the edges. */
#include "ctest.h"
#include "ms5837.h"

/* the datasheet's example PROM; C0 = CRC 9 << 12 | version 0x1A << 5 (a 30BA's word 0) */
static const uint16_t DS[7] = {0x9340u, 34982u, 36352u, 20328u, 22354u, 26646u, 26146u};

CASE(datasheet_example_first_order_matches_the_printed_values)
{
    ms5837_result_t r;
    ms5837_status_t rc = ms5837_compensate(DS, 4958179u, 6815414u, &r);
    CHECK(rc == MS5837_OK, "rc %d", (int)rc);
    CHECK(r.d_t == -5962, "dT %d", (int)r.d_t);
    CHECK(r.temp1_cdeg == 1981, "TEMP %d (datasheet 1981 = 19.81 C)", (int)r.temp1_cdeg);
    CHECK(r.sens == 1145816755LL, "SENS %lld", (long long)r.sens);
    /* the datasheet prints 2381326464: 36352 2^16 + floor(22354 (-5962) / 2^7)
     * = 2382364672 - 1041208 = 2381323464 (a digit typo in the datasheet) */
    CHECK(r.off == 2381323464LL, "OFF %lld", (long long)r.off);
    CHECK(r.p1_dmbar == 39998, "P %d (datasheet 39998 = 3999.8 mbar)", (int)r.p1_dmbar);
}

CASE(datasheet_example_second_order_changes_nothing_printed)
{
    /* TEMP = 1981 < 2000: Ti = floor(3 5962^2 / 2^33) = 0, OFFi = floor(3 19^2 / 2) = 541,
     * SENSi = floor(5 19^2 / 8) = 225: P2 = 39998 still, TEMP2 = 1981 */
    ms5837_result_t r;
    (void)ms5837_compensate(DS, 4958179u, 6815414u, &r);
    CHECK(r.temp_cdeg == 1981 && r.p_dmbar == 39998, "TEMP2 %d P2 %d", (int)r.temp_cdeg, (int)r.p_dmbar);
}

CASE(cold_water_uses_the_low_temperature_second_order_terms)
{
    /* D2 = 6000000: dT = -821376, TEMP = -561, P = 38694; TEMP2 = -796, P2 = 38712 */
    ms5837_result_t r;
    ms5837_status_t rc = ms5837_compensate(DS, 4958179u, 6000000u, &r);
    CHECK(rc == MS5837_OK, "rc %d", (int)rc);
    CHECK(r.d_t == -821376 && r.temp1_cdeg == -561 && r.p1_dmbar == 38694,
          "%d %d %d", (int)r.d_t, (int)r.temp1_cdeg, (int)r.p1_dmbar);
    CHECK(r.temp_cdeg == -796 && r.p_dmbar == 38712, "TEMP2 %d P2 %d", (int)r.temp_cdeg, (int)r.p_dmbar);
}

CASE(below_minus_15_c_adds_the_very_low_temperature_terms)
{
    /* D2 = 5200000: TEMP = -3054 (< -1500), P = 37416; TEMP2 = -3972 (-39.72 C, just
     * inside the rated range), P2 = 36761 */
    ms5837_result_t r;
    ms5837_status_t rc = ms5837_compensate(DS, 4958179u, 5200000u, &r);
    CHECK(rc == MS5837_OK, "rc %d", (int)rc);
    CHECK(r.temp1_cdeg == -3054 && r.p1_dmbar == 37416, "%d %d", (int)r.temp1_cdeg, (int)r.p1_dmbar);
    CHECK(r.temp_cdeg == -3972 && r.p_dmbar == 36761, "TEMP2 %d P2 %d", (int)r.temp_cdeg, (int)r.p_dmbar);
}

CASE(warm_water_uses_the_high_temperature_second_order_terms)
{
    /* D2 = 7600000: dT = 778624, TEMP = 4426, P = 41252; TEMP2 = 4418, P2 = 41297 */
    ms5837_result_t r;
    ms5837_status_t rc = ms5837_compensate(DS, 4958179u, 7600000u, &r);
    CHECK(rc == MS5837_OK, "rc %d", (int)rc);
    CHECK(r.temp1_cdeg == 4426 && r.p1_dmbar == 41252, "%d %d", (int)r.temp1_cdeg, (int)r.p1_dmbar);
    CHECK(r.temp_cdeg == 4418 && r.p_dmbar == 41297, "TEMP2 %d P2 %d", (int)r.temp_cdeg, (int)r.p_dmbar);
}

CASE(extreme_adc_words_neither_overflow_nor_pass_as_valid)
{
    /* D1 = D2 = 1: TEMP = -19262, P2 = 206964; D1 = D2 = 2^24 - 1: TEMP = 33030, P2 =
     * 1395738. Both out of range (the temperature), with exact values. */
    ms5837_result_t r;
    CHECK(ms5837_compensate(DS, 1u, 1u, &r) == MS5837_E_RANGE, "low");
    CHECK(r.temp1_cdeg == -19262 && r.p1_dmbar == -145395 && r.temp_cdeg == -35512 && r.p_dmbar == 206964,
          "low %d %d %d %d", (int)r.temp1_cdeg, (int)r.p1_dmbar, (int)r.temp_cdeg, (int)r.p_dmbar);
    CHECK(ms5837_compensate(DS, 16777215u, 16777215u, &r) == MS5837_E_RANGE, "high");
    CHECK(r.temp1_cdeg == 33030 && r.p1_dmbar == 1388392 && r.temp_cdeg == 31588 && r.p_dmbar == 1395738,
          "high %d %d %d %d", (int)r.temp1_cdeg, (int)r.p1_dmbar, (int)r.temp_cdeg, (int)r.p_dmbar);
}

CASE(pressure_above_30_bar_is_reported_out_of_range)
{
    /* at the example's temperature D1 = 6500000 gives P = 142830 (14.3 bar), fine;
     * D1 = 16000000 gives P2 = 776435 (77.6 bar; P1 776436), beyond the rated 30 bar */
    ms5837_result_t r;
    CHECK(ms5837_compensate(DS, 6500000u, 6815414u, &r) == MS5837_OK && r.p_dmbar == 142830, "%d", (int)r.p_dmbar);
    CHECK(ms5837_compensate(DS, 16000000u, 6815414u, &r) == MS5837_E_RANGE && r.p_dmbar == 776435, "%d", (int)r.p_dmbar);
}

CASE(zero_and_25_bit_adc_words_are_refused_without_output)
{
    ms5837_result_t r;
    r.p_dmbar = 12345;
    CHECK(ms5837_compensate(DS, 0u, 6815414u, &r) == MS5837_E_ADC_ZERO, "d1 0");
    CHECK(ms5837_compensate(DS, 4958179u, 0u, &r) == MS5837_E_ADC_ZERO, "d2 0");
    CHECK(ms5837_compensate(DS, 16777216u, 6815414u, &r) == MS5837_E_ADC_RANGE, "d1 2^24");
    CHECK(ms5837_compensate(DS, 4958179u, 0xFFFFFFFFu, &r) == MS5837_E_ADC_RANGE, "d2 max");
    CHECK(r.p_dmbar == 12345, "output touched");
    CHECK(ms5837_compensate(0, 1u, 1u, &r) == MS5837_E_NULL, "null prom");
    CHECK(ms5837_compensate(DS, 1u, 1u, 0) == MS5837_E_NULL, "null out");
}

CASE(prom_crc_of_the_example_is_9_and_one_flipped_bit_is_caught)
{
    /* CRC = ((words as one 128-bit number, C0's nibble and word 7 zeroed) >> 4) mod
     * (x^4 + x + 1) over GF(2) = 9, worked out by polynomial division */
    uint16_t p[7];
    uint8_t crc = 0xFFu;
    unsigned w, b;
    CHECK(ms5837_crc4(DS) == 9u, "crc %u", (unsigned)ms5837_crc4(DS));
    CHECK(ms5837_prom_check(DS, &crc) == MS5837_OK && crc == 9u, "check");
    for (w = 0u; w < 7u; w++) {
        for (b = 0u; b < 16u; b++) {
            memcpy(p, DS, sizeof p);
            p[w] = (uint16_t)(p[w] ^ (1u << b));
            CHECK(ms5837_prom_check(p, &crc) == MS5837_E_CRC, "flip word %u bit %u not caught", w, b);
        }
    }
    CHECK(ms5837_prom_check(0, 0) == MS5837_E_NULL, "null");
}

CASE(prom_crc_nibble_itself_is_not_part_of_the_sum)
{
    uint16_t p[7];
    memcpy(p, DS, sizeof p);
    p[0] = (uint16_t)((p[0] & 0x0FFFu) | 0x5000u);
    CHECK(ms5837_crc4(p) == 9u, "crc depends on its own nibble");
    CHECK(ms5837_prom_check(p, 0) == MS5837_E_CRC, "wrong nibble accepted");
}

CASE(depth_gain_for_sea_water_is_994_85_um_per_count)
{
    /* rho = 1025 kg/m^3: 10 Pa / (1025 kg/m^3 9.80665 m/s^2) = 994.8451 um per count;
     * Q16: 2^31 5^14 / (1025000 196133) = 524288000000000 / 8041453 = 65198167.55 -> 65198168 */
    ms5837_depth_cfg_t c;
    CHECK(ms5837_depth_configure(&c, 1025000u, 10132) == MS5837_OK, "configure");
    CHECK(c.gain_q16 == 65198168u, "gain %u", (unsigned)c.gain_q16);
    /* fresh water at 25 C, 997.047 kg/m^3: 1022.7486 um per count; Q16: 2^31 5^14 /
     * (997047 196133) = 67026049.66 -> 67026050 */
    CHECK(ms5837_depth_configure(&c, 997047u, 10132) == MS5837_OK, "configure fresh");
    CHECK(c.gain_q16 == 67026050u, "fresh gain %u", (unsigned)c.gain_q16);
}

CASE(depth_is_zero_at_the_surface_pressure_and_10_m_at_one_more_bar_sea_water)
{
    ms5837_depth_cfg_t c;
    bool sat = false;
    (void)ms5837_depth_configure(&c, 1025000u, 10132);
    CHECK(ms5837_depth_um(&c, 10132, &sat) == 0, "surface");
    /* +1 bar = 10000 counts: 10000 65198168 / 2^16 = 9948450.93 -> 9948451 um (the exact
     * 10^5 Pa / (1025 9.80665) is 9948450.86 um) */
    CHECK(ms5837_depth_um(&c, 20132, &sat) == 9948451, "%d", (int)ms5837_depth_um(&c, 20132, &sat));
    /* one count = 994.845 -> 995 um; minus one -> -995 (above the surface: negative depth) */
    CHECK(ms5837_depth_um(&c, 10133, &sat) == 995, "%d", (int)ms5837_depth_um(&c, 10133, &sat));
    CHECK(ms5837_depth_um(&c, 10131, &sat) == -995, "%d", (int)ms5837_depth_um(&c, 10131, &sat));
    CHECK(!sat, "saturated");
}

CASE(depth_saturates_instead_of_wrapping)
{
    ms5837_depth_cfg_t c;
    bool sat = false;
    (void)ms5837_depth_configure(&c, 900000u, 0);
    CHECK(ms5837_depth_um(&c, INT32_MAX, &sat) == INT32_MAX && sat, "high");
    sat = false;
    CHECK(ms5837_depth_um(&c, INT32_MIN, &sat) == INT32_MIN && sat, "low");
    sat = false;
    /* 30 bar: 300000 counts 1132.7 um = 339.8 m, far inside */
    CHECK(ms5837_depth_um(&c, 300000, &sat) > 339000000 && !sat, "30 bar");
}

CASE(bad_density_and_surface_pressure_are_refused_and_leave_the_config)
{
    ms5837_depth_cfg_t c;
    c.gain_q16 = 7u;
    c.surface_dmbar = 7;
    CHECK(ms5837_depth_configure(&c, 899999u, 10132) == MS5837_E_DENSITY, "low density");
    CHECK(ms5837_depth_configure(&c, 1100001u, 10132) == MS5837_E_DENSITY, "high density");
    CHECK(ms5837_depth_configure(&c, 1025000u, -1) == MS5837_E_SURFACE, "negative surface");
    CHECK(ms5837_depth_configure(&c, 1025000u, 300001) == MS5837_E_SURFACE, "surface > 30 bar");
    CHECK(c.gain_q16 == 7u && c.surface_dmbar == 7, "config touched");
    CHECK(ms5837_depth_configure(0, 1025000u, 0) == MS5837_E_NULL, "null");
}

int main(void)
{
    RUN(datasheet_example_first_order_matches_the_printed_values);
    RUN(datasheet_example_second_order_changes_nothing_printed);
    RUN(cold_water_uses_the_low_temperature_second_order_terms);
    RUN(below_minus_15_c_adds_the_very_low_temperature_terms);
    RUN(warm_water_uses_the_high_temperature_second_order_terms);
    RUN(extreme_adc_words_neither_overflow_nor_pass_as_valid);
    RUN(pressure_above_30_bar_is_reported_out_of_range);
    RUN(zero_and_25_bit_adc_words_are_refused_without_output);
    RUN(prom_crc_of_the_example_is_9_and_one_flipped_bit_is_caught);
    RUN(prom_crc_nibble_itself_is_not_part_of_the_sum);
    RUN(depth_gain_for_sea_water_is_994_85_um_per_count);
    RUN(depth_is_zero_at_the_surface_pressure_and_10_m_at_one_more_bar_sea_water);
    RUN(depth_saturates_instead_of_wrapping);
    RUN(bad_density_and_surface_pressure_are_refused_and_leave_the_config);
    return ctest_summary();
}
