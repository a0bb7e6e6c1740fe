/* tb_proto.c - pack/unpack of the thruster board's CAN frames. See tb_proto.h. */
#include "tb_proto.h"

/* ---- byte helpers (little-endian, no signed shifts) ---- */
static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u24(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)(v >> 24);
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)((uint16_t)p[0] | (uint16_t)((uint16_t)p[1] << 8));
}

static uint32_t get_u24(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* Two's complement word -> int32 without implementation-defined conversion. */
static int32_t s32_from_u32(uint32_t u)
{
    if (u <= (uint32_t)INT32_MAX) {
        return (int32_t)u;
    }
    return -(int32_t)(~u) - 1;
}

static int32_t s24_from_u24(uint32_t u)
{
    u &= 0xFFFFFFu;
    if ((u & 0x800000u) != 0u) {
        return (int32_t)u - (int32_t)0x1000000;
    }
    return (int32_t)u;
}

static int32_t clamp_s32(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static bool in_range(int32_t v, int32_t lo, int32_t hi)
{
    return v >= lo && v <= hi;
}

uint16_t tb_sat_u16(uint32_t x)
{
    return x > 0xFFFFu ? (uint16_t)0xFFFFu : (uint16_t)x;
}

/* ---- host -> board ---- */
tb_unpack_t tb_unpack_board_cmd(const uint8_t *data, uint8_t len, tb_board_cmd_t *out)
{
    if (len != TB_LEN_BOARD_CMD) {
        return TB_UNPACK_BAD_LENGTH;
    }
    /* Any command byte is delivered: an unknown one is answered with UNKNOWN_CMD. */
    out->cmd = data[0];
    return TB_UNPACK_OK;
}

/* The layout STATE and SETPOINT_POS share: a depth (s32, um), a rate (s24, um/s), a seq byte;
 * each in the board's ranges, or the frame is refused whole. */
static tb_unpack_t unpack_depth_and_rate(const uint8_t *data, uint8_t len, uint8_t want_len,
                                         int32_t *depth_um, int32_t *rate_um_s, uint8_t *seq)
{
    int32_t depth, rate;
    if (len != want_len) {
        return TB_UNPACK_BAD_LENGTH;
    }
    depth = s32_from_u32(get_u32(&data[0]));
    rate = s24_from_u24(get_u24(&data[4]));
    if (!in_range(depth, BOARD_DEPTH_MIN_UM, BOARD_DEPTH_MAX_UM) ||
        !in_range(rate, BOARD_VEL_MIN_UM_S, BOARD_VEL_MAX_UM_S)) {
        return TB_UNPACK_OUT_OF_RANGE;
    }
    *depth_um = depth;
    *rate_um_s = rate;
    *seq = data[7];
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_state(const uint8_t *data, uint8_t len, tb_state_t *out)
{
    return unpack_depth_and_rate(data, len, TB_LEN_STATE, &out->depth_um, &out->velocity_um_s,
                                 &out->seq);
}

tb_unpack_t tb_unpack_setpoint_pos(const uint8_t *data, uint8_t len, tb_setpoint_pos_t *out)
{
    return unpack_depth_and_rate(data, len, TB_LEN_SETPOINT_POS, &out->z_d_um,
                                 &out->z_d_dot_um_s, &out->seq);
}

tb_unpack_t tb_unpack_setpoint_acc(const uint8_t *data, uint8_t len, tb_setpoint_acc_t *out)
{
    int32_t a;
    if (len != TB_LEN_SETPOINT_ACC) {
        return TB_UNPACK_BAD_LENGTH;
    }
    a = s24_from_u24(get_u24(&data[0]));
    if (!in_range(a, BOARD_ACC_MIN_UM_S2, BOARD_ACC_MAX_UM_S2)) {
        return TB_UNPACK_OUT_OF_RANGE;
    }
    out->z_d_ddot_um_s2 = a;
    out->seq = data[3];
    out->time_us = get_u32(&data[4]);
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_sensor_baro(const uint8_t *data, uint8_t len, tb_sensor_baro_t *out)
{
    if (len != TB_LEN_SENSOR_BARO) {
        return TB_UNPACK_BAD_LENGTH;
    }
    /* any 24-bit word is in the DBC's range; 0 is "no conversion" (the board decides) */
    out->d1 = get_u24(&data[0]);
    out->d2 = get_u24(&data[3]);
    out->seq = data[6];
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_sensor_imu(const uint8_t *data, uint8_t len, tb_sensor_imu_t *out)
{
    uint16_t a;
    if (len != TB_LEN_SENSOR_IMU) {
        return TB_UNPACK_BAD_LENGTH;
    }
    if ((data[3] & 0xFEu) != 0u) {
        return TB_UNPACK_OUT_OF_RANGE;   /* the reserved bits of the flag byte */
    }
    a = get_u16(&data[0]);
    out->acc_z = a <= 0x7FFFu ? (int32_t)a : (int32_t)a - 65536;
    out->seq = data[2];
    out->acc_valid = (data[3] & 1u) != 0u;
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_sim_time(const uint8_t *data, uint8_t len, tb_sim_time_t *out)
{
    if (len != TB_LEN_SIM_TIME) {
        return TB_UNPACK_BAD_LENGTH;
    }
    out->time_us = get_u32(&data[0]);
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_param_read(const uint8_t *data, uint8_t len, tb_param_read_t *out)
{
    if (len != TB_LEN_PARAM_READ) {
        return TB_UNPACK_BAD_LENGTH;
    }
    out->index = data[0];
    return TB_UNPACK_OK;
}

tb_unpack_t tb_unpack_param_write(const uint8_t *data, uint8_t len, tb_param_write_t *out)
{
    if (len != TB_LEN_PARAM_WRITE) {
        return TB_UNPACK_BAD_LENGTH;
    }
    out->index = data[0];
    out->value = s32_from_u32(get_u32(&data[1]));
    return TB_UNPACK_OK;
}

/* ---- packers ---- */
uint8_t tb_pack_state(const tb_state_t *m, uint8_t *data)
{
    put_u32(&data[0], (uint32_t)clamp_s32(m->depth_um, BOARD_DEPTH_MIN_UM, BOARD_DEPTH_MAX_UM));
    put_u24(&data[4], (uint32_t)clamp_s32(m->velocity_um_s, BOARD_VEL_MIN_UM_S, BOARD_VEL_MAX_UM_S));
    data[7] = m->seq;
    return TB_LEN_STATE;
}

uint8_t tb_pack_setpoint_pos(const tb_setpoint_pos_t *m, uint8_t *data)
{
    put_u32(&data[0], (uint32_t)clamp_s32(m->z_d_um, BOARD_DEPTH_MIN_UM, BOARD_DEPTH_MAX_UM));
    put_u24(&data[4], (uint32_t)clamp_s32(m->z_d_dot_um_s, BOARD_VEL_MIN_UM_S, BOARD_VEL_MAX_UM_S));
    data[7] = m->seq;
    return TB_LEN_SETPOINT_POS;
}

uint8_t tb_pack_setpoint_acc(const tb_setpoint_acc_t *m, uint8_t *data)
{
    put_u24(&data[0], (uint32_t)clamp_s32(m->z_d_ddot_um_s2, BOARD_ACC_MIN_UM_S2, BOARD_ACC_MAX_UM_S2));
    data[3] = m->seq;
    put_u32(&data[4], m->time_us);
    return TB_LEN_SETPOINT_ACC;
}

uint8_t tb_pack_param_write(const tb_param_write_t *m, uint8_t *data)
{
    data[0] = m->index;
    put_u32(&data[1], (uint32_t)m->value);
    return TB_LEN_PARAM_WRITE;
}

uint8_t tb_pack_thrust(const tb_thrust_t *m, uint8_t *data)
{
    uint8_t mode = m->mode > 2u ? (uint8_t)2u : m->mode;
    uint8_t flags = (uint8_t)((m->limited ? 1u : 0u) | (m->core_sat ? 2u : 0u) |
                              (m->setpoint_stale ? 4u : 0u) | (m->forced_zero ? 8u : 0u));
    put_u32(&data[0], (uint32_t)m->thrust_uN);
    data[4] = m->seq;
    data[5] = (uint8_t)(mode | (uint8_t)(flags << 4));
    put_u16(&data[6], m->step);
    return TB_LEN_THRUST;
}

tb_unpack_t tb_unpack_thrust(const uint8_t *data, uint8_t len, tb_thrust_t *out)
{
    if (len != TB_LEN_THRUST) {
        return TB_UNPACK_BAD_LENGTH;
    }
    out->thrust_uN = s32_from_u32(get_u32(&data[0]));
    out->seq = data[4];
    out->mode = (uint8_t)(data[5] & 0x0Fu);
    out->limited = (data[5] & 0x10u) != 0u;
    out->core_sat = (data[5] & 0x20u) != 0u;
    out->setpoint_stale = (data[5] & 0x40u) != 0u;
    out->forced_zero = (data[5] & 0x80u) != 0u;
    out->step = get_u16(&data[6]);
    return TB_UNPACK_OK;
}

uint8_t tb_pack_esc(const tb_esc_t *m, uint8_t *data)
{
    uint16_t us = m->esc_us < 1100u ? (uint16_t)1100u : (m->esc_us > 1900u ? (uint16_t)1900u : m->esc_us);
    put_u16(&data[0], us);
    data[2] = m->seq;
    data[3] = (uint8_t)((m->saturated ? 1u : 0u) | (m->baro_used ? 2u : 0u));
    return TB_LEN_ESC;
}

uint8_t tb_pack_telem_a(const tb_telem_a_t *m, uint8_t *data)
{
    put_u32(&data[0], (uint32_t)m->s_q4);
    put_u32(&data[4], (uint32_t)m->d_hat_uN);
    return TB_LEN_TELEM_A;
}

uint8_t tb_pack_telem_b(const tb_telem_b_t *m, uint8_t *data)
{
    put_u32(&data[0], (uint32_t)m->k_uN);
    put_u16(&data[4], m->sat_events);
    put_u16(&data[6], m->limit_events);
    return TB_LEN_TELEM_B;
}

uint8_t tb_pack_param_ack(const tb_param_ack_t *m, uint8_t *data)
{
    data[0] = m->index;
    data[1] = (uint8_t)((m->op & 0x0Fu) | (uint8_t)((m->status & 0x0Fu) << 4));
    put_u32(&data[2], (uint32_t)m->value);
    return TB_LEN_PARAM_ACK;
}

uint8_t tb_pack_cmd_ack(const tb_cmd_ack_t *m, uint8_t *data)
{
    data[0] = m->cmd;
    data[1] = m->result;
    data[2] = m->mode > 2u ? (uint8_t)2u : m->mode;
    data[3] = m->detail;
    return TB_LEN_CMD_ACK;
}

uint8_t tb_pack_status(const tb_status_t *m, uint8_t *data)
{
    data[0] = m->mode > 2u ? (uint8_t)2u : m->mode;
    data[1] = (uint8_t)((m->fault_watchdog ? 0x01u : 0u) | (m->fault_config ? 0x02u : 0u) |
                        (m->fault_tx ? 0x04u : 0u) | (m->fault_rx_overflow ? 0x08u : 0u) |
                        (m->fault_bus_off ? 0x10u : 0u) | (m->fault_sensor ? 0x20u : 0u) |
                        (m->clock_sim ? 0x80u : 0u));
    data[2] = m->proto_version;
    data[3] = m->last_seq;
    put_u32(&data[4], m->board_time_us);
    return TB_LEN_STATUS;
}

uint8_t tb_pack_counters(const tb_counters_t *m, uint8_t *data)
{
    put_u16(&data[0], m->v[0]);
    put_u16(&data[2], m->v[1]);
    put_u16(&data[4], m->v[2]);
    put_u16(&data[6], m->v[3]);
    return TB_LEN_COUNTERS;
}

uint8_t tb_pack_timing(const tb_timing_t *m, uint8_t *data)
{
    put_u16(&data[0], m->jitter_max_us);
    put_u16(&data[2], m->jitter_mean_us);
    put_u16(&data[4], m->exec_max_us);
    put_u16(&data[6], m->overruns);
    return TB_LEN_TIMING;
}
