/* board.c - modes, parameter table, watchdog, thrust limits, counters. See board.h. */
#include "board.h"

#include <stddef.h>

/* The table (PARAMS) and params_to_core(), generated from protocol/parameters.toml. Ranges:
 * what the board accepts on a write; afsmc_configure then checks the combination at ARM. */
#include "board_params_table.h"

/* ARM refusal detail when the board's own limits are inconsistent (not an afsmc_status_t). */
#define BOARD_DETAIL_THR_MIN_MAX 100u
/* ARM refused: the board's limits lie outside the core's clamp (BOARD_P_THR_MIN > BOARD_P_THR_LIM
 * or BOARD_P_THR_MAX < -BOARD_P_THR_LIM): clamping into them would push |u| beyond the thruster's range
 * (found by fuzzing, tests/fuzz/regressions/params). */
#define BOARD_DETAIL_THR_OUTSIDE 101u

static uint32_t sat_add_u32(uint32_t a, uint32_t b)
{
    return (a > 0xFFFFFFFFu - b) ? 0xFFFFFFFFu : a + b;
}

static void inc(uint32_t *c)
{
    if (*c != 0xFFFFFFFFu) {
        (*c)++;
    }
}

static uint32_t core_sat_total(const afsmc_state_t *st)
{
    uint32_t sum = 0u;
    unsigned i;
    for (i = 0u; i < (unsigned)AFSMC_SAT_COUNT; i++) {
        sum = sat_add_u32(sum, st->sat_events[i]);
    }
    return sum;
}

uint32_t board_param_count(void)
{
    return (uint32_t)BOARD_NPARAMS;
}

const board_param_info_t *board_param_info(uint32_t index)
{
    return index < (uint32_t)BOARD_NPARAMS ? &PARAMS[index] : NULL;
}

int32_t board_param_find(const char *name, uint32_t max_len)
{
    uint32_t i, k;
    for (i = 0u; i < (uint32_t)BOARD_NPARAMS; i++) {
        const char *p = PARAMS[i].name;
        bool same = true;
        for (k = 0u; k < max_len; k++) {
            if (p[k] != name[k]) {
                same = false;
                break;
            }
            if (p[k] == '\0') {
                break;
            }
        }
        /* a full-length name (no NUL within max_len) must also end there in the table */
        if (same && k == max_len && p[k] != '\0') {
            same = false;
        }
        if (same) {
            return (int32_t)i;
        }
    }
    return -1;
}

void board_set_seq_bits(board_t *b, unsigned seq_bits)
{
    if (seq_bits == 0u || seq_bits >= 32u) {
        b->seq_mask = 0xFFFFFFFFu;
    } else {
        b->seq_mask = (1u << seq_bits) - 1u;
    }
    b->sample_seq_valid = false;
    b->setpoint_seq_valid = false;
}

void board_init(board_t *b, board_clock_t clock, unsigned seq_bits)
{
    unsigned i;
    unsigned char *p = (unsigned char *)b;
    size_t n;
    for (n = 0u; n < sizeof(*b); n++) {
        p[n] = 0u;
    }
    b->mode = BOARD_DISARMED;
    b->clock = clock;
    board_set_seq_bits(b, seq_bits);
    for (i = 0u; i < (unsigned)BOARD_NPARAMS; i++) {
        b->param[i] = PARAMS[i].def;
    }
    afsmc_reset(&b->core);
    b->events = BOARD_EV_MODE_CHANGED; /* boot: announce the mode */
}

board_param_status_t board_param_get(const board_t *b, uint32_t index, int32_t *value)
{
    if (index >= (uint32_t)BOARD_NPARAMS) {
        return BOARD_PARAM_UNKNOWN;
    }
    *value = b->param[index];
    return BOARD_PARAM_OK;
}

board_param_status_t board_param_set(board_t *b, uint32_t index, int32_t value)
{
    if (index >= (uint32_t)BOARD_NPARAMS) {
        inc(&b->cnt.param_rejected);
        return BOARD_PARAM_UNKNOWN;
    }
    if (b->mode == BOARD_ARMED) {
        inc(&b->cnt.param_rejected);
        return BOARD_PARAM_ARMED;
    }
    if (value < PARAMS[index].min || value > PARAMS[index].max) {
        inc(&b->cnt.param_rejected);
        return BOARD_PARAM_RANGE;
    }
    b->param[index] = value;
    return BOARD_PARAM_OK;
}

