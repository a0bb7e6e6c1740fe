/* Golden-vector runner: the same source runs on the host (io_host.c) and on every Cortex-M
 * target under QEMU (io_semihost.c), so their outputs can be compared bit for bit.
 *
 * Input file (little-endian 32-bit words; written by host/afsmc/golden.py):
 *     'AFGV' magic 0x56474641, version 1, n_param_words (19), n_steps,
 *     the afsmc_params_t fields in declaration order (19 words),
 *     n_steps x {depth_um, velocity_um_s, z_d_um, z_d_dot_um_s, z_d_ddot_um_s2}.
 * Output file (little-endian 32-bit words):
 *     'AFGO' magic 0x4f474641, version 1, afsmc_configure status, n_steps run (0 if the
 *     parameters were refused), words per step (7), AFSMC_SAT_COUNT, AFSMC_NSETS,
 *     n_steps x {thrust_uN, s_q4, d_hat_uN, k_uN, sat_q30, psi_index, psi_w_q30},
 *     the final state: steps, sat_events[AFSMC_SAT_COUNT], d_hat_q32[AFSMC_NSETS] (low word
 *     then high word each),
 *     FNV-1a 32 of every word before it.
 * The console gets one line: "afsmc-golden status=S steps=N fnv1a=H" (hexadecimal; H is the
 * file's last word).
 * Exit status: 0 done, 2 bad input file, 4 I/O error. */
#include <stddef.h>
#include <stdint.h>

#include "afsmc/afsmc.h"
#include "runner.h"
#include "runner_io.h"

#define GOLDEN_IN_MAGIC 0x56474641u
#define GOLDEN_OUT_MAGIC 0x4f474641u
#define GOLDEN_VERSION 1u
#define GOLDEN_PARAM_WORDS 19u
#define GOLDEN_IN_WORDS 5u
#define GOLDEN_OUT_WORDS 7u
#define GOLDEN_CHUNK_STEPS 32u

#define EXIT_OK 0
#define EXIT_BAD_INPUT 2
#define EXIT_IO 4

/* The controller's objects; global so the size report can read their sizes from the image. */
afsmc_config_t afsmc_golden_config;
afsmc_state_t afsmc_golden_state;

static uint8_t in_buf[GOLDEN_CHUNK_STEPS * GOLDEN_IN_WORDS * 4u];
static uint8_t out_buf[GOLDEN_CHUNK_STEPS * GOLDEN_OUT_WORDS * 4u];
static size_t out_len;
static int32_t out_handle;
static uint32_t out_hash;
static int out_error;

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* Two's complement reinterpretation without implementation-defined conversion. */
static int32_t as_s32(uint32_t u)
{
    if (u <= (uint32_t)INT32_MAX) {
        return (int32_t)u;
    }
    return (int32_t)(u - 0x80000000u) - INT32_MAX - 1;
}

static void flush_out(void)
{
    if (out_len != 0u && io_write(out_handle, out_buf, out_len) != 0) {
        out_error = 1;
    }
    out_len = 0u;
}

static void put_word(uint32_t w)
{
    for (unsigned i = 0u; i < 4u; i++) {
        uint8_t b = (uint8_t)(w >> (8u * i));
        out_buf[out_len++] = b;
        out_hash = (out_hash ^ b) * 16777619u;
    }
    if (out_len == sizeof out_buf) {
        flush_out();
    }
}

static void put_s32(int32_t v)
{
    put_word((uint32_t)v);
}

static int read_exact(int32_t h, uint8_t *buf, size_t len)
{
    return io_read(h, buf, len) == len ? 0 : -1;
}

static void hex32(char *dst, uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    for (unsigned i = 0u; i < 8u; i++) {
        dst[i] = digits[(v >> (28u - 4u * i)) & 0xfu];
    }
    dst[8] = '\0';
}

static void report(uint32_t status, uint32_t steps, uint32_t hash)
{
    char line[80];
    const char *parts[] = {"afsmc-golden status=", " steps=", " fnv1a=", "\n"};
    uint32_t values[] = {status, steps, hash};
    size_t n = 0u;
    for (unsigned k = 0u; k < 4u; k++) {
        for (const char *c = parts[k]; *c != '\0'; c++) {
            line[n++] = *c;
        }
        if (k < 3u) {
            hex32(&line[n], values[k]);
            n += 8u;
        }
    }
    line[n] = '\0';
    io_puts(line);
}

