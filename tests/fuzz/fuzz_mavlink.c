/* fuzz_mavlink.c - libFuzzer target: the MAVLink byte parser and framing (mav_link.c) plus
 * the board's message handler (mav_board.c), unsigned and signed, on an ARMED, stepping
 * board. input[0] bit 0: signing on (both ends share a key). Then records, record[0] % 8:
 *   0 a raw datagram of arbitrary bytes ([len] [bytes])
 *   1 AFSMC_STATE_SAMPLE, 2 PARAM_SET, 3 COMMAND_LONG, 4 AFSMC_SIM_TIME, 5 another message
 *     (heartbeat, parameter reads, FTP, any id): payload bytes from the input, packed into a
 *     valid frame (CRC; signed with the key when signing is on, unless record[0] bit 7)
 *   6 the board's housekeeping (mav_board_poll), 7 a valid frame with one byte changed.
 * Invariants: the mode is one of three; every AFSMC_THRUST the board sends without
 * FORCED_ZERO comes from an ARMED board and is within the core's and the board's limits;
 * every datagram the board sends fits a MAVLink 2 frame. */
#include <string.h>

#include "board.h"
#include "fuzz_common.h"
#include "mav_board.h"
#include "mav_link.h"
#include "mavlink_cfg.h"

static board_t g_board;
static mav_board_t g_mb;
static mav_link_t g_host, g_plain;  /* the sender: signing (if on) and never signing */

static bool sink(void *ctx, const uint8_t *buf, uint16_t len)
{
    (void)ctx;
    FUZZ_CHECK(len >= 12u && len <= MAV_LINK_MAX_FRAME);
    FUZZ_CHECK(buf[0] == 0xFDu && (size_t)buf[1] + 12u <= len);
    if ((uint32_t)buf[7] + ((uint32_t)buf[8] << 8u) + ((uint32_t)buf[9] << 16u) ==
        MAVLINK_MSG_ID_AFSMC_THRUST) {
        mavlink_afsmc_thrust_t t;
        int32_t lim = 0, lo = 0, hi = 0;
        memset(&t, 0, sizeof(t));
        memcpy(&t, &buf[10], buf[1] < sizeof(t) ? buf[1] : sizeof(t));
        FUZZ_CHECK(t.mode <= 2u);
        if ((t.flags & AFSMC_THRUST_FLAG_FORCED_ZERO) != 0u) {
            FUZZ_CHECK(t.thrust_uN == 0);
        } else {
            /* a thrust the ESC would apply only from an ARMED board */
            FUZZ_CHECK(board_mode(&g_board) == BOARD_ARMED);
            (void)board_param_get(&g_board, BOARD_P_THR_LIM, &lim);
            (void)board_param_get(&g_board, BOARD_P_THR_MIN, &lo);
            (void)board_param_get(&g_board, BOARD_P_THR_MAX, &hi);
            FUZZ_CHECK(t.thrust_uN <= lim && t.thrust_uN >= -lim);
            FUZZ_CHECK(t.thrust_uN <= hi && t.thrust_uN >= lo);
        }
    }
    return true;
}

static void send(mav_link_t *from, uint32_t msgid, const void *payload, uint8_t len)
{
    uint8_t out[MAV_LINK_MAX_FRAME];
    uint16_t n = mav_link_pack(from, msgid, (const uint8_t *)payload, len, out);
    if (n != 0u) {
        (void)mav_board_rx(&g_mb, out, n, true);
    }
}

