/* See mav_board.h. Payloads are written and read as bytes at the offsets of the generated
 * (packed, wire-ordered) structs; float fields are handled as their IEEE-754 bit patterns
 * through f32_fixed.h, so this file contains no float arithmetic. */
#include "mav_board.h"

#include <stddef.h>

#include "f32_fixed.h"
#include "mavlink_cfg.h"

#define OFF(type, field) offsetof(type, field)

/* The dialect's drop reasons are the board's (C99: a negative array size fails the build). */
typedef char mav_drop_reasons_are_the_boards[
    (AFSMC_DROP_REASON_UNKNOWN_ID == (int)BOARD_DROP_UNKNOWN_ID &&
     AFSMC_DROP_REASON_BAD_LENGTH == (int)BOARD_DROP_BAD_LENGTH &&
     AFSMC_DROP_REASON_OUT_OF_RANGE == (int)BOARD_DROP_OUT_OF_RANGE &&
     AFSMC_DROP_REASON_STALE_SEQ == (int)BOARD_DROP_STALE_SEQ &&
     AFSMC_DROP_REASON_REPEATED_SEQ == (int)BOARD_DROP_REPEATED_SEQ &&
     AFSMC_DROP_REASON_UNPAIRED == (int)BOARD_DROP_UNPAIRED &&
     AFSMC_DROP_REASON_RX_OVERFLOW == (int)BOARD_DROP_RX_OVERFLOW &&
     AFSMC_DROP_REASON_ENUM_END == (int)BOARD_DROP_COUNT) ? 1 : -1];
#define SAT_U16(x) ((x) > 0xffffu ? (uint16_t)0xffffu : (uint16_t)(x))

static const afsmc_fx_scale_t SCALE_UNIT = {1u, 1u, 0};
static const afsmc_fx_scale_t SCALE_MICRO = {1000000u, 1u, 0};    /* N <-> uN */
static const afsmc_fx_scale_t SCALE_MICRO_Q4 = {1000000u, 1u, 4}; /* m/s <-> um/s Q4 */

static void zero(uint8_t *p, size_t n)
{
    while (n-- != 0u) {
        *p++ = 0u;
    }
}

static void send_msg(mav_board_t *mb, uint32_t msgid, const uint8_t *payload, uint8_t len)
{
    const uint16_t n = mav_link_pack(&mb->link, msgid, payload, len, mb->tx);
    if (n == 0u || !mb->send(mb->send_ctx, mb->tx, n)) {
        board_count_tx_failed(mb->board);
    }
}

static void put_text(uint8_t *p, size_t off, size_t cap, const char *s)
{
    size_t i = 0u;
    while (i < cap && s != NULL && s[i] != '\0') {
        p[off + i] = (uint8_t)s[i];
        i++;
    }
}

/* STATUSTEXT: up to 50 characters, pieces concatenated (prefix, name, suffix). */
static void send_text(mav_board_t *mb, uint8_t severity, const char *a, const char *b, const char *c)
{
    uint8_t p[MAVLINK_MSG_ID_STATUSTEXT_LEN];
    const char *parts[3];
    size_t n = 0u;
    size_t k;
    parts[0] = a;
    parts[1] = b;
    parts[2] = c;
    zero(p, sizeof p);
    p[OFF(mavlink_statustext_t, severity)] = severity;
    for (k = 0u; k < 3u; k++) {
        const char *s = parts[k];
        while (s != NULL && *s != '\0' && n < 50u) {
            p[OFF(mavlink_statustext_t, text) + n] = (uint8_t)*s++;
            n++;
        }
    }
    send_msg(mb, MAVLINK_MSG_ID_STATUSTEXT, p, (uint8_t)sizeof p);
}

/* Sum of the drop counters, saturating at 2^32 - 1. */
static uint32_t total_drops(const mav_counters_t *c)
{
    const uint32_t parts[9] = {c->rx_bad_crc,       c->rx_garbage, c->rx_unknown_id,
                               c->rx_other_target,  c->rx_unsigned, c->rx_bad_signature,
                               c->rx_replay,        c->rx_bad_value, c->rx_rate_limited};
    uint32_t sum = 0u;
    size_t i;
    for (i = 0u; i < 9u; i++) {
        sum = parts[i] > 0xffffffffu - sum ? 0xffffffffu : sum + parts[i];
    }
    return sum;
}

/* A read request from a non-peer (with signing: an unsigned one) spends `cost` answers of
 * the bucket; false when it cannot afford them (the request is then not answered). */
static bool read_allowed(mav_board_t *mb, const mav_rx_msg_t *m, uint32_t cost)
{
    const bool limited = mb->link.signing ? !m->is_signed : !mb->rx_from_peer;
    const uint32_t elapsed_ms = mb->now_ms - mb->read_refill_ms;
    if (!limited) {
        return true;
    }
    if (elapsed_ms >= 10u) { /* refill in 10 ms slices: rate * elapsed, capped at one second's */
        const uint32_t add = elapsed_ms >= 1000u ? MAV_BOARD_READ_RATE_PER_S
                                                 : (MAV_BOARD_READ_RATE_PER_S * elapsed_ms) / 1000u;
        mb->read_tokens = mb->read_tokens + add > MAV_BOARD_READ_RATE_PER_S
                              ? MAV_BOARD_READ_RATE_PER_S
                              : mb->read_tokens + add;
        mb->read_refill_ms = mb->now_ms;
    }
    if (mb->read_tokens < cost) {
        return false;
    }
    mb->read_tokens -= cost;
    return true;
}

/* ---- periodic messages ---------------------------------------------------------------- */

