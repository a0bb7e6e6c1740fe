/* See rx_ring.h. */
#include "rx_ring.h"

typedef char rx_ring_size_is_a_power_of_two[(RX_RING_BYTES & (RX_RING_BYTES - 1u)) == 0u ? 1 : -1];

static uint32_t sat_inc(uint32_t v)
{
    return v == 0xffffffffu ? v : v + 1u;
}

uint32_t rx_ring_used(const rx_ring_t *r)
{
    return r->head - r->tail; /* modulo 2^32: both are free-running */
}

void rx_ring_put(rx_ring_t *r, uint8_t c)
{
    const uint32_t head = r->head;
    r->bytes = sat_inc(r->bytes);
    if (head - r->tail >= RX_RING_BYTES) {
        r->drops = sat_inc(r->drops);
        return;
    }
    r->buf[head & (RX_RING_BYTES - 1u)] = c;
    r->head = head + 1u;
}

size_t rx_ring_take(rx_ring_t *r, uint8_t *out, size_t cap)
{
    uint32_t tail = r->tail;
    const uint32_t head = r->head;
    size_t n = 0u;
    while (tail != head && n < cap) {
        out[n++] = r->buf[tail & (RX_RING_BYTES - 1u)];
        tail++;
    }
    r->tail = tail;
    return n;
}
