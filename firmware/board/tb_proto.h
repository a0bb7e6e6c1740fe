/*
 * tb_proto.h - the thruster board's CAN frames (protocol/thruster_board.dbc): identifiers,
 * lengths, value ranges, and pack/unpack between 8-byte payloads and C structs.
 *
 * Freestanding C99, no heap, no float. All multi-byte signals are little-endian (Intel) and
 * start on a byte boundary except the 4-bit / 1-bit fields documented per message.
 *
 *   unpack: checks the length (exactly the DBC's) and every value against the DBC's range;
 *           on any refusal the output struct is left untouched.
 *   pack:   clamps every value to its signal's range first (a cast alone would wrap), so a
 *           packed frame always decodes inside the DBC's range.
 *
 * Keep in step with the DBC: tests/test_board_proto.py checks pack/unpack against cantools
 * on shared vectors, including the range edges.
 */
#ifndef TB_PROTO_H
#define TB_PROTO_H

#include <stdbool.h>
#include <stdint.h>

#include "board.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TB_PROTO_VERSION 1u

/* 11-bit identifiers. Host -> board. */
#define TB_ID_BOARD_CMD    0x080u
#define TB_ID_SIM_TIME     0x0C0u
#define TB_ID_STATE        0x100u
#define TB_ID_SETPOINT_POS 0x101u
#define TB_ID_SETPOINT_ACC 0x102u
#define TB_ID_SENSOR_BARO  0x103u
#define TB_ID_SENSOR_IMU   0x104u
#define TB_ID_PARAM_READ   0x140u
#define TB_ID_PARAM_WRITE  0x141u
/* Board -> host. */
#define TB_ID_THRUST       0x180u
#define TB_ID_TELEM_A      0x181u
#define TB_ID_TELEM_B      0x182u
#define TB_ID_ESC          0x183u
#define TB_ID_PARAM_ACK    0x1C0u
#define TB_ID_CMD_ACK      0x1C1u
#define TB_ID_STATUS       0x1F0u
#define TB_ID_COUNTERS_A   0x1F1u
#define TB_ID_COUNTERS_B   0x1F2u
#define TB_ID_COUNTERS_C   0x1F3u
#define TB_ID_TIMING       0x1F4u
#define TB_ID_COUNTERS_D   0x1F5u
#define TB_ID_COUNTERS_E   0x1F6u

/* Payload lengths (DLC), exactly as in the DBC. */
#define TB_LEN_BOARD_CMD    1u
#define TB_LEN_SIM_TIME     4u
#define TB_LEN_STATE        8u
#define TB_LEN_SETPOINT_POS 8u
#define TB_LEN_SETPOINT_ACC 8u
#define TB_LEN_SENSOR_BARO  7u
#define TB_LEN_SENSOR_IMU   4u
#define TB_LEN_ESC          4u
#define TB_LEN_PARAM_READ   1u
#define TB_LEN_PARAM_WRITE  5u
#define TB_LEN_THRUST       8u
#define TB_LEN_TELEM_A      8u
#define TB_LEN_TELEM_B      8u
#define TB_LEN_PARAM_ACK    6u
#define TB_LEN_CMD_ACK      4u
#define TB_LEN_STATUS       8u
#define TB_LEN_COUNTERS     8u
#define TB_LEN_TIMING       8u

/* Error frames (a bus controller's report, never a data frame): the classes in the
 * identifier the board acts on. The values are Linux's (linux/can/error.h: CAN_ERR_BUSOFF,
 * CAN_ERR_RESTARTED); an MCU's HAL maps its controller's status onto them. */
#define TB_ERR_BUSOFF    0x040u
#define TB_ERR_RESTARTED 0x100u

/* Value ranges of the host's signals: the board layer's (board.h, BOARD_*_MIN/MAX); the DBC
 * states the same in SI (tests/test_board_proto.py checks pack/unpack at the edges). */

/* Commands (BOARD_CMD.cmd) and their results (CMD_ACK.result). */
#define TB_CMD_ARM            1u
#define TB_CMD_DISARM         2u
#define TB_CMD_STATUS_REQUEST 3u
#define TB_CMD_CLEAR_COUNTERS 4u
#define TB_CMD_RESULT_OK             0u
#define TB_CMD_RESULT_REFUSED_CONFIG 1u
#define TB_CMD_RESULT_UNKNOWN_CMD    2u
#define TB_CMD_RESULT_ALREADY        3u

/* PARAM_ACK.op / .status */
#define TB_PARAM_OP_READ  1u
#define TB_PARAM_OP_WRITE 2u
#define TB_PARAM_OK            0u
#define TB_PARAM_UNKNOWN_INDEX 1u
#define TB_PARAM_OUT_OF_RANGE  2u
#define TB_PARAM_ARMED         3u

typedef enum {
    TB_UNPACK_OK = 0,
    TB_UNPACK_BAD_LENGTH = 1,
    TB_UNPACK_OUT_OF_RANGE = 2
} tb_unpack_t;

/* ---- host -> board ---- */
typedef struct { uint8_t cmd; } tb_board_cmd_t;
typedef struct { int32_t depth_um; int32_t velocity_um_s; uint8_t seq; } tb_state_t;
typedef struct { int32_t z_d_um; int32_t z_d_dot_um_s; uint8_t seq; } tb_setpoint_pos_t;
typedef struct { int32_t z_d_ddot_um_s2; uint8_t seq; uint32_t time_us; } tb_setpoint_acc_t;
typedef struct { uint32_t d1; uint32_t d2; uint8_t seq; } tb_sensor_baro_t;   /* 24-bit words */
typedef struct { int32_t acc_z; uint8_t seq; bool acc_valid; } tb_sensor_imu_t;  /* int16 word */
typedef struct { uint8_t index; } tb_param_read_t;
typedef struct { uint32_t time_us; } tb_sim_time_t;
typedef struct { uint8_t index; int32_t value; } tb_param_write_t;

