/* io_selftest.c - the sensor-mode modules (MS5837 compensation and depth, alpha-beta
 * estimator, thrust map), alone and around the AFSMC core as the board runs them in its
 * sensor mode (sensor_mode_step: the whole step in one image), on a Cortex-M (QEMU: mps2-an386 for M4, microbit for M0+) and,
 * built with -DIO_SELFTEST_HOST, on the host. It checks the datasheet's worked example, the
 * PROM CRC, then runs a fixed, deterministic sequence through all three modules and prints
 * an FNV-1a hash of every output word: equal hashes on host, M0+ and M4 = bit-exact.
 * Exit status 0 only if every check passed. Links with -nostdlib on the MCU: no float
 * helper, no heap (firmware/mcu/check_image.py). */
#include <stdint.h>

#include "afsmc/afsmc.h"
#include "depth_est.h"
#include "ms5837.h"
#include "sensor_health.h"
#include "thrust_map.h"

#ifdef IO_SELFTEST_HOST
#include <stdio.h>
static void out_str(const char *s) { fputs(s, stdout); }
#else
#include "semihost.h"
static void out_str(const char *s) { sh_write0(s); }
#endif

/* the objects the size report names (--state-symbol) */
struct {
    est_state_t est;
    est_config_t est_cfg;
    thr_config_t thr_cfg;
    ms5837_depth_cfg_t depth_cfg;
    est_state_t whole_est;
    afsmc_config_t afsmc_cfg;
    afsmc_state_t afsmc_st;
    sh_params_t sh_par;
    sh_state_t sh;
    uint32_t now_us;
    uint32_t baro_refused;
    bool est_valid;
    int32_t est_depth_um;
} io_selftest_state;

static uint32_t g_hash = 2166136261u;
static uint32_t g_fail;

static void hash_u32(uint32_t v)
{
    unsigned k;
    for (k = 0u; k < 4u; k++) {
        g_hash = (g_hash ^ ((v >> (8u * k)) & 0xffu)) * 16777619u;
    }
}

static void out_u32(uint32_t v)
{
    char buf[11];
    int i = 10;
    buf[i] = '\0';
    do {
        buf[--i] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u && i > 0);
    out_str(&buf[i]);
}

static void check(int ok, const char *what)
{
    if (!ok) {
        g_fail++;
        out_str("io-mcu: FAIL ");
        out_str(what);
        out_str("\n");
    }
}

/* xorshift32: the deterministic "noise" of the sequence */
static uint32_t g_rng = 0x12345678u;
static uint32_t rnd(void)
{
    g_rng ^= g_rng << 13;
    g_rng ^= g_rng >> 17;
    g_rng ^= g_rng << 5;
    return g_rng;
}

/* The sensor words of period k, as both 20 s runs feed them: a conversion (a D1 ramp with
 * noise, D2 with noise) every 10th period, else none (0, 0); an accelerometer word each
 * period. Draws from rnd() in that order. */
static void sensor_words(uint32_t k, uint32_t *d1, uint32_t *d2, int32_t *acc)
{
    *d1 = 0u;
    *d2 = 0u;
    if (k % 10u == 0u) {
        *d1 = 4958179u + k * 3u + (rnd() & 0xffu);
        *d2 = 6815414u + (rnd() & 0x3fu);
    }
    *acc = -16384 + (int32_t)(rnd() & 0x7fu) - 64;
}

/* The sensor-mode modules' share of one control step (what the board runs around the core:
 * compensation and depth when a conversion ended, the estimator, the thrust map). A function
 * of its own so that firmware/mcu/bench.py counts its instructions from entry to entry. */
void io_selftest_step(const uint16_t *prom, uint32_t d1, uint32_t d2, int32_t acc,
                      ms5837_result_t *r, est_input_t *in, est_output_t *eo, thr_output_t *to)
    __attribute__((noinline));
void io_selftest_step(const uint16_t *prom, uint32_t d1, uint32_t d2, int32_t acc,
                      ms5837_result_t *r, est_input_t *in, est_output_t *eo, thr_output_t *to)
{
    in->meas_valid = 0u;
    in->meas_um = 0;
    if (d1 != 0u && ms5837_compensate(prom, d1, d2, r) != MS5837_E_ADC_ZERO) {
        in->meas_valid = 1u;
        in->meas_um = ms5837_depth_um(&io_selftest_state.depth_cfg, r->p_dmbar, 0);
    }
    in->acc_valid = 1u;
    in->acc_raw = acc;
    est_step(&io_selftest_state.est_cfg, &io_selftest_state.est, in, eo);
    thr_map(&io_selftest_state.thr_cfg, (eo->depth_um - 30000000) * 4 + eo->velocity_um_s, to);
}

