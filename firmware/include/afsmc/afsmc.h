/*
 * afsmc.h - the fixed-point Adaptive Fuzzy Sliding Mode Controller (Bessa, Dutra & Kreuzer
 * 2008, Eqs. 17, 18, 9, 10, 13) for the heave axis of the thruster board.
 *
 * Freestanding C99: no heap, no float, no libc. The caller owns every struct.
 *
 * Usage:
 *     afsmc_config_t cfg;  afsmc_state_t st;  afsmc_status_t rc;
 *     rc = afsmc_configure(&cfg, &params);      (validates, precomputes; refuses bad values)
 *     afsmc_reset(&st);                          (D_hat = 0, counters = 0)
 *     every control period: afsmc_step(&cfg, &st, &in, &out);  -> out.thrust_uN
 *
 * Per step, in this order (same as the float reference):
 *     z~ = z - z_d,  z~' = z' - z_d',  s = z~' + lambda z~
 *     Psi = memberships of s (7 sets: shoulders at both ends, triangles between; the index
 *           i and weight w give Psi_i = 1 - w, Psi_{i+1} = w, all others 0: sum exactly 1)
 *     d^  = D^ . Psi
 *     a_r = z_d'' - lambda z~'
 *     K   = m^ mu eta + varsigma z'^2 + delta + |d^| + m^ (mu - 1) |a_r|
 *     u   = c^ z'|z'| + d^ + m^ a_r - K sat(s / phi),  clamped to +-thrust_limit
 *     D^ <- D^ - gamma dt s Psi          (explicit Euler, force-form sign)
 *
 * Units and formats. "Qn" means the integer holds value * 2^n in the stated unit.
 *     depth / position       int32 um                    (+-2147 m)
 *     velocity               int32 um/s                  (+-2147 m/s)
 *     acceleration           int32 um/s^2
 *     phi, centres (params)  int32 Q4 um/s               (LSB 62.5 nm/s, +-134 m/s)
 *     s (output)             int32 Q4 um/s
 *     force (thrust, d^, K)  int32 uN at the boundary    (+-2147 N)
 *     weights (Psi, sat)     Q30 dimensionless           (1.0 == 1 << 30)
 * Inside the step s is an int32 um/s Q8 word (the floor, +-8.39 m/s, clamped) plus its
 * 16-bit Q24 fraction, so partition, sat and adaptation see s exact to Q24; phi and the
 * centres must fit the Q8 range (|.| < 8.39 m/s, else AFSMC_ERR_RANGE). D^ is int64 uN Q32
 * (+-1073.7 N); the force terms are int64 uN Q16 and uN Q30 sums of 32x32->64 products.
 * Rounding inside the step: to nearest, ties towards +infinity, except the ratios (truncated
 * products with rounded-up reciprocals: within 1.5 LSB of the exact Q24 ratio, exact at both
 * ends); see RANGES.md.
 * See firmware/RANGES.md for every variable's range and worst-case error.
 */
#ifndef AFSMC_AFSMC_H
#define AFSMC_AFSMC_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define AFSMC_NSETS 7                      /* fuzzy sets over s */
#define AFSMC_ONE_Q30 ((int32_t)1 << 30)   /* 1.0 in Q30 */
#define AFSMC_SMOOTHING_SAT 0u             /* sat(s/phi): supported */
#define AFSMC_SMOOTHING_TANH 1u            /* tanh(s/phi): NOT supported, refused */

/* Result of afsmc_configure. Each refusal has its own code. */
typedef enum {
    AFSMC_OK = 0,
    AFSMC_ERR_NULL = 1,              /* a NULL pointer */
    AFSMC_ERR_MASS = 2,              /* mass_hat_q16 <= 0 */
    AFSMC_ERR_DRAG_HAT = 3,          /* drag_hat_q36 < 0 */
    AFSMC_ERR_MU = 4,                /* mu_q16 < 1.0 (65536) */
    AFSMC_ERR_DRAG_BOUND = 5,        /* drag_bound_q36 < 0 */
    AFSMC_ERR_DELTA = 6,             /* delta_uN < 0 */
    AFSMC_ERR_LAMBDA = 7,            /* lambda_q24 <= 0 */
    AFSMC_ERR_ETA = 8,               /* eta_q4 < 0 */
    AFSMC_ERR_PHI = 9,               /* phi_q4 <= 0 */
    AFSMC_ERR_GAMMA = 10,            /* gamma_q16 < 0 */
    AFSMC_ERR_PERIOD = 11,           /* period_us == 0 or > 1000000 */
    AFSMC_ERR_CENTRES = 12,          /* centres not strictly increasing */
    AFSMC_ERR_THRUST_LIMIT = 13,     /* thrust_limit_uN <= 0 */
    AFSMC_ERR_SMOOTHING = 14,        /* smoothing other than AFSMC_SMOOTHING_SAT (tanh unsupported) */
    AFSMC_ERR_RANGE = 15             /* a derived constant does not fit its format */
} afsmc_status_t;

