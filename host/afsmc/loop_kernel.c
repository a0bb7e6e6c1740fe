/* loop_kernel.c - afsmc.sim's closed loop (the paper's state mode) in C, for lockstep SIL
 * (issue 15): per control step the reference, one call of the controller behind a stepper
 * (loop_kernel.h), the trace row, the plant's RK4 substeps with the thrust held, the bounds
 * check. Bound in afsmc/loop_kernel.py; afsmc.sim's Python loop is its reference and fallback
 * (AFSMC_LOOP_KERNEL=python).
 *
 * Every double is computed with the same IEEE operations in the same order as the Python
 * (HeavePlant.advance, Disturbance.__call__, scenario.reference_at, run_closed_loop): built
 * with -ffp-contract=off and without fast math, so the trace and the thrust words are bit for
 * bit those of the Python loop (tests/test_loop_kernel.py). sin and cos are libm's, as
 * Python's math module calls them. */
#define _POSIX_C_SOURCE 200809L
#include "loop_kernel.h"

#include <math.h>
#include <stddef.h>
#include <time.h>

typedef struct {
    /* plant (HeavePlant): parameters, then its state, read and written back */
    double mass, drag, h;
    int64_t substeps;
    double z, v, t_plant;
    int64_t steps;
    /* d(t) (Disturbance): the constant, then each sine, each step, each noise table */
    double d_const;
    int64_t n_sines;
    const double *s_amp, *s_w, *s_ph;
    int64_t n_steps;
    const double *st_t, *st_amp;
    int64_t n_noise;
    const double *const *noise_vals;
    const int64_t *noise_len;
    const double *noise_dt;
    /* the reference: kind 1 cosine (a, w), else the constant depth */
    int64_t ref_kind;
    double ref_a, ref_w, ref_depth;
    double dt, max_speed, max_length;
    double t_step;          /* seconds spent inside the stepper (the bench's split) */
    double bad_e, bad_v, bad_u;  /* the diverged step's values (afsmc.sim._check_bounded) */
} lk_run;

/* for the binding's check of its mirror (loop_kernel.LkRun) */
int64_t lk_sizeof_run(void) { return (int64_t)sizeof(lk_run); }

double lk_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

int lk_quantise_um(double x, int32_t *out)
{
    double y = x * 1e6;
    if (y >= 2147483647.0) { *out = 2147483647; return 0; }
    if (y <= -2147483648.0) { *out = -2147483647 - 1; return 0; }
    if (y != y)
        return -1;
    *out = y >= 0 ? (int32_t)floor(y + 0.5) : -(int32_t)floor(-y + 0.5);
    return 0;
}

/* The in-process firmware core as a stepper (FixedController.c_stepper): afsmc_step of
 * build/host/libafsmc.so on the quantised words, its outputs as convert turns them into SI. */
typedef struct {
    void (*step)(const void *cfg, void *state, const int32_t *in, int32_t *out);
    void *cfg, *state;
    int32_t *in, *out;     /* afsmc_input_t (5 words), afsmc_output_t (thrust, s, d^, K, ...) */
} lk_fixed;

enum { LK_FIXED_NAN = 10 };

int lk_fixed_step(void *vctx, double t, double z, double v, double z_d, double z_d_dot,
                  double z_d_ddot, lk_out *out)
{
    lk_fixed *c = vctx;
    int32_t *in = c->in;
    (void)t;
    if (lk_quantise_um(z, &in[0]) || lk_quantise_um(v, &in[1]) || lk_quantise_um(z_d, &in[2])
        || lk_quantise_um(z_d_dot, &in[3]) || lk_quantise_um(z_d_ddot, &in[4]))
        return LK_FIXED_NAN;
    c->step(c->cfg, c->state, in, c->out);
    const int32_t *o = c->out;
    out->u_N = (double)o[0] / 1e6;
    out->s_m_s = (double)o[1] / 16e6;
    out->d_hat_N = (double)o[2] / 1e6;
    out->K_N = (double)o[3] / 1e6;
    out->raw = o[0];
    return 0;
}

