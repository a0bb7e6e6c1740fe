/* MAVLink/UDP link of the Linux target (hal_mavlink_open, see link.h; main.c runs the loop).
 *
 *   thruster-board --mavlink udp:HOST:PORT[,key-file=PATH] [--lockstep | --realtime]
 *
 * The board binds HOST:PORT (PORT 0: any free port; the port is printed on stderr). Answers
 * to a request go to its sender; everything else to the peer, which mav_board decides
 * (mav_board.h: the sender of an accepted message while disarmed, with signing a signed one;
 * fixed while armed). Garbage from another address changes nothing. One datagram per
 * message. Receive work is bounded per wake-up and per period (link.h), so that under a flood
 * the main loop still sees its timer, its signals and its housekeeping on time.
 * Signing: a 32-byte key, 64 hex digits, from key-file=PATH or from the environment variable
 * THRUSTER_BOARD_SIGNING_KEY (never on the command line, where `ps` would show it).
 * Heartbeat, status and telemetry run on the monotonic clock in both modes (main calls
 * idle() at least every 100 ms), so they flow before the first sample. */
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "board.h"
#include "link.h"
#include "mav_board.h"

/* 2015-01-01T00:00:00Z in Unix seconds: the MAVLink signing epoch */
#define SIGNING_EPOCH_S 1420070400LL

typedef struct {
    hal_link_t link;
    board_t *board;
    mav_board_t mb;
    int fd;
    struct sockaddr_in peer;
    bool have_peer;
    const struct sockaddr_in *reply_to; /* sender of the datagram being handled */
    uint32_t ovfl_last;
    uint64_t t0_us;
} mav_udp_t;

static mav_udp_t g_udp; /* one MAVLink link per process */

static bool udp_send(void *ctx, const uint8_t *buf, uint16_t len)
{
    mav_udp_t *u = ctx;
    const struct sockaddr_in *to = u->reply_to != NULL ? u->reply_to : (u->have_peer ? &u->peer : NULL);
    if (to == NULL) {
        return true; /* nobody to talk to yet: nothing lost */
    }
    return sendto(u->fd, buf, len, 0, (const struct sockaddr *)to, sizeof(*to)) == (ssize_t)len;
}

static uint64_t signing_now_10us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    if ((long long)ts.tv_sec < SIGNING_EPOCH_S) {
        return 0u;
    }
    return (uint64_t)((long long)ts.tv_sec - SIGNING_EPOCH_S) * 100000u +
           (uint64_t)ts.tv_nsec / 10000u;
}

static int parse_key(const char *hex, uint8_t key[MAV_LINK_KEY_LEN])
{
    size_t i, n = strlen(hex);
    while (n > 0u && (hex[n - 1u] == '\n' || hex[n - 1u] == '\r' || hex[n - 1u] == ' ')) {
        n--;
    }
    if (n != 2u * MAV_LINK_KEY_LEN) {
        return -1;
    }
    for (i = 0; i < 2u * MAV_LINK_KEY_LEN; i++) {
        const char c = hex[i];
        unsigned v;
        if (c >= '0' && c <= '9') {
            v = (unsigned)(c - '0');
        } else if (c >= 'a' && c <= 'f') {
            v = (unsigned)(c - 'a') + 10u;
        } else if (c >= 'A' && c <= 'F') {
            v = (unsigned)(c - 'A') + 10u;
        } else {
            return -1;
        }
        if ((i & 1u) == 0u) {
            key[i / 2u] = (uint8_t)(v << 4u);
        } else {
            key[i / 2u] = (uint8_t)(key[i / 2u] | v);
        }
    }
    return 0;
}

/* "udp:HOST:PORT[,key-file=PATH]" (also "udpin:"). */
static int parse_spec(const char *spec, struct sockaddr_in *addr, char *key_file, size_t key_cap)
{
    char buf[512];
    char *opts, *colon, *end = NULL;
    const char *rest = spec;
    long port;
    if (strncmp(rest, "udp:", 4) == 0) {
        rest += 4;
    } else if (strncmp(rest, "udpin:", 6) == 0) {
        rest += 6;
    }
    if (strlen(rest) >= sizeof buf) {
        return -1;
    }
    strcpy(buf, rest);
    key_file[0] = '\0';
    opts = strchr(buf, ',');
    if (opts != NULL) {
        *opts++ = '\0';
        if (strncmp(opts, "key-file=", 9) != 0 || strlen(opts + 9) >= key_cap) {
            return -1;
        }
        strcpy(key_file, opts + 9);
    }
    colon = strrchr(buf, ':');
    if (colon == NULL) {
        return -1;
    }
    *colon = '\0';
    port = strtol(colon + 1, &end, 10);
    if (end == colon + 1 || *end != '\0' || port < 0 || port > 65535) {
        return -1;
    }
    memset(addr, 0, sizeof(*addr));
    addr->sin_family = AF_INET;
    addr->sin_port = htons((uint16_t)port);
    return inet_pton(AF_INET, buf[0] != '\0' ? buf : "0.0.0.0", &addr->sin_addr) == 1 ? 0 : -1;
}

