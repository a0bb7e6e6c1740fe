/* socketcan.c - the SocketCAN link of the Linux target: raw CAN socket <-> board_can.
 *
 * A shared bus carries other nodes' traffic. The kernel filters it (CAN_RAW_FILTER): the
 * board's socket receives only the six standard data frames it takes (BOARD_CMD, STATE,
 * SETPOINT_POS/ACC, PARAM_READ/WRITE), so a busy bus costs the board nothing per foreign
 * frame. Everything else (other IDs, extended and remote frames of any ID) is still counted
 * as UNKNOWN_ID, cheaply: a second socket whose joined, inverted filters match exactly what
 * the first one does not take, with a bounded receive queue that the loop drains at most every
 * MONITOR_PERIOD_US, MONITOR_BUDGET frames at a time (before a status report: all of it, at
 * most its ~80 frames); what its full queue drops, the kernel counts (SO_MEMINFO's drops)
 * and the board adds, so that the count is exact at every report. The board sends its own
 * frames from that second socket: a socket does not receive what it sends itself, so the
 * board's THRUST, acks and status are not counted, while the same IDs sent by another node
 * are. Where the kernel
 * lacks CAN_RAW_JOIN_FILTERS (before Linux 4.15) there is no second socket and foreign
 * frames are not counted. */
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <linux/sock_diag.h>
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

#include <linux/can/error.h>

/* board_can acts on these error classes by the values of tb_proto.h */
typedef char tb_err_busoff_is_linux_s[(TB_ERR_BUSOFF == CAN_ERR_BUSOFF) ? 1 : -1];
typedef char tb_err_restarted_is_linux_s[(TB_ERR_RESTARTED == CAN_ERR_RESTARTED) ? 1 : -1];

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif

#ifndef CAN_RAW_JOIN_FILTERS
#define CAN_RAW_JOIN_FILTERS 6
#endif
#ifndef SO_MEMINFO
#define SO_MEMINFO 55
#endif

/* Frames are sent and received in batches, one system call each way per wake-up of the main
 * loop (sendmmsg/recvmmsg): a lockstep step is three frames in and three out. Natively that
 * saves little; in User-mode Linux, the VM of machines without SocketCAN (host/afsmc/uml.py),
 * a system call costs some 50 us, and the batches halve the board's share of a step. A frame
 * is queued by can_send and sent before the loop sleeps again (tx_flush at the end of every
 * callback), in order; what cannot be sent is counted as tx_failed then. */
#define HAL_CAN_TX_QUEUE 16
#define HAL_CAN_RX_BATCH 16

#define MONITOR_PERIOD_US 100000u /* drain the unknown-ID counter socket at most 10 times/s */
#define MONITOR_BUDGET 64         /* frames read from it per drain */

/* The frames the board takes: standard data frames with these IDs (protocol/PROTOCOL.md). */
static const canid_t k_rx_ids[] = {TB_ID_BOARD_CMD,    TB_ID_STATE,      TB_ID_SETPOINT_POS,
                                   TB_ID_SETPOINT_ACC, TB_ID_PARAM_READ, TB_ID_PARAM_WRITE,
                                   TB_ID_SENSOR_BARO,  TB_ID_SENSOR_IMU, TB_ID_SIM_TIME};
#define N_RX_IDS (sizeof k_rx_ids / sizeof k_rx_ids[0])

typedef struct {
    hal_link_t link;
    board_can_t can;
    board_t *board;
    int sock;
    uint32_t ovfl_seen;      /* cumulative kernel drop count last reported */
    bool ovfl_valid;
    int mon;                 /* the unknown-ID counter socket, -1 if none */
    int tx;                  /* where frames are sent from: mon, or sock without it */
    uint32_t mon_ovfl_seen;
    uint64_t mon_last_us;
    struct can_frame txq[HAL_CAN_TX_QUEUE]; /* frames sent at the next tx_flush */
    unsigned txn;
} can_impl_t;

