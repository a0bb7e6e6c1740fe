/* The thruster board on a Cortex-M under QEMU, over its UART (processor in the loop).
 *
 * The same board layer (firmware/board/board.c), MAVLink adapter (firmware/mavlink/
 * mav_board.c) and link (mav_link.c) as the Linux board process (firmware/hal/linux/main.c
 * with mavlink_udp.c), in the same lockstep mode: the board's clock is the samples'
 * simulation time, each AFSMC_STATE_SAMPLE runs exactly one control step and is answered by
 * one AFSMC_THRUST. What differs is only the I/O: bytes from the UART's receive interrupt
 * (rx_ring.h) are cut into frames by mav_stream.h (the link judges each frame as it judges
 * a datagram, so garbage and truncated frames are dropped and counted as over UDP); replies
 * are written to the UART (polled). Housekeeping (heartbeat, status, telemetry) runs on
 * SysTick milliseconds, as Linux runs it on its monotonic clock.
 *
 * Measured on the target (AFSMC_TARGET_STATUS, pil_report.h, at 1 Hz and at every change of
 * the board's mode): each step's SysTick ticks from its frame handed to the adapter until its
 * reply is written, afsmc_step's own ticks, the stack's high-water mark, the UART's bytes
 * both ways, receive overruns and ring drops. The main loop sleeps (WFI) when nothing came.
 *
 * Realtime (the semihosting command line holds "realtime": `afsmc pil --realtime`, QEMU
 * without -icount, paced by the host's clock): as Linux's main.c, the board's clock is the
 * local one (SysTick microseconds), a 500 Hz deadline (the period parameter) steps the latest
 * sample and sends an AFSMC_THRUST each period while armed; the wake-up lateness, the step's
 * execution time and the periods missed go into the board's timing (AFSMC_BOARD_STATUS).
 * SysTick interrupts every millisecond wake the loop, so a deadline is seen within one. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "mav_board.h"
#include "mav_stream.h"
#include "pil_hal.h"
#include "pil_report.h"
#include "rx_ring.h"
#include "semihost.h"
#include "stack.h"
#include "step_time.h"
#include "systick.h"

#define PIL_REPORT_PERIOD_MS 1000u
#define PIL_RX_CHUNK 64u

static board_t g_board;
mav_board_t afsmc_pil_board; /* the adapter and its link (named for the image's size report) */
static mav_stream_t g_stream;
static rx_ring_t g_rx;
static tick_stats_t g_step;
static uint32_t g_tx_bytes;

void pil_uart_rx_byte(uint8_t c)
{
    rx_ring_put(&g_rx, c);
}

static bool uart_send(void *ctx, const uint8_t *buf, uint16_t len)
{
    (void)ctx;
    hal_uart_write(buf, len);
    g_tx_bytes = g_tx_bytes + len > g_tx_bytes ? g_tx_bytes + len : 0xffffffffu;
    return true;
}

static void report(void)
{
    pil_report_t r;
    r.step = &g_step;
    r.core = step_time_core();
    r.tick_hz = systick_hz();
    r.timer_overhead_ticks_x256 = step_time_overhead_ticks_x256();
    r.timer_backsteps = step_time_timer_backsteps();
    r.stack_hwm_bytes = stack_hwm_bytes();
    r.stack_size_bytes = stack_size_bytes();
    r.uart_rx_bytes = g_rx.bytes;
    r.uart_tx_bytes = g_tx_bytes;
    r.uart_rx_overruns = hal_uart_overruns();
    r.uart_ring_drops = g_rx.drops;
    r.resyncs = g_stream.resyncs;
    r.uptime_ms = systick_ms();
    r.target = hal_target_name();
    pil_report_send(&afsmc_pil_board, &r);
}

/* One candidate frame (or garbage run) to the adapter; false if the link refused it as a
 * frame. A frame that ran a control step is timed: from here until its reply was written. */
