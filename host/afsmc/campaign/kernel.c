/* kernel.c - the campaign batch engine's inner loop in C (host only, not firmware).
 *
 * Why C: the numpy batch (afsmc.campaign.arrays) spends its time in numpy's per-call cost,
 * not in arithmetic: about 100 ufunc calls per control step at 2-3 us each, whatever the
 * batch size, which caps a core at about 500x real time (issue 14 asks for 10^4x on two
 * cores). This file is the same loop with the per-step calls gone: one call per chunk of
 * control steps, every run of the batch side by side.
 *
 * The semantics are the single run's, operation for operation (afsmc.sim.run_closed_loop,
 * afsmc.plant.HeavePlant.advance, afsmc.reference.FloatController,
 * afsmc.firmware.convert.quantise, afsmc.disturbance.Disturbance): the same IEEE-754 double
 * operations in the same order, element by element. Built with -ffp-contract=off and
 * without -ffast-math (firmware/campaign.mk): no FMA contraction, no reassociation, SSE2
 * doubles on x86-64, so every result is rounded exactly as Python rounds it. The fixed-point
 * controllers are the firmware's own code, compiled in from firmware/core (below) and stepped
 * run by run in the control step's loop, as afsmc_step_n (firmware/core/afsmc_batch.c) steps
 * them for the numpy arrays; this file only converts their inputs and outputs as
 * convert.quantise and convert.thrust_N do. tests/test_campaign_batch.py checks
 * that run i of a batch gives the single run's thrust words (u_sha256) and its float results
 * to 1e-12, with this kernel and with the numpy arrays alike.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* The firmware core, compiled into this library from its own sources (firmware/core: the
 * same C, integer arithmetic only, free of undefined behaviour: any conforming compile gives
 * the same words as build/host/libafsmc.so), so that afsmc_step is inlined into the loop
 * below instead of one call through afsmc_step_n and two word arrays per control step. The
 * library's symbols are hidden (-fvisibility=hidden) except this file's entries (KERNEL_API):
 * the core's copy here is private to the kernel. */
#include "core/fixed.c"
#include "core/afsmc.c"
#include "core/afsmc_config.c"

#if defined(__GNUC__)
#define KERNEL_API __attribute__((visibility("default")))
#else
#define KERNEL_API
#endif

#define UM 1e6
#define I32_MAX_D 2147483647.0
#define I32_MIN_D (-2147483648.0)

/* The float controllers' per-run parameters (afsmc.campaign.arrays.FloatBatch). */
typedef struct {
    const double *lam, *k0, *drag_bound, *delta, *m_mu1, *drag_hat, *m_hat, *phi, *gamma;
    const double *centers;   /* nf x m, row-major */
    double *D;               /* nf x m: D^ of each run, updated in place */
    int64_t m;               /* fuzzy sets */
    double dt;               /* control period */
} float_ctl_t;

/* The fixed controllers: the firmware's configurations and states (FixedBatch's arrays,
 * afsmc_configure's and afsmc_reset's from build/host/libafsmc.so), stepped here with the
 * core's afsmc_step compiled in (above). */
typedef struct {
    const afsmc_config_t *cfg;   /* nx */
    afsmc_state_t *state;        /* nx, updated in place */
} fixed_ctl_t;

/* The batch's distinct disturbances (afsmc.campaign.arrays.DisturbanceBatch): nd of them,
 * each a constant, ns sines and nt steps (arrays ns x nd and nt x nd). */
typedef struct {
    int64_t nd, ns, nt;
    const double *constant, *amp, *w, *ph, *t0, *step_amp;
} dist_t;

/* afsmc.campaign.streamed.StreamedMetrics.add and batch's divergence check, accumulated
 * step by step instead of over (rows, n) buffers, in the same order: numpy reduces a
 * C-ordered (rows, n) array over axis 0 row after row, so each chunk's sums are sequential
 * sums from the chunk's first row, added to the totals at the chunk's end. */