/* The whole sensor-mode step, as board.c's sensor path runs it (board_step): compensation
 * and depth when a conversion ended, the sensor's health checks (sh_check on the conversion,
 * sh_lost every step), the estimator, the AFSMC core on the estimate, the thrust map of its
 * force. firmware/mcu/bench.py counts it from entry to entry (and io_selftest_mark ends the
 * last count). A lost sensor or an estimator without a depth gives no core step (the
 * board's FAILSAFE and forced zero); the board time advances by one period per call. */
void sensor_mode_step(const uint16_t *prom, uint32_t d1, uint32_t d2, int32_t acc,
                      const afsmc_input_t *sp, ms5837_result_t *r, afsmc_output_t *co,
                      est_output_t *eo, thr_output_t *to) __attribute__((noinline));
void sensor_mode_step(const uint16_t *prom, uint32_t d1, uint32_t d2, int32_t acc,
                      const afsmc_input_t *sp, ms5837_result_t *r, afsmc_output_t *co,
                      est_output_t *eo, thr_output_t *to)
{
    est_input_t ei;
    afsmc_input_t in;
    bool used = false;
    io_selftest_state.now_us += 2000u;
    ei.meas_valid = 0u;
    ei.meas_um = 0;
    ei.acc_valid = 1u;
    ei.acc_raw = acc;
    if (d1 != 0u && ms5837_compensate(prom, d1, d2, r) == MS5837_OK) {
        int32_t z_um = ms5837_depth_um(&io_selftest_state.depth_cfg, r->p_dmbar, 0);
        if (sh_check(&io_selftest_state.sh, &io_selftest_state.sh_par, d1, z_um,
                     io_selftest_state.est_valid, io_selftest_state.est_depth_um) == SH_USE) {
            ei.meas_valid = 1u;
            ei.meas_um = z_um;
            used = true;
        } else {
            io_selftest_state.baro_refused++;
        }
    }
    if (sh_lost(&io_selftest_state.sh, &io_selftest_state.sh_par, used, io_selftest_state.now_us)) {
        co->thrust_uN = 0; /* FAILSAFE: zero thrust, the ESC neutral */
        co->d_hat_uN = 0;
        thr_map(&io_selftest_state.thr_cfg, 0, to);
        return;
    }
    est_step(&io_selftest_state.est_cfg, &io_selftest_state.whole_est, &ei, eo);
    io_selftest_state.est_valid = eo->valid != 0u;
    io_selftest_state.est_depth_um = eo->depth_um;
    if (eo->valid == 0u) { /* no depth yet: zero thrust */
        co->thrust_uN = 0;
        co->d_hat_uN = 0;
        thr_map(&io_selftest_state.thr_cfg, 0, to);
        return;
    }
    in = *sp;
    in.depth_um = eo->depth_um;
    in.velocity_um_s = eo->velocity_um_s;
    afsmc_step(&io_selftest_state.afsmc_cfg, &io_selftest_state.afsmc_st, &in, co);
    thr_map(&io_selftest_state.thr_cfg, co->thrust_uN, to);
}

/* A marker between the measured loops (bench.py ends a count at its entry). */
void io_selftest_mark(void) __attribute__((noinline));
void io_selftest_mark(void)
{
    __asm__ volatile("" ::: "memory");
}