static void send_heartbeat(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_HEARTBEAT_LEN];
    const board_mode_t mode = board_mode(mb->board);
    uint8_t base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    uint8_t state = MAV_STATE_STANDBY;
    if (mode == BOARD_ARMED) {
        base = (uint8_t)(base | MAV_MODE_FLAG_SAFETY_ARMED);
        state = MAV_STATE_ACTIVE;
    } else if (mode == BOARD_FAILSAFE) {
        state = MAV_STATE_CRITICAL;
    }
    zero(p, sizeof p);
    mav_put_u32(p, OFF(mavlink_heartbeat_t, custom_mode), (uint32_t)mode);
    p[OFF(mavlink_heartbeat_t, type)] = MAV_TYPE_SUBMARINE;
    p[OFF(mavlink_heartbeat_t, autopilot)] = MAV_AUTOPILOT_GENERIC;
    p[OFF(mavlink_heartbeat_t, base_mode)] = base;
    p[OFF(mavlink_heartbeat_t, system_status)] = state;
    p[OFF(mavlink_heartbeat_t, mavlink_version)] = 3u;
    send_msg(mb, MAVLINK_MSG_ID_HEARTBEAT, p, (uint8_t)sizeof p);
}

static void send_sys_status(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_SYS_STATUS_LEN];
    const mav_counters_t *c = &mb->link.counters;
    const board_counters_t *bc = board_counters(mb->board);
    const uint32_t drops = total_drops(c);
    const uint32_t seen = drops + c->rx_ok;
    uint32_t board_drops = 0u;
    uint32_t i;
    for (i = 0u; i < (uint32_t)BOARD_DROP_COUNT; i++) {
        board_drops += bc->drop[i];
    }
    zero(p, sizeof p);
    mav_put_u16(p, OFF(mavlink_sys_status_t, voltage_battery), 0xffffu);
    mav_put_u16(p, OFF(mavlink_sys_status_t, current_battery), 0xffffu); /* -1: unknown */
    mav_put_u16(p, OFF(mavlink_sys_status_t, drop_rate_comm),
                (uint16_t)(seen == 0u ? 0u : ((uint64_t)drops * 10000u) / seen)); /* <= 10000 */
    mav_put_u16(p, OFF(mavlink_sys_status_t, errors_comm), SAT_U16(drops));
    mav_put_u16(p, OFF(mavlink_sys_status_t, errors_count1), SAT_U16(c->rx_bad_crc + c->rx_garbage));
    mav_put_u16(p, OFF(mavlink_sys_status_t, errors_count2),
                SAT_U16(c->rx_unsigned + c->rx_bad_signature + c->rx_replay));
    mav_put_u16(p, OFF(mavlink_sys_status_t, errors_count3), SAT_U16(board_drops));
    mav_put_u16(p, OFF(mavlink_sys_status_t, errors_count4), SAT_U16(bc->watchdog_trips));
    p[OFF(mavlink_sys_status_t, battery_remaining)] = 0xffu; /* -1: unknown */
    send_msg(mb, MAVLINK_MSG_ID_SYS_STATUS, p, (uint8_t)sizeof p);
}

static void send_link_status(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_LINK_STATUS_LEN];
    const mav_counters_t *c = &mb->link.counters;
    zero(p, sizeof p);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_ok), c->rx_ok);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_bad_crc), c->rx_bad_crc);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_garbage), c->rx_garbage);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_unknown_id), c->rx_unknown_id);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_other_target), c->rx_other_target);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_unsigned), c->rx_unsigned);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_bad_signature), c->rx_bad_signature);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_replay), c->rx_replay);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_bad_value), c->rx_bad_value);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_datagrams), c->rx_datagrams);
    /* + 1: this message itself */
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, tx_datagrams), c->tx_datagrams + 1u);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, steps), board_counters(mb->board)->steps);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_rate_limited), c->rx_rate_limited);
    mav_put_u32(p, OFF(mavlink_afsmc_link_status_t, rx_peer_refused), c->rx_peer_refused);
    send_msg(mb, MAVLINK_MSG_ID_AFSMC_LINK_STATUS, p, (uint8_t)sizeof p);
}

static void send_board_status(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_BOARD_STATUS_LEN];
    const board_counters_t *c = board_counters(mb->board);
    const board_timing_t *t = board_timing(mb->board);
    board_status_t b;
    uint8_t faults = 0u;
    board_get_status(mb->board, &b);
    if (b.fault_watchdog) {
        faults |= AFSMC_BOARD_FAULT_WATCHDOG;
    }
    if (b.fault_config) {
        faults |= AFSMC_BOARD_FAULT_CONFIG;
    }
    if (b.fault_tx) {
        faults |= AFSMC_BOARD_FAULT_TX;
    }
    if (b.fault_rx_overflow) {
        faults |= AFSMC_BOARD_FAULT_RX_OVERFLOW;
    }
    if (b.fault_sensor) {
        faults |= AFSMC_BOARD_FAULT_SENSOR;
    }
    zero(p, sizeof p);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, board_time_us), b.now_us);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_unknown_id), c->drop[BOARD_DROP_UNKNOWN_ID]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_bad_length), c->drop[BOARD_DROP_BAD_LENGTH]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_out_of_range), c->drop[BOARD_DROP_OUT_OF_RANGE]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_stale_seq), c->drop[BOARD_DROP_STALE_SEQ]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_repeated_seq), c->drop[BOARD_DROP_REPEATED_SEQ]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_unpaired), c->drop[BOARD_DROP_UNPAIRED]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, drop_rx_overflow), c->drop[BOARD_DROP_RX_OVERFLOW]);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, param_rejected), c->param_rejected);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, cmd_rejected), c->cmd_rejected);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, watchdog_trips), c->watchdog_trips);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, setpoint_stale), c->setpoint_stale);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, tx_failed), c->tx_failed);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, rx_ok), c->rx_ok);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, steps), c->steps);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, limit_events), c->limit_events);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, sat_events), c->sat_events);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, jitter_max_us), t->jitter_max_us);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, jitter_mean_us), board_jitter_mean_us(mb->board));
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, exec_max_us), t->exec_max_us);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, overruns), t->overruns);
    p[OFF(mavlink_afsmc_board_status_t, mode)] = (uint8_t)b.mode;
    p[OFF(mavlink_afsmc_board_status_t, faults)] = faults;
    p[OFF(mavlink_afsmc_board_status_t, last_config_status)] = b.last_config_status;
    p[OFF(mavlink_afsmc_board_status_t, clock_sim)] = b.clock_sim ? 1u : 0u;
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, baro_rejected), c->baro_rejected);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, baro_stuck), c->baro_stuck);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, baro_implausible), c->baro_implausible);
    mav_put_u32(p, OFF(mavlink_afsmc_board_status_t, sensor_lost), c->sensor_lost);
    send_msg(mb, MAVLINK_MSG_ID_AFSMC_BOARD_STATUS, p, (uint8_t)sizeof p);
}