static bool deliver(void *ctx, const uint8_t *buf, size_t len)
{
    mav_board_t *mb = &afsmc_pil_board;
    const mav_counters_t *c = &mb->link.counters;
    const uint32_t refused = c->rx_bad_crc + c->rx_garbage;
    const uint32_t steps = board_counters(&g_board)->steps;
    const board_mode_t mode = board_mode(&g_board);
    uint32_t t0, t1;
    (void)ctx;
    t0 = systick_ticks();
    (void)mav_board_rx(mb, buf, len, true); /* one link, one peer: the host at the other end */
    t1 = systick_ticks();
    if (board_counters(&g_board)->steps != steps) {
        tick_stats_add(&g_step, t1 - t0); /* modulo 2^32: a difference of readings */
    }
    if (board_mode(&g_board) != mode) {
        report(); /* at ARM: the figures before the run; leaving ARMED: the run's, final */
    }
    return c->rx_bad_crc + c->rx_garbage == refused;
}

/* "realtime" anywhere in the semihosting command line (QEMU -semihosting-config arg=...). */
static bool realtime_requested(void)
{
    static const char word[] = "realtime";
    char cmd[128];
    size_t i, k;
    if (sh_get_cmdline(cmd, sizeof cmd) != 0) {
        return false;
    }
    for (i = 0u; cmd[i] != '\0'; i++) {
        for (k = 0u; word[k] != '\0' && cmd[i + k] == word[k]; k++) {
        }
        if (word[k] == '\0') {
            return true;
        }
    }
    return false;
}

/* Realtime: the step when its deadline has passed; returns the next deadline. */
static uint32_t realtime_poll(uint32_t deadline_us)
{
    const uint32_t now = systick_us();
    uint32_t period = board_period_us(&g_board);
    uint32_t late, missed;
    board_tick(&g_board, now);
    if ((int32_t)(now - deadline_us) < 0) {
        return deadline_us;
    }
    late = now - deadline_us;
    missed = late / period; /* whole periods slept through */
    if (board_mode(&g_board) == BOARD_ARMED) {
        const uint32_t t0 = systick_ticks();
        uint32_t dt;
        mav_board_step(&afsmc_pil_board);
        dt = systick_ticks() - t0; /* modulo 2^32: a difference of readings */
        tick_stats_add(&g_step, dt);
        board_record_timing(&g_board, late, dt / (systick_hz() / 1000000u), missed);
    }
    period = board_period_us(&g_board);
    return deadline_us + (missed + 1u) * period;
}

int main(void)
{
    uint32_t next_report_ms;
    uint32_t deadline_us;
    const bool lockstep = !realtime_requested();
    systick_init(hal_systick_hz());
    board_init(&g_board, lockstep ? BOARD_CLOCK_SIM : BOARD_CLOCK_LOCAL, 8u);
    board_set_seq_bits(&g_board, 32u); /* MAVLink carries the full 32-bit counter */
    if (!lockstep) {
        board_tick(&g_board, systick_us());
    }
    mav_board_init(&afsmc_pil_board, &g_board, lockstep, uart_send, NULL);
    mav_stream_init(&g_stream);
    tick_stats_init(&g_step);
    step_time_init();
    hal_uart_init();
    mav_board_poll(&afsmc_pil_board, systick_ms()); /* boot heartbeat */
    next_report_ms = systick_ms() + PIL_REPORT_PERIOD_MS;
    deadline_us = systick_us() + board_period_us(&g_board);
    for (;;) {
        uint8_t chunk[PIL_RX_CHUNK];
        const size_t n = rx_ring_take(&g_rx, chunk, sizeof chunk);
        uint32_t now;
        if (n != 0u) {
            mav_stream_feed(&g_stream, chunk, n, deliver, NULL);
        }
        if (!lockstep) {
            deadline_us = realtime_poll(deadline_us);
        }
        now = systick_ms();
        mav_board_poll(&afsmc_pil_board, now);
        if ((int32_t)(now - next_report_ms) >= 0) {
            next_report_ms = now + PIL_REPORT_PERIOD_MS;
            report();
        }
        if (n == 0u) {
            /* sleep until an interrupt; with interrupts masked so that a byte arriving
             * between the check and the WFI still wakes it (WFI wakes on a pending one) */
            __asm__ volatile("cpsid i" ::: "memory");
            if (rx_ring_used(&g_rx) == 0u) {
                __asm__ volatile("wfi");
            }
            __asm__ volatile("cpsie i" ::: "memory");
        }
    }
}
