/* The CMSDK APB UART0 of the MPS2 FPGA images AN385 (Cortex-M3) and AN386 (Cortex-M4), as
 * QEMU models them (hw/char/cmsdk-apb-uart.c): 8N1, a one-byte receive holding register (QEMU
 * offers the next byte only once it is read, so a TCP stream is back-pressured, not lost),
 * UART0 receive interrupt IRQ 0, the UARTs' combined overrun interrupt IRQ 12.
 * Receive: interrupt-driven into the ring (pil_uart_rx_byte); transmit: polled.
 * The core clock (and SysTick's) is 25 MHz. PIL_TARGET_NAME comes from the build. */
#include <stdint.h>

#include "pil_hal.h"

#define UART0_BASE 0x40004000u
#define UART_DATA (*(volatile uint32_t *)(UART0_BASE + 0x00u))
#define UART_STATE (*(volatile uint32_t *)(UART0_BASE + 0x04u))
#define UART_CTRL (*(volatile uint32_t *)(UART0_BASE + 0x08u))
#define UART_INT (*(volatile uint32_t *)(UART0_BASE + 0x0Cu)) /* INTSTATUS (r) / INTCLEAR (w) */
#define UART_BAUDDIV (*(volatile uint32_t *)(UART0_BASE + 0x10u))

#define STATE_TXFULL 0x1u
#define STATE_RXFULL 0x2u
#define STATE_RXOVR 0x8u
#define CTRL_TXEN 0x1u
#define CTRL_RXEN 0x2u
#define CTRL_RXINTEN 0x8u
#define CTRL_RXOVRINTEN 0x20u
#define INT_RX 0x2u
#define INT_RXOVR 0x8u

#define IRQ_UART0_RX 0u
#define IRQ_UART_OVERRUN 12u
#define MPS2_CORE_HZ 25000000u
/* >= 16, or QEMU logs an invalid baud rate; the rate has no effect on QEMU's timing */
#define UART_BAUDDIV_MIN 16u

#ifndef PIL_TARGET_NAME
#error "PIL_TARGET_NAME must name the target (cortex-m3, cortex-m4)"
#endif

static volatile uint32_t g_overruns;

void IRQ0_Handler(void);
void IRQ12_Handler(void);

/* UART0 receive: clear the interrupt first, then read while the register is full, so that
 * a byte arriving after the last read raises the interrupt again. */
void IRQ0_Handler(void)
{
    UART_INT = INT_RX;
    while ((UART_STATE & STATE_RXFULL) != 0u) {
        pil_uart_rx_byte((uint8_t)UART_DATA);
    }
}

/* Receive overrun: a byte was lost in the hardware (QEMU does not lose bytes; a real UART
 * does when the interrupt comes late). Counted, cleared. */
void IRQ12_Handler(void)
{
    if ((UART_STATE & STATE_RXOVR) != 0u) {
        g_overruns = g_overruns == 0xffffffffu ? g_overruns : g_overruns + 1u;
        UART_STATE = STATE_RXOVR; /* write 1 to clear */
    }
    UART_INT = INT_RXOVR;
}

void hal_uart_init(void)
{
    UART_BAUDDIV = UART_BAUDDIV_MIN;
    UART_CTRL = CTRL_TXEN | CTRL_RXEN | CTRL_RXINTEN | CTRL_RXOVRINTEN;
    pil_nvic_enable(IRQ_UART0_RX);
    pil_nvic_enable(IRQ_UART_OVERRUN);
}

void hal_uart_write(const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0u; i < len; i++) {
        while ((UART_STATE & STATE_TXFULL) != 0u) {
        }
        UART_DATA = buf[i];
    }
}

uint32_t hal_uart_overruns(void)
{
    return g_overruns;
}

uint32_t hal_systick_hz(void)
{
    return MPS2_CORE_HZ;
}

const char *hal_target_name(void)
{
    return PIL_TARGET_NAME;
}