static void set_mode(board_t *b, board_mode_t m)
{
    if (b->mode != m) {
        b->mode = m;
        b->events |= BOARD_EV_MODE_CHANGED;
    }
}

/* The sensor mode's modules from the parameter table; 0, or the ARM refusal detail. */
static uint8_t configure_sensor_mode(board_t *b)
{
    const int32_t *q = b->param;
    est_params_t ep;
    thr_params_t tp;
    est_status_t es;
    thr_status_t ts;
    unsigned i;
    for (i = 0u; i < MS5837_PROM_WORDS; i++) {
        b->prom[i] = (uint16_t)q[(unsigned)BOARD_P_PROM0 + i];   /* 0..65535 (table range) */
    }
    if (ms5837_prom_check(b->prom, NULL) != MS5837_OK) {
        return (uint8_t)BOARD_DETAIL_PROM_CRC;
    }
    switch (ms5837_depth_configure(&b->depth_cfg, (uint32_t)q[BOARD_P_DENSITY], q[BOARD_P_SURFACE])) {
    case MS5837_OK:
        break;
    case MS5837_E_DENSITY:
        return (uint8_t)BOARD_DETAIL_DENSITY;
    case MS5837_E_NULL:
    case MS5837_E_CRC:
    case MS5837_E_ADC_ZERO:
    case MS5837_E_ADC_RANGE:
    case MS5837_E_RANGE:
    case MS5837_E_SURFACE:
    default:
        return (uint8_t)BOARD_DETAIL_SURFACE;
    }
    ep.alpha_q16 = q[BOARD_P_ALPHA];
    ep.beta_q16 = q[BOARD_P_BETA];
    ep.dt_us = (uint32_t)q[BOARD_P_PERIOD];
    ep.meas_period_us = (uint32_t)q[BOARD_P_SNS_PERIOD];
    ep.acc_lsb_q16 = q[BOARD_P_ACC_LSB] * 256;     /* Q8 word (< 2^23, table range) -> Q16 */
    ep.acc_offset_um_s2 = q[BOARD_P_ACC_OFS];
    es = est_configure(&b->est_cfg, &ep);
    if (es != EST_OK) {
        return (uint8_t)(BOARD_DETAIL_EST + (unsigned)es);
    }
    for (i = 0u; i < (unsigned)THR_NPTS; i++) {
        tp.us_fwd[i] = (uint16_t)q[(unsigned)BOARD_P_US_F0 + i];       /* 1100..1900 */
        tp.thrust_fwd_mN[i] = q[(unsigned)BOARD_P_N_F0 + i];
        tp.us_rev[i] = (uint16_t)q[(unsigned)BOARD_P_US_R0 + i];
        tp.thrust_rev_mN[i] = q[(unsigned)BOARD_P_N_R0 + i];
    }
    tp.count = (uint32_t)q[BOARD_P_COUNT];
    tp.f_min_uN = q[BOARD_P_FMIN];
    ts = thr_configure(&b->thr_cfg, &tp, NULL);
    if (ts != THR_OK) {
        return (uint8_t)(BOARD_DETAIL_THR + (unsigned)ts);
    }
    return 0u;
}