static double dist(const lk_run *r, double t)
{
    double d = r->d_const;
    for (int64_t i = 0; i < r->n_sines; i++)
        d += r->s_amp[i] * sin(r->s_w[i] * t + r->s_ph[i]);
    for (int64_t i = 0; i < r->n_steps; i++)
        if (t >= r->st_t[i])
            d += r->st_amp[i];
    for (int64_t i = 0; i < r->n_noise; i++) {
        const double *vals = r->noise_vals[i];
        double x = t / r->noise_dt[i];
        double xt = trunc(x);  /* Python's int(x) */
        int64_t last = r->noise_len[i] - 2;
        int64_t k = xt < 0.0 ? 0 : (xt > (double)last ? last : (int64_t)xt);
        double f = x - (double)k;
        d += (1.0 - f) * vals[k] + f * vals[k + 1];
    }
    return d;
}

/* HeavePlant.advance(u, h, substeps), operation for operation. */
static void advance(lk_run *r, double u)
{
    const double m = r->mass, c = r->drag, h = r->h;
    const double hh = 0.5 * h, h6 = h / 6.0;
    double z = r->z, v = r->v, t = r->t_plant;
    int64_t steps = r->steps;
    for (int64_t i = 0; i < r->substeps; i++) {
        double k1v = (u - c * v * fabs(v) - dist(r, t)) / m;
        double dm = dist(r, t + hh);
        double v2 = v + hh * k1v;
        double k2v = (u - c * v2 * fabs(v2) - dm) / m;
        double v3 = v + hh * k2v;
        double k3v = (u - c * v3 * fabs(v3) - dm) / m;
        double v4 = v + h * k3v;
        double k4v = (u - c * v4 * fabs(v4) - dist(r, t + h)) / m;
        double zn = z + h6 * (v + 2.0 * v2 + 2.0 * v3 + v4);
        double vn = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        z = zn;
        v = vn;
        steps++;
        t = (double)steps * h;
    }
    r->z = z;
    r->v = v;
    r->t_plant = t;
    r->steps = steps;
}

enum { LK_OK = 0, LK_DIVERGED = 1, LK_STEPPER = 2 };

/* Control steps k0 .. k1-1: rows (k1-k0) x 12 in afsmc.sim's column order (t, z, z_d, error,
 * velocity, u, s, d_hat, d, K, z_d_dot, z_d_ddot), raw the thrust words. Returns the number
 * of rows written; *status LK_OK, LK_DIVERGED (the last row written is the step that left
 * the bounds, its values in bad_*), or LK_STEPPER (the stepper's code in *code; no row for
 * that step). */
int64_t lk_run_steps(lk_run *r, int64_t k0, int64_t k1, lk_step_fn step, void *ctx,
                     double *rows, int64_t *raw, int *status, int *code)
{
    *status = LK_OK;
    *code = 0;
    double t_step = 0.0;
    int64_t j = 0;
    for (int64_t k = k0; k < k1; k++, j++) {
        double t = (double)k * r->dt;
        double zd, zdd, zddd;
        if (r->ref_kind == 1) {
            double a = r->ref_a, w = r->ref_w;
            zd = a * (1.0 - cos(w * t));
            zdd = a * w * sin(w * t);
            zddd = a * w * w * cos(w * t);
        } else {
            zd = r->ref_depth;
            zdd = 0.0;
            zddd = 0.0;
        }
        double z = r->z, v = r->v;
        lk_out o;
        double t0 = lk_now_s();
        int rc = step(ctx, t, z, v, zd, zdd, zddd, &o);
        t_step += lk_now_s() - t0;
        if (rc != 0) {
            *status = LK_STEPPER;
            *code = rc;
            break;
        }
        double *row = rows + 12 * j;
        row[0] = t;
        row[1] = z;
        row[2] = zd;
        row[3] = z - zd;
        row[4] = v;
        row[5] = o.u_N;
        row[6] = o.s_m_s;
        row[7] = o.d_hat_N;
        row[8] = dist(r, t);
        row[9] = o.K_N;
        row[10] = zdd;
        row[11] = zddd;
        raw[j] = o.raw;
        advance(r, o.u_N);
        double e = r->z - zd;
        double vn = r->v;
        if (!(fabs(vn) <= r->max_speed && fabs(e) <= r->max_length && isfinite(o.u_N))) {
            r->bad_e = e;
            r->bad_v = vn;
            r->bad_u = o.u_N;
            *status = LK_DIVERGED;
            j++;
            break;
        }
    }
    r->t_step += t_step;
    return j;
}