/* Sends the queued frames, in order, retrying a full interface queue (ENOBUFS) three times
 * for at most 2 ms each; each frame that is still not sent counts as tx_failed. */
static void tx_flush(can_impl_t *im)
{
    struct mmsghdr m[HAL_CAN_TX_QUEUE];
    struct iovec v[HAL_CAN_TX_QUEUE];
    unsigned i, done = 0u;
    int attempt = 0;
    if (im->txn == 0u) {
        return;
    }
    memset(m, 0, sizeof(m));
    for (i = 0u; i < im->txn; i++) {
        v[i].iov_base = &im->txq[i];
        v[i].iov_len = sizeof(im->txq[i]);
        m[i].msg_hdr.msg_iov = &v[i];
        m[i].msg_hdr.msg_iovlen = 1;
    }
    while (done < im->txn && attempt < 3) {
        int n = sendmmsg(im->tx, &m[done], im->txn - done, MSG_DONTWAIT);
        if (n > 0) {
            done += (unsigned)n;
            continue;
        }
        if (n < 0 && (errno == EAGAIN || errno == ENOBUFS || errno == EINTR)) {
            struct pollfd p;
            p.fd = im->tx;
            p.events = POLLOUT;
            p.revents = 0;
            (void)poll(&p, 1, 2);
            attempt++;
            continue;
        }
        break;
    }
    for (; done < im->txn; done++) {
        board_count_tx_failed(im->board);
    }
    im->txn = 0u;
}

/* Queues one frame (board_can's send callback): false never, a full queue is sent first. */
static bool can_send(void *ctx, const board_can_frame_t *f)
{
    can_impl_t *im = (can_impl_t *)ctx;
    struct can_frame *cf;
    if (im->txn == HAL_CAN_TX_QUEUE) {
        tx_flush(im);
    }
    cf = &im->txq[im->txn++];
    memset(cf, 0, sizeof(*cf));
    cf->can_id = f->id & CAN_SFF_MASK;
    cf->can_dlc = f->len;
    memcpy(cf->data, f->data, f->len);
    return true;
}

/* The kernel's drop count of the board's socket, from a received message's SO_RXQ_OVFL. */
static void note_overflow(can_impl_t *im, struct msghdr *msg)
{
    struct cmsghdr *cm;
    for (cm = CMSG_FIRSTHDR(msg); cm != NULL; cm = CMSG_NXTHDR(msg, cm)) {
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
}

static void take_frame(can_impl_t *im, const struct can_frame *cf, unsigned len)
{
    board_can_frame_t f;
    if (len != (unsigned)sizeof(*cf)) {
        board_count_drop(im->board, BOARD_DROP_BAD_LENGTH);
        return;
    }
    memset(&f, 0, sizeof(f));
    f.extended = (cf->can_id & CAN_EFF_FLAG) != 0u;
    f.remote = (cf->can_id & CAN_RTR_FLAG) != 0u;
    f.error = (cf->can_id & CAN_ERR_FLAG) != 0u;
    f.id = cf->can_id & (f.error ? CAN_ERR_MASK : f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    f.len = cf->can_dlc > 8u ? (uint8_t)8u : cf->can_dlc;
    memcpy(f.data, cf->data, f.len);
    board_can_rx(&im->can, &f);
}

/* Reads up to max_n queued frames into the board and returns how many (-1: a fatal error);
 * the first recvmmsg takes first_flags (MSG_DONTWAIT, or MSG_WAITFORONE to block for the
 * first frame up to the socket's SO_RCVTIMEO), the later ones never block. */
static int rx_frames(hal_link_t *l, int first_flags, int max_n)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    int total = 0;
    int flags = first_flags;
    while (total < max_n) {
        struct can_frame cf[HAL_CAN_RX_BATCH];
        struct iovec iov[HAL_CAN_RX_BATCH];
        struct mmsghdr mm[HAL_CAN_RX_BATCH];
        char ctrl[HAL_CAN_RX_BATCH][CMSG_SPACE(sizeof(uint32_t)) * 2];
        int i, n, want = max_n - total;
        if (want > HAL_CAN_RX_BATCH) {
            want = HAL_CAN_RX_BATCH;
        }
        memset(mm, 0, sizeof(mm));
        for (i = 0; i < want; i++) {
            iov[i].iov_base = &cf[i];
            iov[i].iov_len = sizeof(cf[i]);
            mm[i].msg_hdr.msg_iov = &iov[i];
            mm[i].msg_hdr.msg_iovlen = 1;
            mm[i].msg_hdr.msg_control = ctrl[i];
            mm[i].msg_hdr.msg_controllen = sizeof(ctrl[i]);
        }
        n = recvmmsg(im->sock, mm, (unsigned)want, flags, NULL);
        flags = MSG_DONTWAIT;
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
                break;
            }
            tx_flush(im);
            return -1;
        }
        for (i = 0; i < n; i++) {
            note_overflow(im, &mm[i].msg_hdr);
            take_frame(im, &cf[i], mm[i].msg_len);
        }
        total += n;
        if (n < want) {
            break; /* the queue is empty: no call only to hear EAGAIN */
        }
    }
    tx_flush(im);
    return total; /* max_n read or the queue empty: main's loop decides when to read on */
}