board_cmd_status_t board_arm(board_t *b, uint8_t *detail)
{
    afsmc_params_t p;
    afsmc_status_t rc;
    *detail = 0u;
    if (b->mode == BOARD_ARMED) {
        return BOARD_CMD_ALREADY;
    }
    if (b->param[BOARD_P_THR_MIN] > b->param[BOARD_P_THR_MAX] ||
        b->param[BOARD_P_THR_MIN] > b->param[BOARD_P_THR_LIM] ||
        b->param[BOARD_P_THR_MAX] < -b->param[BOARD_P_THR_LIM]) { /* THR_LIM >= 1: no overflow */
        *detail = (uint8_t)(b->param[BOARD_P_THR_MIN] > b->param[BOARD_P_THR_MAX]
                                ? BOARD_DETAIL_THR_MIN_MAX : BOARD_DETAIL_THR_OUTSIDE);
        b->last_config_status = *detail;
        b->fault_config = true;
        inc(&b->cnt.cmd_rejected);
        return BOARD_CMD_REFUSED_CONFIG;
    }
    params_to_core(b->param, &p);
    rc = afsmc_configure(&b->cfg, &p);
    if (rc != AFSMC_OK) {
        *detail = (uint8_t)rc;
        b->last_config_status = (uint8_t)rc;
        b->fault_config = true;
        inc(&b->cnt.cmd_rejected);
        return BOARD_CMD_REFUSED_CONFIG;
    }
    b->sensor_mode = b->param[BOARD_P_MODE] == BOARD_INPUT_SENSOR;
    if (b->sensor_mode) {
        uint8_t d = configure_sensor_mode(b);
        if (d != 0u) {
            b->sensor_mode = false;
            *detail = d;
            b->last_config_status = d;
            b->fault_config = true;
            inc(&b->cnt.cmd_rejected);
            return BOARD_CMD_REFUSED_CONFIG;
        }
        est_reset(&b->est);
        b->sh_par.timeout_us = (uint32_t)b->param[BOARD_P_TMO_US];   /* 0..1e7 (table) */
        b->sh_par.gate_um = (uint32_t)b->param[BOARD_P_GATE_UM];     /* 0..1e8 */
        b->sh_par.stuck_n = (uint32_t)b->param[BOARD_P_STUCK_N];     /* 0..1e4 */
        b->sh_fresh = true;
        b->est_valid = false;
        b->est_depth_um = 0;
    }
    afsmc_reset(&b->core);
    b->fault_config = false;
    b->fault_watchdog = false;
    b->fault_sensor = false;
    b->last_config_status = 0u;
    b->have_sample = false;
    b->have_setpoint = false;
    b->sample_seq_valid = false;
    b->setpoint_seq_valid = false;
    b->cnt.steps = 0u;
    b->cnt.limit_events = 0u;
    b->cnt.sat_events = 0u;
    {
        board_timing_t z = {0u, 0u, 0u, 0u, 0u};
        b->timing = z;
    }
    if (b->clock == BOARD_CLOCK_SIM) {
        b->time_valid = false; /* the next setpoint sets the clock */
    }
    b->last_sample_us = b->now_us; /* watchdog grace starts at arm */
    set_mode(b, BOARD_ARMED);
    return BOARD_CMD_OK;
}

board_cmd_status_t board_disarm(board_t *b)
{
    set_mode(b, BOARD_DISARMED);
    b->fault_watchdog = false;
    b->fault_sensor = false;
    return BOARD_CMD_OK;
}

void board_clear_counters(board_t *b)
{
    board_counters_t z;
    unsigned char *p = (unsigned char *)&z;
    size_t n;
    uint32_t steps = b->cnt.steps;
    for (n = 0u; n < sizeof(z); n++) {
        p[n] = 0u;
    }
    z.steps = steps;
    b->cnt = z;
    {
        board_timing_t zt = {0u, 0u, 0u, 0u, 0u};
        b->timing = zt;
    }
    b->fault_tx = false;
    b->fault_rx_overflow = false;
}

/* now - then as a signed interval, without implementation-defined conversions. */
static bool elapsed_us(uint32_t now, uint32_t then, uint32_t *out)
{
    uint32_t d = now - then;
    if (d > 0x7FFFFFFFu) {
        return false; /* time went backwards */
    }
    *out = d;
    return true;
}

static void advance_time(board_t *b, uint32_t now)
{
    uint32_t d;
    if (!b->time_valid) {
        b->time_valid = true;
        b->now_us = now;
        b->last_hb_us = now;
        if (b->mode == BOARD_ARMED) {
            b->last_sample_us = now;
        }
        return;
    }
    b->now_us = now;
    if (b->mode == BOARD_ARMED) {
        if (!elapsed_us(now, b->last_sample_us, &d)) {
            b->last_sample_us = now; /* a new time base: restart the interval */
        } else if (d > (uint32_t)b->param[BOARD_P_WDG_US]) {
            b->fault_watchdog = true;
            inc(&b->cnt.watchdog_trips);
            set_mode(b, BOARD_FAILSAFE);
        }
    }
    if (!elapsed_us(now, b->last_hb_us, &d)) {
        b->last_hb_us = now;
    } else if (d >= (uint32_t)b->param[BOARD_P_HB_MS] * 1000u) {
        b->last_hb_us = now;
        b->events |= BOARD_EV_HEARTBEAT;
    }
}

/* BOARD_CLOCK_SIM: the clock moves forward only; a setpoint stamped before the board's clock
 * (a delayed one) leaves it where it is. */
static void advance_sim_time(board_t *b, uint32_t now)
{
    uint32_t d;
    if (b->time_valid && !elapsed_us(now, b->now_us, &d)) {
        return;
    }
    advance_time(b, now);
}

