/* See mav_stream.h. */
#include "mav_stream.h"

#define STX_V2 0xFDu
#define STX_V1 0xFEu
#define HDR_V2 10u
#define HDR_V1 6u
#define CRC_LEN 2u
#define SIG_LEN 13u
#define IFLAG_SIGNED 0x01u

static bool is_stx(uint8_t c)
{
    return c == STX_V2 || c == STX_V1;
}

void mav_stream_init(mav_stream_t *s)
{
    s->frame_len = 0u;
    s->garbage_len = 0u;
    s->frames = 0u;
    s->resyncs = 0u;
}

static void flush_garbage(mav_stream_t *s, mav_stream_deliver_fn deliver, void *ctx)
{
    if (s->garbage_len != 0u) {
        (void)deliver(ctx, s->garbage, s->garbage_len);
        s->garbage_len = 0u;
    }
}

static void add_garbage(mav_stream_t *s, uint8_t c, mav_stream_deliver_fn deliver, void *ctx)
{
    s->garbage[s->garbage_len++] = c;
    if (s->garbage_len == MAV_STREAM_GARBAGE_RUN) {
        flush_garbage(s, deliver, ctx);
    }
}

/* Total length of the frame whose first bytes are held, 0 while the header is incomplete. */
static uint16_t frame_need(const mav_stream_t *s)
{
    const uint8_t *f = s->frame;
    if (f[0] == STX_V2) {
        if (s->frame_len < HDR_V2) {
            return 0u;
        }
        return (uint16_t)(HDR_V2 + f[1] + CRC_LEN + ((f[2] & IFLAG_SIGNED) != 0u ? SIG_LEN : 0u));
    }
    if (s->frame_len < HDR_V1) {
        return 0u;
    }
    return (uint16_t)(HDR_V1 + f[1] + CRC_LEN);
}

/* Drops the first n held bytes (the rest moves to the front). */
static void shift(mav_stream_t *s, uint16_t n)
{
    uint16_t i;
    for (i = 0u; i + n < s->frame_len; i++) {
        s->frame[i] = s->frame[i + n];
    }
    s->frame_len = (uint16_t)(s->frame_len - n);
}

/* Parses what is held: delivers every complete candidate; on a refused one, drops its bytes
 * up to the next start byte inside it and goes on from there. */
static void parse_held(mav_stream_t *s, mav_stream_deliver_fn deliver, void *ctx)
{
    while (s->frame_len != 0u) {
        uint16_t need;
        uint16_t k;
        if (!is_stx(s->frame[0])) { /* after a refused frame: bytes beyond it, not yet counted */
            add_garbage(s, s->frame[0], deliver, ctx);
            shift(s, 1u);
            continue;
        }
        need = frame_need(s);
        if (need == 0u || s->frame_len < need) {
            return; /* wait for more bytes */
        }
        flush_garbage(s, deliver, ctx);
        s->frames++;
        if (deliver(ctx, s->frame, need)) {
            shift(s, need);
            continue;
        }
        s->resyncs++;
        for (k = 1u; k < need && !is_stx(s->frame[k]); k++) {
        }
        shift(s, k); /* counted with the refused frame; what follows is parsed anew */
    }
}

void mav_stream_feed(mav_stream_t *s, const uint8_t *buf, size_t len, mav_stream_deliver_fn deliver,
                     void *ctx)
{
    size_t i;
    for (i = 0u; i < len; i++) {
        const uint8_t c = buf[i];
        if (s->frame_len == 0u) {
            if (!is_stx(c)) {
                add_garbage(s, c, deliver, ctx);
                continue;
            }
        }
        s->frame[s->frame_len++] = c; /* never full: a frame is at most MAV_LINK_MAX_FRAME */
        parse_held(s, deliver, ctx);
    }
}