static void send_autopilot_version(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_AUTOPILOT_VERSION_LEN];
    const uint64_t caps = (uint64_t)MAV_PROTOCOL_CAPABILITY_MAVLINK2 |
                          (uint64_t)MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT |
                          (uint64_t)MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST;
    zero(p, sizeof p);
    mav_put_u64(p, OFF(mavlink_autopilot_version_t, capabilities), caps);
    mav_put_u32(p, OFF(mavlink_autopilot_version_t, flight_sw_version), 0x00010000u);
    send_msg(mb, MAVLINK_MSG_ID_AUTOPILOT_VERSION, p, (uint8_t)sizeof p);
}

static void send_named_float(mav_board_t *mb, const char *name, uint32_t bits)
{
    uint8_t p[MAVLINK_MSG_ID_NAMED_VALUE_FLOAT_LEN];
    zero(p, sizeof p);
    mav_put_u32(p, OFF(mavlink_named_value_float_t, time_boot_ms), mb->now_ms);
    mav_put_u32(p, OFF(mavlink_named_value_float_t, value), bits);
    put_text(p, OFF(mavlink_named_value_float_t, name), 10u, name);
    send_msg(mb, MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, p, (uint8_t)sizeof p);
}

static void send_telemetry(mav_board_t *mb)
{
    uint8_t p[MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS_LEN];
    const board_output_t *o = &mb->last_out;
    if (!mb->have_out) {
        return;
    }
    send_named_float(mb, "s", afsmc_i32_to_f32(o->s_q4, &SCALE_MICRO_Q4));
    send_named_float(mb, "d_hat", afsmc_i32_to_f32(o->d_hat_uN, &SCALE_MICRO));
    send_named_float(mb, "K", afsmc_i32_to_f32(o->k_uN, &SCALE_MICRO));
    send_named_float(mb, "u", afsmc_i32_to_f32(o->thrust_uN, &SCALE_MICRO));
    zero(p, sizeof p);
    mav_put_u64(p, OFF(mavlink_actuator_output_status_t, time_usec), (uint64_t)mb->now_ms * 1000u);
    mav_put_u32(p, OFF(mavlink_actuator_output_status_t, active), 1u);
    mav_put_u32(p, OFF(mavlink_actuator_output_status_t, actuator),
                afsmc_i32_to_f32(o->thrust_uN, &SCALE_MICRO));
    send_msg(mb, MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, p, (uint8_t)sizeof p);
}

static void send_thrust(mav_board_t *mb, const board_output_t *o)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_THRUST_LEN];
    uint8_t flags = 0u;
    if (o->limited) {
        flags |= AFSMC_THRUST_FLAG_LIMITED;
    }
    if (o->core_sat) {
        flags |= AFSMC_THRUST_FLAG_CORE_SAT;
    }
    if (o->setpoint_stale) {
        flags |= AFSMC_THRUST_FLAG_SETPOINT_STALE;
    }
    if (o->forced_zero) {
        flags |= AFSMC_THRUST_FLAG_FORCED_ZERO;
    }
    zero(p, sizeof p);
    mav_put_u64(p, OFF(mavlink_afsmc_thrust_t, time_us), mb->last_sample_time_us);
    mav_put_u32(p, OFF(mavlink_afsmc_thrust_t, seq), o->seq);
    mav_put_i32(p, OFF(mavlink_afsmc_thrust_t, thrust_uN), o->thrust_uN);
    mav_put_i32(p, OFF(mavlink_afsmc_thrust_t, s_q4), o->s_q4);
    mav_put_i32(p, OFF(mavlink_afsmc_thrust_t, d_hat_uN), o->d_hat_uN);
    mav_put_i32(p, OFF(mavlink_afsmc_thrust_t, k_uN), o->k_uN);
    mav_put_u32(p, OFF(mavlink_afsmc_thrust_t, step), o->step);
    p[OFF(mavlink_afsmc_thrust_t, mode)] = o->mode;
    p[OFF(mavlink_afsmc_thrust_t, flags)] = flags;
    send_msg(mb, MAVLINK_MSG_ID_AFSMC_THRUST, p, (uint8_t)sizeof p);
}

static void send_esc(mav_board_t *mb, const board_output_t *o)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_ESC_LEN];
    uint8_t flags = 0u;
    if (!o->sensor_mode) {
        return;
    }
    if (o->esc_saturated) {
        flags |= AFSMC_ESC_FLAG_SATURATED;
    }
    if (o->baro_used) {
        flags |= AFSMC_ESC_FLAG_BARO_USED;
    }
    zero(p, sizeof p);
    mav_put_u64(p, OFF(mavlink_afsmc_esc_t, time_us), mb->last_sample_time_us);
    mav_put_u32(p, OFF(mavlink_afsmc_esc_t, seq), o->seq);
    mav_put_u16(p, OFF(mavlink_afsmc_esc_t, esc_us), o->esc_us);
    p[OFF(mavlink_afsmc_esc_t, flags)] = flags;
    send_msg(mb, MAVLINK_MSG_ID_AFSMC_ESC, p, (uint8_t)sizeof p);
}

