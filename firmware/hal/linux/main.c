/*
 * main.c - the thruster board as a Linux process (software in the loop).
 *
 *   thruster-board --can IFACE [--lockstep [--spin-us N] | --realtime] [--rt-prio N]
 *   thruster-board --mavlink udp:127.0.0.1:PORT [...]     (when the MAVLink link is linked in)
 *   thruster-board --list-params                           (the parameter table as JSON)
 *
 * Lockstep (default): the board's clock is the samples' simulation time; each state sample
 * runs exactly one control step and one thrust frame. Realtime: an absolute timer
 * (timerfd, CLOCK_MONOTONIC, the period parameter: 500 Hz by default) runs the step on the latest sample; the
 * wake-up lateness and the step's execution time go into the board's TIMING telemetry.
 * Receive work is bounded per wake-up and, in realtime, per period (link.h: HAL_RX_*_MAX).
 * --spin-us N (lockstep only): poll the link for up to N us before blocking for the next
 * input, for a host on another CPU (lockstep_spin.h; 0, the default: block at once).
 * SIGINT/SIGTERM: disarm (thrust zero), publish the final status, close, exit 0.
 */
#include <errno.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "board.h"
#include "link.h"
#include "lockstep_spin.h"

static volatile sig_atomic_t g_stop = 0;
static volatile uint64_t g_signal_us = 0; /* when the first stop signal came (Linux x86-64 and
                                             arm64 store a uint64_t in one instruction) */

static void on_signal(int sig)
{
    (void)sig;
    if (!g_stop) {
        g_signal_us = hal_mono_us();
    }
    g_stop = 1;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: thruster-board (--can IFACE | --mavlink udp:HOST:PORT)\n"
            "                      [--lockstep [--spin-us N] | --realtime] [--rt-prio N]\n"
            "       thruster-board --list-params\n");
}

static void json_str(const char *s)
{
    putchar('"');
    for (; *s != '\0'; s++) {
        if (*s == '"' || *s == '\\') {
            putchar('\\');
        }
        putchar(*s);
    }
    putchar('"');
}

static int list_params(void)
{
    uint32_t i, n = board_param_count();
    printf("[\n");
    for (i = 0; i < n; i++) {
        const board_param_info_t *p = board_param_info(i);
        printf("  {\"index\": %u, \"name\": ", (unsigned)i);
        json_str(p->name);
        printf(", \"unit\": ");
        json_str(p->unit);
        printf(", \"min\": %ld, \"max\": %ld, \"default\": %ld, \"scale_mult\": %lu, "
               "\"scale_div\": %lu, \"exp2\": %d}%s\n",
               (long)p->min, (long)p->max, (long)p->def, (unsigned long)p->scale_mult,
               (unsigned long)p->scale_div, (int)p->exp2, i + 1 < n ? "," : "");
    }
    printf("]\n");
    return 0;
}

/* A whole decimal number in [0, max], or -1. */
static long parse_count(const char *s, long max)
{
    char *end = NULL;
    long v;
    if (s[0] < '0' || s[0] > '9') {
        return -1;
    }
    errno = 0;
    v = strtol(s, &end, 10);
    if (errno != 0 || *end != '\0' || v > max) {
        return -1;
    }
    return v;
}

/* Lockstep: the next input, polled for up to spin->spin_us first (lockstep_spin.h), then
 * waited for (at most 100 ms, link.h). Returns what service_rx / wait_rx return. */
static int lockstep_wait(hal_link_t *link, lockstep_spin_t *spin)
{
    uint64_t end = lockstep_spin_begin(spin, hal_mono_us());
    while (end != 0u) {
        int n = link->service_rx(link, HAL_RX_WAKEUP_MAX);
        if (n != 0) {
            if (n > 0) {
                lockstep_spin_caught(spin);
            }
            return n;
        }
        if (hal_mono_us() >= end) {
            lockstep_spin_ran_out(spin);
            break;
        }
    }
    return link->wait_rx(link);
}

static int set_timer(int tfd, uint64_t first_deadline_us, uint32_t period_us)
{
    struct itimerspec its;
    its.it_value.tv_sec = (time_t)(first_deadline_us / 1000000u);
    its.it_value.tv_nsec = (long)((first_deadline_us % 1000000u) * 1000u);
    its.it_interval.tv_sec = (time_t)(period_us / 1000000u);
    its.it_interval.tv_nsec = (long)((period_us % 1000000u) * 1000u);
    return timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL);
}