/* ---- board -> host ---- */
typedef struct {
    int32_t thrust_uN;
    uint8_t seq;
    uint8_t mode;            /* 0..2 (4 bits) */
    bool limited;            /* the board's thrust limits clamped u this step */
    bool core_sat;           /* a core saturation counter moved this step */
    bool setpoint_stale;     /* the setpoint's seq differs from the state's */
    bool forced_zero;        /* thrust forced to zero: not armed, failsafe, or no sample/setpoint yet */
    uint16_t step;           /* control steps since arm, mod 2^16 */
} tb_thrust_t;
typedef struct { uint16_t esc_us; uint8_t seq; bool saturated; bool baro_used; } tb_esc_t;
typedef struct { int32_t s_q4; int32_t d_hat_uN; } tb_telem_a_t;
typedef struct { int32_t k_uN; uint16_t sat_events; uint16_t limit_events; } tb_telem_b_t;
typedef struct { uint8_t index; uint8_t op; uint8_t status; int32_t value; } tb_param_ack_t;
typedef struct { uint8_t cmd; uint8_t result; uint8_t mode; uint8_t detail; } tb_cmd_ack_t;
typedef struct {
    uint8_t mode;
    bool fault_watchdog, fault_config, fault_tx, fault_rx_overflow;
    bool clock_sim;          /* lockstep: the board's clock is the samples' time */
    uint8_t proto_version;
    uint8_t last_seq;        /* seq of the last accepted state sample */
    uint32_t board_time_us;
    bool fault_bus_off;      /* the bus controller is bus-off */
    bool fault_sensor;       /* the depth sensor was lost (sensor mode) */
} tb_status_t;
typedef struct { uint16_t v[4]; } tb_counters_t; /* COUNTERS_A/B/C: four 16-bit counters */
typedef struct { uint16_t jitter_max_us, jitter_mean_us, exec_max_us, overruns; } tb_timing_t;

/* Unpack (host -> board frames; the board calls these). */
tb_unpack_t tb_unpack_board_cmd(const uint8_t *data, uint8_t len, tb_board_cmd_t *out);
tb_unpack_t tb_unpack_state(const uint8_t *data, uint8_t len, tb_state_t *out);
tb_unpack_t tb_unpack_setpoint_pos(const uint8_t *data, uint8_t len, tb_setpoint_pos_t *out);
tb_unpack_t tb_unpack_setpoint_acc(const uint8_t *data, uint8_t len, tb_setpoint_acc_t *out);
tb_unpack_t tb_unpack_sensor_baro(const uint8_t *data, uint8_t len, tb_sensor_baro_t *out);
tb_unpack_t tb_unpack_sensor_imu(const uint8_t *data, uint8_t len, tb_sensor_imu_t *out);
tb_unpack_t tb_unpack_param_read(const uint8_t *data, uint8_t len, tb_param_read_t *out);
tb_unpack_t tb_unpack_sim_time(const uint8_t *data, uint8_t len, tb_sim_time_t *out);
tb_unpack_t tb_unpack_param_write(const uint8_t *data, uint8_t len, tb_param_write_t *out);

/* Pack. Each returns the frame length and fills data[0..len-1] (data has room for 8). The
 * host -> board packers of the frames with ranges exist for the tests (pack/unpack against
 * cantools at the edges) and for a C host; they clamp like the others. */
uint8_t tb_pack_state(const tb_state_t *m, uint8_t *data);
uint8_t tb_pack_setpoint_pos(const tb_setpoint_pos_t *m, uint8_t *data);
uint8_t tb_pack_setpoint_acc(const tb_setpoint_acc_t *m, uint8_t *data);
uint8_t tb_pack_param_write(const tb_param_write_t *m, uint8_t *data);
uint8_t tb_pack_thrust(const tb_thrust_t *m, uint8_t *data);
/* ESC: esc_us clamped to 1100..1900. */
uint8_t tb_pack_esc(const tb_esc_t *m, uint8_t *data);
uint8_t tb_pack_telem_a(const tb_telem_a_t *m, uint8_t *data);
uint8_t tb_pack_telem_b(const tb_telem_b_t *m, uint8_t *data);
uint8_t tb_pack_param_ack(const tb_param_ack_t *m, uint8_t *data);
uint8_t tb_pack_cmd_ack(const tb_cmd_ack_t *m, uint8_t *data);
uint8_t tb_pack_status(const tb_status_t *m, uint8_t *data);
uint8_t tb_pack_counters(const tb_counters_t *m, uint8_t *data);
uint8_t tb_pack_timing(const tb_timing_t *m, uint8_t *data);

/* Unpack of the board -> host frames (tests and C hosts; no range refusals beyond length). */
tb_unpack_t tb_unpack_thrust(const uint8_t *data, uint8_t len, tb_thrust_t *out);

/* Saturating 32 -> 16 bit view used by the counter frames. */
uint16_t tb_sat_u16(uint32_t x);

#ifdef __cplusplus
}
#endif

#endif /* TB_PROTO_H */
