/*
 * board.h - the thruster board layer: above the AFSMC core, below any link (CAN, MAVLink).
 *
 * Freestanding C99, no heap, no float; what an MCU build links. A link adapter (board_can.c
 * for CAN; the MAVLink adapter beside it) turns its messages into the calls below and the
 * board's answers back into its messages. The board never sees frames or datagrams.
 *
 * Modes:  DISARMED --arm--> ARMED --watchdog--> FAILSAFE --arm--> ARMED;  any --disarm--> DISARMED.
 *   ARM configures the core from the parameter table (afsmc_configure) and resets it (D^ = 0),
 *   so every armed run starts from the same state. Thrust is zero unless ARMED.
 * Watchdog: ARMED and no accepted state sample for the watchdog parameter's time
 * (BOARD_P_WDG_US) of board time -> thrust zero,
 *   FAILSAFE, fault flag set; only a new ARM leaves it.
 * Clock: BOARD_CLOCK_SIM (lockstep): board time = the time of the latest accepted setpoint,
 *   so the watchdog and all else are deterministic; BOARD_CLOCK_LOCAL (realtime): the link's
 *   HAL passes a monotonic time to board_tick().
 * Input modes (BOARD_P_MODE, read at ARM): STATE (0, the default) takes the state sample
 *   (board_on_sample: depth and rate); SENSOR (1) takes the raw sensor words instead
 *   (board_on_sensor: the Bar30's D1/D2, the accelerometer's z word) and runs, per step,
 *   ms5837_compensate -> ms5837_depth_um -> est_step -> afsmc_step -> the board's limits ->
 *   thr_map, answering the thrust word and the ESC command. A conversion the compensation
 *   refuses is no measurement (counted: baro_rejected), nor is one sensor_health.h refuses
 *   (stuck: baro_stuck; beyond the gate from the estimate: baro_implausible); before the
 *   estimator's first measurement the thrust is zero and the ESC neutral. No usable
 *   conversion for longer than the sensor time-out (a sensor parameter, PARAMETERS.md) of
 *   board time: the sensor is lost (sensor_lost, fault_sensor), FAILSAFE, thrust zero. Each
 *   mode drops the other's input.
 * Sequence counters: each stream (state, setpoint) is checked against the last accepted
 *   value, modulo 2^seq_bits: equal -> REPEATED, behind by less than half the range ->
 *   STALE; ahead -> accepted (a gap is lost frames). The first frame after ARM is accepted.
 */
#ifndef TB_BOARD_H
#define TB_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "afsmc/afsmc.h"
#include "board_params.h"
#include "depth_est.h"
#include "ms5837.h"
#include "sensor_health.h"
#include "thrust_map.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { BOARD_DISARMED = 0, BOARD_ARMED = 1, BOARD_FAILSAFE = 2 } board_mode_t;
typedef enum { BOARD_CLOCK_SIM = 0, BOARD_CLOCK_LOCAL = 1 } board_clock_t;

/* Why a frame was dropped. Each has its own counter. */
typedef enum {
    BOARD_DROP_UNKNOWN_ID = 0,   /* identifier / message id the board does not take (also
                                    extended-id, remote and error frames on CAN) */
    BOARD_DROP_BAD_LENGTH,       /* payload length differs from the protocol's */
    BOARD_DROP_OUT_OF_RANGE,     /* a value outside its documented range */
    BOARD_DROP_STALE_SEQ,        /* sequence counter behind the last accepted one */
    BOARD_DROP_REPEATED_SEQ,     /* sequence counter equal to the last accepted one */
    BOARD_DROP_UNPAIRED,         /* half of a split message without its other half */
    BOARD_DROP_RX_OVERFLOW,      /* lost before the board saw it (receive queue full) */
    BOARD_DROP_COUNT
} board_drop_t;

