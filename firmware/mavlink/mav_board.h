/* The MAVLink adapter of the thruster board: turns MAVLink messages into board-layer calls
 * (firmware/board/board.h) and the board's answers into MAVLink messages. No sockets, no
 * clock of its own: the HAL (firmware/hal/linux/mavlink_udp.c, or an MCU's UART/UDP driver)
 * hands it datagrams and the time, and sends what it produces, one datagram per message.
 *
 *   HEARTBEAT (MAV_TYPE_SUBMARINE), SYS_STATUS, AFSMC_LINK_STATUS, AFSMC_BOARD_STATUS at 1 Hz, in
 *   every mode and before the first sample (HAL time, not sample time);
 *   STATUSTEXT on every mode change and refused request;
 *   PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE (REAL32, SI units,
 *   the board's own table and ranges; a refused PARAM_SET is answered with the old value);
 *   COMMAND_LONG: MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_REQUEST_MESSAGE,
 *   MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES -> COMMAND_ACK (others: UNSUPPORTED);
 *   AFSMC_STATE_SAMPLE -> (lockstep) one control step and one AFSMC_THRUST;
 *   NAMED_VALUE_FLOAT s, d_hat, K, u and ACTUATOR_OUTPUT_STATUS at 10 Hz (HAL time).
 *
 * The peer (where the HAL sends what is not an answer to a request) is decided here, the HAL
 * only compares addresses: a datagram's sender becomes the peer when it held an accepted
 * message that may claim it (with signing: a signed one) and the board is DISARMED, or when
 * it armed the board; while ARMED or FAILSAFE the peer is fixed, and a claim from another
 * address is counted (rx_peer_refused), not obeyed. Lockstep: a repeated sample (same seq,
 * same words as the last one stepped) is answered again with the last AFSMC_THRUST, without
 * a step, so that a host may resend a sample whose answer it lost. */
#ifndef AFSMC_MAVLINK_MAV_BOARD_H
#define AFSMC_MAVLINK_MAV_BOARD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "mav_link.h"

#define MAV_BOARD_SYSID 1u
#define MAV_BOARD_COMPID 1u /* MAV_COMP_ID_AUTOPILOT1 */

/* Parameter read requests that do not come from the peer (with signing: unsigned ones) are
 * answered at most at this rate, in PARAM_VALUE messages per second (a token bucket of one
 * second's worth; a PARAM_REQUEST_LIST costs one token per parameter): a stranger cannot make
 * the board spend its time answering him. */
#define MAV_BOARD_READ_RATE_PER_S 100u

/* Send one datagram to the current peer. Returns false if it could not be sent. */
typedef bool (*mav_send_fn)(void *ctx, const uint8_t *buf, uint16_t len);

typedef struct {
    board_t *board;
    mav_link_t link;
    bool lockstep;
    mav_send_fn send;
    void *send_ctx;
    uint32_t now_ms;            /* HAL time (monotonic, ms since start) */
    uint32_t next_1hz_ms;
    uint32_t next_10hz_ms;
    board_output_t last_out;
    bool have_out;
    uint64_t last_sample_time_us;
    uint32_t read_tokens;       /* read answers left for non-peers (<= MAV_BOARD_READ_RATE_PER_S) */
    uint32_t read_refill_ms;    /* HAL time of the last refill */
    bool rx_from_peer;          /* the datagram being handled comes from the peer */
    bool rx_claim;              /* ... and holds a message that may claim the peer */
    bool rx_armed;              /* ... and armed the board */
    uint8_t tx[MAV_LINK_MAX_FRAME];
} mav_board_t;

/* board must be initialised by the caller (board_init with 32-bit sequence counters). */
void mav_board_init(mav_board_t *mb, board_t *board, bool lockstep, mav_send_fn send, void *send_ctx);

/* Feed one received datagram; from_peer: its sender is the current peer (or there is none
 * yet). Returns true if the HAL must make the sender its peer (rules above). */
bool mav_board_rx(mav_board_t *mb, const uint8_t *buf, size_t len, bool from_peer);

/* Housekeeping at HAL time now_ms: heartbeat, status, telemetry when due; in realtime the
 * HAL also calls board_tick itself. */
void mav_board_poll(mav_board_t *mb, uint32_t now_ms);

/* Realtime mode: one control step on the latest sample (called by the HAL's 500 Hz timer),
 * publishes AFSMC_THRUST. */
void mav_board_step(mav_board_t *mb);

/* Heartbeat and status now (e.g. at shutdown, after the HAL disarmed the board). */
void mav_board_publish_status(mav_board_t *mb);

#endif
