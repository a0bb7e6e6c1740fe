/* The thruster board on a Cortex-M under QEMU with the CAN protocol over its UART: the same
 * board layer and CAN adapter (firmware/board/board.c, board_can.c, tb_proto.c) as the Linux
 * board on SocketCAN (firmware/hal/linux/main.c with socketcan.c), lockstep; the DBC's frames
 * travel as SLCAN lines (slcan.h) instead of on a bus, so that python-can's `slcan` interface
 * (`socket://127.0.0.1:PORT`, afsmc pil --link slcan) drives it with the host's CAN link code.
 * Startup, SysTick, stack paint, the receive ring and the UART drivers are the MAVLink PIL
 * image's (pil_main.c); CAN has no message for the image's own measurements. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "board_can.h"
#include "pil_hal.h"
#include "rx_ring.h"
#include "slcan.h"
#include "systick.h"

#define PIL_RX_CHUNK 64u

static board_t g_board;
board_can_t afsmc_pil_can_board; /* the adapter (named for the image's size report) */
static slcan_t g_slcan;
static rx_ring_t g_rx;

void pil_uart_rx_byte(uint8_t c)
{
    rx_ring_put(&g_rx, c);
}

static void uart_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    hal_uart_write(buf, len);
}

static bool can_send(void *ctx, const board_can_frame_t *frame)
{
    char line[SLCAN_LINE_MAX];
    const size_t n = slcan_format(frame, line);
    (void)ctx;
    hal_uart_write((const uint8_t *)line, n);
    return true;
}

static void on_frame(void *ctx, const board_can_frame_t *frame)
{
    (void)ctx;
    board_can_rx(&afsmc_pil_can_board, frame);
}

int main(void)
{
    systick_init(hal_systick_hz());
    board_init(&g_board, BOARD_CLOCK_SIM, 8u);
    board_can_init(&afsmc_pil_can_board, &g_board, true, can_send, NULL);
    slcan_init(&g_slcan, on_frame, uart_write, NULL);
    hal_uart_init();
    for (;;) {
        uint8_t chunk[PIL_RX_CHUNK];
        const size_t n = rx_ring_take(&g_rx, chunk, sizeof chunk);
        if (n != 0u) {
            slcan_feed(&g_slcan, chunk, n);
        }
        board_can_service(&afsmc_pil_can_board);
        if (n == 0u) {
            __asm__ volatile("cpsid i" ::: "memory");
            if (rx_ring_used(&g_rx) == 0u) {
                __asm__ volatile("wfi");
            }
            __asm__ volatile("cpsie i" ::: "memory");
        }
    }
}