static int can_service_rx(hal_link_t *l, int max_n) { return rx_frames(l, MSG_DONTWAIT, max_n); }

static int can_wait_rx(hal_link_t *l) { return rx_frames(l, MSG_WAITFORONE, HAL_RX_WAKEUP_MAX); }

/* Count the frames waiting on the unknown-ID socket, and those its full queue dropped, as
 * UNKNOWN_ID drops; at most `budget` frames read (the rest at the next drain). The drop
 * count is the socket's own (SO_MEMINFO), read first: a frame dropped after it is counted
 * at the next drain, never twice. Counts saturate (board_count_drops). */
static void drain_monitor(can_impl_t *im, int budget)
{
    uint32_t mem[SK_MEMINFO_VARS];
    socklen_t len = sizeof(mem);
    struct can_frame cf;
    int i;
    if (im->mon < 0) {
        return;
    }
    memset(mem, 0, sizeof(mem));
    if (getsockopt(im->mon, SOL_SOCKET, SO_MEMINFO, mem, &len) == 0 &&
        len > (socklen_t)(SK_MEMINFO_DROPS * sizeof(uint32_t))) {
        board_count_drops(im->board, BOARD_DROP_UNKNOWN_ID, mem[SK_MEMINFO_DROPS] - im->mon_ovfl_seen);
        im->mon_ovfl_seen = mem[SK_MEMINFO_DROPS];
    }
    for (i = 0; i < budget; i++) {
        if (recv(im->mon, &cf, sizeof(cf), MSG_DONTWAIT) < 0) {
            return; /* empty (EAGAIN) or broken: nothing to count */
        }
        board_count_drop(im->board, BOARD_DROP_UNKNOWN_ID);
    }
}

/* Before a status report: the whole queue (it holds at most ~80 frames). */
static void refresh_counters(void *ctx)
{
    drain_monitor((can_impl_t *)ctx, 256);
}

static void can_step(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    board_can_step(&im->can);
    tx_flush(im);
}

static void can_idle(hal_link_t *l, uint64_t mono_us)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    if (mono_us - im->mon_last_us >= MONITOR_PERIOD_US) {
        im->mon_last_us = mono_us;
        drain_monitor(im, MONITOR_BUDGET);
    }
    board_can_service(&im->can);
    tx_flush(im);
}

static void can_publish_status(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    board_can_publish_report(&im->can);
    tx_flush(im);
}

