/* The time base: SysTick on the core clock, an interrupt every millisecond.
 * systick_ms: milliseconds since systick_init (wraps after 49 days);
 * systick_ticks: core-clock ticks, free-running modulo 2^32 (wraps after 2^32 / hz seconds:
 * 171 s at 25 MHz): only differences of two readings less than that apart are meaningful.
 * Under QEMU -icount shift=0 one tick is 1e9 / hz instructions (1 ns each). */
#ifndef AFSMC_HAL_CORTEXM_SYSTICK_H
#define AFSMC_HAL_CORTEXM_SYSTICK_H

#include <stdint.h>

void systick_init(uint32_t core_hz);
uint32_t systick_ms(void);
uint32_t systick_ticks(void);
/* Microseconds since systick_init, modulo 2^32 (wraps after 71 minutes). */
uint32_t systick_us(void);
uint32_t systick_hz(void);

#endif
