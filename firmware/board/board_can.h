/*
 * board_can.h - the CAN link adapter: CAN frames in, board calls, CAN frames out.
 * Freestanding; the HAL (Linux SocketCAN, or an MCU's CAN peripheral) supplies the frames and
 * a send function. See protocol/PROTOCOL.md for the exchange it implements.
 */
#ifndef TB_BOARD_CAN_H
#define TB_BOARD_CAN_H

#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "tb_proto.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint32_t id;        /* 11-bit (or 29-bit if extended) identifier */
    uint8_t len;        /* 0..8 */
    bool extended;
    bool remote;
    bool error;
    uint8_t data[8];
} board_can_frame_t;

/* Sends one frame; returns false if it could not be queued (counted as tx_failed). */
typedef bool (*board_can_send_fn)(void *ctx, const board_can_frame_t *frame);

typedef struct {
    board_t *board;
    board_can_send_fn send;
    void *send_ctx;
    bool lockstep;                 /* each accepted STATE runs one step and one THRUST */
    bool pos_valid;                /* first half of a setpoint waiting for its second */
    tb_setpoint_pos_t pos;
    bool baro_valid;               /* sensor mode: this period's SENSOR_BARO, waiting for its */
    tb_sensor_baro_t baro;         /* SENSOR_IMU (same seq)                                   */
    bool have_out;                 /* lockstep: the last step's output, answered again to a */
    board_output_t last_out;       /* repeated STATE (the host lost the THRUST)             */
    /* Optional (NULL: none): called before the board reports its counters (STATUS_REQUEST),
     * so that a HAL that counts some drops lazily (unknown IDs, filtered in hardware) can
     * bring them up to date. */
    void (*refresh_counters)(void *ctx);
} board_can_t;

void board_can_init(board_can_t *c, board_t *b, bool lockstep, board_can_send_fn send, void *ctx);

/* One received frame: decode, check, apply; answers (THRUST, acks, status) go out through
 * send before it returns. Lockstep: a STATE repeating the last stepped one (same seq and
 * words) is answered again with the last THRUST (+ telemetry), without a step. */
void board_can_rx(board_can_t *c, const board_can_frame_t *frame);

/* Realtime mode: one control step on the latest sample, THRUST (+ telemetry) out. */
void board_can_step(board_can_t *c);

/* Publish what the board's pending events ask for (mode change, heartbeat): STATUS. */
void board_can_service(board_can_t *c);

/* sizeof(board_can_t) and sizeof(board_can_frame_t), for host bindings. */
uint32_t board_can_sizeof(void);
uint32_t board_can_frame_sizeof(void);

/* STATUS, COUNTERS_A..C, TIMING (the answer to STATUS_REQUEST). */
void board_can_publish_report(board_can_t *c);

#ifdef __cplusplus
}
#endif

#endif /* TB_BOARD_CAN_H */
