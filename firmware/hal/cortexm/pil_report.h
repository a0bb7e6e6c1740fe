/* AFSMC_TARGET_STATUS (protocol/afsmc_board.xml): what the image measures on itself, packed
 * at the generated struct's offsets and sent through the MAVLink adapter's link. */
#ifndef AFSMC_HAL_CORTEXM_PIL_REPORT_H
#define AFSMC_HAL_CORTEXM_PIL_REPORT_H

#include <stdint.h>

#include "mav_board.h"
#include "step_time.h"

typedef struct {
    const tick_stats_t *step;
    const tick_stats_t *core;
    uint32_t tick_hz;
    uint32_t timer_overhead_ticks_x256;
    uint32_t timer_backsteps;
    uint32_t stack_hwm_bytes;
    uint32_t stack_size_bytes;
    uint32_t uart_rx_bytes;
    uint32_t uart_tx_bytes;
    uint32_t uart_rx_overruns;
    uint32_t uart_ring_drops;
    uint32_t resyncs;
    uint32_t uptime_ms;
    const char *target;
} pil_report_t;

void pil_report_send(mav_board_t *mb, const pil_report_t *r);

#endif