/* Raw parameters, as the host's single SI->raw conversion produces them. */
typedef struct {
    int32_t mass_hat_q16;     /* m^        kg (= uN s^2/um), Q16             > 0      */
    int32_t drag_hat_q36;     /* c^        uN s^2/um^2, Q36 (1 N s^2/m^2 = 68719.48 raw) >= 0 */
    int32_t mu_q16;           /* mu        dimensionless, Q16                >= 65536 */
    int32_t drag_bound_q36;   /* varsigma  uN s^2/um^2, Q36                  >= 0     */
    int32_t delta_uN;         /* delta     uN                                 >= 0     */
    int32_t lambda_q24;       /* lambda    1/s, Q24                           > 0      */
    int32_t eta_q4;           /* eta       um/s^2, Q4                         >= 0     */
    int32_t phi_q4;           /* phi       um/s, Q4 (boundary layer)          > 0      */
    int32_t gamma_q16;        /* gamma     uN/(um/s)/s = N/(m/s)/s, Q16       >= 0 (0: SMC) */
    uint32_t period_us;       /* control period dt, us                        1..1000000 */
    int32_t centres_q4[AFSMC_NSETS]; /* set centres, um/s Q4, strictly increasing */
    int32_t thrust_limit_uN;  /* |u| clamp, uN                                > 0      */
    uint32_t smoothing;       /* AFSMC_SMOOTHING_SAT only                              */
} afsmc_params_t;

/* The constants of one ratio x / d (x, d in um/s Q8, d in [2^b, 2^(b+1))), formed in Q30
 * without a division: w = floor(((x << sh) + (E >> k)) * inv / 2^32) with inv =
 * ceil(2^(31+b) / d) in (2^30, 2^31], sh = 31 - b and k = b, where E = e << 15 carries the
 * Q24 fraction e of x (0 <= e < 2^16): one 32x32->64 product, its high word; within 1.5 LSB
 * of the exact ratio, exact at x = 0 and at x = d. */
typedef struct {
    uint32_t inv;
    uint32_t sh;
    uint32_t k;
} afsmc_ratio_t;

/* One cell of the partition, c[r] <= s < c[r+1]: its lower centre and width (um/s Q8) and the
 * ratio constants of x / width (afsmc_ratio_t's inv and k; its shift sh is 31 - k). 16 bytes,
 * so that the step addresses a cell with one shift of its index. */
typedef struct {
    int32_t lo_q8;                 /* c[r], um/s Q8 */
    uint32_t width_q8;             /* c[r+1] - c[r], um/s Q8, in (0, 2^32) */
    uint32_t inv;                  /* ceil(2^(31+b) / width), width in [2^b, 2^(b+1)) */
    uint32_t k;                    /* b */
} afsmc_cell_t;

/* Validated parameters and derived constants (afsmc_configure fills it; treat as opaque).
 * The one_* words are constants the step multiplies by, kept here so that the compiler emits
 * one multiply-accumulate instead of a 64-bit shift-and-add sequence. */
typedef struct {
    int32_t lambda_q24;            /* lambda, 1/s Q24 */
    int32_t one_q24;               /* 2^24: z~' in um/s Q24, as a multiply-accumulate */
    int32_t one_q16;               /* 2^16: |d^| in uN Q16, likewise */
    int32_t mass_hat_q16;          /* m^, kg Q16 */
    int32_t neg_m_lambda_q16;      /* -m^ lambda, kg/s Q16 */
    int32_t m_mu1_q16;             /* m^ (mu - 1), kg Q16 */
    int32_t neg_m_mu1_lambda_q16;  /* -m^ (mu - 1) lambda, kg/s Q16 */
    uint32_t drag_hat_q36;         /* c^ */
    uint32_t drag_bound_q36;       /* varsigma */
    int32_t thrust_limit_uN;
    int64_t k0r_f16;               /* m^ mu eta + delta + 1/2 uN (rounding), uN Q16, < 2^47 */
    int64_t thrust_hi_f30;         /* (limit + 1) uN Q30: round(u) > limit from here, on u + 1/2 */
    int64_t thrust_lo_f30;         /* -limit uN Q30: round(u) < -limit below this, on u + 1/2 */
    int32_t gdt_q24;               /* gamma * dt, uN/(um/s) Q24 */
    uint32_t phi_q8;               /* phi, um/s Q8 */
    afsmc_ratio_t phi;             /* x / phi */
    int32_t centres_q8[AFSMC_NSETS]; /* um/s Q8 */
    afsmc_cell_t cell[AFSMC_NSETS - 1]; /* cell r: c[r], its width, x / (c[r+1] - c[r]) */
    uint32_t drag_free_av_um_s;    /* |z'| below this: no drag clamp acts (um/s, <= 2^31 + 1) */
    uint32_t drag_hat_pos_av_um_s; /* c^ z'|z'| clamped from this |z'| on for z' >= 0 (um/s) */
    uint32_t drag_hat_neg_av_um_s; /* likewise for z' < 0 (um/s) */
    uint32_t drag_bound_av_um_s;   /* varsigma z'^2 clamped from this |z'| on (um/s) */
    uint32_t drag_free_neg_av_um_s; /* for z' < 0, a drag clamp acts from this |z'| on (um/s) */
} afsmc_config_t;

