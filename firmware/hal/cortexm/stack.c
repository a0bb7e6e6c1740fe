/* See stack.h. __stack_bottom .. __stack_top: the RAM above .bss (firmware/mcu/sections.ld). */
#include "stack.h"

#include <stddef.h>

extern uint32_t __stack_bottom[];
extern uint32_t __stack_top[];

/* Words left unpainted below the caller's stack pointer (the painting frame itself). */
#define STACK_PAINT_MARGIN_WORDS 16u

void stack_paint(void)
{
    uint32_t *p = __stack_bottom;
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    while (p + STACK_PAINT_MARGIN_WORDS < sp) {
        *p++ = STACK_PAINT_WORD;
    }
}

uint32_t stack_hwm_bytes(void)
{
    const uint32_t *p = __stack_bottom;
    while (p < __stack_top && *p == STACK_PAINT_WORD) {
        p++;
    }
    return (uint32_t)((uintptr_t)__stack_top - (uintptr_t)p);
}

uint32_t stack_size_bytes(void)
{
    return (uint32_t)((uintptr_t)__stack_top - (uintptr_t)__stack_bottom);
}
