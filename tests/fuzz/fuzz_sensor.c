/* fuzz_sensor.c - libFuzzer target: the sensor mode's chain as board_step runs it, the Bar30
 * driver (ms5837.c) -> the plausibility and liveness checks (sensor_health.c) -> the alpha-beta
 * estimator (depth_est.c), on arbitrary PROM words, arbitrary configuration words and
 * arbitrary D1/D2 conversions and accelerometer words for as many steps as the input holds.
 *
 * Each module is checked against its header's contract after every call, with an independent
 * reference computed here in 128-bit integers:
 *   ms5837_prom_check   OK exactly when C0's CRC nibble is the CRC-4; the CRC is 0..15
 *   ms5837_compensate   a documented code; *out untouched on ADC_ZERO / ADC_RANGE; otherwise
 *                       |dT| < 2^25, |P| < 2^25, |TEMP| < 2^19 (the overflow contract), and
 *                       OK exactly when P2 is in 0..300000 and TEMP2 in -4000..8500
 *   ms5837_depth_*      refused: cfg untouched; accepted: the gain is round(2^16 10^7 / (rho g));
 *                       depth_um is round(dP gain / 2^16) (ties away), saturated, *sat set
 *                       exactly when it saturated
 *   sh_check / sh_lost  the verdict a reference model of the rules gives (stuck run, gate
 *                       against the estimate or the held conversion, timeout, latch); in
 *                       particular a used conversion is never beyond the gate
 *   est_configure       refused: cfg untouched; accepted: the documented dt_q31 and beta / T
 *   est_step            z and v in the int32 range (Q16); valid exactly once a measurement was
 *                       given; outputs the rounded state; and, in a step where no saturation
 *                       was counted, exactly the header's predict / correct equations.
 * Input: [mode] [configuration per the mode bits] then 9-byte step records
 *   [op] [D1: 3 bytes LE] [D2: 3 bytes LE] [acc: int16 LE]
 *   op bit 0: the accelerometer word is valid; bit 1: a reset (ARM) before this step;
 *   bit 2: D1 and D2 get bit 24 (words out of the ADC's range); bits 3..6: board time advances
 *   by that many control periods; bit 7: and by 2^31 us more (a wrap of the board clock).
 * D1 = D2 = 0 is no conversion in this step (the board's rule).
 * mode bit 0: all seven PROM words from the input (else the datasheet's, word k replaced by
 * the next byte's index and word); bit 1: C0's CRC nibble fixed to the words' CRC (else kept,
 * and the chain runs on a PROM that failed its check, as the compensation's contract allows);
 * bit 2: the estimator's six words from the input (else the board's defaults); bit 3: the
 * health parameters from the input (else the defaults); bit 4: density and surface pressure
 * from the input (else 1025 kg/m^3 and 1013.3 mbar). */
#include <string.h>

#include "depth_est.h"
#include "fuzz_common.h"
#include "ms5837.h"
#include "sensor_health.h"

__extension__ typedef __int128 i128;

/* round(x / 2^n), ties away from zero (the modules' documented rounding) */
static i128 rnd(i128 x, unsigned n)
{
    i128 h = (i128)1 << (n - 1u);
    return x >= 0 ? (x + h) >> n : -((-x + h) >> n);
}

static i128 fl(i128 x, unsigned n) /* floor(x / 2^n) */
{
    i128 d = (i128)1 << n;
    i128 q = x / d;
    return (x % d != 0 && x < 0) ? q - 1 : q;
}

static uint16_t fuzz_u16(fuzz_in_t *f)
{
    uint16_t lo = fuzz_u8(f);
    return (uint16_t)(lo | (uint16_t)((uint16_t)fuzz_u8(f) << 8u));
}

static uint32_t fuzz_u24(fuzz_in_t *f)
{
    uint32_t v = fuzz_u8(f);
    v |= (uint32_t)fuzz_u8(f) << 8u;
    return v | ((uint32_t)fuzz_u8(f) << 16u);
}

#define Z_LIM ((i128)INT32_MAX * 65536)

/* The reference of sensor_health.h's rules (kept apart from the module's state). */
typedef struct {
    uint32_t last_d1;
    uint32_t repeats;
    int have_d1;
    int32_t prev_um;
    int have_prev;
    uint32_t last_used_us;
    int lost;
} ref_sh_t;

