/* See mav_link.h. */
#include "mav_link.h"

#include "mavlink_cfg.h"

typedef struct {
    mavlink_message_t rx;
    mavlink_status_t status;
    mavlink_signing_t signing;
    mavlink_signing_streams_t streams;
    mavlink_message_t tx;
} link_impl_t;

typedef char link_impl_fits[(sizeof(link_impl_t) <= sizeof(mav_link_storage_t)) ? 1 : -1];

static link_impl_t *impl(mav_link_t *link)
{
    return (link_impl_t *)(void *)&link->impl;
}

/* Counters saturate at 2^32 - 1, never wrap. */
static void inc(uint32_t *c)
{
    if (*c != 0xffffffffu) {
        (*c)++;
    }
}

static void zero(void *p, size_t n)
{
    uint8_t *b = p;
    while (n-- != 0u) {
        *b++ = 0u;
    }
}

/* With a key, only the read-only parameter requests may come unsigned (protocol/MAVLINK.md,
 * "Signing"). Not HEARTBEAT: an unsigned heartbeat is the cheapest thing to forge, and the
 * board has no use for a stranger's. Not RADIO_STATUS either (the MAVLink signing guide lets
 * a radio's through): this board has no radio link to adapt to. */
static bool accept_unsigned(const mavlink_status_t *status, uint32_t msgid)
{
    (void)status;
    return msgid == MAVLINK_MSG_ID_PARAM_REQUEST_READ || msgid == MAVLINK_MSG_ID_PARAM_REQUEST_LIST;
}

void mav_link_init(mav_link_t *link, uint8_t sysid, uint8_t compid)
{
    zero(link, sizeof(*link));
    link->sysid = sysid;
    link->compid = compid;
    impl(link)->status.parse_state = MAVLINK_PARSE_STATE_IDLE;
}

void mav_link_set_key(mav_link_t *link, const uint8_t key[MAV_LINK_KEY_LEN], uint64_t timestamp_10us)
{
    link_impl_t *li = impl(link);
    size_t i;
    for (i = 0u; i < MAV_LINK_KEY_LEN; i++) {
        li->signing.secret_key[i] = key[i];
    }
    li->signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    li->signing.link_id = 0u;
    li->signing.timestamp = timestamp_10us;
    li->signing.accept_unsigned_callback = accept_unsigned;
    li->streams.num_signing_streams = 0u;
    li->status.signing = &li->signing;
    li->status.signing_streams = &li->streams;
    link->signing = true;
}

void mav_link_update_clock(mav_link_t *link, uint64_t timestamp_10us)
{
    link_impl_t *li = impl(link);
    if (link->signing && timestamp_10us > li->signing.timestamp) {
        li->signing.timestamp = timestamp_10us;
    }
}

static void deliver(mav_link_t *link, mav_handler_fn handler, void *ctx)
{
    link_impl_t *li = impl(link);
    mav_rx_msg_t m;
    const uint8_t *src = (const uint8_t *)_MAV_PAYLOAD(&li->rx);
    size_t i;
    m.msgid = li->rx.msgid;
    m.sysid = li->rx.sysid;
    m.compid = li->rx.compid;
    m.len = li->rx.len;
    /* signed = signed with the key: a frame that carries the signed flag but fails the check
     * is delivered only when accept_unsigned lets its message through unsigned, and then it
     * counts as unsigned (a forged signature must not buy a stranger what a real one does) */
    m.is_signed = link->signing && (li->rx.incompat_flags & MAVLINK_IFLAG_SIGNED) != 0u &&
                  li->signing.last_status == MAVLINK_SIGNING_STATUS_OK;
    for (i = 0u; i < MAV_LINK_MAX_PAYLOAD; i++) {
        m.payload[i] = i < m.len ? src[i] : 0u;
    }
    switch (handler(ctx, &m)) {
    case MAV_RX_ACCEPTED:
        inc(&link->counters.rx_ok);
        break;
    case MAV_RX_UNKNOWN:
        inc(&link->counters.rx_unknown_id);
        break;
    case MAV_RX_OTHER_TARGET:
        inc(&link->counters.rx_other_target);
        break;
    case MAV_RX_RATE_LIMITED:
        inc(&link->counters.rx_rate_limited);
        break;
    case MAV_RX_BAD_VALUE:
    default:
        inc(&link->counters.rx_bad_value);
        break;
    }
}