void board_on_sim_time(board_t *b, uint32_t now_us)
{
    if (b->clock == BOARD_CLOCK_SIM && b->time_valid) {
        advance_sim_time(b, now_us);
    }
}

void board_on_bus_error(board_t *b, bool bus_off, bool restarted)
{
    inc(&b->cnt.bus_errors);
    if (bus_off) {
        if (!b->fault_bus_off) {
            inc(&b->cnt.bus_off);
        }
        b->fault_bus_off = true;
        if (b->mode == BOARD_ARMED) {
            inc(&b->cnt.link_lost);
            set_mode(b, BOARD_FAILSAFE);
        }
    }
    if (restarted) {
        b->fault_bus_off = false;
    }
}

void board_tick(board_t *b, uint32_t now_us)
{
    if (b->clock == BOARD_CLOCK_LOCAL) {
        advance_time(b, now_us);
    }
}

static board_drop_t seq_check(const board_t *b, bool valid, uint32_t last, uint32_t seq)
{
    uint32_t d;
    if (!valid) {
        return BOARD_DROP_COUNT;
    }
    d = (seq - last) & b->seq_mask;
    if (d == 0u) {
        return BOARD_DROP_REPEATED_SEQ;
    }
    if (d > (b->seq_mask >> 1)) {
        return BOARD_DROP_STALE_SEQ;
    }
    return BOARD_DROP_COUNT;
}

board_drop_t board_on_setpoint(board_t *b, const board_setpoint_t *sp)
{
    board_drop_t r = seq_check(b, b->setpoint_seq_valid, b->setpoint.seq, sp->seq & b->seq_mask);
    if (r != BOARD_DROP_COUNT) {
        board_count_drop(b, r);
        return r;
    }
    b->setpoint = *sp;
    b->setpoint.seq &= b->seq_mask;
    b->setpoint_seq_valid = true;
    b->have_setpoint = true;
    if (b->clock == BOARD_CLOCK_SIM) {
        advance_sim_time(b, sp->time_us);
    }
    return BOARD_DROP_COUNT;
}

bool board_sensor_input(const board_t *b)
{
    return b->mode == BOARD_DISARMED ? b->param[BOARD_P_MODE] == BOARD_INPUT_SENSOR : b->sensor_mode;
}

board_drop_t board_on_sensor(board_t *b, const board_sensor_t *smp)
{
    board_drop_t r;
    if (!board_sensor_input(b)) {
        board_count_drop(b, BOARD_DROP_UNKNOWN_ID);
        return BOARD_DROP_UNKNOWN_ID;
    }
    if (smp->d1 > MS5837_ADC_MAX || smp->d2 > MS5837_ADC_MAX ||
        (smp->acc_valid && (smp->acc_raw < BOARD_ACC_RAW_MIN || smp->acc_raw > BOARD_ACC_RAW_MAX))) {
        board_count_drop(b, BOARD_DROP_OUT_OF_RANGE);
        return BOARD_DROP_OUT_OF_RANGE;
    }
    r = seq_check(b, b->sample_seq_valid, b->sample.seq, smp->seq & b->seq_mask);
    if (r != BOARD_DROP_COUNT) {
        board_count_drop(b, r);
        return r;
    }
    b->sensor = *smp;
    b->sensor.seq &= b->seq_mask;
    b->sample.seq = b->sensor.seq;       /* one sample stream: THRUST echoes it */
    b->sample_seq_valid = true;
    b->have_sample = true;
    b->last_sample_us = b->now_us;
    return BOARD_DROP_COUNT;
}

board_drop_t board_on_sample(board_t *b, const board_sample_t *smp)
{
    board_drop_t r;
    if (board_sensor_input(b)) {
        board_count_drop(b, BOARD_DROP_UNKNOWN_ID);
        return BOARD_DROP_UNKNOWN_ID;
    }
    r = seq_check(b, b->sample_seq_valid, b->sample.seq, smp->seq & b->seq_mask);
    if (r != BOARD_DROP_COUNT) {
        board_count_drop(b, r);
        return r;
    }
    b->sample = *smp;
    b->sample.seq &= b->seq_mask;
    b->sample_seq_valid = true;
    b->have_sample = true;
    b->last_sample_us = b->now_us;
    return BOARD_DROP_COUNT;
}

