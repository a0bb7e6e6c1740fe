/* See slcan.h. */
#include "slcan.h"

static const char HEX[] = "0123456789ABCDEF";

static int hex_val(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return -1;
}

/* n hex digits at p into *v; false if one is not a hex digit. */
static bool hex_n(const char *p, unsigned n, uint32_t *v)
{
    unsigned i;
    uint32_t x = 0u;
    for (i = 0u; i < n; i++) {
        const int d = hex_val(p[i]);
        if (d < 0) {
            return false;
        }
        x = (x << 4u) | (uint32_t)d;
    }
    *v = x;
    return true;
}

void slcan_init(slcan_t *s, slcan_frame_fn on_frame, slcan_write_fn write, void *ctx)
{
    s->len = 0u;
    s->overlong = false;
    s->open = false;
    s->frames = 0u;
    s->bad_lines = 0u;
    s->on_frame = on_frame;
    s->write = write;
    s->ctx = ctx;
}

static void reply(slcan_t *s, const char *text, size_t n)
{
    s->write(s->ctx, (const uint8_t *)text, n);
}

static void refuse(slcan_t *s)
{
    if (s->bad_lines != 0xffffffffu) {
        s->bad_lines++;
    }
    reply(s, "\a", 1u);
}

/* t/T/r/R lines: a frame, or false if malformed. */
static bool parse_frame(const slcan_t *s, board_can_frame_t *f)
{
    const char kind = s->line[0];
    const bool ext = kind == 'T' || kind == 'R';
    const unsigned id_digits = ext ? 8u : 3u;
    uint32_t id, dlc, byte;
    unsigned i;
    if ((unsigned)s->len < 1u + id_digits + 1u || !hex_n(&s->line[1], id_digits, &id) ||
        !hex_n(&s->line[1u + id_digits], 1u, &dlc) || dlc > 8u) {
        return false;
    }
    f->id = id;
    f->len = (uint8_t)dlc;
    f->extended = ext;
    f->remote = kind == 'r' || kind == 'R';
    f->error = false;
    if ((ext && id > 0x1FFFFFFFu) || (!ext && id > 0x7FFu)) {
        return false;
    }
    if (f->remote) {
        return (unsigned)s->len == 2u + id_digits;
    }
    if ((unsigned)s->len != 2u + id_digits + 2u * dlc) {
        return false;
    }
    for (i = 0u; i < dlc; i++) {
        if (!hex_n(&s->line[2u + id_digits + 2u * i], 2u, &byte)) {
            return false;
        }
        f->data[i] = (uint8_t)byte;
    }
    for (; i < 8u; i++) {
        f->data[i] = 0u;
    }
    return true;
}

static void handle_line(slcan_t *s)
{
    board_can_frame_t f;
    const char c = s->len != 0u ? s->line[0] : '\0';
    switch (c) {
    case 'O':
        s->open = true;
        reply(s, "\r", 1u);
        break;
    case 'C':
        s->open = false;
        reply(s, "\r", 1u);
        break;
    case 'S':
        if (s->len == 2u && s->line[1] >= '0' && s->line[1] <= '8') {
            reply(s, "\r", 1u);
        } else {
            refuse(s);
        }
        break;
    case 'V':
        reply(s, "V1013\r", 6u);
        break;
    case 'N':
        reply(s, "NAFSM\r", 6u);
        break;
    case 'F':
        reply(s, "F00\r", 4u);
        break;
    case 'Z':
        if (s->len == 2u && s->line[1] == '0') {
            reply(s, "\r", 1u);
        } else {
            refuse(s);
        }
        break;
    case 't':
    case 'T':
    case 'r':
    case 'R':
        if (!s->open || !parse_frame(s, &f)) {
            refuse(s);
            break;
        }
        reply(s, c == 't' || c == 'r' ? "z\r" : "Z\r", 2u);
        if (s->frames != 0xffffffffu) {
            s->frames++;
        }
        s->on_frame(s->ctx, &f);
        break;
    case '\0':
        break; /* an empty line: nothing asked */
    default:
        refuse(s);
        break;
    }
}

void slcan_feed(slcan_t *s, const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0u; i < len; i++) {
        const char c = (char)buf[i];
        if (c == '\r') {
            if (s->overlong) {
                refuse(s);
            } else {
                handle_line(s);
            }
            s->len = 0u;
            s->overlong = false;
        } else if (c == '\n') {
            /* some hosts end lines in \r\n: the \n is not part of any command */
        } else if (s->len < SLCAN_LINE_MAX) {
            s->line[s->len++] = c;
        } else {
            s->overlong = true;
        }
    }
}

size_t slcan_format(const board_can_frame_t *f, char out[SLCAN_LINE_MAX])
{
    size_t n = 0u;
    unsigned i, digits = f->extended ? 8u : 3u;
    const uint8_t len = f->len > 8u ? 8u : f->len;
    out[n++] = f->extended ? (f->remote ? 'R' : 'T') : (f->remote ? 'r' : 't');
    for (i = digits; i > 0u; i--) {
        out[n++] = HEX[(f->id >> (4u * (i - 1u))) & 0xFu];
    }
    out[n++] = HEX[len];
    if (!f->remote) {
        for (i = 0u; i < len; i++) {
            out[n++] = HEX[f->data[i] >> 4u];
            out[n++] = HEX[f->data[i] & 0xFu];
        }
    }
    out[n++] = '\r';
    return n;
}
