/* fuzz_params.c - libFuzzer target: the parameter table's write path. Sequences of
 *   [op] [index] [int32 value]   (6 bytes)
 * op % 6: 0 board_param_set, 1 the MAVLink PARAM_SET path (the value's bits as a float32,
 * converted float-free with the parameter's scale, then set), 2 ARM, 3 DISARM, 4 a control
 * step on words from the value, 5 read back. Invariants: every held word stays inside its
 * table range; a write is refused (and changes nothing) while ARMED; ARM either arms or
 * refuses with the board's documented detail; an armed step's thrust is within the core's
 * and the board's limits. */
#include "board.h"
#include "f32_fixed.h"
#include "fuzz_common.h"

static void check_table(const board_t *b)
{
    uint32_t i;
    for (i = 0u; i < board_param_count(); i++) {
        const board_param_info_t *info = board_param_info(i);
        int32_t v = 0;
        FUZZ_CHECK(info != NULL);
        FUZZ_CHECK(board_param_get(b, i, &v) == BOARD_PARAM_OK);
        FUZZ_CHECK(v >= info->min && v <= info->max);
    }
    FUZZ_CHECK(board_param_info(board_param_count()) == NULL);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static board_t b;
    fuzz_in_t in = {data, size, 0u};
    uint32_t seq = 0u;
    board_init(&b, BOARD_CLOCK_SIM, 8u);
    while (fuzz_more(&in)) {
        uint8_t op = (uint8_t)(fuzz_u8(&in) % 6u);
        uint32_t index = fuzz_u8(&in);
        int32_t value = fuzz_i32(&in);
        int32_t old = 0, now = 0;
        board_param_status_t st;
        bool armed = board_mode(&b) == BOARD_ARMED;
        (void)board_param_get(&b, index, &old);
        switch (op) {
        case 0:
        case 1:
            if (op == 1) {
                const board_param_info_t *info = board_param_info(index % board_param_count());
                afsmc_fx_scale_t sc;
                int32_t raw = 0;
                index %= board_param_count();
                sc.num = info->scale_mult;
                sc.den = info->scale_div;
                sc.exp2 = info->exp2;
                if (afsmc_f32_to_i32((uint32_t)value, &sc, &raw) != AFSMC_F32_OK) {
                    break;
                }
                (void)board_param_get(&b, index, &old);
                value = raw;
            }
            st = board_param_set(&b, index, value);
            if (index >= board_param_count()) {
                FUZZ_CHECK(st == BOARD_PARAM_UNKNOWN);
                break;
            }
            (void)board_param_get(&b, index, &now);
            if (armed) {
                FUZZ_CHECK(st == BOARD_PARAM_ARMED);
            }
            FUZZ_CHECK(st == BOARD_PARAM_OK ? now == value : now == old);
            break;
        case 2: {
            uint8_t detail = 0u;
            board_cmd_status_t rc = board_arm(&b, &detail);
            if (rc == BOARD_CMD_OK) {
                FUZZ_CHECK(board_mode(&b) == BOARD_ARMED);
            } else if (rc == BOARD_CMD_REFUSED_CONFIG) {
                FUZZ_CHECK(detail != 0u);
                FUZZ_CHECK(board_mode(&b) != BOARD_ARMED);
            } else {
                FUZZ_CHECK(rc == BOARD_CMD_ALREADY && armed);
            }
            break;
        }
        case 3:
            (void)board_disarm(&b);
            FUZZ_CHECK(board_mode(&b) == BOARD_DISARMED);
            break;
        case 4: {
            board_setpoint_t sp;
            board_sample_t smp;
            board_output_t o;
            int32_t lim = 0, lo = 0, hi = 0;
            seq++;
            sp.seq = seq;
            sp.z_d_um = value;
            sp.z_d_dot_um_s = (int32_t)(index * 1000u);
            sp.z_d_ddot_um_s2 = 0;
            sp.time_us = seq * 2000u;
            smp.seq = seq;
            smp.depth_um = value / 2;
            smp.velocity_um_s = (int32_t)index - 128;
            (void)board_on_setpoint(&b, &sp);
            (void)board_on_sample(&b, &smp);
            board_step(&b, &o);
            (void)board_param_get(&b, BOARD_P_THR_LIM, &lim);
            (void)board_param_get(&b, BOARD_P_THR_MIN, &lo);
            (void)board_param_get(&b, BOARD_P_THR_MAX, &hi);
            if (o.forced_zero) {
                FUZZ_CHECK(o.thrust_uN == 0);
            } else {
                FUZZ_CHECK(board_mode(&b) == BOARD_ARMED);
                FUZZ_CHECK(o.thrust_uN <= lim && o.thrust_uN >= -lim);
                FUZZ_CHECK(o.thrust_uN <= hi && o.thrust_uN >= lo);
            }
            break;
        }
        default:
            (void)board_param_get(&b, index, &now);
            break;
        }
        check_table(&b);
    }
    return 0;
}