void board_step(board_t *b, board_output_t *o)
{
    afsmc_input_t in;
    afsmc_output_t co;
    uint32_t before, after;
    int32_t u;
    uint32_t div;

    o->thrust_uN = 0;
    o->seq = b->sample.seq;
    o->mode = (uint8_t)b->mode;
    o->limited = false;
    o->core_sat = false;
    o->setpoint_stale = false;
    o->forced_zero = false;
    o->s_q4 = 0;
    o->d_hat_uN = 0;
    o->k_uN = 0;
    o->publish_telemetry = false;
    o->step = b->cnt.steps;
    o->sensor_mode = b->sensor_mode && b->mode != BOARD_DISARMED;
    o->esc_us = THR_US_NEUTRAL;
    o->esc_saturated = false;
    o->baro_used = false;
    o->depth_est_um = 0;
    o->velocity_est_um_s = 0;

    if (b->mode != BOARD_ARMED || !b->have_sample || !b->have_setpoint) {
        o->forced_zero = true;
        return;
    }
    if (b->sensor_mode) {
        est_input_t ei;
        est_output_t eo;
        ms5837_result_t r;
        ei.meas_valid = 0u;
        ei.meas_um = 0;
        ei.acc_valid = b->sensor.acc_valid ? 1u : 0u;
        ei.acc_raw = b->sensor.acc_raw;
        if (b->sh_fresh) {
            sh_reset(&b->sh, b->now_us);
            b->sh_fresh = false;
        }
        if (b->sensor.d1 != 0u || b->sensor.d2 != 0u) {
            if (ms5837_compensate(b->prom, b->sensor.d1, b->sensor.d2, &r) == MS5837_OK) {
                int32_t z_um = ms5837_depth_um(&b->depth_cfg, r.p_dmbar, NULL);
                switch (sh_check(&b->sh, &b->sh_par, b->sensor.d1, z_um, b->est_valid, b->est_depth_um)) {
                case SH_USE:
                    ei.meas_valid = 1u;
                    ei.meas_um = z_um;
                    o->baro_used = true;
                    break;
                case SH_STUCK:
                    inc(&b->cnt.baro_stuck);
                    break;
                case SH_IMPLAUSIBLE:
                    inc(&b->cnt.baro_implausible);
                    break;
                case SH_HELD:
                default:
                    break; /* the first after ARM: it confirms the next */
                }
            } else {
                inc(&b->cnt.baro_rejected);
            }
        }
        if (sh_lost(&b->sh, &b->sh_par, o->baro_used, b->now_us)) {
            /* never a depth the sensor did not give: FAILSAFE, thrust zero, the ESC neutral */
            b->fault_sensor = true;
            inc(&b->cnt.sensor_lost);
            set_mode(b, BOARD_FAILSAFE);
            o->mode = (uint8_t)b->mode;
            o->baro_used = false;
            o->forced_zero = true;
            return;
        }
        est_step(&b->est_cfg, &b->est, &ei, &eo);
        b->est_valid = eo.valid != 0u;
        b->est_depth_um = eo.depth_um;
        o->depth_est_um = eo.depth_um;
        o->velocity_est_um_s = eo.velocity_um_s;
        if (eo.valid == 0u) {
            o->forced_zero = true;
            return;
        }
        in.depth_um = eo.depth_um;
        in.velocity_um_s = eo.velocity_um_s;
    } else {
        in.depth_um = b->sample.depth_um;
        in.velocity_um_s = b->sample.velocity_um_s;
    }
    in.z_d_um = b->setpoint.z_d_um;
    in.z_d_dot_um_s = b->setpoint.z_d_dot_um_s;
    in.z_d_ddot_um_s2 = b->setpoint.z_d_ddot_um_s2;
    before = core_sat_total(&b->core);
    afsmc_step(&b->cfg, &b->core, &in, &co);
    after = core_sat_total(&b->core);
    if (after != before) {
        o->core_sat = true;
        b->cnt.sat_events = sat_add_u32(b->cnt.sat_events, after - before);
    }
    u = co.thrust_uN;
    if (u > b->param[BOARD_P_THR_MAX]) {
        u = b->param[BOARD_P_THR_MAX];
        o->limited = true;
    } else if (u < b->param[BOARD_P_THR_MIN]) {
        u = b->param[BOARD_P_THR_MIN];
        o->limited = true;
    }
    if (o->limited) {
        inc(&b->cnt.limit_events);
    }
    if (b->setpoint.seq != b->sample.seq) {
        o->setpoint_stale = true;
        inc(&b->cnt.setpoint_stale);
    }
    inc(&b->cnt.steps);
    o->thrust_uN = u;
    o->step = b->cnt.steps;
    o->s_q4 = co.s_q4;
    o->d_hat_uN = co.d_hat_uN;
    o->k_uN = co.k_uN;
    if (b->sensor_mode) {
        thr_output_t to;
        thr_map(&b->thr_cfg, u, &to);
        o->esc_us = to.esc_us;
        o->esc_saturated = to.saturated != 0u;
    }
    div = (uint32_t)b->param[BOARD_P_TELEM_DIV];
    o->publish_telemetry = (div <= 1u) || (b->cnt.steps % div) == 0u;
}