/* ---- parameters ----------------------------------------------------------------------- */

static afsmc_fx_scale_t param_scale(const board_param_info_t *info)
{
    afsmc_fx_scale_t s;
    s.num = info->scale_mult;
    s.den = info->scale_div;
    s.exp2 = info->exp2;
    return s;
}

static void send_param(mav_board_t *mb, uint32_t index)
{
    uint8_t p[MAVLINK_MSG_ID_PARAM_VALUE_LEN];
    const board_param_info_t *info = board_param_info(index);
    int32_t raw = 0;
    afsmc_fx_scale_t sc;
    if (info == NULL || board_param_get(mb->board, index, &raw) != BOARD_PARAM_OK) {
        return;
    }
    sc = param_scale(info);
    zero(p, sizeof p);
    mav_put_u32(p, OFF(mavlink_param_value_t, param_value), afsmc_i32_to_f32(raw, &sc));
    mav_put_u16(p, OFF(mavlink_param_value_t, param_count), (uint16_t)board_param_count());
    mav_put_u16(p, OFF(mavlink_param_value_t, param_index), (uint16_t)index);
    put_text(p, OFF(mavlink_param_value_t, param_id), 16u, info->name);
    p[OFF(mavlink_param_value_t, param_type)] = MAV_PARAM_TYPE_REAL32;
    send_msg(mb, MAVLINK_MSG_ID_PARAM_VALUE, p, (uint8_t)sizeof p);
}

static bool for_us(const mav_board_t *mb, uint8_t sys, uint8_t comp)
{
    return (sys == 0u || sys == mb->link.sysid) && (comp == 0u || comp == mb->link.compid);
}