void mav_link_rx_datagram(mav_link_t *link, const uint8_t *buf, size_t len, mav_handler_fn handler,
                          void *ctx)
{
    link_impl_t *li = impl(link);
    size_t i;
    inc(&link->counters.rx_datagrams);
    li->status.parse_state = MAVLINK_PARSE_STATE_IDLE; /* frames never span datagrams */
    for (i = 0u; i < len; i++) {
        const uint8_t c = buf[i];
        const bool idle = li->status.parse_state == MAVLINK_PARSE_STATE_IDLE ||
                          li->status.parse_state == MAVLINK_PARSE_STATE_UNINIT;
        uint8_t r;
        if (idle && c != MAVLINK_STX && c != MAVLINK_STX_MAVLINK1) {
            inc(&link->counters.rx_garbage);
            continue;
        }
        li->signing.last_status = MAVLINK_SIGNING_STATUS_NONE;
        r = mavlink_frame_char_buffer(&li->rx, &li->status, c, NULL, NULL);
        if (r == MAVLINK_FRAMING_OK) {
            deliver(link, handler, ctx);
        } else if (r == MAVLINK_FRAMING_BAD_CRC) {
            if (li->status.parse_state == MAVLINK_PARSE_STATE_SIGNATURE_WAIT_BAD_CRC) {
                continue; /* signed frame: the library reports it again after the signature */
            }
            if (mavlink_get_msg_entry(li->rx.msgid) == NULL) {
                inc(&link->counters.rx_unknown_id); /* no CRC_EXTRA: cannot even be checked */
            } else {
                inc(&link->counters.rx_bad_crc);
            }
        } else if (r == MAVLINK_FRAMING_BAD_SIGNATURE) {
            if ((li->rx.incompat_flags & MAVLINK_IFLAG_SIGNED) == 0u) {
                inc(&link->counters.rx_unsigned);
            } else if (li->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY ||
                       li->signing.last_status == MAVLINK_SIGNING_STATUS_OLD_TIMESTAMP) {
                inc(&link->counters.rx_replay);
            } else {
                inc(&link->counters.rx_bad_signature);
            }
        } else if (!idle && (li->status.parse_state == MAVLINK_PARSE_STATE_IDLE)) {
            inc(&link->counters.rx_garbage); /* header refused (length, incompatible flags) */
        }
    }
    if (li->status.parse_state != MAVLINK_PARSE_STATE_IDLE &&
        li->status.parse_state != MAVLINK_PARSE_STATE_UNINIT) {
        inc(&link->counters.rx_garbage); /* truncated frame at the end of the datagram */
        li->status.parse_state = MAVLINK_PARSE_STATE_IDLE;
    }
}

uint16_t mav_link_pack(mav_link_t *link, uint32_t msgid, const uint8_t *payload, uint8_t len,
                       uint8_t *out)
{
    link_impl_t *li = impl(link);
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msgid);
    uint8_t *dst = (uint8_t *)_MAV_PAYLOAD_NON_CONST(&li->tx);
    size_t i;
    uint16_t n;
    if (e == NULL) {
        return 0u;
    }
    for (i = 0u; i < len; i++) {
        dst[i] = payload[i];
    }
    li->tx.msgid = msgid & 0xffffffu;
    li->status.current_tx_seq = link->tx_seq;
    (void)mavlink_finalize_message_buffer(&li->tx, link->sysid, link->compid, &li->status,
                                          e->min_msg_len, len, e->crc_extra);
    link->tx_seq = li->status.current_tx_seq;
    n = mavlink_msg_to_send_buffer(out, &li->tx);
    inc(&link->counters.tx_datagrams);
    return n;
}