static int beyond(int32_t a, int32_t b, uint32_t gate)
{
    i128 d = (i128)a - (i128)b;
    return (d < 0 ? -d : d) > (i128)gate;
}

static sh_verdict_t ref_check(ref_sh_t *r, const sh_params_t *p, uint32_t d1, int32_t z, bool ev,
                              int32_t ez)
{
    int had = r->have_prev;
    int32_t prev = r->prev_um;
    r->repeats = (r->have_d1 && d1 == r->last_d1) ? (r->repeats == UINT32_MAX ? r->repeats : r->repeats + 1u) : 0u;
    r->last_d1 = d1;
    r->have_d1 = 1;
    if (p->stuck_n != 0u && r->repeats >= p->stuck_n) {
        return SH_STUCK;
    }
    r->prev_um = z;
    r->have_prev = 1;
    if (p->gate_um == 0u) {
        return SH_USE;
    }
    if (ev) {
        return beyond(z, ez, p->gate_um) ? SH_IMPLAUSIBLE : SH_USE;
    }
    if (!had) {
        return SH_HELD;
    }
    return beyond(z, prev, p->gate_um) ? SH_IMPLAUSIBLE : SH_USE;
}

static void check_compensate(const uint16_t prom[MS5837_PROM_WORDS], uint32_t d1, uint32_t d2,
                             ms5837_status_t rc, const ms5837_result_t *r, const ms5837_result_t *before)
{
    if (d1 == 0u || d2 == 0u) {
        FUZZ_CHECK(rc == MS5837_E_ADC_ZERO);
        FUZZ_CHECK(memcmp(r, before, sizeof(*r)) == 0);
        return;
    }
    if (d1 > MS5837_ADC_MAX || d2 > MS5837_ADC_MAX) {
        FUZZ_CHECK(rc == MS5837_E_ADC_RANGE);
        FUZZ_CHECK(memcmp(r, before, sizeof(*r)) == 0);
        return;
    }
    FUZZ_CHECK(rc == MS5837_OK || rc == MS5837_E_RANGE);
    /* the overflow contract (ms5837.h): the first run of this target found P2 beyond the
     * 2^25 an earlier note claimed (tests/fuzz/regressions/sensor/) */
    FUZZ_CHECK(r->d_t > -(1 << 25) && r->d_t < (1 << 25));
    FUZZ_CHECK(r->p_dmbar > -(1 << 26) && r->p_dmbar < (1 << 26));
    FUZZ_CHECK(r->p1_dmbar > -(1 << 23) && r->p1_dmbar < (1 << 23));
    FUZZ_CHECK(r->temp_cdeg > -(1 << 18) && r->temp_cdeg < (1 << 18));
    FUZZ_CHECK(r->temp1_cdeg > -(1 << 18) && r->temp1_cdeg < (1 << 18));
    FUZZ_CHECK((rc == MS5837_OK) ==
               (r->p_dmbar >= 0 && r->p_dmbar <= MS5837_P_MAX_DMBAR && r->temp_cdeg >= MS5837_TEMP_MIN_CDEG &&
                r->temp_cdeg <= MS5837_TEMP_MAX_CDEG));
    {
        /* the datasheet's first order, in 128 bits */
        i128 dt = (i128)d2 - (i128)prom[5] * 256;
        i128 temp = 2000 + fl(dt * prom[6], 23u);
        i128 off = (i128)prom[2] * 65536 + fl((i128)prom[4] * dt, 7u);
        i128 sens = (i128)prom[1] * 32768 + fl((i128)prom[3] * dt, 8u);
        FUZZ_CHECK((i128)r->d_t == dt && (i128)r->temp1_cdeg == temp);
        FUZZ_CHECK((i128)r->off == off && (i128)r->sens == sens);
        i128 dtemp = temp - 2000, ti, offi, senst;
        FUZZ_CHECK((i128)r->p1_dmbar == fl(fl((i128)d1 * sens, 21u) - off, 13u));
        /* and the 30BA's second order */
        if (temp < 2000) {
            ti = fl(3 * dt * dt, 33u);
            offi = fl(3 * dtemp * dtemp, 1u);
            senst = fl(5 * dtemp * dtemp, 3u);
            if (temp < -1500) {
                offi += 7 * (temp + 1500) * (temp + 1500);
                senst += 4 * (temp + 1500) * (temp + 1500);
            }
        } else {
            ti = fl(2 * dt * dt, 37u);
            offi = fl(dtemp * dtemp, 4u);
            senst = 0;
        }
        FUZZ_CHECK((i128)r->temp_cdeg == temp - ti);
        FUZZ_CHECK((i128)r->p_dmbar == fl(fl((i128)d1 * (sens - senst), 21u) - (off - offi), 13u));
    }
}

