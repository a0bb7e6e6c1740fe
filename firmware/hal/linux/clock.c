/* clock.c - the Linux target's monotonic clock (link.h). Its own file, so that a link uses
 * the clock without depending on main.c, which depends on the links. */
#include <stdint.h>
#include <time.h>

#include "link.h"

uint64_t hal_mono_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts); /* async-signal-safe (POSIX) */
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}
