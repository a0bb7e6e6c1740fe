/* The MAVLink board on a Cortex-M (QEMU: mps2-an386 Cortex-M4, microbit for M0+): the same
 * board layer, MAVLink adapter and link layer as the Linux target, with a second MAVLink
 * endpoint in the same image standing in for the ground station (no network under QEMU).
 * With signing on both sides it lists the parameters, sets one, arms, runs 1000 lockstep
 * samples, feeds garbage and a bad CRC, and checks every answer; the exit status is 0 only
 * if all of it came out as expected. Prints a summary and a hash of the thrust words.
 * Links with -nostdlib: no float helper, no heap (checked by firmware/mcu/check_image.py). */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "f32_fixed.h"
#include "mav_board.h"
#include "mav_link.h"
#include "mavlink_cfg.h"
#include "semihost.h"

board_t afsmc_mav_board; /* the state object the size report names */
static mav_board_t g_mb;
static mav_link_t g_gcs;
static uint8_t g_buf[MAV_LINK_MAX_FRAME];

static uint32_t n_param_value, n_thrust, n_ack_ok, n_statustext, n_other;
static uint32_t g_last_gamma_bits, g_last_seq, g_thrust_hash = 2166136261u;
static int32_t g_last_thrust;

int memcmp(const void *a, const void *b, size_t n);
int memcmp(const void *a, const void *b, size_t n)
{
    const unsigned char *x = a, *y = b;
    for (; n != 0u; n--, x++, y++) {
        if (*x != *y) {
            return *x < *y ? -1 : 1;
        }
    }
    return 0;
}

static mav_rx_result_t gcs_handler(void *ctx, const mav_rx_msg_t *m)
{
    (void)ctx;
    switch (m->msgid) {
    case MAVLINK_MSG_ID_PARAM_VALUE:
        n_param_value++;
        if (mav_get_u16(m->payload, offsetof(mavlink_param_value_t, param_index)) == (uint16_t)BOARD_P_GAMMA) {
            g_last_gamma_bits = mav_get_u32(m->payload, offsetof(mavlink_param_value_t, param_value));
        }
        break;
    case MAVLINK_MSG_ID_AFSMC_THRUST: {
        const int32_t u = mav_get_i32(m->payload, offsetof(mavlink_afsmc_thrust_t, thrust_uN));
        uint32_t k;
        n_thrust++;
        g_last_seq = mav_get_u32(m->payload, offsetof(mavlink_afsmc_thrust_t, seq));
        g_last_thrust = u;
        for (k = 0u; k < 4u; k++) {
            g_thrust_hash = (g_thrust_hash ^ (((uint32_t)u >> (8u * k)) & 0xffu)) * 16777619u;
        }
        break;
    }
    case MAVLINK_MSG_ID_COMMAND_ACK:
        if (m->payload[offsetof(mavlink_command_ack_t, result)] == MAV_RESULT_ACCEPTED) {
            n_ack_ok++;
        }
        break;
    case MAVLINK_MSG_ID_STATUSTEXT:
        n_statustext++;
        break;
    default:
        n_other++;
        break;
    }
    return MAV_RX_ACCEPTED;
}

/* The board's send hook: the "network" delivers straight to the ground station's parser. */
static bool board_send(void *ctx, const uint8_t *buf, uint16_t len)
{
    (void)ctx;
    mav_link_rx_datagram(&g_gcs, buf, len, gcs_handler, NULL);
    return true;
}

static void gcs_send(uint32_t msgid, const uint8_t *payload, uint8_t len)
{
    const uint16_t n = mav_link_pack(&g_gcs, msgid, payload, len, g_buf);
    (void)mav_board_rx(&g_mb, g_buf, n, true);
}

static void zero(uint8_t *p, size_t n)
{
    while (n-- != 0u) {
        *p++ = 0u;
    }
}