int runner_main(int argc, char **argv)
{
    const char *in_path = NULL;
    const char *out_path = NULL;
    uint8_t head[16];
    uint8_t praw[GOLDEN_PARAM_WORDS * 4u];
    afsmc_params_t p;
    afsmc_input_t in;
    afsmc_output_t out;
    afsmc_status_t rc;
    uint32_t n_steps;
    uint32_t done = 0u;
    uint32_t hash;
    int32_t h;

    if (io_args(argc, argv, &in_path, &out_path) != 0) {
        io_puts("afsmc-golden: usage: runner IN OUT\n");
        return EXIT_BAD_INPUT;
    }
    h = io_open_read(in_path);
    if (h < 0) {
        io_puts("afsmc-golden: cannot open input\n");
        return EXIT_IO;
    }
    if (read_exact(h, head, sizeof head) != 0 || get_u32(&head[0]) != GOLDEN_IN_MAGIC ||
        get_u32(&head[4]) != GOLDEN_VERSION || get_u32(&head[8]) != GOLDEN_PARAM_WORDS ||
        read_exact(h, praw, sizeof praw) != 0) {
        io_puts("afsmc-golden: bad input header\n");
        io_close(h);
        return EXIT_BAD_INPUT;
    }
    n_steps = get_u32(&head[12]);
    p.mass_hat_q16 = as_s32(get_u32(&praw[0]));
    p.drag_hat_q36 = as_s32(get_u32(&praw[4]));
    p.mu_q16 = as_s32(get_u32(&praw[8]));
    p.drag_bound_q36 = as_s32(get_u32(&praw[12]));
    p.delta_uN = as_s32(get_u32(&praw[16]));
    p.lambda_q24 = as_s32(get_u32(&praw[20]));
    p.eta_q4 = as_s32(get_u32(&praw[24]));
    p.phi_q4 = as_s32(get_u32(&praw[28]));
    p.gamma_q16 = as_s32(get_u32(&praw[32]));
    p.period_us = get_u32(&praw[36]);
    for (unsigned i = 0u; i < (unsigned)AFSMC_NSETS; i++) {
        p.centres_q4[i] = as_s32(get_u32(&praw[40u + 4u * i]));
    }
    p.thrust_limit_uN = as_s32(get_u32(&praw[68]));
    p.smoothing = get_u32(&praw[72]);

    rc = afsmc_configure(&afsmc_golden_config, &p);
    afsmc_reset(&afsmc_golden_state);
    if (rc != AFSMC_OK) {
        n_steps = 0u;
    }

    out_handle = io_open_write(out_path);
    if (out_handle < 0) {
        io_puts("afsmc-golden: cannot open output\n");
        io_close(h);
        return EXIT_IO;
    }
    out_hash = 2166136261u;
    put_word(GOLDEN_OUT_MAGIC);
    put_word(GOLDEN_VERSION);
    put_word((uint32_t)rc);
    put_word(n_steps);
    put_word(GOLDEN_OUT_WORDS);
    put_word((uint32_t)AFSMC_SAT_COUNT);
    put_word((uint32_t)AFSMC_NSETS);

    while (done < n_steps) {
        uint32_t chunk = n_steps - done;
        if (chunk > GOLDEN_CHUNK_STEPS) {
            chunk = GOLDEN_CHUNK_STEPS;
        }
        if (read_exact(h, in_buf, (size_t)chunk * GOLDEN_IN_WORDS * 4u) != 0) {
            io_puts("afsmc-golden: input ends early\n");
            io_close(h);
            io_close(out_handle);
            return EXIT_BAD_INPUT;
        }
        for (uint32_t k = 0u; k < chunk; k++) {
            const uint8_t *w = &in_buf[k * GOLDEN_IN_WORDS * 4u];
            in.depth_um = as_s32(get_u32(&w[0]));
            in.velocity_um_s = as_s32(get_u32(&w[4]));
            in.z_d_um = as_s32(get_u32(&w[8]));
            in.z_d_dot_um_s = as_s32(get_u32(&w[12]));
            in.z_d_ddot_um_s2 = as_s32(get_u32(&w[16]));
            afsmc_step(&afsmc_golden_config, &afsmc_golden_state, &in, &out);
            put_s32(out.thrust_uN);
            put_s32(out.s_q4);
            put_s32(out.d_hat_uN);
            put_s32(out.k_uN);
            put_s32(out.sat_q30);
            put_s32(out.psi_index);
            put_s32(out.psi_w_q30);
        }
        done += chunk;
    }
    io_close(h);

    put_word(afsmc_golden_state.steps);
    for (unsigned i = 0u; i < (unsigned)AFSMC_SAT_COUNT; i++) {
        put_word(afsmc_golden_state.sat_events[i]);
    }
    for (unsigned i = 0u; i < (unsigned)AFSMC_NSETS; i++) {
        uint64_t d = (uint64_t)afsmc_golden_state.d_hat_q32[i];
        put_word((uint32_t)(d & 0xffffffffu));
        put_word((uint32_t)(d >> 32));
    }
    hash = out_hash;
    put_word(hash);
    flush_out();
    io_close(out_handle);
    if (out_error != 0) {
        io_puts("afsmc-golden: write failed\n");
        return EXIT_IO;
    }
    report((uint32_t)rc, done, hash);
    return EXIT_OK;
}
