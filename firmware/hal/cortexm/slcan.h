/* SLCAN (Lawicel ASCII) over the UART: the CAN frames of the DBC (protocol/PROTOCOL.md) as
 * text lines, so that python-can's `slcan` interface drives the CAN adapter of the board
 * (firmware/board/board_can.c) with no CAN controller (QEMU's mps2 and micro:bit have none).
 *
 * Lines end in '\r'. Commands: O (open), C (close), S0..S8 (bit rate: accepted, no effect),
 * V (version), N (serial number), F (status flags), Z0/Z1 (timestamps: off only) answer '\r'
 * on success and '\a' on error; tIIIL<hex> (standard data frame, open channel only) answers
 * 'z\r' and hands the frame over; TIIIIIIIIL<hex> extended frames and r/R remote frames are
 * handed over too (the adapter drops what it does not take). Anything else, a malformed
 * frame, or a line longer than any command is answered '\a' and counted (bad_lines).
 * slcan_format writes a received-frame line for the host. No heap; one instance per UART. */
#ifndef AFSMC_HAL_CORTEXM_SLCAN_H
#define AFSMC_HAL_CORTEXM_SLCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "board_can.h"

#define SLCAN_LINE_MAX 32u /* "T" + 8 id + 1 len + 16 data = 26 */

typedef void (*slcan_frame_fn)(void *ctx, const board_can_frame_t *frame);
typedef void (*slcan_write_fn)(void *ctx, const uint8_t *buf, size_t len);

typedef struct {
    char line[SLCAN_LINE_MAX];
    uint16_t len;
    bool overlong;             /* the current line is longer than any command */
    bool open;
    uint32_t frames;           /* frames handed over */
    uint32_t bad_lines;        /* refused lines (answered '\a') */
    slcan_frame_fn on_frame;
    slcan_write_fn write;
    void *ctx;
} slcan_t;

void slcan_init(slcan_t *s, slcan_frame_fn on_frame, slcan_write_fn write, void *ctx);
void slcan_feed(slcan_t *s, const uint8_t *buf, size_t len);
/* The line for one frame the board sends ("tIIIL<hex>\r"); returns its length (<= 28). */
size_t slcan_format(const board_can_frame_t *f, char out[SLCAN_LINE_MAX]);

#endif
