/* mav_inproc.c - the MAVLink adapter (firmware/mavlink/) on a board (firmware/board/) in one
 * struct with no socket and no clock, for host tests through ctypes
 * (build/host/libafsmc_mav_inproc.so, tests/test_mavlink_inproc.py): datagrams in, the
 * datagrams the board sent collected in order. Not part of any firmware image. */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "mav_board.h"
#include "mav_link.h"

#define INPROC_MAX_OUT 128u /* the parameter list (65 since issue 11) in one call */

typedef struct {
    board_t board;
    mav_board_t mb;
    uint32_t n_out;          /* datagrams held (the oldest are kept when full) */
    uint32_t n_lost;
    uint32_t fail_tx;        /* sends still to refuse, as a HAL with a full socket buffer */
    uint16_t out_len[INPROC_MAX_OUT];
    uint8_t out[INPROC_MAX_OUT][MAV_LINK_MAX_FRAME];
} mav_inproc_t;

static bool collect(void *ctx, const uint8_t *buf, uint16_t len)
{
    mav_inproc_t *p = ctx;
    uint16_t i;
    if (p->fail_tx != 0u) {
        p->fail_tx--;
        return false;
    }
    if (p->n_out >= INPROC_MAX_OUT) {
        p->n_lost++;
        return true;
    }
    for (i = 0u; i < len; i++) {
        p->out[p->n_out][i] = buf[i];
    }
    p->out_len[p->n_out] = len;
    p->n_out++;
    return true;
}

uint32_t mav_inproc_sizeof(void) { return (uint32_t)sizeof(mav_inproc_t); }

void mav_inproc_init(mav_inproc_t *p, int lockstep)
{
    board_init(&p->board, lockstep ? BOARD_CLOCK_SIM : BOARD_CLOCK_LOCAL, 32u);
    mav_board_init(&p->mb, &p->board, lockstep != 0, collect, p);
    p->n_out = 0u;
    p->n_lost = 0u;
    p->fail_tx = 0u;
}

/* The next n sends of the board fail (the HAL's send returns false). */
void mav_inproc_fail_tx(mav_inproc_t *p, uint32_t n) { p->fail_tx = n; }

void mav_inproc_set_key(mav_inproc_t *p, const uint8_t *key, uint64_t timestamp_10us)
{
    mav_link_set_key(&p->mb.link, key, timestamp_10us);
}

void mav_inproc_update_clock(mav_inproc_t *p, uint64_t timestamp_10us)
{
    mav_link_update_clock(&p->mb.link, timestamp_10us);
}

/* The one sender of the harness is the board's peer. Returns how many messages of the
 * datagram the board accepted (its rx_ok counter's advance; the counter saturates, so a test
 * that runs it to UINT32_MAX sees 0). */
uint32_t mav_inproc_rx(mav_inproc_t *p, const uint8_t *buf, uint32_t len)
{
    uint32_t before = board_counters(&p->board)->rx_ok;
    (void)mav_board_rx(&p->mb, buf, (size_t)len, true);
    return board_counters(&p->board)->rx_ok - before;
}

/* As mav_inproc_rx, from a sender that is (from_peer) or is not the board's peer; returns
 * mav_board_rx's answer: 1 when the HAL must make the sender its peer. */
int mav_inproc_rx_from(mav_inproc_t *p, const uint8_t *buf, uint32_t len, int from_peer)
{
    return mav_board_rx(&p->mb, buf, (size_t)len, from_peer != 0) ? 1 : 0;
}

void mav_inproc_poll(mav_inproc_t *p, uint32_t now_ms) { mav_board_poll(&p->mb, now_ms); }

/* The link's counters, in the order of mav_counters_t (11 words). */
void mav_inproc_link_counters(const mav_inproc_t *p, uint32_t out[11])
{
    const mav_counters_t *c = &p->mb.link.counters;
    out[0] = c->rx_ok;
    out[1] = c->rx_bad_crc;
    out[2] = c->rx_garbage;
    out[3] = c->rx_unknown_id;
    out[4] = c->rx_other_target;
    out[5] = c->rx_unsigned;
    out[6] = c->rx_bad_signature;
    out[7] = c->rx_replay;
    out[8] = c->rx_bad_value;
    out[9] = c->rx_datagrams;
    out[10] = c->tx_datagrams;
}

/* The board's drop counters (BOARD_DROP_COUNT words), steps and mode. */
void mav_inproc_board_counters(const mav_inproc_t *p, uint32_t out[BOARD_DROP_COUNT + 2])
{
    unsigned i;
    for (i = 0u; i < (unsigned)BOARD_DROP_COUNT; i++) {
        out[i] = board_counters(&p->board)->drop[i];
    }
    out[BOARD_DROP_COUNT] = board_counters(&p->board)->steps;
    out[BOARD_DROP_COUNT + 1] = (uint32_t)board_mode(&p->board);
}

/* Moves the oldest datagram the board sent to buf (>= MAV_LINK_MAX_FRAME bytes); returns its
 * length, 0 when there is none. */
uint32_t mav_inproc_take(mav_inproc_t *p, uint8_t *buf)
{
    uint32_t n, i, k;
    if (p->n_out == 0u) {
        return 0u;
    }
    n = p->out_len[0];
    for (i = 0u; i < n; i++) {
        buf[i] = p->out[0][i];
    }
    for (k = 1u; k < p->n_out; k++) {
        p->out_len[k - 1u] = p->out_len[k];
        for (i = 0u; i < p->out_len[k]; i++) {
            p->out[k - 1u][i] = p->out[k][i];
        }
    }
    p->n_out--;
    return n;
}

/* The raw word of parameter index now in the board's table (0 for an unknown index). */
int32_t mav_inproc_param_raw(const mav_inproc_t *p, uint32_t index)
{
    int32_t v = 0;
    (void)board_param_get(&p->board, index, &v);
    return v;
}
