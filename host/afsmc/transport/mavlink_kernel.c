/* mavlink_kernel.c - MavlinkUdpLink.exchange_words in C (issue 15), a stepper of the closed
 * loop's C kernel (afsmc/loop_kernel.h): the five words quantised as convert.quantise_um
 * does, the AFSMC_STATE_SAMPLE frame packed in place into a preallocated buffer (header
 * precomputed, MAVLink's X.25 / MCRF4XX CRC), one send(), one recv() per datagram on the
 * link's own blocking socket (its SO_RCVTIMEO set by the link), the AFSMC_THRUST checked and
 * unpacked, every datagram in link.tlog with its microsecond timestamp. The same bytes on the
 * wire and in the log, the same resends, as the Python exchange (tests/test_loop_kernel.py);
 * unsigned frames only (a signed link keeps the Python path). Bound in
 * afsmc/transport/mavlink_udp.py. */
#define _POSIX_C_SOURCE 200809L
#include "../loop_kernel.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define MK_LOG_CAP 65536
#define MK_RX_CAP 4096
#define MK_SAMPLE_PAYLOAD 34   /* <QIiiiiiBB */
#define MK_THRUST_PAYLOAD 34   /* <QIiiiiIBB */

typedef struct {
    /* configuration (MavlinkUdpLink) */
    int32_t fd, log_fd;         /* log_fd < 0: no log */
    int32_t tries;              /* resend_tries(timeout) */
    double interval_s;          /* timeout / tries */
    uint8_t src_sys, src_comp, tgt_sys, tgt_comp;
    uint32_t msgid_sample, msgid_thrust;
    uint8_t crc_sample, crc_thrust, flag_stale, pad0;
    /* the stream's state, read and written back */
    int64_t seq;                /* LinkController.seq */
    int64_t mav_seq;            /* the MAVLink sequence number (shared with pymavlink) */
    int64_t tx, rx, bad_rx, stale_setpoints, resends;
    int32_t last_mode, tel_s, tel_d, tel_k;
    int32_t err;                /* errno of a failed system call */
    int32_t pad1;
    double t_pack, t_send, t_wait, t_unpack;   /* seconds, summed (the bench's split) */
    uint32_t log_len, pad2;
    uint8_t frame[10 + MK_SAMPLE_PAYLOAD + 2];
    uint8_t rx_buf[MK_RX_CAP];
    uint8_t log_buf[MK_LOG_CAP];
} mk_ctx;

enum { MK_NAN = 10, MK_NO_REPLY = 11, MK_OS = 12 };

static uint16_t crc_x25(const uint8_t *p, size_t n, uint16_t crc)
{
    for (size_t i = 0; i < n; i++) {
        uint8_t tmp = (uint8_t)(p[i] ^ (uint8_t)(crc & 0xFF));
        tmp = (uint8_t)(tmp ^ (uint8_t)(tmp << 4));
        crc = (uint16_t)((crc >> 8) ^ ((uint16_t)tmp << 8) ^ ((uint16_t)tmp << 3) ^ (tmp >> 4));
    }
    return crc;
}

/* pymavlink's CRC of a buffer: for the test of this CRC against fastcrc's */
uint16_t mk_crc(const uint8_t *p, size_t n) { return crc_x25(p, n, 0xFFFF); }

static void put_le(uint8_t *p, uint64_t v, int n)
{
    for (int i = 0; i < n; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static uint64_t get_le(const uint8_t *p, int n)
{
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; i--)
        v = (v << 8) | p[i];
    return v;
}

int mk_flush_log(mk_ctx *c)
{
    uint32_t off = 0;
    while (off < c->log_len) {
        ssize_t w = write(c->log_fd, c->log_buf + off, c->log_len - off);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            c->err = errno;
            return -1;
        }
        off += (uint32_t)w;
    }
    c->log_len = 0;
    return 0;
}

static int log_datagram(mk_ctx *c, const uint8_t *p, size_t n)
{
    if (c->log_fd < 0)
        return 0;
    if ((size_t)c->log_len + 8 + n > MK_LOG_CAP && mk_flush_log(c) != 0)
        return -1;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);   /* time.time_ns() // 1000 */
    uint64_t us = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
    uint8_t *q = c->log_buf + c->log_len;
    for (int i = 0; i < 8; i++)
        q[i] = (uint8_t)(us >> (56 - 8 * i));    /* >Q */
    memcpy(q + 8, p, n);
    c->log_len += (uint32_t)(8 + n);
    return 0;
}

/* pack_sample_words: the frame in place, the MAVLink sequence number advanced */
static void pack(mk_ctx *c, uint64_t time_us, uint32_t seq, const int32_t w[5])
{
    uint8_t *f = c->frame;
    f[0] = 0xFD;
    f[1] = MK_SAMPLE_PAYLOAD;
    f[2] = 0;
    f[3] = 0;
    f[4] = (uint8_t)c->mav_seq;
    c->mav_seq = (c->mav_seq + 1) % 256;
    f[5] = c->src_sys;
    f[6] = c->src_comp;
    put_le(f + 7, c->msgid_sample, 3);
    uint8_t *p = f + 10;
    put_le(p, time_us, 8);
    put_le(p + 8, seq, 4);
    for (int i = 0; i < 5; i++)
        put_le(p + 12 + 4 * i, (uint32_t)w[i], 4);
    p[32] = c->tgt_sys;
    p[33] = c->tgt_comp;
    uint16_t crc = crc_x25(f + 1, 9 + MK_SAMPLE_PAYLOAD, 0xFFFF);
    crc = crc_x25(&c->crc_sample, 1, crc);
    f[10 + MK_SAMPLE_PAYLOAD] = (uint8_t)crc;
    f[11 + MK_SAMPLE_PAYLOAD] = (uint8_t)(crc >> 8);
}