static void check_depth(const ms5837_depth_cfg_t *dc, int32_t p, int32_t z, int sat)
{
    i128 want = rnd(((i128)p - dc->surface_dmbar) * dc->gain_q16, 16u);
    int clamp = want > INT32_MAX || want < INT32_MIN;
    if (want > INT32_MAX) {
        want = INT32_MAX;
    } else if (want < INT32_MIN) {
        want = INT32_MIN;
    }
    FUZZ_CHECK((i128)z == want);
    FUZZ_CHECK(sat == clamp);
}

/* one est_step against the header's equations (exact when no saturation was counted) */
static void check_est(const est_config_t *c, const est_state_t *b, const est_state_t *a, const est_input_t *in,
                      const est_output_t *o)
{
    unsigned k, sat = 0u;
    FUZZ_CHECK((i128)a->z_q16 <= Z_LIM && (i128)a->z_q16 >= -Z_LIM - 65536);
    FUZZ_CHECK((i128)a->v_q16 <= Z_LIM && (i128)a->v_q16 >= -Z_LIM - 65536);
    FUZZ_CHECK(a->initialised == ((b->initialised != 0u || in->meas_valid != 0u) ? 1u : 0u));
    FUZZ_CHECK(o->valid == a->initialised);
    FUZZ_CHECK((i128)o->depth_um == rnd(a->z_q16, 16u));
    FUZZ_CHECK((i128)o->velocity_um_s == rnd(a->v_q16, 16u));
    if (a->initialised == 0u) {
        FUZZ_CHECK(o->depth_um == 0 && o->velocity_um_s == 0);
    }
    for (k = 0u; k < (unsigned)EST_SAT_COUNT; k++) {
        FUZZ_CHECK(a->sat_events[k] >= b->sat_events[k]);
        sat |= a->sat_events[k] != b->sat_events[k];
    }
    if (sat == 0u) {
        i128 z = b->z_q16, v = b->v_q16;
        if (b->initialised != 0u) {
            i128 dv = 0;
            if (in->acc_valid != 0u) {
                i128 acc = (i128)in->acc_raw * c->acc_lsb_q16 + c->acc_offset_q16;
                dv = rnd(acc * c->dt_q31, 31u);
            }
            z += rnd((2 * v + dv) * c->dt_q31, 32u);
            v += dv;
        }
        if (in->meas_valid != 0u) {
            i128 y = (i128)in->meas_um * 65536;
            if (b->initialised == 0u) {
                z = y;
                v = 0;
            } else {
                i128 r = y - z;
                z += rnd(r * c->alpha_q16, 16u);
                v += rnd(r * c->kv_q16, 16u);
            }
        }
        FUZZ_CHECK((i128)a->z_q16 == z && (i128)a->v_q16 == v);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* the datasheet's C1..C6 with version 0x1A (host/afsmc/sensors/ms5837.py DEFAULT_PROM) */
    uint16_t prom[MS5837_PROM_WORDS] = {0x9340u, 34982u, 36352u, 20328u, 22354u, 26646u, 26146u};
    est_params_t ep = {19661, 2621, 2000u, 20000u, 153229 * 256, EST_G_UM_S2};
    sh_params_t sp = {200000u, 500000u, 24u};
    uint32_t density = 1025000u;
    int32_t surface = 10133;
    ms5837_depth_cfg_t dc, dc0;
    est_config_t ec, ec0;
    est_state_t es;
    sh_state_t sh;
    ref_sh_t ref;
    fuzz_in_t in = {data, size, 0u};
    uint8_t mode = fuzz_u8(&in);
    uint8_t crc;
    ms5837_status_t prc;
    unsigned i;
    uint32_t now = 0u;
    bool fresh = true;
    bool est_valid = false;
    int32_t est_depth = 0;

    if ((mode & 1u) != 0u) {
        for (i = 0u; i < MS5837_PROM_WORDS; i++) {
            prom[i] = fuzz_u16(&in);
        }
    } else {
        unsigned k = fuzz_u8(&in) % (MS5837_PROM_WORDS + 1u); /* 7: none replaced */
        uint16_t w = fuzz_u16(&in);
        if (k < MS5837_PROM_WORDS) {
            prom[k] = w;
        }
    }
    if ((mode & 2u) != 0u) {
        prom[0] = (uint16_t)((prom[0] & 0x0FFFu) | ((unsigned)ms5837_crc4(prom) << 12));
    }
    crc = 0xFFu;
    prc = ms5837_prom_check(prom, &crc);
    FUZZ_CHECK(crc <= 15u);
    FUZZ_CHECK((prc == MS5837_OK) == (((unsigned)prom[0] >> 12) == crc));
    FUZZ_CHECK(prc == MS5837_OK || prc == MS5837_E_CRC);
    FUZZ_CHECK((mode & 2u) == 0u || prc == MS5837_OK);
    if ((mode & 4u) != 0u) {
        ep.alpha_q16 = fuzz_i32(&in);
        ep.beta_q16 = fuzz_i32(&in);
        ep.dt_us = fuzz_u32(&in);
        ep.meas_period_us = fuzz_u32(&in);
        ep.acc_lsb_q16 = fuzz_i32(&in);
        ep.acc_offset_um_s2 = fuzz_i32(&in);
    }
    if ((mode & 8u) != 0u) {
        sp.timeout_us = fuzz_u32(&in);
        sp.gate_um = fuzz_u32(&in);
        sp.stuck_n = fuzz_u32(&in);
    }
    if ((mode & 16u) != 0u) {
        density = fuzz_u32(&in);
        surface = fuzz_i32(&in);
    }

    memset(&dc, 0x5A, sizeof(dc));
    dc0 = dc;
    switch (ms5837_depth_configure(&dc, density, surface)) {
    case MS5837_OK:
        FUZZ_CHECK(density >= MS5837_DENSITY_MIN_G_M3 && density <= MS5837_DENSITY_MAX_G_M3);
        FUZZ_CHECK(surface >= 0 && surface <= MS5837_P_MAX_DMBAR);
        FUZZ_CHECK(dc.surface_dmbar == surface);
        {
            /* round(2^16 10^15 / (density 980665)) */
            i128 num = (i128)65536 * 1000000000000000LL, den = (i128)density * 980665;
            FUZZ_CHECK((i128)dc.gain_q16 == (2 * num + den) / (2 * den));
        }
        break;
    case MS5837_E_DENSITY:
        FUZZ_CHECK(density < MS5837_DENSITY_MIN_G_M3 || density > MS5837_DENSITY_MAX_G_M3);
        FUZZ_CHECK(memcmp(&dc, &dc0, sizeof(dc)) == 0);
        return 0;
    case MS5837_E_SURFACE:
        FUZZ_CHECK(surface < 0 || surface > MS5837_P_MAX_DMBAR);
        FUZZ_CHECK(memcmp(&dc, &dc0, sizeof(dc)) == 0);
        return 0;
    case MS5837_E_NULL:
    case MS5837_E_CRC:
    case MS5837_E_ADC_ZERO:
    case MS5837_E_ADC_RANGE:
    case MS5837_E_RANGE:
    default:
        FUZZ_CHECK(0);
        return 0;
    }

    memset(&ec, 0xA5, sizeof(ec));
    ec0 = ec;
    if (est_configure(&ec, &ep) != EST_OK) {
        FUZZ_CHECK(memcmp(&ec, &ec0, sizeof(ec)) == 0);
        return 0;
    }
    FUZZ_CHECK(ep.alpha_q16 > 0 && ep.alpha_q16 <= EST_ALPHA_ONE_Q16);
    FUZZ_CHECK(ep.beta_q16 >= 0 && ep.beta_q16 <= 2 * EST_ALPHA_ONE_Q16);
    FUZZ_CHECK((int64_t)ep.beta_q16 < 4 * (int64_t)EST_ALPHA_ONE_Q16 - 2 * (int64_t)ep.alpha_q16);
    FUZZ_CHECK(ep.dt_us >= EST_DT_MIN_US && ep.dt_us <= EST_DT_MAX_US);
    FUZZ_CHECK(ep.meas_period_us >= ep.dt_us && ep.meas_period_us <= EST_T_MAX_US);
    FUZZ_CHECK(ep.acc_lsb_q16 > 0);
    FUZZ_CHECK((i128)ec.dt_q31 == ((((i128)ep.dt_us << 32) + 1000000) / 2000000));
    FUZZ_CHECK((i128)ec.kv_q16 == ((i128)ep.beta_q16 * 2000000 + ep.meas_period_us) / (2 * (i128)ep.meas_period_us));
    FUZZ_CHECK(ec.dt_q31 > 0 && ec.kv_q16 >= 0);

    est_reset(&es);
    memset(&sh, 0, sizeof(sh)); /* board_init zeroes the board */
    memset(&ref, 0, sizeof(ref));
    while (fuzz_more(&in)) {
        uint8_t op = fuzz_u8(&in);
        uint32_t d1 = fuzz_u24(&in), d2 = fuzz_u24(&in);
        int32_t acc = (int32_t)fuzz_u16(&in) - 32768; /* the int16 range */
        est_input_t ei;
        est_output_t eo;
        est_state_t before;
        int used = 0;
        bool lost;
        if ((op & 4u) != 0u) {
            d1 |= 1u << 24;
            d2 |= 1u << 24;
        }
        now += ep.dt_us * ((op >> 3) & 15u);
        if ((op & 128u) != 0u) {
            now += 0x80000000u;
        }
        if ((op & 2u) != 0u) {
            est_reset(&es);
            fresh = true;
            est_valid = false;
            est_depth = 0;
        }
        if (fresh) {
            sh_reset(&sh, now);
            ref.have_prev = 0;
            ref.prev_um = 0;
            ref.last_used_us = now;
            ref.lost = 0;
            fresh = false;
        }
        ei.meas_valid = 0u;
        ei.meas_um = 0;
        ei.acc_valid = (op & 1u) != 0u ? 1u : 0u;
        ei.acc_raw = acc;
        if (d1 != 0u || d2 != 0u) {
            ms5837_result_t r, r0;
            ms5837_status_t rc;
            memset(&r, 0x3C, sizeof(r));
            r0 = r;
            rc = ms5837_compensate(prom, d1, d2, &r);
            check_compensate(prom, d1, d2, rc, &r, &r0);
            if (rc == MS5837_OK) {
                bool sat = false;
                int32_t z = ms5837_depth_um(&dc, r.p_dmbar, &sat);
                sh_verdict_t v, want;
                check_depth(&dc, r.p_dmbar, z, sat);
                want = ref_check(&ref, &sp, d1, z, est_valid, est_depth);
                v = sh_check(&sh, &sp, d1, z, est_valid, est_depth);
                FUZZ_CHECK(v == want);
                if (v == SH_USE) {
                    /* never a depth beyond the gate reaches the estimator */
                    FUZZ_CHECK(sp.gate_um == 0u || !est_valid || !beyond(z, est_depth, sp.gate_um));
                    ei.meas_valid = 1u;
                    ei.meas_um = z;
                    used = 1;
                }
            }
        }
        lost = sh_lost(&sh, &sp, used != 0, now);
        {
            uint32_t d = now - ref.last_used_us;
            if (used || d > 0x7FFFFFFFu) {
                ref.last_used_us = now;
            } else if (sp.timeout_us != 0u && d > sp.timeout_us) {
                ref.lost = 1;
            }
        }
        FUZZ_CHECK(lost == (ref.lost != 0));
        FUZZ_CHECK(!lost || sp.timeout_us != 0u);
        if (lost) {
            continue; /* the board: FAILSAFE, no estimator step, until a reset */
        }
        before = es;
        est_step(&ec, &es, &ei, &eo);
        check_est(&ec, &before, &es, &ei, &eo);
        est_valid = eo.valid != 0u;
        est_depth = eo.depth_um;
    }
    return 0;
}
