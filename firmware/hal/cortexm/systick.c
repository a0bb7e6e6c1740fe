/* See systick.h. */
#include "systick.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 1u
#define SYST_CSR_TICKINT 2u
#define SYST_CSR_CLKSOURCE_CORE 4u
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)
#define ICSR_PENDSTSET (1u << 26u)

static volatile uint32_t g_ms;
static uint32_t g_ticks_per_ms;
static uint32_t g_hz;
static uint32_t g_ticks_per_us;

void SysTick_Handler(void);

void SysTick_Handler(void)
{
    g_ms = g_ms + 1u; /* modulo 2^32 by design */
}

void systick_init(uint32_t core_hz)
{
    g_hz = core_hz;
    g_ticks_per_ms = core_hz / 1000u; /* 25 MHz: 25000, 16 MHz: 16000 (<= 2^24) */
    g_ticks_per_us = core_hz / 1000000u; /* 25, 16: whole numbers on every machine used */
    SYST_CSR = 0u;
    SYST_RVR = g_ticks_per_ms - 1u;
    SYST_CVR = 0u;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE_CORE;
}

uint32_t systick_hz(void)
{
    return g_hz;
}

uint32_t systick_ms(void)
{
    return g_ms;
}

/* Milliseconds and the ticks elapsed in the current one (0 .. ticks_per_ms - 1), consistent
 * across a reload. The counter counts RVR, RVR - 1, ..., 1, 0, then RVR again; the interrupt
 * comes when it reaches 0 (the period's last tick), and its handler a few instructions later
 * (later still where QEMU takes interrupts only between translation blocks). So:
 * - 0 with the interrupt pending: the last tick of millisecond g_ms;
 * - 0 with the handler done: the last tick of millisecond g_ms - 1 (g_ms is already the next);
 * - a high value with the interrupt still pending: reloaded, millisecond g_ms + 1.
 * Without this a reading could go back (or jump ahead) by one millisecond. */
static void read_ms_elapsed(uint32_t *ms_out, uint32_t *elapsed_out)
{
    uint32_t ms, val, pending;
    do {
        ms = g_ms;
        val = SYST_CVR;
        pending = SCB_ICSR & ICSR_PENDSTSET;
    } while (ms != g_ms);
    if (val == 0u) {
        *ms_out = pending != 0u ? ms : ms - 1u; /* modulo 2^32 by design */
        *elapsed_out = g_ticks_per_ms - 1u;
        return;
    }
    if (pending != 0u && val > g_ticks_per_ms / 2u) {
        ms += 1u;
    }
    *ms_out = ms;
    *elapsed_out = g_ticks_per_ms - 1u - val;
}

/* Never behind the last reading. Under -icount the cases above are exact; without it (QEMU
 * paced by the host's clock) the counter can sit at 0 for as long as the host is late to run
 * QEMU's reload, which reads like case 2 but is case 1: the reading is then held at the last
 * one until the reload comes, rather than going back a millisecond. Thread mode only. */
static uint32_t g_last_ticks;
static uint32_t g_last_us;

uint32_t systick_ticks(void)
{
    uint32_t ms, e, t;
    read_ms_elapsed(&ms, &e);
    t = ms * g_ticks_per_ms + e; /* modulo 2^32 by design */
    if ((int32_t)(t - g_last_ticks) < 0) {
        t = g_last_ticks;
    }
    g_last_ticks = t;
    return t;
}

uint32_t systick_us(void)
{
    uint32_t ms, e, t;
    read_ms_elapsed(&ms, &e);
    t = ms * 1000u + e / g_ticks_per_us; /* modulo 2^32 by design */
    if ((int32_t)(t - g_last_us) < 0) {
        t = g_last_us;
    }
    g_last_us = t;
    return t;
}