int main(void)
{
    static const uint16_t prom[7] = {0x9340u, 34982u, 36352u, 20328u, 22354u, 26646u, 26146u};
    static const thr_params_t thr = {
        {1532u, 1600u, 1680u, 1760u, 1840u, 1900u}, {0, 3455, 11991, 23941, 38738, 51500},
        {1464u, 1400u, 1320u, 1240u, 1160u, 1100u}, {0, 2491, 9117, 18487, 30134, 40200},
        2u, 0};
    est_params_t ep;
    ms5837_result_t r;
    est_input_t in;
    est_output_t eo;
    thr_output_t to;
    uint32_t k;

    check(ms5837_prom_check(prom, 0) == MS5837_OK, "prom crc");
    check(ms5837_compensate(prom, 4958179u, 6815414u, &r) == MS5837_OK, "compensate");
    check(r.temp1_cdeg == 1981 && r.p1_dmbar == 39998 && r.sens == 1145816755LL, "datasheet example");
    check(ms5837_depth_configure(&io_selftest_state.depth_cfg, 1025000u, 10132) == MS5837_OK, "depth cfg");
    check(io_selftest_state.depth_cfg.gain_q16 == 65198168u, "depth gain");

    ep.alpha_q16 = 19661;        /* 0.3 */
    ep.beta_q16 = 2621;          /* 0.04 */
    ep.dt_us = 2000u;
    ep.meas_period_us = 20000u;
    ep.acc_lsb_q16 = 39226624;   /* 598.55 um/s^2 per count (16384 counts per g), Q16 */
    ep.acc_offset_um_s2 = EST_G_UM_S2;
    check(est_configure(&io_selftest_state.est_cfg, &ep) == EST_OK, "est cfg");
    check(thr_configure(&io_selftest_state.thr_cfg, &thr, 0) == THR_OK, "thr cfg");
    est_reset(&io_selftest_state.est);

    /* 20 s at 500 Hz: a D1 ramp with noise every 10th step, an accelerometer word each step,
     * the estimate's depth error driving a force through the thrust map */
    for (k = 0u; k < 10000u; k++) {
        uint32_t d1, d2;
        int32_t acc;
        sensor_words(k, &d1, &d2, &acc);
        io_selftest_step(prom, d1, d2, acc, &r, &in, &eo, &to);
        if (d1 != 0u) {
            hash_u32((uint32_t)r.p_dmbar);
            hash_u32((uint32_t)r.temp_cdeg);
            hash_u32((uint32_t)in.meas_um);
        }
        hash_u32((uint32_t)eo.depth_um);
        hash_u32((uint32_t)eo.velocity_um_s);
        hash_u32(to.esc_us);
    }
    check(io_selftest_state.est.sat_events[EST_SAT_PRODUCT] == 0u, "estimator saturated");
    io_selftest_mark();

    /* 20 s of the whole sensor-mode step: the same sensor words, the t200-bar30 scenario's
     * controller words (afsmc.firmware.convert.to_raw_params), holding 30 m */
    {
        static const afsmc_params_t ap = {
            3276800, 17179869, 65536, 0, 5000000, 50331648, 1600000, 1280000, 524288, 2000u,
            {-80000, -16000, -8000, 0, 8000, 16000, 80000}, 500000000, AFSMC_SMOOTHING_SAT};
        afsmc_input_t sp = {0, 0, 30000000, 0, 0};
        afsmc_output_t co;
        check(afsmc_configure(&io_selftest_state.afsmc_cfg, &ap) == AFSMC_OK, "afsmc cfg");
        afsmc_reset(&io_selftest_state.afsmc_st);
        est_reset(&io_selftest_state.whole_est);
        /* health limits that let a healthy sensor through (the board ships with these:
         * 0.2 s time-out, 0.5 m gate, 24 repeats; this image does not read the board's table) */
        io_selftest_state.sh_par.timeout_us = 200000u;
        io_selftest_state.sh_par.gate_um = 500000u;
        io_selftest_state.sh_par.stuck_n = 24u;
        sh_reset(&io_selftest_state.sh, io_selftest_state.now_us);
        g_rng = 0x12345678u;
        for (k = 0u; k < 10000u; k++) {
            uint32_t d1, d2;
            int32_t acc;
            sensor_words(k, &d1, &d2, &acc);
            sensor_mode_step(prom, d1, d2, acc, &sp, &r, &co, &eo, &to);
            hash_u32((uint32_t)co.thrust_uN);
            hash_u32((uint32_t)co.d_hat_uN);
            hash_u32(to.esc_us);
        }
        /* the health checks ran and let the sensor words through: only the first conversion
         * (held to confirm the next) was refused, and the sensor was never lost */
        check(io_selftest_state.baro_refused == 1u, "sensor health refused a conversion");
        check(!io_selftest_state.sh.lost, "sensor lost");
    }
    io_selftest_mark();

    out_str(g_fail == 0u ? "io-mcu: OK" : "io-mcu: FAILED");
    out_str(" hash ");
    out_u32(g_hash);
    out_str("\n");
    return g_fail == 0u ? 0 : 1;
}
