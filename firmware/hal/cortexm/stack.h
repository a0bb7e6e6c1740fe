/* Stack paint: the reset handler fills the stack below its own frame with STACK_PAINT_WORD;
 * stack_hwm_bytes scans for the lowest word ever overwritten: the most stack ever used
 * since reset (interrupts included), to the word. */
#ifndef AFSMC_HAL_CORTEXM_STACK_H
#define AFSMC_HAL_CORTEXM_STACK_H

#include <stdint.h>

#define STACK_PAINT_WORD 0x5AC3A55Au

/* From the reset handler, before anything else uses the stack deeply. */
void stack_paint(void);
uint32_t stack_hwm_bytes(void);
uint32_t stack_size_bytes(void);

#endif
