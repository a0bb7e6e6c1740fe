/* See systick.h. */
#include "systick.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 1u
#define SYST_CSR_TICKINT 2u
#define SYST_CSR_CLKSOURCE_CORE 4u

static volatile uint32_t g_ms;
static uint32_t g_ticks_per_ms;
static uint32_t g_hz;

void SysTick_Handler(void);

void SysTick_Handler(void)
{
    g_ms = g_ms + 1u; /* modulo 2^32 by design */
}

void systick_init(uint32_t core_hz)
{
    g_hz = core_hz;
    g_ticks_per_ms = core_hz / 1000u; /* 25 MHz: 25000, 16 MHz: 16000 (<= 2^24) */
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

uint32_t systick_ticks(void)
{
    uint32_t ms, val;
    do { /* a reload between the two reads of g_ms is taken at once and shows as a change */
        ms = g_ms;
        val = SYST_CVR;
    } while (ms != g_ms);
    return ms * g_ticks_per_ms + (g_ticks_per_ms - 1u - val); /* modulo 2^32 by design */
}
