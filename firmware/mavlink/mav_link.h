/* The MAVLink 2 link layer of the board: one datagram in, zero or more accepted messages out
 * to a handler; messages out packed into one buffer each (one datagram per message).
 * Framing, CRC and signing are the generated MAVLink C library's (mavlink_helpers.h), included
 * in mav_link.c only; this module adds the policy and counts every drop under one reason.
 *
 * Signing (when a 32-byte key is set): messages that change the board (PARAM_SET,
 * COMMAND_LONG, AFSMC_STATE_SAMPLE and anything else not read-only) are accepted only when
 * signed with the key; unsigned ones count as rx_unsigned, wrong signatures as
 * rx_bad_signature, and a timestamp not newer than the last one of the same stream (sysid,
 * compid, link id), or more than a minute older than the newest seen, as rx_replay.
 * Only the read-only requests PARAM_REQUEST_READ and PARAM_REQUEST_LIST are accepted unsigned
 * (the adapter answers them to their sender only, rate-limited, and they never make the sender
 * the board's peer); everything else unsigned, HEARTBEAT included, is dropped as rx_unsigned.
 * Outgoing messages are signed. */
#ifndef AFSMC_MAVLINK_MAV_LINK_H
#define AFSMC_MAVLINK_MAV_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define MAV_LINK_MAX_FRAME 280u /* MAVLINK_MAX_PACKET_LEN: 12 + 255 + 13 */
#define MAV_LINK_MAX_PAYLOAD 255u
#define MAV_LINK_KEY_LEN 32u

/* Counters, one per reason; every received byte sequence ends up in exactly one of the rx_*
 * message counters (or rx_garbage for bytes outside any frame). */
typedef struct {
    uint32_t rx_ok;
    uint32_t rx_bad_crc;
    uint32_t rx_garbage;       /* bytes outside frames, malformed headers, truncated frames */
    uint32_t rx_unknown_id;    /* message IDs not in the dialect or not handled by the board */
    uint32_t rx_other_target;
    uint32_t rx_unsigned;
    uint32_t rx_bad_signature;
    uint32_t rx_replay;
    uint32_t rx_bad_value;
    uint32_t rx_rate_limited;  /* read requests beyond the rate allowed to non-peers */
    uint32_t rx_peer_refused;  /* accepted messages whose sender was not made the peer
                                  (the peer is fixed while armed); not a drop */
    uint32_t rx_datagrams;
    uint32_t tx_datagrams;
} mav_counters_t;

/* What the handler did with an accepted (framed, CRC-checked, signature-checked) message. */
typedef enum {
    MAV_RX_ACCEPTED = 0,
    MAV_RX_UNKNOWN = 1,      /* valid frame, message not handled */
    MAV_RX_OTHER_TARGET = 2, /* addressed to another system or component */
    MAV_RX_BAD_VALUE = 3,    /* refused value (range, not finite, bad sequence) */
    MAV_RX_RATE_LIMITED = 4  /* a read request beyond the rate allowed (not answered) */
} mav_rx_result_t;

/* A received message as the handler sees it: payload zero-extended to 255 bytes, so fields
 * beyond a truncated MAVLink 2 payload read as 0. */
typedef struct {
    uint32_t msgid;
    uint8_t sysid;
    uint8_t compid;
    uint8_t len;
    bool is_signed;
    uint8_t payload[MAV_LINK_MAX_PAYLOAD];
} mav_rx_msg_t;

typedef mav_rx_result_t (*mav_handler_fn)(void *ctx, const mav_rx_msg_t *msg);

/* Opaque storage for the link state (parser, signing), sized for the generated library. */
typedef struct {
    uint64_t opaque[96];
} mav_link_storage_t;

typedef struct {
    mav_link_storage_t impl;
    mav_counters_t counters;
    uint8_t sysid;
    uint8_t compid;
    uint8_t tx_seq;
    bool signing;
} mav_link_t;

void mav_link_init(mav_link_t *link, uint8_t sysid, uint8_t compid);

/* Require signatures from now on and sign every outgoing message. timestamp_10us: the
 * signing clock (10 us units since 2015-01-01 00:00 UTC); 0 if the board has no clock (it
 * then takes the newest timestamp it receives). */
void mav_link_set_key(mav_link_t *link, const uint8_t key[MAV_LINK_KEY_LEN], uint64_t timestamp_10us);

/* Advance the signing clock if the board's own clock is later (never moves it back). */
void mav_link_update_clock(mav_link_t *link, uint64_t timestamp_10us);

/* Parse one datagram and call handler for every accepted message in it. A frame that the
 * datagram ends in the middle of is counted as garbage (one datagram per message). */
void mav_link_rx_datagram(mav_link_t *link, const uint8_t *buf, size_t len, mav_handler_fn handler,
                          void *ctx);

/* Build one frame (header, CRC, signature) of message msgid whose payload (full length,
 * `len` bytes, trailing zeros are trimmed) is given; writes it to out (>= MAV_LINK_MAX_FRAME
 * bytes) and returns its length, 0 for an unknown msgid. Counts it as a sent datagram. */
uint16_t mav_link_pack(mav_link_t *link, uint32_t msgid, const uint8_t *payload, uint8_t len,
                       uint8_t *out);

/* Little-endian field access into payloads (the MAVLink wire order). */
static inline void mav_put_u8(uint8_t *p, size_t off, uint8_t v) { p[off] = v; }
static inline void mav_put_u16(uint8_t *p, size_t off, uint16_t v)
{
    p[off] = (uint8_t)v;
    p[off + 1u] = (uint8_t)(v >> 8u);
}
static inline void mav_put_u32(uint8_t *p, size_t off, uint32_t v)
{
    p[off] = (uint8_t)v;
    p[off + 1u] = (uint8_t)(v >> 8u);
    p[off + 2u] = (uint8_t)(v >> 16u);
    p[off + 3u] = (uint8_t)(v >> 24u);
}
static inline void mav_put_i32(uint8_t *p, size_t off, int32_t v) { mav_put_u32(p, off, (uint32_t)v); }
static inline void mav_put_u64(uint8_t *p, size_t off, uint64_t v)
{
    mav_put_u32(p, off, (uint32_t)v);
    mav_put_u32(p, off + 4u, (uint32_t)(v >> 32u));
}
static inline uint16_t mav_get_u16(const uint8_t *p, size_t off)
{
    return (uint16_t)((uint16_t)p[off] | (uint16_t)((uint16_t)p[off + 1u] << 8u));
}
static inline uint32_t mav_get_u32(const uint8_t *p, size_t off)
{
    return (uint32_t)p[off] | ((uint32_t)p[off + 1u] << 8u) | ((uint32_t)p[off + 2u] << 16u) |
           ((uint32_t)p[off + 3u] << 24u);
}
static inline int32_t mav_get_i32(const uint8_t *p, size_t off)
{
    const uint32_t u = mav_get_u32(p, off);
    return u <= 0x7fffffffu ? (int32_t)u : -(int32_t)(~u) - 1;
}
static inline uint64_t mav_get_u64(const uint8_t *p, size_t off)
{
    return (uint64_t)mav_get_u32(p, off) | ((uint64_t)mav_get_u32(p, off + 4u) << 32u);
}

#endif