typedef struct {
    const double *tc;                    /* rows: the control times */
    double late_from;                    /* 0.5 * duration: the late window */
    double max_len, max_speed;           /* the divergence bounds */
    const double *thr_e, *thr_edot;      /* n: Remark 1's box */
    double *sq_err, *max_err, *max_late, *sq_u, *max_u, *tv_u, *sq_dh, *sq_d;  /* n */
    int64_t *entry, *exits;              /* n */
    int64_t k0;                          /* the chunk's first control step */
    double *last_u;                      /* n: u of the step before the chunk */
    int64_t has_last;                    /* 0 in the first chunk */
    double *cs;                          /* 6 x n: the chunk's sums, and |u_0 - last_u| */
    int64_t *bad_row;                    /* n: the chunk's first step that failed the check,
                                            or -1 */
    double *bad_e, *bad_v, *bad_u;       /* n: its error, z' and u */
} metrics_t;

/* One chunk of `rows` control steps, `sub` plant steps each, for n runs: runs 0 .. nf - 1
 * float, nf .. n - 1 fixed. The times at which d is needed are formed here as batch.py's
 * numpy branch and HeavePlant form them: the control times (metrics_t.tc), and for plant
 * step P = ps0 + j sub + q: t = P h, t + h/2 (0.5 h added), t + h. */
typedef struct {
    int64_t rows, sub, n, nf;
    double h;                            /* plant period */
    int64_t ps0;                         /* plant steps before the chunk */
    const double *mass, *drag;           /* n */
    double *z, *v;                       /* n: the plant state, advanced in place */
    const dist_t *dist;                  /* the nd distinct disturbances */
    double *dval;                        /* DSLOTS x nd: d of each at a few times */
    const int64_t *col;                  /* n: each run's disturbance */
    const double *zd, *zd_dot, *zd_ddot; /* rows: the reference */
    const float_ctl_t *fl;
    const fixed_ctl_t *fx;
    double *ubuf;                        /* 2 x n: this step's thrust and the last one's */
    double *dhbuf, *dcbuf;               /* n: this step's d^ and d at the control time */
    int32_t *rawbuf;                     /* (n - nf) x rows: each fixed run's thrust words */
    int32_t *rawstep;                    /* rows x (n - nf): the same, step by step (written
                                            in the loop: one cache line for 16 runs, not one
                                            per run), transposed into rawbuf at the end */
    double *scratch;                     /* 5 x n */
    const metrics_t *mx;
} chunk_t;

/* convert.quantise(x, UM) (FixedBatch._words on arrays): nearest, ties away from zero, saturated to int32. NaN (only in a
 * run that has already diverged, whose words are never reported) gives INT32_MIN, as numpy's
 * float-to-int32 conversion does on x86-64. */
static inline int32_t quantise_um(double x)
{
    const double y = x * UM;
    double r;
    if (y >= I32_MAX_D) {
        return INT32_MAX;
    }
    if (y <= I32_MIN_D) {
        return INT32_MIN;
    }
    if (y != y) {
        return INT32_MIN;
    }
    r = floor(fabs(y) + 0.5);
    return (int32_t)copysign(r, y);
}

/* afsmc.reference.FloatController.step with smoothing "sat", as FloatBatch.step writes it
 * (memberships: at most the two sets r and r + 1 are non-zero, the others add exact zeros). */
static inline void float_step(const float_ctl_t *p, int64_t i, double z, double v, double zd,
                       double zd_dot, double zd_ddot, double *u_out, double *dhat_out)
{
    const int64_t m = p->m;
    const double *c = p->centers + i * m;
    double *D = p->D + i * m;
    const double lam = p->lam[i];
    const double e = z - zd;
    const double e_dot = v - zd_dot;
    const double s = e_dot + lam * e;
    int64_t r = 0, k;
    double lo, hi, w_lo, w_hi, d_lo, d_hi, d_hat, a_r, K, sat, u, g;

    for (k = 0; k < m; ++k) {            /* the number of centres <= s (searchsorted right) */
        if (c[k] <= s) {
            r = k + 1;
        }
    }
    r -= 1;
    if (r < 0) {
        r = 0;
    }
    if (r > m - 2) {
        r = m - 2;
    }
    lo = c[r];
    hi = c[r + 1];
    w_lo = (hi - s) / (hi - lo);
    w_hi = 1.0 - w_lo;
    if (s <= c[0]) {
        w_lo = 1.0;
        w_hi = 0.0;
    }
    if (s >= c[m - 1]) {
        w_lo = 0.0;
        w_hi = 1.0;
    }
    d_lo = D[r];
    d_hi = D[r + 1];
    d_hat = d_lo * w_lo + d_hi * w_hi;
    a_r = zd_ddot - lam * e_dot;
    K = p->k0[i] + p->drag_bound[i] * v * v + p->delta[i] + fabs(d_hat)
        + p->m_mu1[i] * fabs(a_r);
    sat = s / p->phi[i];
    if (sat > 1.0) {
        sat = 1.0;
    }
    if (sat < -1.0) {
        sat = -1.0;
    }
    u = p->drag_hat[i] * v * fabs(v) + d_hat + p->m_hat[i] * a_r - K * sat;
    g = p->gamma[i] * s * p->dt;
    D[r] = d_lo - g * w_lo;
    D[r + 1] = d_hi - g * w_hi;
    *u_out = u;
    *dhat_out = d_hat;
}