/* Saturation counters: one per variable that can saturate (events, saturating at UINT32_MAX). */
typedef enum {
    AFSMC_SAT_ZTILDE = 0,      /* z~ clamped to int32 um */
    AFSMC_SAT_ZTILDE_DOT,      /* z~' clamped to int32 um/s */
    AFSMC_SAT_S,               /* s clamped to int32 um/s Q8 (+-8.39 m/s) */
    AFSMC_SAT_AR,              /* m^ a_r clamped to +-2^47 uN Q16 (+-2147 N) */
    AFSMC_SAT_DRAG,            /* c^ z'|z'| or varsigma z'^2 clamped (+-2147 N) */
    AFSMC_SAT_K,               /* K clamped to 2147 N */
    AFSMC_SAT_DHAT_ADAPT,      /* a D^ element clamped to [-2^62, 2^62) uN Q32 (+-1073.7 N) */
    AFSMC_SAT_THRUST,          /* u clamped to +-thrust_limit_uN */
    AFSMC_SAT_COUNT
} afsmc_sat_id_t;

/* Controller state: 56 + 32 + 4 = 92 bytes (96 where int64 is 8-byte aligned). */
typedef struct {
    /* D^ per set, int64 uN Q32,
     * in [-2^62, 2^62), i.e. +-1073.7 N; the high word is floor(D^) in uN. */
    int64_t d_hat_q32[AFSMC_NSETS];
    uint32_t sat_events[AFSMC_SAT_COUNT];
    uint32_t steps;                     /* steps since reset (wraps) */
} afsmc_state_t;

/* One control sample (the wire words of the boundary). */
typedef struct {
    int32_t depth_um;          /* z, positive down */
    int32_t velocity_um_s;     /* z' */
    int32_t z_d_um;            /* z_d */
    int32_t z_d_dot_um_s;      /* z_d' */
    int32_t z_d_ddot_um_s2;    /* z_d'' */
} afsmc_input_t;

typedef struct {
    int32_t thrust_uN;         /* u, after the thrust-limit clamp */
    int32_t s_q4;              /* s, um/s Q4 */
    int32_t d_hat_uN;          /* d^ used in this step's u */
    int32_t k_uN;              /* K used in this step's u */
    int32_t sat_q30;           /* sat(s/phi), Q30 in [-2^30, 2^30] */
    int32_t psi_index;         /* i: Psi_i = 1 - w, Psi_{i+1} = w (0..5) */
    int32_t psi_w_q30;         /* w, Q30 in [0, 2^30] */
} afsmc_output_t;

/* Validate params and fill cfg. On any refusal cfg is left untouched. Not called per step
 * (it uses an iterative integer division). */
afsmc_status_t afsmc_configure(afsmc_config_t *cfg, const afsmc_params_t *params);

/* D^ = 0, counters = 0, steps = 0. */
void afsmc_reset(afsmc_state_t *state);

/* One control step. No division, no float; 32x32->64 multiplies, 64-bit adds and fixed
 * shifts (no 64x64 product, no variable 64-bit shift).
 * cfg must be one that afsmc_configure accepted (its shift counts are trusted). */
void afsmc_step(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                afsmc_output_t *out);

/* n independent controllers in one call (firmware/core/afsmc_batch.c, host campaigns):
 * element i is afsmc_step(&cfg[i], &state[i], &in[i], &out[i]), i = 0 .. n-1 in order, so
 * each element's words are those of the same controller stepped alone. Overflow contract:
 * afsmc_step's, per element (no arithmetic is shared between elements); n = 0 does nothing.
 * Each array holds n elements; every cfg[i] must be one that afsmc_configure accepted; the
 * arrays must not overlap (state and out are written). */
void afsmc_step_n(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                  afsmc_output_t *out, uint32_t n);

/* The fuzzy partition alone (used by the step; exposed for tests): s in um/s Q4 ->
 * index i in 0..5 and w in [0, 2^30] with Psi_i = 2^30 - w, Psi_{i+1} = w. */
void afsmc_partition(const afsmc_config_t *cfg, int32_t s_q4, int32_t *index, int32_t *w_q30);

/* sizeof helpers for the host binding (ctypes checks its mirrors against them). */
uint32_t afsmc_sizeof_params(void);
uint32_t afsmc_sizeof_config(void);
uint32_t afsmc_sizeof_state(void);
uint32_t afsmc_sizeof_input(void);
uint32_t afsmc_sizeof_output(void);

#ifdef __cplusplus
}
#endif

#endif /* AFSMC_AFSMC_H */
