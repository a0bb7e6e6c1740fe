/* Linux HAL of the MAVLink link (see mavlink_udp.h): the board answers whoever last sent it
 * an accepted message; replies to a request go to its sender. One datagram per message.
 * Heartbeat, status and telemetry run on CLOCK_MONOTONIC in both modes (so they flow before
 * the first sample and while the simulator is paused); control in lockstep runs only on
 * samples, whose time is the board's clock. */
#define _GNU_SOURCE
#include "mavlink_udp.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "board.h"
#include "mav_board.h"

#define PERIOD_NS 2000000L /* 500 Hz */
/* 2015-01-01T00:00:00Z in Unix seconds: MAVLink signing epoch */
#define SIGNING_EPOCH_S 1420070400LL

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

typedef struct {
    int fd;
    struct sockaddr_in peer;
    bool have_peer;
    const struct sockaddr_in *reply_to; /* sender of the datagram being handled */
} udp_ctx_t;

static bool udp_send(void *ctx, const uint8_t *buf, uint16_t len)
{
    udp_ctx_t *u = ctx;
    const struct sockaddr_in *to = u->reply_to != NULL ? u->reply_to : (u->have_peer ? &u->peer : NULL);
    if (to == NULL) {
        return true; /* nobody to talk to yet: nothing lost */
    }
    return sendto(u->fd, buf, len, 0, (const struct sockaddr *)to, sizeof(*to)) == (ssize_t)len;
}

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static uint64_t signing_now_10us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    if ((long long)ts.tv_sec < SIGNING_EPOCH_S) {
        return 0u;
    }
    return (uint64_t)((long long)ts.tv_sec - SIGNING_EPOCH_S) * 100000u + (uint64_t)ts.tv_nsec / 10000u;
}

static int parse_endpoint(const char *ep, struct sockaddr_in *addr)
{
    char host[64];
    const char *rest = ep;
    const char *colon;
    long port;
    char *end = NULL;
    if (strncmp(rest, "udp:", 4) == 0) {
        rest += 4;
    } else if (strncmp(rest, "udpin:", 6) == 0) {
        rest += 6;
    }
    colon = strrchr(rest, ':');
    if (colon == NULL || (size_t)(colon - rest) >= sizeof host) {
        return -1;
    }
    memcpy(host, rest, (size_t)(colon - rest));
    host[colon - rest] = '\0';
    port = strtol(colon + 1, &end, 10);
    if (end == colon + 1 || *end != '\0' || port < 0 || port > 65535) {
        return -1;
    }
    memset(addr, 0, sizeof(*addr));
    addr->sin_family = AF_INET;
    addr->sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, host[0] != '\0' ? host : "0.0.0.0", &addr->sin_addr) != 1) {
        return -1;
    }
    return 0;
}

static int parse_key(const char *hex, uint8_t key[MAV_LINK_KEY_LEN])
{
    size_t i;
    if (strlen(hex) != 2u * MAV_LINK_KEY_LEN) {
        return -1;
    }
    for (i = 0; i < MAV_LINK_KEY_LEN; i++) {
        unsigned v;
        if (sscanf(hex + 2u * i, "%2x", &v) != 1) {
            return -1;
        }
        key[i] = (uint8_t)v;
    }
    return 0;
}

int tb_mavlink_requested(int argc, char **argv)
{
    int i;
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--mavlink") == 0) {
            return 1;
        }
    }
    return 0;
}

/* Drain the socket; returns -1 on a fatal error. */
static int drain(udp_ctx_t *u, mav_board_t *mb, board_t *b, uint32_t *ovfl_last)
{
    for (;;) {
        uint8_t buf[2048];
        char cbuf[CMSG_SPACE(sizeof(uint32_t))];
        struct sockaddr_in src;
        struct iovec iov = {buf, sizeof buf};
        struct msghdr mh;
        struct cmsghdr *c;
        ssize_t n;
        memset(&mh, 0, sizeof mh);
        mh.msg_name = &src;
        mh.msg_namelen = sizeof src;
        mh.msg_iov = &iov;
        mh.msg_iovlen = 1;
        mh.msg_control = cbuf;
        mh.msg_controllen = sizeof cbuf;
        n = recvmsg(u->fd, &mh, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
                return 0;
            }
            perror("thruster-board: recvmsg");
            return -1;
        }
        for (c = CMSG_FIRSTHDR(&mh); c != NULL; c = CMSG_NXTHDR(&mh, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
                uint32_t total;
                memcpy(&total, CMSG_DATA(c), sizeof total);
                if (total != *ovfl_last) {
                    board_count_drops(b, BOARD_DROP_RX_OVERFLOW, total - *ovfl_last);
                    *ovfl_last = total;
                }
            }
        }
        u->reply_to = &src;
        if (mav_board_rx(mb, buf, (size_t)n) > 0u) {
            u->peer = src;
            u->have_peer = true;
        }
        u->reply_to = NULL;
    }
}