/* d(t) of disturbance b: afsmc.disturbance.Disturbance.__call__ in its order (the constant,
 * then each sine, then each step), with libm's sin, which math.sin calls. */
static inline double dist_at(const dist_t *ds, int64_t b, double t)
{
    const int64_t nd = ds->nd;
    double d = ds->constant[b];
    int64_t j;
    for (j = 0; j < ds->ns; ++j) {
        d += ds->amp[j * nd + b] * sin(ds->w[j * nd + b] * t + ds->ph[j * nd + b]);
    }
    for (j = 0; j < ds->nt; ++j) {
        if (t >= ds->t0[j * nd + b]) {
            d += ds->step_amp[j * nd + b];
        }
    }
    return d;
}

/* d(t) of every disturbance at U times, into du (U x nd): for the tests. */
KERNEL_API void afsmc_campaign_disturbance(const dist_t *ds, const double *t, int64_t U, double *du)
{
    int64_t a, b;
    for (a = 0; a < U; ++a) {
        for (b = 0; b < ds->nd; ++b) {
            du[a * ds->nd + b] = dist_at(ds, b, t[a]);
        }
    }
}

/* d values by time: the plant asks for t, t + h/2 and t + h each step, and the next step's
 * t is often this one's t + h (the same double), a control time a plant step's t. A few
 * slots, each d of the disturbances b0 .. b1 - 1 at one time, keyed by the time's value (d
 * is a function of t alone: the same double gives the same d), reused while they last
 * (least recently used out): about 2.3 evaluations per plant step, the number of distinct
 * times, no (times x nd) table. Three gets in a row never evict each other (DSLOTS >= 3). */
#define DSLOTS 4
typedef struct {
    const dist_t *ds;
    double *val;          /* DSLOTS x nd */
    int64_t b0, b1;       /* the disturbances this cache evaluates */
    double key[DSLOTS];   /* the time, or NaN (equal to nothing) */
    int64_t used[DSLOTS];
    int64_t clock;
} dcache_t;

static inline void dcache_init(dcache_t *c, const dist_t *ds, double *val, int64_t b0,
                               int64_t b1)
{
    int64_t s;
    c->ds = ds;
    c->val = val;
    c->b0 = b0;
    c->b1 = b1;
    c->clock = 0;
    for (s = 0; s < DSLOTS; ++s) {
        c->key[s] = NAN;
        c->used[s] = 0;
    }
}

/* The row of d at t (indexed by disturbance: entries b0 .. b1 - 1 valid). */
static inline const double *dcache_get(dcache_t *c, double t)
{
    int64_t s, victim = 0, b;
    double *row;
    for (s = 0; s < DSLOTS; ++s) {
        if (c->key[s] == t) {
            c->used[s] = ++c->clock;
            return c->val + s * c->ds->nd;
        }
        if (c->used[s] < c->used[victim]) {
            victim = s;
        }
    }
    row = c->val + victim * c->ds->nd;
    if (c->ds->ns == 1 && c->ds->nt == 0) {
        /* one sine and a constant (the usual campaign): dist_at's sum written out, the loop
         * around each sin call without the component loops' bookkeeping */
        const double *restrict cst = c->ds->constant, *restrict amp = c->ds->amp;
        const double *restrict w = c->ds->w, *restrict ph = c->ds->ph;
        for (b = c->b0; b < c->b1; ++b) {
            row[b] = cst[b] + amp[b] * sin(w[b] * t + ph[b]);
        }
    } else {
        for (b = c->b0; b < c->b1; ++b) {
            row[b] = dist_at(c->ds, b, t);
        }
    }
    c->key[victim] = t;
    c->used[victim] = ++c->clock;
    return row;
}

