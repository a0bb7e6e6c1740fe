/* Reset handler and vector table for the QEMU Cortex-M machines (mps2-an385, mps2-an386,
 * microbit). Copies .data from flash, zeroes .bss, calls main(), and hands main's return
 * value to the debugger as the exit status. The FPU of the M4 stays off: the images are
 * built with -mfloat-abi=soft and contain no FPU instruction (checked by the build). Any
 * fault ends the run with exit status 3 so a test never hangs on a crash. */
#include <stddef.h>
#include <stdint.h>

#include "semihost.h"
#include "vectors.h"

int main(void);
void Reset_Handler(void);
void Fault_Handler(void);

#define MCU_EXIT_FAULT 3

void Reset_Handler(void)
{
    uint32_t *src = __data_load;
    uint32_t *dst = __data_start;
    while (dst < __data_end) {
        *dst++ = *src++;
    }
    for (dst = __bss_start; dst < __bss_end; dst++) {
        *dst = 0u;
    }
    sh_exit(main());
}

void Fault_Handler(void)
{
    sh_write0("mcu: fault\n");
    sh_exit(MCU_EXIT_FAULT);
}

/* No device interrupts are used. */
__attribute__((section(".vectors"), used)) static const vector_fn vectors[16] = {
    MCU_SYSTEM_VECTORS(Reset_Handler, Fault_Handler, Fault_Handler),
};

/* gcc may turn struct copies and loops into calls to these even with -ffreestanding. */
void *memcpy(void *dst, const void *src, size_t n);
void *memset(void *dst, int c, size_t n);

void *memcpy(void *dst, const void *src, size_t n)
{
    unsigned char *d = dst;
    const unsigned char *s = src;
    while (n-- != 0u) {
        *d++ = *s++;
    }
    return dst;
}

void *memset(void *dst, int c, size_t n)
{
    unsigned char *d = dst;
    while (n-- != 0u) {
        *d++ = (unsigned char)c;
    }
    return dst;
}
