/* What the processor-in-the-loop board (firmware/hal/cortexm: main loop, startup, SysTick,
 * stack paint, step timing) needs from a target's UART driver (firmware/hal/<target>/:
 * mps2 = the CMSDK APB UART of mps2-an385/an386, microbit = the nRF51 UART). The driver's
 * receive interrupt hands every byte to pil_uart_rx_byte; transmit is polled. */
#ifndef AFSMC_HAL_CORTEXM_PIL_HAL_H
#define AFSMC_HAL_CORTEXM_PIL_HAL_H

#include <stddef.h>
#include <stdint.h>

/* ---- provided by the target (firmware/hal/<target>/) ---- */
/* Enables the UART (8N1), its receive interrupt in the UART and in the NVIC. */
void hal_uart_init(void);
/* Sends len bytes, waiting while the transmitter is full (polled). */
void hal_uart_write(const uint8_t *buf, size_t len);
/* Receive overruns the UART flagged (bytes the hardware lost). */
uint32_t hal_uart_overruns(void);
/* The SysTick clock of the machine, Hz (the core clock: SysTick runs on CLKSOURCE = 1). */
uint32_t hal_systick_hz(void);
/* The target's name as the host calls it (cortex-m4, cortex-m3, cortex-m0plus). */
const char *hal_target_name(void);

/* ---- provided by firmware/hal/cortexm/ ---- */
/* From the receive interrupt: one byte into the receive ring (counted when the ring is full). */
void pil_uart_rx_byte(uint8_t c);

/* NVIC, the same on ARMv6-M and ARMv7-M. */
#define PIL_NVIC_ISER0 (*(volatile uint32_t *)0xE000E100u)
static inline void pil_nvic_enable(unsigned irq)
{
    PIL_NVIC_ISER0 = 1u << (irq & 31u);
}

#endif
