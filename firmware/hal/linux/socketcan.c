/* socketcan.c - the SocketCAN link of the Linux target: raw CAN socket <-> board_can. */
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include "board_can.h"
#include "link.h"

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif

typedef struct {
    hal_link_t link;
    board_can_t can;
    board_t *board;
    int sock;
    uint32_t ovfl_seen;      /* cumulative kernel drop count last reported */
    bool ovfl_valid;
} can_impl_t;

static bool can_send(void *ctx, const board_can_frame_t *f)
{
    can_impl_t *im = (can_impl_t *)ctx;
    struct can_frame cf;
    int attempt;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = f->id & CAN_SFF_MASK;
    cf.can_dlc = f->len;
    memcpy(cf.data, f->data, f->len);
    for (attempt = 0; attempt < 3; attempt++) {
        ssize_t n = write(im->sock, &cf, sizeof(cf));
        if (n == (ssize_t)sizeof(cf)) {
            return true;
        }
        if (n < 0 && (errno == EAGAIN || errno == ENOBUFS || errno == EINTR)) {
            struct pollfd p;
            p.fd = im->sock;
            p.events = POLLOUT;
            p.revents = 0;
            (void)poll(&p, 1, 2);
            continue;
        }
        return false;
    }
    return false;
}

/* Frames read per can_service_rx call (per wake-up of the main loop): see HAL_RX_BUDGET in
 * mavlink_udp.c. A lockstep step is three frames. */
#define HAL_CAN_RX_BUDGET 64

static int can_service_rx(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    int budget;
    for (budget = 0; budget < HAL_CAN_RX_BUDGET; budget++) {
        struct can_frame cf;
        struct iovec iov;
        struct msghdr msg;
        char ctrl[CMSG_SPACE(sizeof(uint32_t)) * 2];
        struct cmsghdr *cm;
        board_can_frame_t f;
        ssize_t n;

        iov.iov_base = &cf;
        iov.iov_len = sizeof(cf);
        memset(&msg, 0, sizeof(msg));
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl;
        msg.msg_controllen = sizeof(ctrl);
        n = recvmsg(im->sock, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                return 0;
            }
            if (errno == EINTR) {
                return 0;
            }
            return -1;
        }
        for (cm = CMSG_FIRSTHDR(&msg); cm != NULL; cm = CMSG_NXTHDR(&msg, cm)) {
            if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SO_RXQ_OVFL) {
                uint32_t total;
                memcpy(&total, CMSG_DATA(cm), sizeof(total));
                if (im->ovfl_valid && total != im->ovfl_seen) {
                    board_count_drops(im->board, BOARD_DROP_RX_OVERFLOW, total - im->ovfl_seen);
                } else if (!im->ovfl_valid && total != 0u) {
                    board_count_drops(im->board, BOARD_DROP_RX_OVERFLOW, total);
                }
                im->ovfl_seen = total;
                im->ovfl_valid = true;
            }
        }
        if (n != (ssize_t)sizeof(cf)) {
            board_count_drop(im->board, BOARD_DROP_BAD_LENGTH);
            continue;
        }
        memset(&f, 0, sizeof(f));
        f.extended = (cf.can_id & CAN_EFF_FLAG) != 0u;
        f.remote = (cf.can_id & CAN_RTR_FLAG) != 0u;
        f.error = (cf.can_id & CAN_ERR_FLAG) != 0u;
        f.id = cf.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
        f.len = cf.can_dlc > 8u ? (uint8_t)8u : cf.can_dlc;
        memcpy(f.data, cf.data, f.len);
        board_can_rx(&im->can, &f);
    }
    return 0; /* budget spent: main's loop polls again (at once if more is queued) */
}

static void can_step(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    board_can_step(&im->can);
}

static void can_idle(hal_link_t *l, uint64_t mono_us)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    (void)mono_us;
    board_can_service(&im->can);
}

static void can_publish_status(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    board_can_publish_report(&im->can);
}

static void can_close(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    if (im->sock >= 0) {
        close(im->sock);
    }
    free(im);
}

hal_link_t *hal_can_open(const char *iface, board_t *board, bool lockstep, char *err, size_t errlen)
{
    can_impl_t *im;
    struct ifreq ifr;
    struct sockaddr_can addr;
    int on = 1;
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        snprintf(err, errlen, "socket(PF_CAN): %s (no SocketCAN in this kernel?)", strerror(errno));
        return NULL;
    }
    memset(&ifr, 0, sizeof(ifr));
    if (strlen(iface) >= sizeof(ifr.ifr_name)) {
        snprintf(err, errlen, "interface name too long: %s", iface);
        close(s);
        return NULL;
    }
    strcpy(ifr.ifr_name, iface);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(err, errlen, "no CAN interface %s: %s", iface, strerror(errno));
        close(s);
        return NULL;
    }
    (void)setsockopt(s, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on));
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        snprintf(err, errlen, "bind %s: %s", iface, strerror(errno));
        close(s);
        return NULL;
    }
    (void)fcntl(s, F_SETFL, fcntl(s, F_GETFL, 0) | O_NONBLOCK);
    im = (can_impl_t *)calloc(1, sizeof(*im));
    if (im == NULL) {
        snprintf(err, errlen, "out of memory");
        close(s);
        return NULL;
    }
    im->sock = s;
    im->board = board;
    board_set_seq_bits(board, 8u);
    board_can_init(&im->can, board, lockstep, can_send, im);
    im->link.name = "can";
    im->link.fd = s;
    im->link.impl = im;
    im->link.service_rx = can_service_rx;
    im->link.step = can_step;
    im->link.idle = can_idle;
    im->link.publish_status = can_publish_status;
    im->link.close = can_close;
    return &im->link;
}
