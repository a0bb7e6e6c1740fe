/* board_can.c - CAN link adapter of the board layer. See board_can.h. */
#include "board_can.h"

static void send_frame(board_can_t *c, uint32_t id, const uint8_t *data, uint8_t len)
{
    board_can_frame_t f;
    uint8_t i;
    f.id = id;
    f.len = len;
    f.extended = false;
    f.remote = false;
    f.error = false;
    for (i = 0u; i < 8u; i++) {
        f.data[i] = i < len ? data[i] : 0u;
    }
    if (!c->send(c->send_ctx, &f)) {
        board_count_tx_failed(c->board);
    }
}

static void publish_status(board_can_t *c)
{
    board_status_t b;
    tb_status_t s;
    uint8_t d[8];
    uint8_t n;
    board_get_status(c->board, &b);
    s.mode = (uint8_t)b.mode;
    s.fault_watchdog = b.fault_watchdog;
    s.fault_config = b.fault_config;
    s.fault_tx = b.fault_tx;
    s.fault_rx_overflow = b.fault_rx_overflow;
    s.clock_sim = b.clock_sim;
    s.proto_version = (uint8_t)TB_PROTO_VERSION;
    s.last_seq = (uint8_t)(b.last_seq & 0xFFu);
    s.board_time_us = b.now_us;
    s.fault_bus_off = b.fault_bus_off;
    s.fault_sensor = b.fault_sensor;
    n = tb_pack_status(&s, d);
    send_frame(c, TB_ID_STATUS, d, n);
}

void board_can_publish_report(board_can_t *c)
{
    const board_counters_t *k = board_counters(c->board);
    const board_timing_t *t = board_timing(c->board);
    tb_counters_t a, bb, cc, dd;
    tb_counters_t ee = {{0u, 0u, 0u, 0u}}; /* v[3] reserved: 0 */
    tb_timing_t tm;
    uint8_t d[8];
    uint8_t n;
    publish_status(c);
    a.v[0] = tb_sat_u16(k->drop[BOARD_DROP_UNKNOWN_ID]);
    a.v[1] = tb_sat_u16(k->drop[BOARD_DROP_BAD_LENGTH]);
    a.v[2] = tb_sat_u16(k->drop[BOARD_DROP_OUT_OF_RANGE]);
    a.v[3] = tb_sat_u16(k->drop[BOARD_DROP_STALE_SEQ]);
    n = tb_pack_counters(&a, d);
    send_frame(c, TB_ID_COUNTERS_A, d, n);
    bb.v[0] = tb_sat_u16(k->drop[BOARD_DROP_REPEATED_SEQ]);
    bb.v[1] = tb_sat_u16(k->drop[BOARD_DROP_UNPAIRED]);
    bb.v[2] = tb_sat_u16(k->drop[BOARD_DROP_RX_OVERFLOW]);
    bb.v[3] = tb_sat_u16(k->param_rejected);
    n = tb_pack_counters(&bb, d);
    send_frame(c, TB_ID_COUNTERS_B, d, n);
    cc.v[0] = tb_sat_u16(k->cmd_rejected);
    cc.v[1] = tb_sat_u16(k->watchdog_trips);
    cc.v[2] = tb_sat_u16(k->setpoint_stale);
    cc.v[3] = tb_sat_u16(k->tx_failed);
    n = tb_pack_counters(&cc, d);
    send_frame(c, TB_ID_COUNTERS_C, d, n);
    tm.jitter_max_us = tb_sat_u16(t->jitter_max_us);
    tm.jitter_mean_us = tb_sat_u16(board_jitter_mean_us(c->board));
    tm.exec_max_us = tb_sat_u16(t->exec_max_us);
    tm.overruns = tb_sat_u16(t->overruns);
    n = tb_pack_timing(&tm, d);
    send_frame(c, TB_ID_TIMING, d, n);
    dd.v[0] = tb_sat_u16(k->bus_errors);
    dd.v[1] = tb_sat_u16(k->bus_off);
    dd.v[2] = tb_sat_u16(k->link_lost);
    dd.v[3] = tb_sat_u16(k->sensor_lost);
    n = tb_pack_counters(&dd, d);
    send_frame(c, TB_ID_COUNTERS_D, d, n);
    ee.v[0] = tb_sat_u16(k->baro_rejected);
    ee.v[1] = tb_sat_u16(k->baro_stuck);
    ee.v[2] = tb_sat_u16(k->baro_implausible);
    n = tb_pack_counters(&ee, d);
    send_frame(c, TB_ID_COUNTERS_E, d, n);
}