static int send_frame(mk_ctx *c)
{
    size_t n = sizeof c->frame;
    for (int attempt = 0;; attempt++) {
        ssize_t s = send(c->fd, c->frame, n, 0);
        if (s >= 0)
            break;
        if (errno == EINTR)
            continue;
        if (errno == ECONNREFUSED && attempt == 0)
            continue;   /* ICMP from before the board was up: resend once */
        c->err = errno;
        return -1;
    }
    c->tx++;
    return log_datagram(c, c->frame, n);
}

/* _thrust_fields + the seq test: 1 and the fields if the datagram answers `want` */
static int accept_thrust(mk_ctx *c, const uint8_t *d, size_t n, uint32_t want, int32_t *thrust,
                  uint8_t *mode, uint8_t *flags, int32_t *s, int32_t *dh, int32_t *k)
{
    if (n < 12 || get_le(d + 7, 3) != c->msgid_thrust)
        return 0;
    /* check_frame (unsigned) */
    size_t len = d[1], end = 10 + len;
    if (d[0] != 0xFD || n < end + 2) {
        c->bad_rx++;
        return 0;
    }
    uint16_t crc = crc_x25(d + 1, end - 1, 0xFFFF);
    crc = crc_x25(&c->crc_thrust, 1, crc);
    if (crc != (uint16_t)(d[end] | (d[end + 1] << 8))) {
        c->bad_rx++;
        return 0;
    }
    uint8_t p[MK_THRUST_PAYLOAD];
    memset(p, 0, MK_THRUST_PAYLOAD);
    memcpy(p, d + 10, len < MK_THRUST_PAYLOAD ? len : MK_THRUST_PAYLOAD);
    if ((uint32_t)get_le(p + 8, 4) != want)
        return 0;
    *thrust = (int32_t)(uint32_t)get_le(p + 12, 4);
    *s = (int32_t)(uint32_t)get_le(p + 16, 4);
    *dh = (int32_t)(uint32_t)get_le(p + 20, 4);
    *k = (int32_t)(uint32_t)get_le(p + 24, 4);
    *mode = p[32];
    *flags = p[33];
    return 1;
}

/* The stepper (loop_kernel.h's lk_step_fn): LinkController.step_values over this link. */
int mk_step(void *vctx, double t, double z, double v, double z_d, double z_d_dot,
            double z_d_ddot, lk_out *out)
{
    mk_ctx *c = vctx;
    double t0 = lk_now_s();
    int32_t w[5];
    if (lk_quantise_um(z, &w[0]) || lk_quantise_um(v, &w[1]) || lk_quantise_um(z_d, &w[2])
        || lk_quantise_um(z_d_dot, &w[3]) || lk_quantise_um(z_d_ddot, &w[4]))
        return MK_NAN;
    double tu = t * 1e6;   /* convert.round_half_away(t * 1e6), t >= 0 */
    uint64_t time_us = (uint64_t)floor(fabs(tu) + 0.5);
    uint32_t want = (uint32_t)c->seq;
    pack(c, time_us, want, w);
    double t1 = lk_now_s();
    if (send_frame(c) != 0)
        return MK_OS;
    double t2 = lk_now_s();
    c->t_pack += t1 - t0;
    c->t_send += t2 - t1;
    /* MavlinkUdpLink._await_reply */
    int sent = 1;
    int have_deadline = 0;
    double deadline = 0.0;
    int32_t thrust = 0, s = 0, dh = 0, k = 0;
    uint8_t mode = 0, flags = 0;
    for (;;) {
        ssize_t n = recv(c->fd, c->rx_buf, MK_RX_CAP, 0);
        int timed_out = 0;
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK)
                timed_out = 1;
            else if (errno == EINTR)
                continue;
            else if (errno == ECONNREFUSED)
                n = 0;
            else {
                c->err = errno;
                return MK_OS;
            }
        }
        if (n > 0) {
            double t3 = lk_now_s();
            c->rx++;
            if (log_datagram(c, c->rx_buf, (size_t)n) != 0)
                return MK_OS;
            if (accept_thrust(c, c->rx_buf, (size_t)n, want, &thrust, &mode, &flags, &s, &dh, &k)) {
                c->t_wait += t3 - t2;
                c->t_unpack += lk_now_s() - t3;
                break;
            }
        }
        if (timed_out || (have_deadline && lk_now_s() > deadline)) {
            if (sent >= c->tries)
                return MK_NO_REPLY;
            pack(c, time_us, want, w);   /* packed anew, as encode_sample does */
            if (send_frame(c) != 0)
                return MK_OS;
            sent++;
            c->resends++;
            have_deadline = 1;
            deadline = lk_now_s() + c->interval_s;
        } else if (!have_deadline) {
            have_deadline = 1;
            deadline = lk_now_s() + c->interval_s;
        }
    }
    c->seq++;
    c->last_mode = mode;
    if (flags & c->flag_stale)
        c->stale_setpoints++;
    c->tel_s = s;
    c->tel_d = dh;
    c->tel_k = k;
    out->u_N = (double)thrust / 1e6;
    out->s_m_s = (double)s / 16e6;
    out->d_hat_N = (double)dh / 1e6;
    out->K_N = (double)k / 1e6;
    out->raw = thrust;
    return 0;
}