static const uint8_t k_key[MAV_LINK_KEY_LEN] = {
    1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
    17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

static void start(bool signing)
{
    mavlink_command_long_t arm;
    mavlink_afsmc_state_sample_t s;
    board_init(&g_board, BOARD_CLOCK_SIM, 32u);
    mav_board_init(&g_mb, &g_board, true, sink, NULL);
    mav_link_init(&g_host, 255u, 190u);
    mav_link_init(&g_plain, 255u, 190u);
    if (signing) {
        mav_link_set_key(&g_mb.link, k_key, 1000u);
        mav_link_set_key(&g_host, k_key, 2000u);
    }
    memset(&arm, 0, sizeof(arm));
    arm.command = 400u; /* MAV_CMD_COMPONENT_ARM_DISARM */
    arm.param1 = 1.0f;
    arm.target_system = 1u;
    arm.target_component = 1u;
    send(&g_host, MAVLINK_MSG_ID_COMMAND_LONG, &arm, (uint8_t)sizeof(arm));
    FUZZ_CHECK(board_mode(&g_board) == BOARD_ARMED);
    memset(&s, 0, sizeof(s));
    s.time_us = 2000u;
    s.seq = 1u;
    s.depth_um = 200000;
    s.z_d_um = 200000;
    s.target_system = 1u;
    s.target_component = 1u;
    send(&g_host, MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE, &s, (uint8_t)sizeof(s));
    FUZZ_CHECK(board_counters(&g_board)->steps == 1u);
}

static const uint32_t k_other[8] = {MAVLINK_MSG_ID_HEARTBEAT, MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                                    MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
                                    MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,
                                    MAVLINK_MSG_ID_AFSMC_THRUST, MAVLINK_MSG_ID_AFSMC_LINK_STATUS,
                                    MAVLINK_MSG_ID_PARAM_VALUE, MAVLINK_MSG_ID_SYS_STATUS};

static uint8_t fill(fuzz_in_t *in, uint8_t *buf, uint8_t max)
{
    uint8_t n = (uint8_t)(fuzz_u8(in) % ((unsigned)max + 1u));
    uint8_t i;
    memset(buf, 0, max);
    for (i = 0u; i < n; i++) {
        buf[i] = fuzz_u8(in);
    }
    return max;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = {data, size, 0u};
    bool signing = (fuzz_u8(&in) & 1u) != 0u;
    uint32_t now_ms = 0u, seq = 1u;
    start(signing);
    while (fuzz_more(&in)) {
        uint8_t rec = fuzz_u8(&in);
        mav_link_t *from = (rec & 0x80u) != 0u ? &g_plain : &g_host;
        uint8_t buf[MAV_LINK_MAX_FRAME];
        switch (rec % 8u) {
        case 0: {
            uint16_t n = fuzz_u8(&in), i;
            n = (uint16_t)(n + ((rec & 0x40u) != 0u ? 24u : 0u));
            for (i = 0u; i < n && i < sizeof(buf); i++) {
                buf[i] = fuzz_u8(&in);
            }
            (void)mav_board_rx(&g_mb, buf, i, (rec & 0x20u) == 0u);
            break;
        }
        case 1: {
            mavlink_afsmc_state_sample_t s;
            (void)fill(&in, (uint8_t *)&s, (uint8_t)sizeof(s));
            if ((rec & 0x40u) != 0u) { /* mostly well-formed: next seq, for us */
                s.seq = ++seq;
                s.target_system = 1u;
                s.target_component = 1u;
                s.time_us = (uint64_t)seq * 2000u;
            }
            send(from, MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE, &s, (uint8_t)sizeof(s));
            break;
        }
        case 2: {
            mavlink_param_set_t p;
            (void)fill(&in, (uint8_t *)&p, (uint8_t)sizeof(p));
            send(from, MAVLINK_MSG_ID_PARAM_SET, &p, (uint8_t)sizeof(p));
            break;
        }
        case 3: {
            mavlink_command_long_t c;
            static const uint16_t cmds[4] = {400u, 512u, 520u, 54100u};
            (void)fill(&in, (uint8_t *)&c, (uint8_t)sizeof(c));
            if ((rec & 0x40u) != 0u) {
                c.command = cmds[(rec >> 3) & 3u];
                c.target_system = 1u;
                c.target_component = 1u;
            }
            send(from, MAVLINK_MSG_ID_COMMAND_LONG, &c, (uint8_t)sizeof(c));
            break;
        }
        case 4: {
            mavlink_afsmc_sim_time_t t;
            (void)fill(&in, (uint8_t *)&t, (uint8_t)sizeof(t));
            if ((rec & 0x40u) != 0u) {
                t.target_system = 1u;
                t.target_component = 1u;
            }
            send(from, MAVLINK_MSG_ID_AFSMC_SIM_TIME, &t, (uint8_t)sizeof(t));
            break;
        }
        case 5: {
            uint32_t id = k_other[(rec >> 3) & 7u];
            uint8_t len = (uint8_t)(fuzz_u8(&in) % 100u);
            if ((rec & 0x40u) != 0u) {
                id = fuzz_u32(&in) & 0xFFFFFFu;
            }
            (void)fill(&in, buf, len);
            send(from, id, buf, len);
            break;
        }
        case 6:
            now_ms += (uint32_t)fuzz_u8(&in) * 10u;
            mav_board_poll(&g_mb, now_ms);
            break;
        default: {
            mavlink_param_request_read_t r;
            uint16_t n, at;
            (void)fill(&in, (uint8_t *)&r, (uint8_t)sizeof(r));
            n = mav_link_pack(from, MAVLINK_MSG_ID_PARAM_REQUEST_READ, (const uint8_t *)&r,
                              (uint8_t)sizeof(r), buf);
            at = (uint16_t)(fuzz_u8(&in) % (n ? n : 1u));
            buf[at] ^= (uint8_t)(fuzz_u8(&in) | 1u);
            (void)mav_board_rx(&g_mb, buf, n, true);
            break;
        }
        }
        FUZZ_CHECK((unsigned)board_mode(&g_board) <= 2u);
    }
    return 0;
}