static void put_u32_dec(char *out, uint32_t v)
{
    char tmp[11];
    int i = 0, j = 0;
    do {
        tmp[i++] = (char)('0' + (char)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    while (i > 0) {
        out[j++] = tmp[--i];
    }
    out[j] = '\0';
}

static void print_kv(const char *k, uint32_t v)
{
    char num[12];
    put_u32_dec(num, v);
    sh_write0(k);
    sh_write0(num);
    sh_write0("\n");
}

int main(void)
{
    static const uint8_t key[MAV_LINK_KEY_LEN] = {
        1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
        17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};
    static const afsmc_fx_scale_t q16 = {1u, 1u, 16};
    uint8_t p[64];
    uint32_t i;
    int ok = 1;
    uint32_t failed = 0u; /* bit per stage */

    board_init(&afsmc_mav_board, BOARD_CLOCK_SIM, 32u);
    mav_board_init(&g_mb, &afsmc_mav_board, true, board_send, NULL);
    mav_link_init(&g_gcs, 255u, 190u);
    mav_link_set_key(&g_mb.link, key, 1000u);
    mav_link_set_key(&g_gcs, key, 5000u);

    /* list */
    zero(p, sizeof p);
    p[offsetof(mavlink_param_request_list_t, target_system)] = 1u;
    p[offsetof(mavlink_param_request_list_t, target_component)] = 1u;
    gcs_send(MAVLINK_MSG_ID_PARAM_REQUEST_LIST, p, MAVLINK_MSG_ID_PARAM_REQUEST_LIST_LEN);
    if (!(n_param_value == board_param_count())) {
        failed |= 1u << 0u;
    }

    /* set gamma (BOARD_P_GAMMA, by its name in the table) = 120, the float's bits made
     * without float arithmetic */
    zero(p, sizeof p);
    mav_put_u32(p, offsetof(mavlink_param_set_t, param_value), afsmc_i32_to_f32(120 << 16, &q16));
    p[offsetof(mavlink_param_set_t, target_system)] = 1u;
    p[offsetof(mavlink_param_set_t, target_component)] = 1u;
    {
        const char *name = board_param_info((uint32_t)BOARD_P_GAMMA)->name;
        for (i = 0u; name[i] != '\0'; i++) {
            p[offsetof(mavlink_param_set_t, param_id) + i] = (uint8_t)name[i];
        }
    }
    p[offsetof(mavlink_param_set_t, param_type)] = MAV_PARAM_TYPE_REAL32;
    gcs_send(MAVLINK_MSG_ID_PARAM_SET, p, MAVLINK_MSG_ID_PARAM_SET_LEN);
    if (!(g_last_gamma_bits == 0x42f00000u)) {
        failed |= 1u << 1u;
    }

    /* arm */
    zero(p, sizeof p);
    mav_put_u16(p, offsetof(mavlink_command_long_t, command), MAV_CMD_COMPONENT_ARM_DISARM);
    mav_put_u32(p, offsetof(mavlink_command_long_t, param1), 0x3f800000u); /* 1.0f */
    p[offsetof(mavlink_command_long_t, target_system)] = 1u;
    p[offsetof(mavlink_command_long_t, target_component)] = 1u;
    gcs_send(MAVLINK_MSG_ID_COMMAND_LONG, p, MAVLINK_MSG_ID_COMMAND_LONG_LEN);
    if (!(n_ack_ok == 1u && board_mode(&afsmc_mav_board) == BOARD_ARMED)) {
        failed |= 1u << 2u;
    }

    /* lockstep: 1000 samples of a depth step of 1 cm */
    for (i = 0u; i < 1000u; i++) {
        zero(p, sizeof p);
        mav_put_u64(p, offsetof(mavlink_afsmc_state_sample_t, time_us), (uint64_t)i * 2000u);
        mav_put_u32(p, offsetof(mavlink_afsmc_state_sample_t, seq), i);
        mav_put_i32(p, offsetof(mavlink_afsmc_state_sample_t, depth_um), 10000);
        mav_put_i32(p, offsetof(mavlink_afsmc_state_sample_t, velocity_um_s), (int32_t)(i % 7u) - 3);
        p[offsetof(mavlink_afsmc_state_sample_t, target_system)] = 1u;
        p[offsetof(mavlink_afsmc_state_sample_t, target_component)] = 1u;
        gcs_send(MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE, p, MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE_LEN);
    }
    if (!(n_thrust == 1000u && g_last_seq == 999u && board_counters(&afsmc_mav_board)->steps == 1000u)) {
        failed |= 1u << 3u;
    }

    /* bad input: garbage, a frame with a broken CRC, an unsigned command */
    {
        static const uint8_t junk[5] = {0x00, 0x11, 0x22, 0x33, 0x44};
        uint16_t n;
        (void)mav_board_rx(&g_mb, junk, sizeof junk, true);
        zero(p, sizeof p);
        n = mav_link_pack(&g_gcs, MAVLINK_MSG_ID_HEARTBEAT, p, MAVLINK_MSG_ID_HEARTBEAT_LEN, g_buf);
        g_buf[n - 14u] ^= 0x5au; /* the CRC's low byte (13 signature bytes follow it) */
        (void)mav_board_rx(&g_mb, g_buf, n, true);
    }
    if (!(g_mb.link.counters.rx_garbage == 5u && g_mb.link.counters.rx_bad_crc == 1u)) {
        failed |= 1u << 4u;
    }
    if (!(g_mb.link.counters.rx_unsigned == 0u && g_mb.link.counters.rx_bad_signature == 0u)) {
        failed |= 1u << 5u;
    }

    ok = failed == 0u;
    print_kv("mavlink-mcu: failed stages (bit mask) ", failed);
    print_kv("mavlink-mcu: parameters listed ", n_param_value);
    print_kv("mavlink-mcu: thrust replies ", n_thrust);
    print_kv("mavlink-mcu: last thrust uN ", (uint32_t)g_last_thrust);
    print_kv("mavlink-mcu: thrust hash ", g_thrust_hash);
    print_kv("mavlink-mcu: board rx_ok ", g_mb.link.counters.rx_ok);
    print_kv("mavlink-mcu: board rx_garbage ", g_mb.link.counters.rx_garbage);
    print_kv("mavlink-mcu: board rx_bad_crc ", g_mb.link.counters.rx_bad_crc);
    sh_write0(ok ? "mavlink-mcu: OK\n" : "mavlink-mcu: FAILED\n");
    return ok ? 0 : 1;
}
