/*
 * link.h - what the Linux target's main loop needs from a link (SocketCAN here; MAVLink/UDP
 * in mavlink_*.c beside it). Every link feeds the same board_t (firmware/board/board.h).
 *
 * Adding a link: implement an open function with the signature of hal_can_open, returning a
 * hal_link_t whose callbacks are set, and define it in its own file. main.c refers to
 * hal_mavlink_open as a weak symbol: linking mavlink_udp.c into the binary enables
 * `--mavlink SPEC`; without it the option reports that the link is not built in.
 */
#ifndef TB_HAL_LINUX_LINK_H
#define TB_HAL_LINUX_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "board.h"

typedef struct hal_link hal_link_t;

struct hal_link {
    const char *name;        /* "can", "mavlink" */
    int fd;                  /* poll()ed for input by main */
    void *impl;
    /* Read at most max_n of the frames or datagrams queued on fd and feed the board; in
     * lockstep a state sample is stepped and answered in here. Returns how many it read, or
     * -1 on a fatal error (main exits non-zero). */
    int (*service_rx)(hal_link_t *l, int max_n);
    /* Optional, lockstep only (NULL: main polls fd): as service_rx, but first waits for input
     * for at most 100 ms itself, so that a step costs one system call where poll and a read
     * were two (in User-mode Linux each is a trip through the host kernel). */
    int (*wait_rx)(hal_link_t *l);
    /* Realtime mode: one control step on the latest sample, publish its output. */
    void (*step)(hal_link_t *l);
    /* Called every loop iteration (at least every 100 ms) with the monotonic time: publish
     * pending board events, wall-clock heartbeats, ... */
    void (*idle)(hal_link_t *l, uint64_t mono_us);
    /* Publish the board's status once more (used at shutdown after disarming). */
    void (*publish_status)(hal_link_t *l);
    void (*close)(hal_link_t *l);
};

/* Receive work is bounded twice, so that a flood can neither hold the loop off its timer nor
 * take the CPU: at most HAL_RX_WAKEUP_MAX frames or datagrams are read per wake-up of the main
 * loop (then it looks at its timer and signals again), and in realtime at most
 * HAL_RX_PERIOD_MAX per control period. Once a period's share is read, the loop sleeps on its
 * timer alone; what comes meanwhile waits in the socket, and what overflows it the kernel
 * counts (SO_RXQ_OVFL: drop_rx_overflow). Measured under a garbage flood of 1-2 x 10^5
 * datagrams/s, the board took 80-97 % of a core without the period share, and as a SCHED_FIFO
 * task was then throttled by the kernel (sched_rt_runtime_us: 50 ms of every second) and missed
 * 25 periods a second. A host's own traffic is a few frames a period (a lockstep step is one
 * datagram or three frames), so neither bound is ever met without a flood. */
#define HAL_RX_WAKEUP_MAX 64
#define HAL_RX_PERIOD_MAX 128

/* Monotonic clock in microseconds (clock.c: main and every link use it, none owns it). */
uint64_t hal_mono_us(void);

/* SocketCAN: iface e.g. "vcan0". On failure returns NULL with a message in err. */
hal_link_t *hal_can_open(const char *iface, board_t *board, bool lockstep, char *err, size_t errlen);

/* MAVLink/UDP (issue 5), spec e.g. "udp:127.0.0.1:14560". Weak: NULL if not linked in. */
hal_link_t *hal_mavlink_open(const char *spec, board_t *board, bool lockstep, char *err,
                             size_t errlen) __attribute__((weak));

#endif /* TB_HAL_LINUX_LINK_H */