int tb_mavlink_main(int argc, char **argv)
{
    const char *endpoint = NULL;
    const char *key_hex = NULL;
    bool lockstep = true;
    struct sockaddr_in addr;
    socklen_t alen = sizeof addr;
    udp_ctx_t u;
    static board_t board;
    static mav_board_t mb;
    struct sigaction sa;
    int tfd = -1;
    int one = 1;
    int rcvbuf = 4 << 20;
    uint32_t ovfl_last = 0u;
    uint64_t t0;
    uint64_t next_deadline = 0u;
    int i;

    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--mavlink") == 0 && i + 1 < argc) {
            endpoint = argv[++i];
        } else if (strcmp(argv[i], "--lockstep") == 0) {
            lockstep = true;
        } else if (strcmp(argv[i], "--realtime") == 0) {
            lockstep = false;
        } else if (strcmp(argv[i], "--signing-key") == 0 && i + 1 < argc) {
            key_hex = argv[++i];
        } else {
            fprintf(stderr,
                    "usage: %s --mavlink udp:HOST:PORT [--lockstep|--realtime] [--signing-key HEX]\n",
                    argv[0]);
            return 2;
        }
    }
    if (endpoint == NULL || parse_endpoint(endpoint, &addr) != 0) {
        fprintf(stderr, "thruster-board: bad or missing --mavlink endpoint (udp:HOST:PORT)\n");
        return 2;
    }

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    memset(&u, 0, sizeof u);
    u.fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (u.fd < 0) {
        perror("thruster-board: socket");
        return 1;
    }
    (void)setsockopt(u.fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    (void)setsockopt(u.fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);
    if (bind(u.fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        perror("thruster-board: bind");
        return 1;
    }
    (void)getsockname(u.fd, (struct sockaddr *)&addr, &alen);

    board_init(&board, lockstep ? BOARD_CLOCK_SIM : BOARD_CLOCK_LOCAL, 32u);
    mav_board_init(&mb, &board, lockstep, udp_send, &u);
    if (key_hex != NULL) {
        uint8_t key[MAV_LINK_KEY_LEN];
        if (parse_key(key_hex, key) != 0) {
            fprintf(stderr, "thruster-board: --signing-key needs 64 hex digits\n");
            return 2;
        }
        mav_link_set_key(&mb.link, key, signing_now_10us());
        memset(key, 0, sizeof key);
    }

    if (!lockstep) {
        struct itimerspec its;
        tfd = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK);
        if (tfd < 0) {
            perror("thruster-board: timerfd_create");
            return 1;
        }
        memset(&its, 0, sizeof its);
        its.it_interval.tv_nsec = PERIOD_NS;
        its.it_value.tv_nsec = PERIOD_NS;
        if (timerfd_settime(tfd, 0, &its, NULL) != 0) {
            perror("thruster-board: timerfd_settime");
            return 1;
        }
    }
    t0 = mono_ns();
    next_deadline = t0 + (uint64_t)PERIOD_NS;
    printf("thruster-board: mavlink udp:%s:%u %s%s\n", inet_ntoa(addr.sin_addr),
           (unsigned)ntohs(addr.sin_port), lockstep ? "lockstep" : "realtime",
           key_hex != NULL ? " signed" : "");
    fflush(stdout);

    while (!g_stop) {
        struct pollfd pfd[2];
        nfds_t nfds = 1;
        uint64_t now = mono_ns();
        int timeout_ms;
        mav_board_poll(&mb, (uint32_t)((now - t0) / 1000000u));
        timeout_ms = (int)mav_board_ms_to_next(&mb) + 1;
        pfd[0].fd = u.fd;
        pfd[0].events = POLLIN;
        pfd[0].revents = 0;
        if (tfd >= 0) {
            pfd[1].fd = tfd;
            pfd[1].events = POLLIN;
            pfd[1].revents = 0;
            nfds = 2;
        }
        if (poll(pfd, nfds, timeout_ms) < 0) {
            if (errno == EINTR) {
                continue;
            }
            perror("thruster-board: poll");
            return 1;
        }
        if ((pfd[0].revents & POLLIN) != 0 && drain(&u, &mb, &board, &ovfl_last) != 0) {
            return 1;
        }
        if (tfd >= 0 && (pfd[1].revents & POLLIN) != 0) {
            uint64_t expirations = 0u;
            uint64_t woke;
            uint64_t done;
            if (read(tfd, &expirations, sizeof expirations) == (ssize_t)sizeof expirations &&
                expirations > 0u) {
                woke = mono_ns();
                next_deadline += (uint64_t)PERIOD_NS * expirations;
                board_tick(&board, (uint32_t)((woke - t0) / 1000u));
                mav_board_step(&mb);
                done = mono_ns();
                {
                    const uint64_t deadline = next_deadline - (uint64_t)PERIOD_NS;
                    const uint64_t late = woke > deadline ? woke - deadline : deadline - woke;
                    board_record_timing(&board, (uint32_t)(late / 1000u), (uint32_t)((done - woke) / 1000u),
                                        (uint32_t)(expirations - 1u));
                }
            }
        }
    }
    if (tfd >= 0) {
        close(tfd);
    }
    close(u.fd);
    fprintf(stderr, "thruster-board: stopped (rx %u datagrams, %u accepted, tx %u)\n",
            (unsigned)mb.link.counters.rx_datagrams, (unsigned)mb.link.counters.rx_ok,
            (unsigned)mb.link.counters.tx_datagrams);
    return 0;
}
