/* Reset, vector table and fault handler of the processor-in-the-loop images (every QEMU
 * Cortex-M machine of the project). Copies .data, zeroes .bss, paints the stack (stack.h),
 * runs main. The system exceptions and 32 device interrupts: IRQn_Handler is weak; a target's
 * UART driver defines the ones it uses (mps2: IRQ0_Handler, IRQ12_Handler; microbit:
 * IRQ2_Handler). Any fault, and any interrupt nobody handles, is reported on the semihosting
 * console (the exception, the stacked PC, LR and xPSR) and ends the run with exit status 3:
 * QEMU exits, the host sees the link close and shows the report. */
#include <stddef.h>
#include <stdint.h>

#include "semihost.h"
#include "stack.h"
#include "vectors.h"

#define PIL_EXIT_FAULT 3

int main(void);
void Reset_Handler(void);
void Fault_Handler(void);
void fault_report(const uint32_t *frame, uint32_t exc_return);
void SysTick_Handler(void);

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
    stack_paint();
    sh_exit(main());
}

static void put_hex(char *out, uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    unsigned i;
    out[0] = '0';
    out[1] = 'x';
    for (i = 0u; i < 8u; i++) {
        out[2u + i] = digits[(v >> (28u - 4u * i)) & 0xfu];
    }
}

/* Called from Fault_Handler with the exception frame (MSP: the images use no process stack). */
void fault_report(const uint32_t *frame, uint32_t exc_return)
{
    char line[] = "pil: fault: exception 0x00000000 pc 0x00000000 lr 0x00000000 xpsr 0x00000000\n";
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    (void)exc_return;
    put_hex(&line[22], ipsr & 0x1ffu);
    put_hex(&line[36], frame[6]);
    put_hex(&line[50], frame[5]);
    put_hex(&line[66], frame[7]);
    sh_write0(line);
    sh_exit(PIL_EXIT_FAULT);
}

__attribute__((naked)) void Fault_Handler(void)
{
    __asm__ volatile("mrs r0, msp\n"
                     "mov r1, lr\n"
                     "ldr r2, =fault_report\n"
                     "bx r2\n");
}

#define WEAK_IRQ(n) void IRQ##n##_Handler(void) __attribute__((weak, alias("Fault_Handler")))
WEAK_IRQ(0); WEAK_IRQ(1); WEAK_IRQ(2); WEAK_IRQ(3); WEAK_IRQ(4); WEAK_IRQ(5); WEAK_IRQ(6);
WEAK_IRQ(7); WEAK_IRQ(8); WEAK_IRQ(9); WEAK_IRQ(10); WEAK_IRQ(11); WEAK_IRQ(12); WEAK_IRQ(13);
WEAK_IRQ(14); WEAK_IRQ(15); WEAK_IRQ(16); WEAK_IRQ(17); WEAK_IRQ(18); WEAK_IRQ(19);
WEAK_IRQ(20); WEAK_IRQ(21); WEAK_IRQ(22); WEAK_IRQ(23); WEAK_IRQ(24); WEAK_IRQ(25);
WEAK_IRQ(26); WEAK_IRQ(27); WEAK_IRQ(28); WEAK_IRQ(29); WEAK_IRQ(30); WEAK_IRQ(31);

__attribute__((section(".vectors"), used)) static const vector_fn vectors[16u + 32u] = {
    MCU_SYSTEM_VECTORS(Reset_Handler, Fault_Handler, SysTick_Handler),
    IRQ0_Handler, IRQ1_Handler, IRQ2_Handler, IRQ3_Handler, IRQ4_Handler, IRQ5_Handler,
    IRQ6_Handler, IRQ7_Handler, IRQ8_Handler, IRQ9_Handler, IRQ10_Handler, IRQ11_Handler,
    IRQ12_Handler, IRQ13_Handler, IRQ14_Handler, IRQ15_Handler, IRQ16_Handler, IRQ17_Handler,
    IRQ18_Handler, IRQ19_Handler, IRQ20_Handler, IRQ21_Handler, IRQ22_Handler, IRQ23_Handler,
    IRQ24_Handler, IRQ25_Handler, IRQ26_Handler, IRQ27_Handler, IRQ28_Handler, IRQ29_Handler,
    IRQ30_Handler, IRQ31_Handler,
};

/* gcc may turn struct copies and loops into calls to these even with -ffreestanding; the
 * generated MAVLink signature check calls memcmp. */
void *memcpy(void *dst, const void *src, size_t n);
void *memset(void *dst, int c, size_t n);
int memcmp(const void *a, const void *b, size_t n);

int memcmp(const void *a, const void *b, size_t n)
{
    const unsigned char *x = a;
    const unsigned char *y = b;
    for (; n != 0u; n--, x++, y++) {
        if (*x != *y) {
            return *x < *y ? -1 : 1;
        }
    }
    return 0;
}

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