static int load_key(const char *key_file, uint8_t key[MAV_LINK_KEY_LEN], bool *have, char *err,
                    size_t errlen)
{
    char hex[160];
    const char *env = getenv("THRUSTER_BOARD_SIGNING_KEY");
    *have = false;
    if (key_file[0] != '\0') {
        FILE *f = fopen(key_file, "r");
        size_t n;
        if (f == NULL) {
            snprintf(err, errlen, "mavlink: key file %s: %s", key_file, strerror(errno));
            return -1;
        }
        n = fread(hex, 1, sizeof hex - 1u, f);
        fclose(f);
        hex[n] = '\0';
    } else if (env != NULL && env[0] != '\0') {
        snprintf(hex, sizeof hex, "%s", env);
    } else {
        return 0;
    }
    if (parse_key(hex, key) != 0) {
        snprintf(err, errlen, "mavlink: the signing key must be 64 hex digits (32 bytes)");
        return -1;
    }
    memset(hex, 0, sizeof hex);
    *have = true;
    return 0;
}

static bool same_addr(const struct sockaddr_in *a, const struct sockaddr_in *b)
{
    return a->sin_addr.s_addr == b->sin_addr.s_addr && a->sin_port == b->sin_port;
}

/* One batch of datagrams per recvmmsg() call: under a flood one system call fetches many. */
#define HAL_RX_BATCH 16

typedef struct {
    uint8_t buf[HAL_RX_BATCH][2048];
    char cbuf[HAL_RX_BATCH][CMSG_SPACE(sizeof(uint32_t))];
    struct sockaddr_in src[HAL_RX_BATCH];
    struct iovec iov[HAL_RX_BATCH];
    struct mmsghdr mh[HAL_RX_BATCH];
} rx_batch_t;

static rx_batch_t g_rx; /* one link per process; too large for the stack of a small thread */

/* The kernel's count of datagrams it dropped for a full receive queue (SO_RXQ_OVFL). */
static void take_overflow(mav_udp_t *u, struct msghdr *mh)
{
    struct cmsghdr *c;
    for (c = CMSG_FIRSTHDR(mh); c != NULL; c = CMSG_NXTHDR(mh, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
            uint32_t total;
            memcpy(&total, CMSG_DATA(c), sizeof total);
            if (total != u->ovfl_last) {
                board_count_drops(u->board, BOARD_DROP_RX_OVERFLOW, total - u->ovfl_last);
                u->ovfl_last = total;
            }
        }
    }
}

/* flags: MSG_DONTWAIT (main's poll said the socket is readable), or MSG_WAITFORONE
 * (lockstep's wait_rx: the first call blocks until a datagram comes, at most the socket's
 * SO_RCVTIMEO, then takes what is queued without waiting); every later call MSG_DONTWAIT. */
static int rx_datagrams(hal_link_t *l, int flags, int max_n)
{
    mav_udp_t *u = l->impl;
    rx_batch_t *b = &g_rx;
    int done = 0;
    while (done < max_n) {
        int i, n, want = max_n - done < HAL_RX_BATCH ? max_n - done : HAL_RX_BATCH;
        for (i = 0; i < want; i++) {
            b->iov[i].iov_base = b->buf[i];
            b->iov[i].iov_len = sizeof b->buf[i];
            memset(&b->mh[i], 0, sizeof b->mh[i]);
            b->mh[i].msg_hdr.msg_name = &b->src[i];
            b->mh[i].msg_hdr.msg_namelen = sizeof b->src[i];
            b->mh[i].msg_hdr.msg_iov = &b->iov[i];
            b->mh[i].msg_hdr.msg_iovlen = 1;
            b->mh[i].msg_hdr.msg_control = b->cbuf[i];
            b->mh[i].msg_hdr.msg_controllen = sizeof b->cbuf[i];
        }
        n = recvmmsg(u->fd, b->mh, (unsigned)want, flags, NULL);
        flags = MSG_DONTWAIT;
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR || errno == ECONNREFUSED) {
                return done;
            }
            return -1;
        }
        for (i = 0; i < n; i++) {
            const struct sockaddr_in *src = &b->src[i];
            take_overflow(u, &b->mh[i].msg_hdr);
            u->reply_to = src;
            if (mav_board_rx(&u->mb, b->buf[i], (size_t)b->mh[i].msg_len,
                             !u->have_peer || same_addr(src, &u->peer))) {
                u->peer = *src;
                u->have_peer = true;
            }
            u->reply_to = NULL;
        }
        done += n;
        if (n < want) {
            return done; /* the queue is empty */
        }
    }
    return done; /* max_n read: main's loop decides when to read on */
}

static int service_rx(hal_link_t *l, int max_n) { return rx_datagrams(l, MSG_DONTWAIT, max_n); }

