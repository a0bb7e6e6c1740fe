/* The UART of the nRF51822 (BBC micro:bit), as QEMU models it (hw/char/nrf51_uart.c): a
 * 6-byte receive FIFO, events RXDRDY / TXDRDY / ERROR, one interrupt (IRQ 2). Receive:
 * interrupt-driven into the ring (pil_uart_rx_byte); transmit: polled on TXDRDY.
 * The core clock (and SysTick's) is 16 MHz. */
#include <stdint.h>

#include "pil_hal.h"

#define UART0_BASE 0x40002000u
#define REG(off) (*(volatile uint32_t *)(UART0_BASE + (off)))
#define TASKS_STARTRX REG(0x000u)
#define TASKS_STARTTX REG(0x008u)
#define EVENTS_RXDRDY REG(0x108u)
#define EVENTS_TXDRDY REG(0x11Cu)
#define EVENTS_ERROR REG(0x124u)
#define INTENSET REG(0x304u)
#define ERRORSRC REG(0x480u)
#define ENABLE REG(0x500u)
#define RXD REG(0x518u)
#define TXD REG(0x51Cu)
#define BAUDRATE REG(0x524u)

#define INT_RXDRDY (1u << 2u)
#define INT_ERROR (1u << 9u)
#define ERRORSRC_OVERRUN 0x1u
#define ENABLE_UART 4u
#define BAUD_115200 0x01D7E000u
#define IRQ_UART0 2u
#define NRF51_CORE_HZ 16000000u

static volatile uint32_t g_overruns;
static uint8_t g_tx_started;

void IRQ2_Handler(void);

/* Clear the event before reading RXD: QEMU sets RXDRDY again when more bytes wait. */
void IRQ2_Handler(void)
{
    while (EVENTS_RXDRDY != 0u) {
        EVENTS_RXDRDY = 0u;
        pil_uart_rx_byte((uint8_t)RXD);
    }
    if (EVENTS_ERROR != 0u) {
        EVENTS_ERROR = 0u;
        if ((ERRORSRC & ERRORSRC_OVERRUN) != 0u) {
            g_overruns = g_overruns == 0xffffffffu ? g_overruns : g_overruns + 1u;
        }
        ERRORSRC = ERRORSRC; /* write 1 to clear */
    }
}

void hal_uart_init(void)
{
    BAUDRATE = BAUD_115200;
    ENABLE = ENABLE_UART;
    INTENSET = INT_RXDRDY | INT_ERROR;
    TASKS_STARTRX = 1u;
    pil_nvic_enable(IRQ_UART0);
}

void hal_uart_write(const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0u; i < len; i++) {
        if (g_tx_started == 0u) {
            TASKS_STARTTX = 1u;
            g_tx_started = 1u;
        } else {
            while (EVENTS_TXDRDY == 0u) { /* the previous byte is still going out */
            }
        }
        EVENTS_TXDRDY = 0u;
        TXD = buf[i];
    }
}

uint32_t hal_uart_overruns(void)
{
    return g_overruns;
}

uint32_t hal_systick_hz(void)
{
    return NRF51_CORE_HZ;
}

const char *hal_target_name(void)
{
    return "cortex-m0plus";
}