static void can_close(hal_link_t *l)
{
    can_impl_t *im = (can_impl_t *)l->impl;
    tx_flush(im);
    if (im->sock >= 0) {
        close(im->sock);
    }
    if (im->mon >= 0) {
        close(im->mon);
    }
    free(im);
}

/* The unknown-ID counter socket on ifindex: every frame that the board's socket filter does
 * not pass (each inverted filter matches "not this ID as a standard data frame"; joined, all
 * must match). -1 where the kernel cannot join filters. */
static int open_monitor(int ifindex)
{
    struct can_filter inv[N_RX_IDS];
    struct sockaddr_can addr;
    int on = 1, queue = 64 * 1024, s;
    size_t i;
    s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        return -1;
    }
    for (i = 0u; i < N_RX_IDS; i++) {
        inv[i].can_id = k_rx_ids[i] | CAN_INV_FILTER;
        inv[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_JOIN_FILTERS, &on, sizeof(on)) != 0 ||
        setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, inv, sizeof(inv)) != 0) {
        close(s);
        return -1;
    }
    /* some 80 frames: a burst between two drains is counted exactly; beyond, the kernel's
     * drop count arrives with the next frame queued */
    (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &queue, sizeof(queue));
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        close(s);
        return -1;
    }
    return s;
}

hal_link_t *hal_can_open(const char *iface, board_t *board, bool lockstep, char *err, size_t errlen)
{
    struct can_filter want[N_RX_IDS];
    size_t k;
    can_impl_t *im;
    struct ifreq ifr;
    struct sockaddr_can addr;
    int on = 1;
    can_err_mask_t err_mask = CAN_ERR_MASK;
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
    for (k = 0u; k < N_RX_IDS; k++) { /* standard data frames of the board's IDs only */
        want[k].can_id = k_rx_ids[k];
        want[k].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, want, sizeof(want)) != 0) {
        snprintf(err, errlen, "CAN_RAW_FILTER on %s: %s", iface, strerror(errno));
        close(s);
        return NULL;
    }
    /* the controller's error frames (bus errors, bus-off, restarted): counted, and bus-off is
     * link loss (board_on_bus_error). They bypass CAN_RAW_FILTER; this mask selects them. */
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
        snprintf(err, errlen, "CAN_RAW_ERR_FILTER on %s: %s", iface, strerror(errno));
        close(s);
        return NULL;
    }
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        snprintf(err, errlen, "bind %s: %s", iface, strerror(errno));
        close(s);
        return NULL;
    }
    /* a blocking socket: every read and send says MSG_DONTWAIT but can_wait_rx's first,
     * which blocks for at most this long (main's loop then runs its housekeeping) */
    {
        struct timeval rcvtimeo = {0, 100000};
        (void)setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &rcvtimeo, sizeof(rcvtimeo));
    }
    im = (can_impl_t *)calloc(1, sizeof(*im));
    if (im == NULL) {
        snprintf(err, errlen, "out of memory");
        close(s);
        return NULL;
    }
    im->sock = s;
    im->board = board;
    im->mon = open_monitor(ifr.ifr_ifindex);
    im->tx = im->mon >= 0 ? im->mon : s;
    if (im->mon < 0) {
        fprintf(stderr, "thruster-board: can: no CAN_RAW_JOIN_FILTERS in this kernel: frames of "
                        "other IDs are filtered out and not counted\n");
    }
    board_set_seq_bits(board, 8u);
    board_can_init(&im->can, board, lockstep, can_send, im);
    im->can.refresh_counters = refresh_counters;
    im->link.name = "can";
    im->link.fd = s;
    im->link.impl = im;
    im->link.service_rx = can_service_rx;
    im->link.wait_rx = lockstep ? can_wait_rx : NULL;
    im->link.step = can_step;
    im->link.idle = can_idle;
    im->link.publish_status = can_publish_status;
    im->link.close = can_close;
    return &im->link;
}
