/* The linker script's symbols and the system part of the vector table, shared by the
 * golden-vector images (firmware/mcu/startup.c) and the processor-in-the-loop images
 * (firmware/hal/cortexm/startup.c): one layout of the exception table for every image. */
#ifndef MCU_VECTORS_H
#define MCU_VECTORS_H

#include <stddef.h>
#include <stdint.h>

/* sections.ld */
extern uint32_t __data_load[];
extern uint32_t __data_start[];
extern uint32_t __data_end[];
extern uint32_t __bss_start[];
extern uint32_t __bss_end[];
extern uint32_t __stack_top[];

typedef void (*vector_fn)(void);

/* The initial stack pointer and the 15 system exceptions, in the order of the ARMv7-M
 * architecture manual (B1.5.2). ARMv6-M (the M0+) has the same table with MemManage,
 * BusFault, UsageFault and DebugMonitor reserved: it never takes them. Every exception but
 * reset and SysTick goes to `fault`. */
#define MCU_SYSTEM_VECTORS(reset, fault, systick)                                           \
    (vector_fn)(uintptr_t)__stack_top, (reset), (fault) /* NMI */, (fault) /* HardFault */, \
        (fault) /* MemManage */, (fault) /* BusFault */, (fault) /* UsageFault */, NULL,    \
        NULL, NULL, NULL, (fault) /* SVCall */, (fault) /* DebugMonitor */, NULL,           \
        (fault) /* PendSV */, (systick)

#endif