/* Lockstep: one recvmmsg() a sample where poll() and recvmmsg() were two (issue 15). */
static int wait_rx(hal_link_t *l) { return rx_datagrams(l, MSG_WAITFORONE, HAL_RX_WAKEUP_MAX); }

static void step(hal_link_t *l)
{
    mav_udp_t *u = l->impl;
    mav_board_step(&u->mb);
}

static void idle(hal_link_t *l, uint64_t mono_us)
{
    mav_udp_t *u = l->impl;
    /* keep the signing clock on real time (it only ever moves forward), so that a ground
     * station joining later does not take the board's messages for old ones */
    mav_link_update_clock(&u->mb.link, signing_now_10us());
    mav_board_poll(&u->mb, (uint32_t)((mono_us - u->t0_us) / 1000u));
}

static void publish_status(hal_link_t *l)
{
    mav_udp_t *u = l->impl;
    mav_board_publish_status(&u->mb);
}

static void close_link(hal_link_t *l)
{
    mav_udp_t *u = l->impl;
    fprintf(stderr,
            "thruster-board: mavlink: rx %u datagrams, %u accepted; dropped: bad_crc %u garbage %u "
            "unknown_id %u other_target %u unsigned %u bad_signature %u replay %u bad_value %u "
            "rate_limited %u; peer_refused %u; tx %u\n",
            (unsigned)u->mb.link.counters.rx_datagrams, (unsigned)u->mb.link.counters.rx_ok,
            (unsigned)u->mb.link.counters.rx_bad_crc, (unsigned)u->mb.link.counters.rx_garbage,
            (unsigned)u->mb.link.counters.rx_unknown_id, (unsigned)u->mb.link.counters.rx_other_target,
            (unsigned)u->mb.link.counters.rx_unsigned, (unsigned)u->mb.link.counters.rx_bad_signature,
            (unsigned)u->mb.link.counters.rx_replay, (unsigned)u->mb.link.counters.rx_bad_value,
            (unsigned)u->mb.link.counters.rx_rate_limited,
            (unsigned)u->mb.link.counters.rx_peer_refused,
            (unsigned)u->mb.link.counters.tx_datagrams);
    if (u->fd >= 0) {
        close(u->fd);
        u->fd = -1;
    }
}

hal_link_t *hal_mavlink_open(const char *spec, board_t *board, bool lockstep, char *err, size_t errlen)
{
    mav_udp_t *u = &g_udp;
    struct sockaddr_in addr;
    socklen_t alen = sizeof addr;
    char key_file[400];
    uint8_t key[MAV_LINK_KEY_LEN];
    bool have_key = false;
    int one = 1;
    int rcvbuf = 4 << 20;

    if (parse_spec(spec, &addr, key_file, sizeof key_file) != 0) {
        snprintf(err, errlen, "mavlink: bad endpoint %s (want udp:HOST:PORT[,key-file=PATH])", spec);
        return NULL;
    }
    if (load_key(key_file, key, &have_key, err, errlen) != 0) {
        return NULL;
    }
    memset(u, 0, sizeof(*u));
    u->board = board;
    u->fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (u->fd < 0) {
        snprintf(err, errlen, "mavlink: socket: %s", strerror(errno));
        return NULL;
    }
    (void)setsockopt(u->fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    (void)setsockopt(u->fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);
    if (bind(u->fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        snprintf(err, errlen, "mavlink: bind %s: %s", spec, strerror(errno));
        close(u->fd);
        return NULL;
    }
    (void)getsockname(u->fd, (struct sockaddr *)&addr, &alen);
    if (lockstep) {
        /* a blocking socket: every receive says MSG_DONTWAIT but wait_rx's first, which
         * blocks for at most this long (main's loop then runs its housekeeping) */
        struct timeval rcvtimeo = {0, 100000};
        (void)setsockopt(u->fd, SOL_SOCKET, SO_RCVTIMEO, &rcvtimeo, sizeof rcvtimeo);
    }

    board_set_seq_bits(board, 32u); /* MAVLink carries the full 32-bit counter */
    mav_board_init(&u->mb, board, lockstep, udp_send, u);
    if (have_key) {
        mav_link_set_key(&u->mb.link, key, signing_now_10us());
        memset(key, 0, sizeof key);
    }
    u->t0_us = hal_mono_us();
    u->link.name = "mavlink";
    u->link.fd = u->fd;
    u->link.impl = u;
    u->link.service_rx = service_rx;
    u->link.wait_rx = lockstep ? wait_rx : NULL;
    u->link.step = step;
    u->link.idle = idle;
    u->link.publish_status = publish_status;
    u->link.close = close_link;
    fprintf(stderr, "thruster-board: mavlink listening on udp:%s:%u%s\n", inet_ntoa(addr.sin_addr),
            (unsigned)ntohs(addr.sin_port), have_key ? " (signing required)" : "");
    return &u->link;
}