/* Other events counted (32-bit, saturating). */
typedef struct {
    uint32_t drop[BOARD_DROP_COUNT];
    uint32_t param_rejected;     /* parameter writes refused (range, index, armed) */
    uint32_t cmd_rejected;       /* commands refused (unknown, config refused on arm) */
    uint32_t watchdog_trips;
    uint32_t setpoint_stale;     /* steps run with a setpoint whose seq != the state's */
    uint32_t tx_failed;          /* frames the link could not send */
    uint32_t rx_ok;              /* frames accepted */
    uint32_t steps;              /* control steps since arm */
    uint32_t limit_events;       /* steps the board's thrust limits clamped u (since arm) */
    uint32_t sat_events;         /* sum of the core's saturation events (since arm) */
    uint32_t baro_rejected;      /* sensor mode: conversions the compensation refused */
    uint32_t baro_stuck;         /* sensor mode: conversions refused as stuck (sensor_health.h) */
    uint32_t baro_implausible;   /* sensor mode: conversions refused beyond the gate */
    uint32_t sensor_lost;        /* ARMED -> FAILSAFE because the depth sensor was lost */
    uint32_t bus_errors;         /* error frames the bus controller reported (CAN) */
    uint32_t bus_off;            /* times the bus controller went bus-off (CAN) */
    uint32_t link_lost;          /* ARMED -> FAILSAFE because the link was lost (bus-off) */
} board_counters_t;

/* Realtime timing statistics (the HAL measures, the board stores and reports). */
typedef struct {
    uint32_t jitter_max_us;      /* max |wake-up - deadline| */
    uint64_t jitter_sum_us;
    uint32_t jitter_n;
    uint32_t exec_max_us;        /* max control-step execution time */
    uint32_t overruns;           /* periods missed (timer expired more than once) */
} board_timing_t;

/* Parameter table: protocol/parameters.toml is its one source. The build generates the enum
 * (BOARD_P_* indices, BOARD_NPARAMS) into build/generated/board_params.h and the table into
 * board_params_table.h (board.c). Values are raw int32 words (the core's raw formats, see
 * afsmc.h); SI value = raw * scale_div / (scale_mult * 2^exp2). */
typedef struct {
    const char *name;            /* <= 16 characters (MAVLink param_id) */
    const char *unit;            /* SI unit of the scaled value */
    int32_t min, max, def;       /* raw words, inclusive range */
    uint32_t scale_mult;         /* raw = SI * scale_mult / scale_div * 2^exp2 */
    uint32_t scale_div;
    int8_t exp2;
} board_param_info_t;

typedef enum {
    BOARD_PARAM_OK = 0, BOARD_PARAM_UNKNOWN = 1, BOARD_PARAM_RANGE = 2, BOARD_PARAM_ARMED = 3
} board_param_status_t;

typedef enum {
    BOARD_CMD_OK = 0, BOARD_CMD_REFUSED_CONFIG = 1, BOARD_CMD_UNKNOWN = 2, BOARD_CMD_ALREADY = 3
} board_cmd_status_t;

/* Value ranges of the inputs (raw words): what every link accepts; outside them an input is
 * dropped (BOARD_DROP_OUT_OF_RANGE), never clamped into use. */
#define BOARD_DEPTH_MIN_UM     (-10000000L)      /* -10 m (above the surface) */
#define BOARD_DEPTH_MAX_UM     (2000000000L)     /* 2000 m */
#define BOARD_VEL_MIN_UM_S     (-5000000L)       /* -5 m/s */
#define BOARD_VEL_MAX_UM_S     (5000000L)        /*  5 m/s */
#define BOARD_ACC_MIN_UM_S2    (-5000000L)       /* -5 m/s^2 */
#define BOARD_ACC_MAX_UM_S2    (5000000L)        /*  5 m/s^2 */

/* Inputs from the link. */
typedef struct { uint32_t seq; int32_t depth_um; int32_t velocity_um_s; } board_sample_t;
typedef struct {
    uint32_t seq; int32_t z_d_um; int32_t z_d_dot_um_s; int32_t z_d_ddot_um_s2; uint32_t time_us;
} board_setpoint_t;
/* Sensor mode's sample: d1 = d2 = 0 when no conversion ended in this period (what the ADC
 * reads before one ends); acc_valid 0 without an accelerometer word. */
typedef struct {
    uint32_t seq; uint32_t d1; uint32_t d2; int32_t acc_raw; bool acc_valid;
} board_sensor_t;
#define BOARD_ACC_RAW_MIN (-32768L)      /* the accelerometer's int16 word */
#define BOARD_ACC_RAW_MAX 32767L

/* Input modes (BOARD_P_MODE) */
#define BOARD_INPUT_STATE 0
#define BOARD_INPUT_SENSOR 1
/* ARM refusal details of the sensor mode (CMD_ACK detail; the core's are 1..15):
 * 101 PROM CRC, 102 density, 103 surface pressure, 110 + est_status_t, 120 + thr_status_t */
