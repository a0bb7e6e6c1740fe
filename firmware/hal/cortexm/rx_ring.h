/* The UART receive ring: one producer (the receive interrupt), one consumer (the main loop),
 * no lock (each index is written by one side only; 32-bit loads and stores are atomic on
 * Cortex-M). A byte that finds the ring full is dropped and counted, never overwrites. */
#ifndef AFSMC_HAL_CORTEXM_RX_RING_H
#define AFSMC_HAL_CORTEXM_RX_RING_H

#include <stddef.h>
#include <stdint.h>

#define RX_RING_BYTES 512u /* a power of two; > two frames of 280 bytes */

typedef struct {
    uint8_t buf[RX_RING_BYTES];
    volatile uint32_t head;   /* written by the interrupt: bytes ever put */
    volatile uint32_t tail;   /* written by the main loop: bytes ever taken */
    volatile uint32_t drops;  /* bytes that found the ring full */
    volatile uint32_t bytes;  /* bytes received (kept or dropped) */
} rx_ring_t;

/* From the interrupt. The indices count modulo 2^32 by design (free-running counters). */
void rx_ring_put(rx_ring_t *r, uint8_t c);
/* From the main loop: up to cap bytes out; returns how many. */
size_t rx_ring_take(rx_ring_t *r, uint8_t *out, size_t cap);
/* Bytes waiting. */
uint32_t rx_ring_used(const rx_ring_t *r);

#endif
