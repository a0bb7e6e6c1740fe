/* MAVLink over a byte stream (a UART): cuts the stream into candidate frames and hands each
 * to the link layer as one "datagram" (mav_link_rx_datagram's rule: frames never span
 * datagrams), so the link's own parser, CRC and counters judge it, exactly as over UDP.
 *
 * - Bytes outside any frame are handed over as one run (at most MAV_STREAM_GARBAGE_RUN bytes
 *   a run): the link counts each as rx_garbage.
 * - A candidate frame is cut by its header's length (MAVLink 2: 10-byte header, payload,
 *   CRC, a 13-byte signature when flagged; MAVLink 1: 6-byte header). If the link refuses it
 *   (deliver returns false: a bad CRC or a refused header, e.g. a frame truncated on the wire
 *   whose length ran into the next frame), the framer looks for the next start byte inside
 *   the refused bytes and parses on from there, so that the frame after a truncated one is
 *   not lost with it. The bytes it skips were counted with the refused frame, not again.
 * No heap, no clock; one instance per stream. */
#ifndef AFSMC_MAVLINK_MAV_STREAM_H
#define AFSMC_MAVLINK_MAV_STREAM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mav_link.h"

#define MAV_STREAM_GARBAGE_RUN 32u

/* Hands one candidate frame (or one run of garbage) to the link; returns false if the link
 * refused it as a frame (bad CRC, refused header). Garbage runs' answers are ignored. */
typedef bool (*mav_stream_deliver_fn)(void *ctx, const uint8_t *buf, size_t len);

typedef struct {
    uint8_t frame[MAV_LINK_MAX_FRAME];
    uint16_t frame_len;                   /* bytes of the candidate frame held */
    uint8_t garbage[MAV_STREAM_GARBAGE_RUN];
    uint16_t garbage_len;
    uint32_t frames;                      /* candidate frames delivered */
    uint32_t resyncs;                     /* refused candidates searched for a start byte */
} mav_stream_t;

void mav_stream_init(mav_stream_t *s);

/* Feeds received bytes; deliver is called for every complete candidate frame or garbage run. */
void mav_stream_feed(mav_stream_t *s, const uint8_t *buf, size_t len, mav_stream_deliver_fn deliver,
                     void *ctx);

#endif