#define BOARD_DETAIL_PROM_CRC 101u
#define BOARD_DETAIL_DENSITY 102u
#define BOARD_DETAIL_SURFACE 103u
#define BOARD_DETAIL_EST 110u
#define BOARD_DETAIL_THR 120u

/* What one control step produced (the link publishes it). */
typedef struct {
    int32_t thrust_uN;           /* after the core's and the board's limits */
    uint32_t seq;                /* seq of the state sample used */
    uint8_t mode;
    bool limited, core_sat, setpoint_stale, forced_zero;
    uint32_t step;               /* steps since arm */
    int32_t s_q4, d_hat_uN, k_uN;
    bool publish_telemetry;      /* every BOARD_P_TELEM_DIV steps */
    /* sensor mode (sensor_mode false: state mode, the fields below unused) */
    bool sensor_mode;
    uint16_t esc_us;             /* the ESC command, 1100..1900 (1500 when thrust is forced 0) */
    bool esc_saturated;          /* u beyond the curve's end */
    bool baro_used;              /* a conversion corrected the estimate this step */
    int32_t depth_est_um, velocity_est_um_s;
} board_output_t;

/* Events a call may raise for the link to publish. */
#define BOARD_EV_MODE_CHANGED 0x01u
#define BOARD_EV_HEARTBEAT    0x02u

typedef struct {
    board_mode_t mode;
    board_clock_t clock;
    uint32_t seq_mask;           /* 2^seq_bits - 1 */
    int32_t param[BOARD_NPARAMS];
    afsmc_config_t cfg;
    afsmc_state_t core;
    bool sensor_mode;            /* BOARD_P_MODE at the last ARM */
    uint16_t prom[MS5837_PROM_WORDS];
    ms5837_depth_cfg_t depth_cfg;
    est_config_t est_cfg;
    est_state_t est;
    thr_config_t thr_cfg;
    sh_params_t sh_par;
    sh_state_t sh;
    bool sh_fresh;               /* sh_reset due at the first step after ARM (time valid) */
    int32_t est_depth_um;        /* the estimator's depth after the last step (est_valid) */
    bool est_valid;
    board_sensor_t sensor;
    board_counters_t cnt;
    board_timing_t timing;
    bool fault_watchdog, fault_config, fault_tx, fault_rx_overflow;
    uint8_t last_config_status;  /* afsmc_status_t of the last refused ARM */
    bool fault_bus_off;          /* the bus controller is bus-off (until it restarts) */
    bool fault_sensor;           /* the depth sensor was lost (FAILSAFE); cleared by ARM, DISARM */
    /* time */
    uint32_t now_us;
    bool time_valid;
    uint32_t last_sample_us;
    uint32_t last_hb_us;
    /* streams */
    bool have_sample, have_setpoint;
    board_sample_t sample;
    board_setpoint_t setpoint;
    bool sample_seq_valid, setpoint_seq_valid;
    uint32_t events;             /* BOARD_EV_* pending, cleared by board_take_events */
} board_t;

/* Defaults (parameter table defaults, DISARMED). seq_bits: 1..32 (8 on CAN). */
void board_init(board_t *b, board_clock_t clock, unsigned seq_bits);

/* A link whose sequence counters are wider than CAN's 8 bits sets its width (1..32). */
void board_set_seq_bits(board_t *b, unsigned seq_bits);

/* Parameter table (static, the same for every link). */
uint32_t board_param_count(void);
const board_param_info_t *board_param_info(uint32_t index);   /* NULL if out of table */
int32_t board_param_find(const char *name, uint32_t max_len); /* -1 if unknown; compares at
                                                                  most max_len characters */
board_param_status_t board_param_get(const board_t *b, uint32_t index, int32_t *value);
board_param_status_t board_param_set(board_t *b, uint32_t index, int32_t value);

/* Commands. On BOARD_CMD_REFUSED_CONFIG, *detail = the afsmc_status_t of the refusal. */
board_cmd_status_t board_arm(board_t *b, uint8_t *detail);
board_cmd_status_t board_disarm(board_t *b);
void board_clear_counters(board_t *b);

/* Time (BOARD_CLOCK_LOCAL): advances the clock, runs the watchdog and the heartbeat timer.
 * Ignored in BOARD_CLOCK_SIM (there the setpoint's time does this). */
