/* See pil_report.h. */
#include "pil_report.h"

#include <stddef.h>

#include "mavlink_cfg.h"

#define OFF(field) offsetof(mavlink_afsmc_target_status_t, field)

void pil_report_send(mav_board_t *mb, const pil_report_t *r)
{
    uint8_t p[MAVLINK_MSG_ID_AFSMC_TARGET_STATUS_LEN];
    uint16_t n;
    size_t i;
    for (i = 0u; i < sizeof p; i++) {
        p[i] = 0u;
    }
    mav_put_u64(p, OFF(step_ticks_sum), r->step->sum_ticks);
    mav_put_u64(p, OFF(core_ticks_sum), r->core->sum_ticks);
    mav_put_u32(p, OFF(tick_hz), r->tick_hz);
    mav_put_u32(p, OFF(steps_timed), r->step->count);
    mav_put_u32(p, OFF(step_ticks_max), r->step->max_ticks);
    mav_put_u32(p, OFF(step_ticks_min), r->step->count == 0u ? 0u : r->step->min_ticks);
    mav_put_u32(p, OFF(core_calls), r->core->count);
    mav_put_u32(p, OFF(core_ticks_max), r->core->max_ticks);
    mav_put_u32(p, OFF(hist_base_ticks), r->step->base_ticks);
    mav_put_u32(p, OFF(hist_bin_ticks), r->step->bin_ticks);
    mav_put_u32(p, OFF(timer_overhead_ticks_x256), r->timer_overhead_ticks_x256);
    mav_put_u32(p, OFF(timer_backsteps), r->timer_backsteps);
    for (i = 0u; i < TICK_HIST_BINS; i++) {
        mav_put_u16(p, OFF(step_hist) + 2u * i, r->step->hist[i]);
    }
    mav_put_u32(p, OFF(stack_hwm_bytes), r->stack_hwm_bytes);
    mav_put_u32(p, OFF(stack_size_bytes), r->stack_size_bytes);
    mav_put_u32(p, OFF(uart_rx_bytes), r->uart_rx_bytes);
    mav_put_u32(p, OFF(uart_tx_bytes), r->uart_tx_bytes);
    mav_put_u32(p, OFF(uart_rx_overruns), r->uart_rx_overruns);
    mav_put_u32(p, OFF(uart_ring_drops), r->uart_ring_drops);
    mav_put_u32(p, OFF(resyncs), r->resyncs);
    mav_put_u32(p, OFF(uptime_ms), r->uptime_ms);
    for (i = 0u; i < 16u && r->target[i] != '\0'; i++) {
        p[OFF(target) + i] = (uint8_t)r->target[i];
    }
    n = mav_link_pack(&mb->link, MAVLINK_MSG_ID_AFSMC_TARGET_STATUS, p, (uint8_t)sizeof p, mb->tx);
    if (n != 0u) {
        (void)mb->send(mb->send_ctx, mb->tx, n);
    }
}