void board_can_service(board_can_t *c)
{
    uint32_t ev = board_take_events(c->board);
    if ((ev & (BOARD_EV_MODE_CHANGED | BOARD_EV_HEARTBEAT)) != 0u) {
        publish_status(c);
    }
}

static void publish_output(board_can_t *c, const board_output_t *o)
{
    tb_thrust_t t;
    uint8_t d[8];
    uint8_t n;
    t.thrust_uN = o->thrust_uN;
    t.seq = (uint8_t)(o->seq & 0xFFu);
    t.mode = o->mode;
    t.limited = o->limited;
    t.core_sat = o->core_sat;
    t.setpoint_stale = o->setpoint_stale;
    t.forced_zero = o->forced_zero;
    t.step = (uint16_t)(o->step & 0xFFFFu);
    n = tb_pack_thrust(&t, d);
    send_frame(c, TB_ID_THRUST, d, n);
    if (o->sensor_mode) {
        tb_esc_t e;
        e.esc_us = o->esc_us;
        e.seq = t.seq;
        e.saturated = o->esc_saturated;
        e.baro_used = o->baro_used;
        n = tb_pack_esc(&e, d);
        send_frame(c, TB_ID_ESC, d, n);
    }
    if (o->publish_telemetry) {
        tb_telem_a_t a;
        tb_telem_b_t bb;
        a.s_q4 = o->s_q4;
        a.d_hat_uN = o->d_hat_uN;
        n = tb_pack_telem_a(&a, d);
        send_frame(c, TB_ID_TELEM_A, d, n);
        bb.k_uN = o->k_uN;
        bb.sat_events = tb_sat_u16(board_counters(c->board)->sat_events);
        bb.limit_events = tb_sat_u16(board_counters(c->board)->limit_events);
        n = tb_pack_telem_b(&bb, d);
        send_frame(c, TB_ID_TELEM_B, d, n);
    }
}

void board_can_step(board_can_t *c)
{
    board_output_t o;
    board_step(c->board, &o);
    c->last_out = o;
    c->have_out = true;
    publish_output(c, &o);
    board_can_service(c);
}

void board_can_init(board_can_t *c, board_t *b, bool lockstep, board_can_send_fn send, void *ctx)
{
    c->board = b;
    c->send = send;
    c->send_ctx = ctx;
    c->lockstep = lockstep;
    c->pos_valid = false;
    c->baro_valid = false;
    c->pos.z_d_um = 0;
    c->pos.z_d_dot_um_s = 0;
    c->pos.seq = 0u;
    c->have_out = false;
    c->refresh_counters = (void (*)(void *))0;
}

static bool unpack_ok(board_can_t *c, tb_unpack_t r)
{
    if (r == TB_UNPACK_BAD_LENGTH) {
        board_count_drop(c->board, BOARD_DROP_BAD_LENGTH);
        return false;
    }
    if (r == TB_UNPACK_OUT_OF_RANGE) {
        board_count_drop(c->board, BOARD_DROP_OUT_OF_RANGE);
        return false;
    }
    return true;
}

/* Where a setpoint seq stands against the last assembled setpoint. */
static board_drop_t setpoint_seq_class(const board_t *b, uint8_t seq)
{
    uint32_t d;
    if (!b->setpoint_seq_valid) {
        return BOARD_DROP_COUNT;
    }
    d = ((uint32_t)seq - b->setpoint.seq) & b->seq_mask;
    if (d == 0u) {
        return BOARD_DROP_REPEATED_SEQ;
    }
    if (d > (b->seq_mask >> 1)) {
        return BOARD_DROP_STALE_SEQ;
    }
    return BOARD_DROP_COUNT;
}

static void on_setpoint_pos(board_can_t *c, const board_can_frame_t *f)
{
    tb_setpoint_pos_t m;
    board_drop_t r;
    if (!unpack_ok(c, tb_unpack_setpoint_pos(f->data, f->len, &m))) {
        return;
    }
    r = setpoint_seq_class(c->board, m.seq);
    if (r == BOARD_DROP_COUNT && c->pos_valid && c->pos.seq == m.seq) {
        r = BOARD_DROP_REPEATED_SEQ; /* the same first half twice */
    }
    if (r != BOARD_DROP_COUNT) {
        board_count_drop(c->board, r);
        return;
    }
    if (c->pos_valid) {
        board_count_drop(c->board, BOARD_DROP_UNPAIRED); /* the waiting half never got its pair */
    }
    c->pos = m;
    c->pos_valid = true;
    board_count_rx_ok(c->board);
}