static mav_rx_result_t on_param_request_list(mav_board_t *mb, const mav_rx_msg_t *m)
{
    uint32_t i;
    if (!for_us(mb, m->payload[OFF(mavlink_param_request_list_t, target_system)],
                m->payload[OFF(mavlink_param_request_list_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    if (!read_allowed(mb, m, board_param_count())) {
        return MAV_RX_RATE_LIMITED;
    }
    for (i = 0u; i < board_param_count(); i++) {
        send_param(mb, i);
    }
    return MAV_RX_ACCEPTED;
}

/* A refusal as a code (AFSMC_PARAM_REFUSAL): the host tells refusals apart by it. */
static void send_param_refused(mav_board_t *mb, uint16_t index, const uint8_t *id16, uint8_t reason)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_PARAM_REFUSED_LEN];
    size_t i;
    zero(p, sizeof p);
    mav_put_u16(p, OFF(mavlink_afsmc_param_refused_t, param_index), index);
    for (i = 0u; i < 16u; i++) {
        p[OFF(mavlink_afsmc_param_refused_t, param_id) + i] = id16[i];
    }
    p[OFF(mavlink_afsmc_param_refused_t, reason)] = reason;
    send_msg(mb, MAVLINK_MSG_ID_AFSMC_PARAM_REFUSED, p, (uint8_t)sizeof p);
}

static int32_t find_param(const uint8_t *id16)
{
    char name[17];
    size_t i;
    for (i = 0u; i < 16u; i++) {
        name[i] = (char)id16[i];
    }
    name[16] = '\0';
    return board_param_find(name, 16u);
}

static mav_rx_result_t on_param_request_read(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint16_t raw_index = mav_get_u16(m->payload, OFF(mavlink_param_request_read_t, param_index));
    int32_t index;
    if (!for_us(mb, m->payload[OFF(mavlink_param_request_read_t, target_system)],
                m->payload[OFF(mavlink_param_request_read_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    if (!read_allowed(mb, m, 1u)) {
        return MAV_RX_RATE_LIMITED;
    }
    if (raw_index == 0xffffu) { /* -1: by name */
        index = find_param(&m->payload[OFF(mavlink_param_request_read_t, param_id)]);
    } else {
        index = raw_index < board_param_count() ? (int32_t)raw_index : -1;
    }
    if (index < 0) {
        send_param_refused(mb, raw_index, &m->payload[OFF(mavlink_param_request_read_t, param_id)],
                           AFSMC_PARAM_REFUSAL_UNKNOWN);
        send_text(mb, MAV_SEVERITY_WARNING, "PARAM_REQUEST_READ: unknown parameter", NULL, NULL);
        return MAV_RX_BAD_VALUE;
    }
    send_param(mb, (uint32_t)index);
    return MAV_RX_ACCEPTED;
}

static mav_rx_result_t on_param_set(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint32_t bits = mav_get_u32(m->payload, OFF(mavlink_param_set_t, param_value));
    const uint8_t *id16 = &m->payload[OFF(mavlink_param_set_t, param_id)];
    const board_param_info_t *info;
    const char *why = NULL;
    uint8_t reason = 0u;
    int32_t index;
    int32_t raw = 0;
    afsmc_fx_scale_t sc;
    if (!for_us(mb, m->payload[OFF(mavlink_param_set_t, target_system)],
                m->payload[OFF(mavlink_param_set_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    index = find_param(id16);
    info = index < 0 ? NULL : board_param_info((uint32_t)index);
    if (info == NULL) {
        send_param_refused(mb, 0xffffu, id16, AFSMC_PARAM_REFUSAL_UNKNOWN);
        send_text(mb, MAV_SEVERITY_WARNING, "PARAM_SET: unknown parameter", NULL, NULL);
        return MAV_RX_BAD_VALUE;
    }
    sc = param_scale(info);
    switch (afsmc_f32_to_i32(bits, &sc, &raw)) {
    case AFSMC_F32_OK:
        switch (board_param_set(mb->board, (uint32_t)index, raw)) {
        case BOARD_PARAM_OK:
            break;
        case BOARD_PARAM_ARMED:
            why = " refused: armed";
            reason = AFSMC_PARAM_REFUSAL_ARMED;
            break;
        case BOARD_PARAM_RANGE:
        case BOARD_PARAM_UNKNOWN:
        default:
            why = " refused: out of range";
            reason = AFSMC_PARAM_REFUSAL_OUT_OF_RANGE;
            break;
        }
        break;
    case AFSMC_F32_NOT_FINITE:
        why = " refused: not finite";
        reason = AFSMC_PARAM_REFUSAL_NOT_FINITE;
        break;
    case AFSMC_F32_SATURATED:
    case AFSMC_F32_BAD_SCALE:
    default:
        why = " refused: out of range";
        reason = AFSMC_PARAM_REFUSAL_OUT_OF_RANGE;
        break;
    }
    /* the answer is always the value now in the table: the new one, or the old one */
    send_param(mb, (uint32_t)index);
    if (why != NULL) {
        send_param_refused(mb, (uint16_t)index, id16, reason);
        send_text(mb, MAV_SEVERITY_WARNING, "PARAM_SET ", info->name, why);
        return MAV_RX_BAD_VALUE;
    }
    return MAV_RX_ACCEPTED;
}

/* ---- commands ------------------------------------------------------------------------- */

static void send_ack(mav_board_t *mb, uint16_t command, uint8_t result, int32_t param2,
                     const mav_rx_msg_t *req)
{
    uint8_t p[MAVLINK_MSG_ID_COMMAND_ACK_LEN];
    zero(p, sizeof p);
    mav_put_u16(p, OFF(mavlink_command_ack_t, command), command);
    p[OFF(mavlink_command_ack_t, result)] = result;
    mav_put_i32(p, OFF(mavlink_command_ack_t, result_param2), param2);
    p[OFF(mavlink_command_ack_t, target_system)] = req->sysid;
    p[OFF(mavlink_command_ack_t, target_component)] = req->compid;
    send_msg(mb, MAVLINK_MSG_ID_COMMAND_ACK, p, (uint8_t)sizeof p);
}

/* A float32 parameter that must be an exact integer (a command's argument, not a measured
 * value): true with *v when the bit pattern is exactly an integer within int32 (-0.0 is 0);
 * 0.5, 1.49, -0.4, NaN and infinities give false. No float arithmetic: the integer found by
 * the rounding conversion must convert back to the very same bit pattern. Cannot overflow
 * (afsmc_f32_to_i32 saturates and reports it). */
static bool f32_exact_int(uint32_t bits, int32_t *v)
{
    int32_t r = 0;
    if ((bits & 0x7fffffffu) == 0u) {
        *v = 0;
        return true;
    }
    if (afsmc_f32_to_i32(bits, &SCALE_UNIT, &r) != AFSMC_F32_OK ||
        afsmc_i32_to_f32(r, &SCALE_UNIT) != bits) {
        return false;
    }
    *v = r;
    return true;
}

static mav_rx_result_t on_command_long(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint16_t cmd = mav_get_u16(m->payload, OFF(mavlink_command_long_t, command));
    int32_t p1 = 0;
    const bool p1_int = f32_exact_int(mav_get_u32(m->payload, OFF(mavlink_command_long_t, param1)), &p1);
    if (!for_us(mb, m->payload[OFF(mavlink_command_long_t, target_system)],
                m->payload[OFF(mavlink_command_long_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    if (cmd == MAV_CMD_COMPONENT_ARM_DISARM) {
        uint8_t detail = 0u;
        board_cmd_status_t r;
        if (!p1_int || (p1 != 0 && p1 != 1)) { /* exactly 1 or 0, as CAN's ARM / DISARM codes */
            send_ack(mb, cmd, MAV_RESULT_DENIED, 0, m);
            send_text(mb, MAV_SEVERITY_WARNING, "ARM_DISARM refused: param1 must be 1 or 0", NULL,
                      NULL);
            return MAV_RX_BAD_VALUE;
        }
        r = p1 == 1 ? board_arm(mb->board, &detail) : board_disarm(mb->board);
        if (p1 == 1 && r == BOARD_CMD_OK) {
            mb->rx_armed = true; /* the sender of an accepted ARM becomes the peer */
        }
        if (r == BOARD_CMD_OK || r == BOARD_CMD_ALREADY) {
            /* ACCEPTED for ground stations either way; ARM while armed says ALREADY in
             * result_param2, as CAN's CMD_ACK does in its result */
            send_ack(mb, cmd, MAV_RESULT_ACCEPTED,
                     r == BOARD_CMD_ALREADY ? (int32_t)AFSMC_CMD_DETAIL_ALREADY : (int32_t)AFSMC_CMD_DETAIL_DONE, m);
            return MAV_RX_ACCEPTED;
        }
        send_ack(mb, cmd, MAV_RESULT_DENIED, (int32_t)detail, m);
        send_text(mb, MAV_SEVERITY_ERROR, "ARM refused: parameters rejected by the controller",
                  NULL, NULL);
        return MAV_RX_BAD_VALUE;
    }
    if (cmd == MAV_CMD_REQUEST_MESSAGE || cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES) {
        const int32_t id = cmd == MAV_CMD_REQUEST_MESSAGE ? p1 : (int32_t)MAVLINK_MSG_ID_AUTOPILOT_VERSION;
        if ((cmd == MAV_CMD_REQUEST_MESSAGE && !p1_int) ||
            (id != (int32_t)MAVLINK_MSG_ID_HEARTBEAT && id != (int32_t)MAVLINK_MSG_ID_SYS_STATUS &&
             id != (int32_t)MAVLINK_MSG_ID_AUTOPILOT_VERSION &&
             id != (int32_t)MAVLINK_MSG_ID_AFSMC_LINK_STATUS &&
             id != (int32_t)MAVLINK_MSG_ID_AFSMC_BOARD_STATUS)) {
            send_ack(mb, cmd, MAV_RESULT_DENIED, 0, m);
            return MAV_RX_BAD_VALUE;
        }
        send_ack(mb, cmd, MAV_RESULT_ACCEPTED, 0, m);
        if (id == (int32_t)MAVLINK_MSG_ID_HEARTBEAT) {
            send_heartbeat(mb);
        } else if (id == (int32_t)MAVLINK_MSG_ID_SYS_STATUS) {
            send_sys_status(mb);
        } else if (id == (int32_t)MAVLINK_MSG_ID_AUTOPILOT_VERSION) {
            send_autopilot_version(mb);
        } else if (id == (int32_t)MAVLINK_MSG_ID_AFSMC_BOARD_STATUS) {
            send_board_status(mb); /* counts as of before this request */
        } else {
            send_link_status(mb); /* counts as of before this request */
        }
        return MAV_RX_ACCEPTED;
    }
    if (cmd == MAV_CMD_AFSMC_CLEAR_COUNTERS) {
        board_clear_counters(mb->board);
        zero((uint8_t *)&mb->link.counters, sizeof mb->link.counters);
        send_ack(mb, cmd, MAV_RESULT_ACCEPTED, 0, m);
        return MAV_RX_ACCEPTED;
    }
    board_count_cmd_rejected(mb->board);
    send_ack(mb, cmd, MAV_RESULT_UNSUPPORTED, 0, m);
    return MAV_RX_ACCEPTED;
}

/* ---- MAVLink FTP: not offered. Every request gets a NAK at once, so that a ground station
 * that tries to download the parameters by FTP first (MAVProxy) falls back to
 * PARAM_REQUEST_LIST immediately instead of timing out. ---- */

#define FTP_OP_NAK 129u
#define FTP_ERR_FILE_NOT_FOUND 10u

static mav_rx_result_t on_ftp(mav_board_t *mb, const mav_rx_msg_t *m)
{
    uint8_t p[MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL_LEN];
    const size_t req = OFF(mavlink_file_transfer_protocol_t, payload);
    if (!for_us(mb, m->payload[OFF(mavlink_file_transfer_protocol_t, target_system)],
                m->payload[OFF(mavlink_file_transfer_protocol_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    zero(p, sizeof p);
    p[OFF(mavlink_file_transfer_protocol_t, target_system)] = m->sysid;
    p[OFF(mavlink_file_transfer_protocol_t, target_component)] = m->compid;
    /* FTP header: seq u16, session u8, opcode u8, size u8, req_opcode u8, burst u8, pad u8,
     * offset u32, data[] */
    mav_put_u16(p, req, (uint16_t)(mav_get_u16(m->payload, req) + 1u));
    p[req + 2u] = m->payload[req + 2u];
    p[req + 3u] = FTP_OP_NAK;
    p[req + 4u] = 1u;
    p[req + 5u] = m->payload[req + 3u];
    p[req + 12u] = FTP_ERR_FILE_NOT_FOUND;
    send_msg(mb, MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL, p, (uint8_t)sizeof p);
    return MAV_RX_ACCEPTED;
}

/* ---- the control stream --------------------------------------------------------------- */

static bool in_range(int32_t v, long lo, long hi)
{
    return (long)v >= lo && (long)v <= hi;
}

/* The setpoint part of a sample, as both sample messages carry it: the same words at
 * their own offsets. The board's clock wraps at 2^32 us. */
static void get_setpoint(const uint8_t *p, size_t off_z_d, size_t off_z_d_dot, size_t off_z_d_ddot,
                         uint32_t seq, uint64_t t_us, board_setpoint_t *sp)
{
    sp->seq = seq;
    sp->z_d_um = mav_get_i32(p, off_z_d);
    sp->z_d_dot_um_s = mav_get_i32(p, off_z_d_dot);
    sp->z_d_ddot_um_s2 = mav_get_i32(p, off_z_d_ddot);
    sp->time_us = (uint32_t)t_us;
}

static bool setpoint_in_range(const board_setpoint_t *sp)
{
    return in_range(sp->z_d_um, BOARD_DEPTH_MIN_UM, BOARD_DEPTH_MAX_UM) &&
           in_range(sp->z_d_dot_um_s, BOARD_VEL_MIN_UM_S, BOARD_VEL_MAX_UM_S) &&
           in_range(sp->z_d_ddot_um_s2, BOARD_ACC_MIN_UM_S2, BOARD_ACC_MAX_UM_S2);
}

/* The setpoint and time of the sample the last step answered (the measurement's words are
 * compared by the caller, per kind of sample). */
static bool is_last_setpoint(const mav_board_t *mb, const board_setpoint_t *sp, uint64_t t_us)
{
    const board_t *b = mb->board;
    return mb->have_out && b->have_sample && b->have_setpoint && mb->last_out.seq == sp->seq &&
           b->setpoint.seq == sp->seq && b->setpoint.z_d_um == sp->z_d_um &&
           b->setpoint.z_d_dot_um_s == sp->z_d_dot_um_s &&
           b->setpoint.z_d_ddot_um_s2 == sp->z_d_ddot_um_s2 && mb->last_sample_time_us == t_us;
}

/* The sample (seq, setpoint and every measured word) is the one the last step answered. */
static bool is_last_sample(const mav_board_t *mb, const board_sample_t *smp,
                           const board_setpoint_t *sp, uint64_t t_us)
{
    const board_sample_t *last = &mb->board->sample;
    return is_last_setpoint(mb, sp, t_us) && last->seq == smp->seq &&
           last->depth_um == smp->depth_um && last->velocity_um_s == smp->velocity_um_s;
}

static bool is_last_sensor(const mav_board_t *mb, const board_sensor_t *smp,
                           const board_setpoint_t *sp, uint64_t t_us)
{
    const board_sensor_t *last = &mb->board->sensor;
    return is_last_setpoint(mb, sp, t_us) && last->seq == smp->seq && last->d1 == smp->d1 &&
           last->d2 == smp->d2 && last->acc_valid == smp->acc_valid &&
           last->acc_raw == smp->acc_raw;
}

/* A sample whose setpoint the board refused (stale, repeated). In lockstep, the very sample
 * the last step answered means the host lost our answer: the same again, through
 * board_repeat_output (zero thrust and a neutral ESC on a board no longer ARMED), with the
 * AFSMC_ESC too in sensor mode. Anything else is counted by the board and dropped. */
static mav_rx_result_t on_refused_setpoint(mav_board_t *mb, bool same_as_last, bool sensor)
{
    board_output_t again;
    if (!mb->lockstep || !same_as_last) {
        return MAV_RX_BAD_VALUE;
    }
    again = mb->last_out;
    board_repeat_output(mb->board, &again);
    send_thrust(mb, &again);
    if (sensor) {
        send_esc(mb, &again);
    }
    return MAV_RX_ACCEPTED;
}

/* A sample the board took: in lockstep it is stepped at once. */
static mav_rx_result_t on_taken_sample(mav_board_t *mb, uint64_t t_us)
{
    mb->last_sample_time_us = t_us;
    if (mb->lockstep) {
        mav_board_step(mb);
    }
    return MAV_RX_ACCEPTED;
}

static mav_rx_result_t on_state_sample(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint8_t *p = m->payload;
    board_setpoint_t sp;
    board_sample_t smp;
    uint64_t t_us;
    if (p[OFF(mavlink_afsmc_state_sample_t, target_system)] != mb->link.sysid ||
        !for_us(mb, mb->link.sysid, p[OFF(mavlink_afsmc_state_sample_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    t_us = mav_get_u64(p, OFF(mavlink_afsmc_state_sample_t, time_us));
    smp.seq = mav_get_u32(p, OFF(mavlink_afsmc_state_sample_t, seq));
    smp.depth_um = mav_get_i32(p, OFF(mavlink_afsmc_state_sample_t, depth_um));
    smp.velocity_um_s = mav_get_i32(p, OFF(mavlink_afsmc_state_sample_t, velocity_um_s));
    get_setpoint(p, OFF(mavlink_afsmc_state_sample_t, z_d_um),
                 OFF(mavlink_afsmc_state_sample_t, z_d_dot_um_s),
                 OFF(mavlink_afsmc_state_sample_t, z_d_ddot_um_s2), smp.seq, t_us, &sp);
    if (!in_range(smp.depth_um, BOARD_DEPTH_MIN_UM, BOARD_DEPTH_MAX_UM) ||
        !in_range(smp.velocity_um_s, BOARD_VEL_MIN_UM_S, BOARD_VEL_MAX_UM_S) ||
        !setpoint_in_range(&sp)) {
        board_count_drop(mb->board, BOARD_DROP_OUT_OF_RANGE);
        return MAV_RX_BAD_VALUE;
    }
    if (board_on_setpoint(mb->board, &sp) != BOARD_DROP_COUNT) {
        return on_refused_setpoint(mb, is_last_sample(mb, &smp, &sp, t_us), false);
    }
    if (board_on_sample(mb->board, &smp) != BOARD_DROP_COUNT) {
        return MAV_RX_BAD_VALUE;
    }
    return on_taken_sample(mb, t_us);
}

static mav_rx_result_t on_sensor_sample(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint8_t *p = m->payload;
    board_setpoint_t sp;
    board_sensor_t smp;
    uint64_t t_us;
    uint8_t flags;
    uint16_t acc_word;
    if (p[OFF(mavlink_afsmc_sensor_sample_t, target_system)] != mb->link.sysid ||
        !for_us(mb, mb->link.sysid, p[OFF(mavlink_afsmc_sensor_sample_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    if (!board_sensor_input(mb->board)) {
        board_count_drop(mb->board, BOARD_DROP_UNKNOWN_ID);
        return MAV_RX_BAD_VALUE;   /* counted by the board (drop_unknown_id) */
    }
    t_us = mav_get_u64(p, OFF(mavlink_afsmc_sensor_sample_t, time_us));
    flags = p[OFF(mavlink_afsmc_sensor_sample_t, flags)];
    smp.seq = mav_get_u32(p, OFF(mavlink_afsmc_sensor_sample_t, seq));
    smp.d1 = mav_get_u32(p, OFF(mavlink_afsmc_sensor_sample_t, d1));
    smp.d2 = mav_get_u32(p, OFF(mavlink_afsmc_sensor_sample_t, d2));
    smp.acc_valid = (flags & AFSMC_SENSOR_FLAG_ACC_VALID) != 0u;
    acc_word = mav_get_u16(p, OFF(mavlink_afsmc_sensor_sample_t, acc_z));
    smp.acc_raw = acc_word <= 0x7FFFu ? (int32_t)acc_word : (int32_t)acc_word - 65536;
    get_setpoint(p, OFF(mavlink_afsmc_sensor_sample_t, z_d_um),
                 OFF(mavlink_afsmc_sensor_sample_t, z_d_dot_um_s),
                 OFF(mavlink_afsmc_sensor_sample_t, z_d_ddot_um_s2), smp.seq, t_us, &sp);
    if ((flags & (uint8_t)~AFSMC_SENSOR_FLAG_ACC_VALID) != 0u || smp.d1 > MS5837_ADC_MAX ||
        smp.d2 > MS5837_ADC_MAX || !setpoint_in_range(&sp)) {
        board_count_drop(mb->board, BOARD_DROP_OUT_OF_RANGE);
        return MAV_RX_BAD_VALUE;
    }
    if (board_on_setpoint(mb->board, &sp) != BOARD_DROP_COUNT) {
        return on_refused_setpoint(mb, is_last_sensor(mb, &smp, &sp, t_us), true);
    }
    if (board_on_sensor(mb->board, &smp) != BOARD_DROP_COUNT) {
        return MAV_RX_BAD_VALUE;
    }
    return on_taken_sample(mb, t_us);
}

static mav_rx_result_t on_sim_time(mav_board_t *mb, const mav_rx_msg_t *m)
{
    const uint8_t *p = m->payload;
    if (p[OFF(mavlink_afsmc_sim_time_t, target_system)] != mb->link.sysid ||
        !for_us(mb, mb->link.sysid, p[OFF(mavlink_afsmc_sim_time_t, target_component)])) {
        return MAV_RX_OTHER_TARGET;
    }
    /* the board's clock wraps at 2^32 us */
    board_on_sim_time(mb->board, (uint32_t)mav_get_u64(p, OFF(mavlink_afsmc_sim_time_t, time_us)));
    return MAV_RX_ACCEPTED;
}

/* ---- dispatch ------------------------------------------------------------------------- */

static void publish_events(mav_board_t *mb)
{
    const uint32_t ev = board_take_events(mb->board);
    if ((ev & BOARD_EV_MODE_CHANGED) != 0u) {
        switch (board_mode(mb->board)) {
        case BOARD_ARMED:
            send_text(mb, MAV_SEVERITY_NOTICE, "AFSMC board: ARMED", NULL, NULL);
            break;
        case BOARD_FAILSAFE:
            send_text(mb, MAV_SEVERITY_CRITICAL, "AFSMC board: FAILSAFE (no state sample)", NULL,
                      NULL);
            break;
        case BOARD_DISARMED:
        default:
            send_text(mb, MAV_SEVERITY_NOTICE, "AFSMC board: DISARMED", NULL, NULL);
            break;
        }
        send_heartbeat(mb);
    }
}

static mav_rx_result_t handle(void *ctx, const mav_rx_msg_t *m)
{
    mav_board_t *mb = ctx;
    mav_rx_result_t r;
    switch (m->msgid) {
    case MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE:
        r = on_state_sample(mb, m);
        break;
    case MAVLINK_MSG_ID_AFSMC_SENSOR_SAMPLE:
        r = on_sensor_sample(mb, m);
        break;
    case MAVLINK_MSG_ID_AFSMC_SIM_TIME:
        r = on_sim_time(mb, m);
        break;
    case MAVLINK_MSG_ID_HEARTBEAT:
        r = MAV_RX_ACCEPTED; /* a ground station's presence (with signing: signed only) */
        break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        r = on_param_request_list(mb, m);
        break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ:
        r = on_param_request_read(mb, m);
        break;
    case MAVLINK_MSG_ID_PARAM_SET:
        r = on_param_set(mb, m);
        break;
    case MAVLINK_MSG_ID_COMMAND_LONG:
        r = on_command_long(mb, m);
        break;
    case MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
        r = on_ftp(mb, m);
        break;
    default:
        board_count_drop(mb->board, BOARD_DROP_UNKNOWN_ID);
        return MAV_RX_UNKNOWN;
    }
    if (r == MAV_RX_ACCEPTED) {
        board_count_rx_ok(mb->board);
        if (!mb->link.signing || m->is_signed) {
            mb->rx_claim = true; /* unsigned reads under signing never claim the peer */
        }
    }
    publish_events(mb);
    return r;
}

/* ---- public --------------------------------------------------------------------------- */

void mav_board_init(mav_board_t *mb, board_t *board, bool lockstep, mav_send_fn send, void *send_ctx)
{
    zero((uint8_t *)mb, sizeof(*mb));
    mb->board = board;
    mb->lockstep = lockstep;
    mb->send = send;
    mb->send_ctx = send_ctx;
    mb->read_tokens = MAV_BOARD_READ_RATE_PER_S;
    mav_link_init(&mb->link, MAV_BOARD_SYSID, MAV_BOARD_COMPID);
}

bool mav_board_rx(mav_board_t *mb, const uint8_t *buf, size_t len, bool from_peer)
{
    mb->rx_from_peer = from_peer;
    mb->rx_claim = false;
    mb->rx_armed = false;
    mav_link_rx_datagram(&mb->link, buf, len, handle, mb);
    if (!mb->rx_claim) {
        return false;
    }
    if (from_peer || mb->rx_armed || board_mode(mb->board) == BOARD_DISARMED) {
        return true;
    }
    if (mb->link.counters.rx_peer_refused != 0xffffffffu) {
        mb->link.counters.rx_peer_refused++; /* the peer is fixed while armed */
    }
    return false;
}

void mav_board_step(mav_board_t *mb)
{
    board_output_t out;
    board_step(mb->board, &out);
    mb->last_out = out;
    mb->have_out = true;
    send_thrust(mb, &out);
    send_esc(mb, &out);
    publish_events(mb);
}

void mav_board_poll(mav_board_t *mb, uint32_t now_ms)
{
    mb->now_ms = now_ms;
    publish_events(mb); /* e.g. a watchdog trip seen by board_tick */
    if ((int32_t)(now_ms - mb->next_1hz_ms) >= 0) {
        mb->next_1hz_ms = now_ms + 1000u;
        send_heartbeat(mb);
        send_sys_status(mb);
        send_link_status(mb);
        send_board_status(mb);
    }
    if ((int32_t)(now_ms - mb->next_10hz_ms) >= 0) {
        mb->next_10hz_ms = now_ms + 100u;
        send_telemetry(mb);
    }
}

void mav_board_publish_status(mav_board_t *mb)
{
    publish_events(mb);
    send_heartbeat(mb);
    send_link_status(mb);
    send_board_status(mb);
}