void board_tick(board_t *b, uint32_t now_us);

/* Simulation time (BOARD_CLOCK_SIM, lockstep): the simulator's clock, which a faulted link
 * does not carry (it stands for the board's own oscillator). Moves the clock forward only
 * (an older time is ignored), runs the watchdog and the heartbeat timer. Ignored before the
 * first setpoint after ARM set the clock, and in BOARD_CLOCK_LOCAL. */
void board_on_sim_time(board_t *b, uint32_t now_us);

/* Bus errors (CAN error frames): counted; bus_off: the controller is off the bus, which is
 * link loss: ARMED -> FAILSAFE at once (thrust zero, counted in link_lost); restarted: the
 * controller is back on the bus (the fault flag clears; only a new ARM leaves FAILSAFE). */
void board_on_bus_error(board_t *b, bool bus_off, bool restarted);

/* Streams. They return BOARD_DROP_COUNT when accepted, else the reason the input was
 * dropped (already counted). A state sample accepted in lockstep is then stepped by the
 * link with board_step(). */
board_drop_t board_on_setpoint(board_t *b, const board_setpoint_t *sp);
board_drop_t board_on_sample(board_t *b, const board_sample_t *smp);
/* Sensor mode's sample (dropped as UNKNOWN_ID in the state mode, as the state sample is in
 * the sensor mode; OUT_OF_RANGE for a D1/D2 above 24 bits or an accelerometer word outside
 * int16). The same sequence stream as the state sample. */
board_drop_t board_on_sensor(board_t *b, const board_sensor_t *smp);
/* true if the board takes the sensor mode's input (BOARD_P_MODE, as of the last ARM; before
 * any ARM, the parameter) */
bool board_sensor_input(const board_t *b);

/* One control step on the latest sample and setpoint. Thrust zero unless ARMED with both. */
void board_step(board_t *b, board_output_t *out);

/* The answer to a repeated sample (lockstep: the host lost the THRUST): *o holds the last
 * step's output; a board no longer ARMED (watchdog, bus-off, a lost depth sensor, disarm
 * since) answers it with thrust zero, forced_zero, the ESC neutral and its mode now, never
 * the old thrust or pulse (found by fuzzing, tests/fuzz/regressions/can; the sensor sample's
 * resend on both links now goes through it too). */
void board_repeat_output(const board_t *b, board_output_t *o);

/* Counters fed by links. */
void board_count_drop(board_t *b, board_drop_t reason);
void board_count_drops(board_t *b, board_drop_t reason, uint32_t n);
void board_count_rx_ok(board_t *b);
void board_count_tx_failed(board_t *b);
void board_record_timing(board_t *b, uint32_t lateness_us, uint32_t exec_us, uint32_t missed);

/* Read access for the link adapters and the HALs: they never touch board_t's fields. */
typedef struct {
    board_mode_t mode;
    bool fault_watchdog, fault_config, fault_tx, fault_rx_overflow;
    bool clock_sim;              /* lockstep: the board's clock is the samples' time */
    uint8_t last_config_status;  /* afsmc_status_t of the last refused ARM (0: none) */
    uint32_t last_seq;           /* seq of the last accepted state sample */
    uint32_t now_us;             /* board time */
    bool fault_bus_off;          /* the bus controller is bus-off */
    bool fault_sensor;           /* the depth sensor was lost (sensor mode) */
} board_status_t;

board_mode_t board_mode(const board_t *b);
void board_get_status(const board_t *b, board_status_t *st);
const board_counters_t *board_counters(const board_t *b);
const board_timing_t *board_timing(const board_t *b);
uint32_t board_jitter_mean_us(const board_t *b);  /* 0 before any measurement */
uint32_t board_period_us(const board_t *b);       /* BOARD_P_PERIOD */

/* Refusals a link decides itself (a request the board layer never sees), counted here. */
void board_count_cmd_rejected(board_t *b);
void board_count_param_rejected(board_t *b);

/* sizeof(board_t), for host bindings that allocate one; sizeof(board_output_t), for a
 * binding's mirror of it to check itself against. */
uint32_t board_sizeof(void);
uint32_t board_output_sizeof(void);

/* Pending events (BOARD_EV_*), cleared. */
uint32_t board_take_events(board_t *b);

#ifdef __cplusplus
}
#endif

#endif /* TB_BOARD_H */