void board_repeat_output(const board_t *b, board_output_t *o)
{
    if (b->mode != BOARD_ARMED) {
        o->thrust_uN = 0;
        o->mode = (uint8_t)b->mode;
        o->limited = false;
        o->core_sat = false;
        o->setpoint_stale = false;
        o->forced_zero = true;
        o->s_q4 = 0;
        o->d_hat_uN = 0;
        o->k_uN = 0;
        o->publish_telemetry = false;
        o->esc_us = THR_US_NEUTRAL;   /* sensor mode: no pulse from a board not ARMED */
        o->esc_saturated = false;
        o->baro_used = false;
    }
}

void board_count_drop(board_t *b, board_drop_t reason)
{
    if ((unsigned)reason < (unsigned)BOARD_DROP_COUNT) {
        inc(&b->cnt.drop[reason]);
    }
}

void board_count_drops(board_t *b, board_drop_t reason, uint32_t n)
{
    if ((unsigned)reason < (unsigned)BOARD_DROP_COUNT) {
        b->cnt.drop[reason] = sat_add_u32(b->cnt.drop[reason], n);
        if (reason == BOARD_DROP_RX_OVERFLOW && n > 0u) {
            b->fault_rx_overflow = true;
        }
    }
}

void board_count_rx_ok(board_t *b)
{
    inc(&b->cnt.rx_ok);
}

void board_count_tx_failed(board_t *b)
{
    inc(&b->cnt.tx_failed);
    b->fault_tx = true;
}

void board_record_timing(board_t *b, uint32_t lateness_us, uint32_t exec_us, uint32_t missed)
{
    board_timing_t *t = &b->timing;
    if (lateness_us > t->jitter_max_us) {
        t->jitter_max_us = lateness_us;
    }
    t->jitter_sum_us += lateness_us;
    if (t->jitter_n != 0xFFFFFFFFu) {
        t->jitter_n++;
    }
    if (exec_us > t->exec_max_us) {
        t->exec_max_us = exec_us;
    }
    t->overruns = sat_add_u32(t->overruns, missed);
}

uint32_t board_take_events(board_t *b)
{
    uint32_t e = b->events;
    b->events = 0u;
    return e;
}

board_mode_t board_mode(const board_t *b)
{
    return b->mode;
}

void board_get_status(const board_t *b, board_status_t *st)
{
    st->mode = b->mode;
    st->fault_watchdog = b->fault_watchdog;
    st->fault_config = b->fault_config;
    st->fault_tx = b->fault_tx;
    st->fault_rx_overflow = b->fault_rx_overflow;
    st->clock_sim = b->clock == BOARD_CLOCK_SIM;
    st->last_config_status = b->last_config_status;
    st->last_seq = b->sample.seq;
    st->now_us = b->now_us;
    st->fault_bus_off = b->fault_bus_off;
    st->fault_sensor = b->fault_sensor;
}

const board_counters_t *board_counters(const board_t *b)
{
    return &b->cnt;
}

const board_timing_t *board_timing(const board_t *b)
{
    return &b->timing;
}

uint32_t board_jitter_mean_us(const board_t *b)
{
    return b->timing.jitter_n == 0u ? 0u : (uint32_t)(b->timing.jitter_sum_us / b->timing.jitter_n);
}

uint32_t board_period_us(const board_t *b)
{
    return (uint32_t)b->param[BOARD_P_PERIOD]; /* range 100..1e6 (parameters.toml) */
}

void board_count_cmd_rejected(board_t *b)
{
    inc(&b->cnt.cmd_rejected);
}

void board_count_param_rejected(board_t *b)
{
    inc(&b->cnt.param_rejected);
}

uint32_t board_sizeof(void)
{
    return (uint32_t)sizeof(board_t);
}

uint32_t board_output_sizeof(void)
{
    return (uint32_t)sizeof(board_output_t);
}