/* (u - c v|v| - d) / m, left to right (HeavePlant.acceleration). */
static inline double accel(double u, double c, double v, double d, double m)
{
    return (u - c * v * fabs(v) - d) / m;
}

/* One RK4 step of every run (HeavePlant.advance, the z stages left out): contiguous arrays,
 * no aliasing, so the compiler may run several runs per instruction (SIMD lanes compute each
 * element's IEEE operations exactly as the scalar code would; no FMA, no reassociation). */
static inline void plant_step(int64_t n, const double *restrict mass,
                              const double *restrict drag, const double *restrict u,
                              const double *restrict d0, const double *restrict dm,
                              const double *restrict d1, double *restrict z,
                              double *restrict v, double h)
{
    const double hh = 0.5 * h;
    const double h6 = h / 6.0;
    int64_t i;
    for (i = 0; i < n; ++i) {
        const double m = mass[i], c = drag[i], ui = u[i];
        const double vi = v[i];
        const double k1v = accel(ui, c, vi, d0[i], m);
        const double v2 = vi + hh * k1v;
        const double k2v = accel(ui, c, v2, dm[i], m);
        const double v3 = vi + hh * k2v;
        const double k3v = accel(ui, c, v3, dm[i], m);
        const double v4 = vi + h * k3v;
        const double k4v = accel(ui, c, v4, d1[i], m);
        z[i] = z[i] + h6 * (vi + 2.0 * v2 + 2.0 * v3 + v4);
        v[i] = vi + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
}

/* The x86-64 build also gets an AVX2 clone, chosen at load time when the CPU has it (4 runs
 * per instruction, a rounding instruction for floor): AVX2 has no FMA of its own and
 * -ffp-contract=off forbids contraction, so both clones give the same bits. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define KERNEL_CLONES
#endif
/* afsmc_step inlined into the loop (gcc declines it at -O3 on size alone) */
#if defined(__GNUC__)
#define KERNEL_FLATTEN __attribute__((flatten))
#else
#define KERNEL_FLATTEN
#endif

/* The chunk's sums (metrics_t.cs) and the step's per-run reads of StreamedMetrics.add. */
typedef struct {
    double *err, *u, *tv, *dh, *d, *edge;
} csums_t;

/* StreamedMetrics.add for run i at control step j, from the state before the step (e, edot
 * against the step's reference), its thrust u and d^ (dh), d at the control time (dc; both
 * read in the late window only) and the run's previous thrust (u_prev[i] for j > 0, else
 * mx->last_u when has_last). */
static inline void metrics_add(const metrics_t *mx, const csums_t *cs, int64_t i, int64_t j,
                               int late, double e, double edot, double ui, double dhi,
                               double dci, const double *u_prev)
{
    const double ae = fabs(e);
    int inside;
    cs->err[i] += e * e;
    if (ae > mx->max_err[i]) {
        mx->max_err[i] = ae;
    }
    if (late) {
        const double x = dhi - dci;
        if (ae > mx->max_late[i]) {
            mx->max_late[i] = ae;
        }
        cs->dh[i] += x * x;
        cs->d[i] += dci * dci;
    }
    cs->u[i] += ui * ui;
    if (fabs(ui) > mx->max_u[i]) {
        mx->max_u[i] = fabs(ui);
    }
    if (j > 0) {
        cs->tv[i] += fabs(ui - u_prev[i]);
    } else if (mx->has_last) {
        cs->edge[i] = fabs(ui - mx->last_u[i]);
    }
    inside = ae <= mx->thr_e[i] && fabs(edot) <= mx->thr_edot[i];
    if (mx->entry[i] < 0 && inside) {
        mx->entry[i] = mx->k0 + j;
    }
    if (mx->entry[i] >= 0 && !inside) {
        mx->exits[i] += 1;
    }
}

/* Runs per block when run i has the i-th disturbance: each block runs the chunk's steps
 * alone, its arrays (state, metrics, the core's configurations and states, its d values) in
 * the L1 cache, its disturbances evaluated for it alone (the same sin calls in all). */
#define BLOCK_RUNS 32

/* The chunk's steps for runs i0 .. i1 - 1 (their disturbances evaluated by dc). Per control
 * step: d at the control time (late window), each controller and its metrics
 * (StreamedMetrics.add from the state before the step, run by run), the plant's substeps on
 * the block's runs at once, then the divergence check on the new state. */
static inline void chunk_block(const chunk_t *k, const csums_t *cs, dcache_t *dc_cache,
                               int identity, int64_t i0, int64_t i1)
{
    const int64_t n = k->n, nf = k->nf, nx = k->n - k->nf, sub = k->sub, nb = i1 - i0;
    const int64_t f1 = nf < i1 ? nf : i1;          /* float runs i0 .. f1 - 1 */
    const int64_t x0 = nf > i0 ? nf : i0;          /* fixed runs x0 .. i1 - 1 */
    const double h = k->h;
    const double hh = 0.5 * h;
    double *z = k->z, *v = k->v;
    double *d0 = k->scratch, *dm = k->scratch + n, *d1 = k->scratch + 2 * n;
    double *dc = k->dcbuf;
    const metrics_t *mx = k->mx;
    int64_t j, q, i;

    for (j = 0; j < k->rows; ++j) {
        double *u = k->ubuf + (j & 1) * n;
        const double *u_prev = k->ubuf + ((j + 1) & 1) * n;   /* read for j > 0 only */
        const double zd = k->zd[j], zd_dot = k->zd_dot[j], zd_ddot = k->zd_ddot[j];
        const int late = mx->tc[j] >= mx->late_from;
        const double *dcr = dc;
        if (late) {                     /* d at the control time: only the late window's */
            const double *drow = dcache_get(dc_cache, mx->tc[j]);
            if (identity) {
                dcr = drow;             /* no other get before the metrics have read it */
            } else {
                for (i = i0; i < i1; ++i) {
                    dc[i] = drow[k->col[i]];
                }
            }
        }
        for (i = i0; i < f1; ++i) {
            double ui, dhi;
            float_step(k->fl, i, z[i], v[i], zd, zd_dot, zd_ddot, &ui, &dhi);
            u[i] = ui;
            metrics_add(mx, cs, i, j, late, z[i] - zd, v[i] - zd_dot, ui, dhi,
                        late ? dcr[i] : 0.0, u_prev);
        }
        if (x0 < i1) {
            const afsmc_config_t *cfg = k->fx->cfg;        /* fixed run i: cfg[i - nf] */
            afsmc_state_t *st = k->fx->state;
            int32_t *raw = k->rawstep + j * nx;
            afsmc_input_t in;
            /* the reference's words, the same for every run (FixedBatch.reference_words) */
            in.z_d_um = quantise_um(zd);
            in.z_d_dot_um_s = quantise_um(zd_dot);
            in.z_d_ddot_um_s2 = quantise_um(zd_ddot);
            for (i = x0; i < i1; ++i) {
                afsmc_output_t o;
                double ui;
                in.depth_um = quantise_um(z[i]);
                in.velocity_um_s = quantise_um(v[i]);
                afsmc_step(&cfg[i - nf], &st[i - nf], &in, &o);
                raw[i - nf] = o.thrust_uN;
                ui = (double)o.thrust_uN / UM;         /* convert.thrust_N */
                u[i] = ui;
                metrics_add(mx, cs, i, j, late, z[i] - zd, v[i] - zd_dot, ui,
                            late ? (double)o.d_hat_uN / UM : 0.0, late ? dcr[i] : 0.0, u_prev);
            }
        }
        for (q = 0; q < sub; ++q) {
            const double t = (double)(k->ps0 + j * sub + q) * h;
            const double *r0 = dcache_get(dc_cache, t);
            const double *rm = dcache_get(dc_cache, t + hh);
            const double *r1 = dcache_get(dc_cache, t + h);
            if (identity) {
                plant_step(nb, k->mass + i0, k->drag + i0, u + i0, r0 + i0, rm + i0, r1 + i0,
                           z + i0, v + i0, h);
                continue;
            }
            for (i = i0; i < i1; ++i) {        /* each run's d at t, t + h/2 and t + h */
                d0[i] = r0[k->col[i]];
                dm[i] = rm[k->col[i]];
                d1[i] = r1[k->col[i]];
            }
            plant_step(nb, k->mass + i0, k->drag + i0, u + i0, d0 + i0, dm + i0, d1 + i0,
                       z + i0, v + i0, h);
        }
        for (i = i0; i < i1; ++i) {
            /* run_closed_loop's divergence check: the new state against this step's z_d, and
             * the thrust */
            const double post_e = z[i] - zd;
            const double post_v = v[i];
            const double ui = u[i];
            if (mx->bad_row[i] < 0
                && !(isfinite(post_e) && isfinite(post_v) && isfinite(ui)
                     && fabs(post_v) <= mx->max_speed && fabs(post_e) <= mx->max_len)) {
                mx->bad_row[i] = j;
                mx->bad_e[i] = post_e;
                mx->bad_v[i] = post_v;
                mx->bad_u[i] = ui;
            }
        }
    }
}

/* One chunk: the runs in blocks of BLOCK_RUNS when run i has the i-th disturbance, else all
 * at once (runs that share a disturbance share its evaluations). */
KERNEL_CLONES KERNEL_API KERNEL_FLATTEN
void afsmc_campaign_chunk(const chunk_t *k)
{
    const int64_t n = k->n, nx = k->n - k->nf;
    const metrics_t *mx = k->mx;
    dcache_t dcache;
    csums_t cs;
    int identity = k->dist->nd == n;   /* run i's disturbance is the i-th: no gathers */
    int64_t i, j;

    for (i = 0; identity && i < n; ++i) {
        identity = k->col[i] == i;
    }
    cs.err = mx->cs;
    cs.u = mx->cs + n;
    cs.tv = mx->cs + 2 * n;
    cs.dh = mx->cs + 3 * n;
    cs.d = mx->cs + 4 * n;
    cs.edge = mx->cs + 5 * n;
    for (i = 0; i < n; ++i) {
        cs.err[i] = cs.u[i] = cs.tv[i] = cs.dh[i] = cs.d[i] = cs.edge[i] = 0.0;
        mx->bad_row[i] = -1;
    }
    if (identity) {
        int64_t i0;
        for (i0 = 0; i0 < n; i0 += BLOCK_RUNS) {
            const int64_t i1 = i0 + BLOCK_RUNS < n ? i0 + BLOCK_RUNS : n;
            dcache_init(&dcache, k->dist, k->dval, i0, i1);
            chunk_block(k, &cs, &dcache, 1, i0, i1);
        }
    } else {
        dcache_init(&dcache, k->dist, k->dval, 0, k->dist->nd);
        chunk_block(k, &cs, &dcache, 0, 0, n);
    }
    {
        /* rawstep (rows x nx) -> rawbuf (nx x rows), in tiles of 32 x 32 words */
        const int64_t rows = k->rows, T = 32;
        int64_t j0, x0;
        for (j0 = 0; j0 < rows; j0 += T) {
            const int64_t j1 = j0 + T < rows ? j0 + T : rows;
            for (x0 = 0; x0 < nx; x0 += T) {
                const int64_t x1 = x0 + T < nx ? x0 + T : nx;
                for (i = x0; i < x1; ++i) {
                    for (j = j0; j < j1; ++j) {
                        k->rawbuf[i * rows + j] = k->rawstep[j * nx + i];
                    }
                }
            }
        }
    }
    {
        const double *u_last = k->ubuf + ((k->rows - 1) & 1) * n;
        for (i = 0; i < n; ++i) {
            double du = cs.tv[i];
            if (mx->has_last) {
                du += cs.edge[i];             /* after the chunk's own sum, as add() */
            }
            mx->tv_u[i] += du;
            mx->last_u[i] = u_last[i];
            mx->sq_err[i] += cs.err[i];
            mx->sq_u[i] += cs.u[i];
            mx->sq_dh[i] += cs.dh[i];
            mx->sq_d[i] += cs.d[i];
        }
    }
}

/* quantise_um of n values: for the tests (tests/test_campaign_batch.py checks it against
 * convert.quantise on the edge cases). */
KERNEL_API void afsmc_campaign_quantise(const double *x, int32_t *out, int64_t n)
{
    int64_t i;
    for (i = 0; i < n; ++i) {
        out[i] = quantise_um(x[i]);
    }
}

/* sizeof(afsmc_config_t) and sizeof(afsmc_state_t) as compiled into the kernel: the binding
 * checks them against libafsmc.so's, whose afsmc_configure fills the arrays stepped here. */
KERNEL_API int64_t afsmc_campaign_sizeof_core(int64_t which)
{
    return which == 0 ? (int64_t)sizeof(afsmc_config_t) : (int64_t)sizeof(afsmc_state_t);
}

/* The size of the chunk's dval (DSLOTS x nd), for the binding. */
KERNEL_API int64_t afsmc_campaign_dslots(void)
{
    return DSLOTS;
}