static void on_setpoint_acc(board_can_t *c, const board_can_frame_t *f)
{
    tb_setpoint_acc_t m;
    board_setpoint_t sp;
    board_drop_t r;
    if (!unpack_ok(c, tb_unpack_setpoint_acc(f->data, f->len, &m))) {
        return;
    }
    if (!c->pos_valid || c->pos.seq != m.seq) {
        r = setpoint_seq_class(c->board, m.seq);
        board_count_drop(c->board, r != BOARD_DROP_COUNT ? r : BOARD_DROP_UNPAIRED);
        return;
    }
    sp.seq = m.seq;
    sp.z_d_um = c->pos.z_d_um;
    sp.z_d_dot_um_s = c->pos.z_d_dot_um_s;
    sp.z_d_ddot_um_s2 = m.z_d_ddot_um_s2;
    sp.time_us = m.time_us;
    c->pos_valid = false;
    if (board_on_setpoint(c->board, &sp) == BOARD_DROP_COUNT) {
        board_count_rx_ok(c->board);
    }
}

static void on_state(board_can_t *c, const board_can_frame_t *f)
{
    tb_state_t m;
    board_sample_t s;
    if (!unpack_ok(c, tb_unpack_state(f->data, f->len, &m))) {
        return;
    }
    s.seq = m.seq;
    s.depth_um = m.depth_um;
    s.velocity_um_s = m.velocity_um_s;
    if (board_on_sample(c->board, &s) != BOARD_DROP_COUNT) {
        const board_t *b = c->board;
        if (c->lockstep && c->have_out && b->have_sample && c->last_out.seq == b->sample.seq &&
            b->sample.seq == (uint32_t)m.seq && b->sample.depth_um == s.depth_um &&
            b->sample.velocity_um_s == s.velocity_um_s) {
            board_output_t again = c->last_out; /* the host lost the THRUST: the same again */
            board_repeat_output(c->board, &again);
            publish_output(c, &again);
        }
        return;
    }
    board_count_rx_ok(c->board);
    if (c->lockstep) {
        board_can_step(c);
    }
}

static void on_sensor_baro(board_can_t *c, const board_can_frame_t *f)
{
    tb_sensor_baro_t m;
    if (!unpack_ok(c, tb_unpack_sensor_baro(f->data, f->len, &m))) {
        return;
    }
    if (!board_sensor_input(c->board)) {
        board_count_drop(c->board, BOARD_DROP_UNKNOWN_ID);
        return;
    }
    if (c->baro_valid) {
        board_count_drop(c->board, BOARD_DROP_UNPAIRED);  /* the earlier one had no IMU frame */
    }
    c->baro = m;
    c->baro_valid = true;
}

static void on_sensor_imu(board_can_t *c, const board_can_frame_t *f)
{
    tb_sensor_imu_t m;
    board_sensor_t s;
    if (!unpack_ok(c, tb_unpack_sensor_imu(f->data, f->len, &m))) {
        return;
    }
    s.seq = m.seq;
    s.d1 = 0u;
    s.d2 = 0u;
    s.acc_raw = m.acc_z;
    s.acc_valid = m.acc_valid;
    if (c->baro_valid) {
        if (c->baro.seq == m.seq) {
            s.d1 = c->baro.d1;
            s.d2 = c->baro.d2;
        } else {
            board_count_drop(c->board, BOARD_DROP_UNPAIRED);
        }
    }
    if (board_on_sensor(c->board, &s) != BOARD_DROP_COUNT) {
        const board_t *b = c->board;
        if (c->lockstep && c->have_out && b->have_sample && c->last_out.seq == b->sample.seq &&
            b->sample.seq == (uint32_t)m.seq) {
            board_output_t again = c->last_out; /* the host lost the THRUST: the same again */
            board_repeat_output(c->board, &again);   /* (zero thrust, neutral ESC if not ARMED) */
            publish_output(c, &again);
        }
        c->baro_valid = false;
        return;
    }
    c->baro_valid = false;
    board_count_rx_ok(c->board);
    if (c->lockstep) {
        board_can_step(c);
    }
}