int main(int argc, char **argv)
{
    const char *can_iface = NULL;
    const char *mav_spec = NULL;
    bool lockstep = true;
    const char *spin_arg = NULL;
    lockstep_spin_t spin = {0u, 0u, 1u, 0u, 0u, 0u};
    int rt_prio = 0;
    int i;
    char err[256];
    board_t board;
    hal_link_t *link = NULL;
    struct sigaction sa;
    int rc = 0;
    int tfd = -1;
    uint32_t period_us = 0;
    uint64_t deadline_us = 0;
    int rx_left = HAL_RX_PERIOD_MAX; /* realtime: what this period may still read (link.h) */

    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--can") == 0 && i + 1 < argc) {
            can_iface = argv[++i];
        } else if (strcmp(argv[i], "--mavlink") == 0 && i + 1 < argc) {
            mav_spec = argv[++i];
        } else if (strcmp(argv[i], "--lockstep") == 0) {
            lockstep = true;
        } else if (strcmp(argv[i], "--realtime") == 0) {
            lockstep = false;
        } else if (strcmp(argv[i], "--spin-us") == 0 && i + 1 < argc) {
            spin_arg = argv[++i];
        } else if (strcmp(argv[i], "--rt-prio") == 0 && i + 1 < argc) {
            rt_prio = atoi(argv[++i]);
        } else if (strcmp(argv[i], "--list-params") == 0) {
            return list_params();
        } else if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "thruster-board: unknown argument %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if ((can_iface == NULL) == (mav_spec == NULL)) {
        fprintf(stderr, "thruster-board: give exactly one link: --can IFACE or --mavlink SPEC\n");
        usage(stderr);
        return 2;
    }
    if (spin_arg != NULL) {
        long v = parse_count(spin_arg, (long)LOCKSTEP_SPIN_MAX_US);
        if (v < 0) {
            fprintf(stderr, "thruster-board: --spin-us %s: want whole microseconds, 0 to %u\n",
                    spin_arg, (unsigned)LOCKSTEP_SPIN_MAX_US);
            return 2;
        }
        if (!lockstep && v > 0) {
            fprintf(stderr, "thruster-board: --spin-us is for --lockstep (realtime waits on its "
                            "timer)\n");
            return 2;
        }
        spin.spin_us = (uint32_t)v;
    }

    board_init(&board, lockstep ? BOARD_CLOCK_SIM : BOARD_CLOCK_LOCAL, 8u);
    if (!lockstep) {
        board_tick(&board, (uint32_t)hal_mono_us());
    }
    err[0] = '\0';
    if (can_iface != NULL) {
        link = hal_can_open(can_iface, &board, lockstep, err, sizeof(err));
    } else if (hal_mavlink_open == NULL) {
        fprintf(stderr, "thruster-board: --mavlink: this binary was built without the MAVLink link\n");
        return 2;
    } else {
        link = hal_mavlink_open(mav_spec, &board, lockstep, err, sizeof(err));
    }
    if (link == NULL) {
        fprintf(stderr, "thruster-board: %s\n", err);
        return 1;
    }

    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: poll returns EINTR */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    if (rt_prio > 0) {
        struct sched_param sp;
        sp.sched_priority = rt_prio;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            fprintf(stderr, "thruster-board: SCHED_FIFO %d: %s (continuing)\n", rt_prio, strerror(errno));
        }
        (void)mlockall(MCL_CURRENT | MCL_FUTURE);
    }

    if (!lockstep) {
        tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
        if (tfd < 0) {
            fprintf(stderr, "thruster-board: timerfd: %s\n", strerror(errno));
            link->close(link);
            return 1;
        }
        period_us = board_period_us(&board);
        deadline_us = hal_mono_us() + period_us;
        set_timer(tfd, deadline_us, period_us);
    }
    if (lockstep) {
        fprintf(stderr, "thruster-board: %s link up (%s), lockstep\n", link->name,
                can_iface != NULL ? can_iface : mav_spec);
    } else {
        fprintf(stderr, "thruster-board: %s link up (%s), realtime, period %u us\n",
                link->name, can_iface != NULL ? can_iface : mav_spec, (unsigned)period_us);
    }
    link->idle(link, hal_mono_us()); /* boot heartbeat */

    while (!g_stop) {
        struct pollfd p[2];
        int np = 0, r, ilink = -1, itimer = -1;
        if (lockstep && link->wait_rx != NULL) {
            if (lockstep_wait(link, &spin) < 0) {
                fprintf(stderr, "thruster-board: link receive failed: %s\n", strerror(errno));
                rc = 1;
                break;
            }
            link->idle(link, hal_mono_us());
            continue;
        }
        if (rx_left > 0) { /* this period's receive share not yet read (link.h) */
            ilink = np++;
            p[ilink].fd = link->fd;
            p[ilink].events = POLLIN;
            p[ilink].revents = 0;
        }
        if (tfd >= 0) {
            itimer = np++;
            p[itimer].fd = tfd;
            p[itimer].events = POLLIN;
            p[itimer].revents = 0;
        }
        r = poll(p, (nfds_t)np, 100);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "thruster-board: poll: %s\n", strerror(errno));
            rc = 1;
            break;
        }
        if (!lockstep) {
            board_tick(&board, (uint32_t)hal_mono_us());
        }
        if (ilink >= 0 && (p[ilink].revents & (POLLIN | POLLERR)) != 0) {
            int n = link->service_rx(link, rx_left < HAL_RX_WAKEUP_MAX ? rx_left : HAL_RX_WAKEUP_MAX);
            if (n < 0) {
                fprintf(stderr, "thruster-board: link receive failed: %s\n", strerror(errno));
                rc = 1;
                break;
            }
            if (!lockstep) {
                rx_left -= n;
            }
        }
        if (itimer >= 0 && (p[itimer].revents & POLLIN) != 0) {
            uint64_t expirations = 0;
            uint64_t woke, t1;
            uint32_t late;
            if (read(tfd, &expirations, sizeof(expirations)) == (ssize_t)sizeof(expirations) &&
                expirations > 0u) {
                rx_left = HAL_RX_PERIOD_MAX;
                woke = hal_mono_us();
                deadline_us += (expirations - 1u) * period_us; /* the deadline that just passed */
                late = woke > deadline_us ? (uint32_t)(woke - deadline_us) : 0u;
                board_tick(&board, (uint32_t)woke);
                if (board_mode(&board) == BOARD_ARMED) {
                    link->step(link); /* thrust stream while armed; disarmed, the board is quiet */
                }
                t1 = hal_mono_us();
                if (board_mode(&board) == BOARD_ARMED) {
                    board_record_timing(&board, late, (uint32_t)(t1 - woke),
                                        (uint32_t)(expirations - 1u));
                }
                deadline_us += period_us;
                if (board_period_us(&board) != period_us) {
                    period_us = board_period_us(&board);
                    deadline_us = hal_mono_us() + period_us;
                    set_timer(tfd, deadline_us, period_us);
                }
            }
        }
        link->idle(link, hal_mono_us());
    }

    (void)board_disarm(&board);
    (void)board_take_events(&board);
    link->publish_status(link);
    {
        const board_counters_t *k = board_counters(&board);
        fprintf(stderr,
                "thruster-board: stopped; rx_ok %u, steps %u, drops: unknown_id %u bad_length %u "
                "out_of_range %u stale %u repeated %u unpaired %u rx_overflow %u; tx_failed %u\n",
                (unsigned)k->rx_ok, (unsigned)k->steps,
                (unsigned)k->drop[BOARD_DROP_UNKNOWN_ID], (unsigned)k->drop[BOARD_DROP_BAD_LENGTH],
                (unsigned)k->drop[BOARD_DROP_OUT_OF_RANGE], (unsigned)k->drop[BOARD_DROP_STALE_SEQ],
                (unsigned)k->drop[BOARD_DROP_REPEATED_SEQ], (unsigned)k->drop[BOARD_DROP_UNPAIRED],
                (unsigned)k->drop[BOARD_DROP_RX_OVERFLOW], (unsigned)k->tx_failed);
    }
    if (spin.spin_us > 0u) {
        fprintf(stderr, "thruster-board: lockstep spin %u us: caught %llu, ran out %llu\n",
                (unsigned)spin.spin_us, (unsigned long long)spin.caught,
                (unsigned long long)spin.ran_out);
    }
    if (tfd >= 0) {
        close(tfd);
    }
    link->close(link);
    if (g_signal_us != 0u) {
        /* how long the board took from the signal to here: its loop's share of a shutdown */
        fprintf(stderr, "thruster-board: exit %llu us after the stop signal\n",
                (unsigned long long)(hal_mono_us() - g_signal_us));
    }
    return rc;
}
