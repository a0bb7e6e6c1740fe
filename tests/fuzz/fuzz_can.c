/* fuzz_can.c - libFuzzer target: the board's CAN frame handler (board_can_rx) on an ARMED,
 * stepping board, fed arbitrary frame sequences. Each record of the input is one frame:
 *   [selector] [len] [8 data bytes]  (10 bytes)
 * selector: bits 0..3 pick one of the board's IDs (or, 12..15, a raw ID from the next byte
 * pair), bit 4 extended, bit 5 remote, bit 6 error frame. Invariants after every frame: the
 * mode is one of three; every THRUST frame the board sends carries a thrust within the
 * core's limit and the board's limits, zero when forced; every frame has len <= 8. */
#include <string.h>

#include "board_can.h"
#include "fuzz_common.h"

static board_t g_board;
static board_can_t g_can;
static int32_t g_lim_uN, g_min_uN, g_max_uN;

static bool sink(void *ctx, const board_can_frame_t *f)
{
    (void)ctx;
    FUZZ_CHECK(f->len <= 8u);
    if (f->id == TB_ID_THRUST) {
        tb_thrust_t t;
        FUZZ_CHECK(tb_unpack_thrust(f->data, f->len, &t) == TB_UNPACK_OK);
        FUZZ_CHECK(t.mode <= 2u);
        /* a thrust the ESC would apply only from an ARMED board */
        FUZZ_CHECK(t.forced_zero || board_mode(&g_board) == BOARD_ARMED);
        if (t.forced_zero) {
            FUZZ_CHECK(t.thrust_uN == 0);
        } else {
            FUZZ_CHECK(t.mode == (uint8_t)BOARD_ARMED);
            FUZZ_CHECK(t.thrust_uN <= g_lim_uN && t.thrust_uN >= -g_lim_uN);
            FUZZ_CHECK(t.thrust_uN <= g_max_uN && t.thrust_uN >= g_min_uN);
        }
    }
    return true;
}

static void frame(uint32_t id, const uint8_t *d, uint8_t len)
{
    board_can_frame_t f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = len;
    memcpy(f.data, d, len);
    board_can_rx(&g_can, &f);
}

/* ARM with the default (paper) parameters, then one valid step: an armed, stepping board. */
static void start(void)
{
    uint8_t d[8];
    tb_setpoint_pos_t pos = {200000, 0, 0u};
    tb_setpoint_acc_t acc = {0, 0u, 0u};
    tb_state_t st = {200000, 0, 0u};
    board_init(&g_board, BOARD_CLOCK_SIM, 8u);
    board_can_init(&g_can, &g_board, true, sink, NULL);
    /* this input's limits, not the last input's (a harness bug the first long run found) */
    (void)board_param_get(&g_board, BOARD_P_THR_LIM, &g_lim_uN);
    (void)board_param_get(&g_board, BOARD_P_THR_MIN, &g_min_uN);
    (void)board_param_get(&g_board, BOARD_P_THR_MAX, &g_max_uN);
    d[0] = (uint8_t)TB_CMD_ARM;
    frame(TB_ID_BOARD_CMD, d, 1u);
    FUZZ_CHECK(board_mode(&g_board) == BOARD_ARMED);
    frame(TB_ID_SETPOINT_POS, d, tb_pack_setpoint_pos(&pos, d));
    frame(TB_ID_SETPOINT_ACC, d, tb_pack_setpoint_acc(&acc, d));
    frame(TB_ID_STATE, d, tb_pack_state(&st, d));
    FUZZ_CHECK(board_counters(&g_board)->steps == 1u);
}

static const uint32_t k_ids[12] = {TB_ID_STATE,       TB_ID_SETPOINT_POS, TB_ID_SETPOINT_ACC,
                                   TB_ID_STATE,       TB_ID_SIM_TIME,     TB_ID_BOARD_CMD,
                                   TB_ID_PARAM_WRITE, TB_ID_PARAM_READ,   TB_ID_SETPOINT_POS,
                                   TB_ID_SETPOINT_ACC, TB_ID_THRUST,      TB_ID_STATUS};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = {data, size, 0u};
    start();
    while (fuzz_more(&in)) {
        board_can_frame_t f;
        uint8_t sel = fuzz_u8(&in);
        uint8_t k;
        int32_t v;
        memset(&f, 0, sizeof(f));
        if ((sel & 0x0Fu) < 12u) {
            f.id = k_ids[sel & 0x0Fu];
        } else {
            f.id = (uint32_t)fuzz_u8(&in) | ((uint32_t)fuzz_u8(&in) << 8u);
        }
        f.extended = (sel & 0x10u) != 0u;
        f.remote = (sel & 0x20u) != 0u;
        f.error = (sel & 0x40u) != 0u;
        f.id &= f.extended ? 0x1FFFFFFFu : 0x7FFu;
        f.len = (uint8_t)(fuzz_u8(&in) % 9u);
        for (k = 0u; k < 8u; k++) {
            f.data[k] = fuzz_u8(&in);
        }
        /* the limits the next step runs with (writes are refused while armed) */
        (void)board_param_get(&g_board, BOARD_P_THR_LIM, &g_lim_uN);
        (void)board_param_get(&g_board, BOARD_P_THR_MIN, &g_min_uN);
        (void)board_param_get(&g_board, BOARD_P_THR_MAX, &g_max_uN);
        board_can_rx(&g_can, &f);
        FUZZ_CHECK((unsigned)board_mode(&g_board) <= 2u);
        v = 0;
        (void)board_param_get(&g_board, BOARD_P_WDG_US, &v);
        FUZZ_CHECK(v >= 1000 && v <= 1000000);
    }
    return 0;
}