static void on_cmd(board_can_t *c, const board_can_frame_t *f)
{
    tb_board_cmd_t m;
    tb_cmd_ack_t ack;
    uint8_t d[8];
    uint8_t n;
    board_cmd_status_t rc;
    if (!unpack_ok(c, tb_unpack_board_cmd(f->data, f->len, &m))) {
        return;
    }
    board_count_rx_ok(c->board);
    ack.cmd = m.cmd;
    ack.detail = 0u;
    switch (m.cmd) {
    case TB_CMD_ARM:
        rc = board_arm(c->board, &ack.detail);
        c->pos_valid = false;
        c->baro_valid = false;
        if (rc == BOARD_CMD_OK) {
            c->have_out = false; /* nothing of the last arming is answered again */
        }
        break;
    case TB_CMD_DISARM:
        rc = board_disarm(c->board);
        break;
    case TB_CMD_STATUS_REQUEST:
    case TB_CMD_CLEAR_COUNTERS:
        rc = BOARD_CMD_OK;
        break;
    default:
        rc = BOARD_CMD_UNKNOWN;
        board_count_cmd_rejected(c->board);
        break;
    }
    if (m.cmd == TB_CMD_CLEAR_COUNTERS) {
        board_clear_counters(c->board);
    }
    ack.result = (uint8_t)rc;
    ack.mode = (uint8_t)board_mode(c->board);
    n = tb_pack_cmd_ack(&ack, d);
    send_frame(c, TB_ID_CMD_ACK, d, n);
    if (m.cmd == TB_CMD_STATUS_REQUEST) {
        if (c->refresh_counters != (void (*)(void *))0) {
            c->refresh_counters(c->send_ctx);
        }
        board_can_publish_report(c);
    }
}

static void param_ack(board_can_t *c, uint8_t index, uint8_t op, uint8_t status, int32_t value)
{
    tb_param_ack_t a;
    uint8_t d[8];
    uint8_t n;
    a.index = index;
    a.op = op;
    a.status = status;
    a.value = value;
    n = tb_pack_param_ack(&a, d);
    send_frame(c, TB_ID_PARAM_ACK, d, n);
}

static void on_param_read(board_can_t *c, const board_can_frame_t *f)
{
    tb_param_read_t m;
    int32_t v = 0;
    board_param_status_t st;
    if (!unpack_ok(c, tb_unpack_param_read(f->data, f->len, &m))) {
        return;
    }
    board_count_rx_ok(c->board);
    st = board_param_get(c->board, m.index, &v);
    if (st != BOARD_PARAM_OK) {
        board_count_param_rejected(c->board);
    }
    param_ack(c, m.index, (uint8_t)TB_PARAM_OP_READ, (uint8_t)st, v);
}

static void on_param_write(board_can_t *c, const board_can_frame_t *f)
{
    tb_param_write_t m;
    int32_t v = 0;
    board_param_status_t st;
    if (!unpack_ok(c, tb_unpack_param_write(f->data, f->len, &m))) {
        return;
    }
    board_count_rx_ok(c->board);
    st = board_param_set(c->board, m.index, m.value);
    (void)board_param_get(c->board, m.index, &v); /* the value now held (old one if refused) */
    param_ack(c, m.index, (uint8_t)TB_PARAM_OP_WRITE, (uint8_t)st, v);
}

static void on_sim_time(board_can_t *c, const board_can_frame_t *f)
{
    tb_sim_time_t m;
    if (!unpack_ok(c, tb_unpack_sim_time(f->data, f->len, &m))) {
        return;
    }
    board_count_rx_ok(c->board);
    board_on_sim_time(c->board, m.time_us);
}

/* An error frame: the controller's report of the bus (its identifier holds the classes). */
static void on_error_frame(board_can_t *c, const board_can_frame_t *f)
{
    board_on_bus_error(c->board, (f->id & TB_ERR_BUSOFF) != 0u, (f->id & TB_ERR_RESTARTED) != 0u);
}

void board_can_rx(board_can_t *c, const board_can_frame_t *f)
{
    if (f->error) {
        on_error_frame(c, f);
        board_can_service(c);
        return;
    }
    if (f->remote || f->extended) {
        board_count_drop(c->board, BOARD_DROP_UNKNOWN_ID);
        return;
    }
    switch (f->id) {
    case TB_ID_STATE:
        on_state(c, f);
        break;
    case TB_ID_SETPOINT_POS:
        on_setpoint_pos(c, f);
        break;
    case TB_ID_SETPOINT_ACC:
        on_setpoint_acc(c, f);
        break;
    case TB_ID_SENSOR_BARO:
        on_sensor_baro(c, f);
        break;
    case TB_ID_SENSOR_IMU:
        on_sensor_imu(c, f);
        break;
    case TB_ID_BOARD_CMD:
        on_cmd(c, f);
        break;
    case TB_ID_PARAM_READ:
        on_param_read(c, f);
        break;
    case TB_ID_PARAM_WRITE:
        on_param_write(c, f);
        break;
    case TB_ID_SIM_TIME:
        on_sim_time(c, f);
        break;
    default:
        board_count_drop(c->board, BOARD_DROP_UNKNOWN_ID);
        break;
    }
    board_can_service(c);
}

uint32_t board_can_sizeof(void)
{
    return (uint32_t)sizeof(board_can_t);
}

uint32_t board_can_frame_sizeof(void)
{
    return (uint32_t)sizeof(board_can_frame_t);
}
