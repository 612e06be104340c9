/*
 * The B2 flight computer's integer-only control core, in C11 for the Cortex-M4.
 *
 * One to one with the modules of firmware_emulator/core: every struct is the Python dataclass of the
 * same name (fields in the order the ABI packs them, see firmware_emulator/arm/abi.py), every
 * function the Python function of the same name. Steps update the state in place where the
 * Python returns a new frozen state; the tests compare both, field by field, bit for bit.
 *
 * Layouts are part of the ABI with the Unicorn runner: the _Static_asserts below pin them and
 * firmware_emulator/arm/abi.py packs the same bytes with struct.
 */
#ifndef B2_CORE_H
#define B2_CORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* ---- servo.py ---------------------------------------------------------------------- */
#define B2_SERVO_NEUTRAL_US 1500
#define B2_SERVO_MIN_US 1000
#define B2_SERVO_MAX_US 2000
#define B2_THROTTLE_OFF_US 1000
#define B2_THROTTLE_FULL_US 2000
#define B2_SERVO_US_PER_RAD_Q16 31291135 /* round(500 / (pi/3) * 2^16); a test checks it */
#define B2_THROTTLE_US_PER_UNIT_Q16 (1000 << 16)
#define B2_Q16_ONE (1 << 16)
#define B2_TIM3_ARR 19999

int32_t b2_angle_to_pulse_us(int32_t angle, int32_t direction, int32_t trim_us, int32_t min_us,
                             int32_t max_us, bool *clamped);
int32_t b2_throttle_to_pulse_us(int32_t throttle, int32_t max_us);
int32_t b2_pulse_to_ccr(int32_t pulse_us);
/* Fold servos (TIM4): open wing at 2000 us, FOLD_US_PER_M shorter per metre retracted. */
#define B2_FOLD_OPEN_US 2000
#define B2_FOLD_US_PER_M_Q16 744727273 /* round(1000 / 0.088 * 2^16); a test checks it */
#define B2_FOLD_OPEN_Q16 14418         /* round(0.22 * 2^16): the open wing, Q16.16 m */
int32_t b2_fold_to_pulse_us(int32_t retraction);

/* ---- pd.py ------------------------------------------------------------------------- */
typedef struct {
    int32_t kp_pitch, kd_pitch, kp_alt, kd_alt;
    int32_t tail_sign, tail_min, tail_max, tail_rot_max;
    int32_t trim_left_us, trim_right_us, servo_dir_left, servo_dir_right;
    int32_t servo_min_us, servo_max_us, rate_hz;
} b2_pd_cfg;

typedef struct {
    int32_t alt_prev;
    bool primed;
} b2_pd_state;

typedef struct {
    int32_t pitch_ref, alt_ref, tail_ff, pitch, pitch_rate, alt;
    int32_t pitch_rate_ref, climb_ref, tail_rot_ref;
} b2_pd_inputs;

typedef struct {
    int32_t tail_cmd, tail_rot_cmd, servo_left_us, servo_right_us, ccr_left, ccr_right;
    bool saturated;
} b2_mix_outputs;

typedef struct {
    int32_t pitch_err, alt_err, climb;
    b2_mix_outputs mix;
} b2_pd_outputs;

void b2_pd_reset(b2_pd_state *st, int32_t alt);
void b2_mix(const b2_pd_cfg *cfg, int32_t tail, int32_t tail_rot, b2_mix_outputs *m);
void b2_pd_step(const b2_pd_cfg *cfg, b2_pd_state *st, const b2_pd_inputs *in, b2_pd_outputs *out);

/* ---- lateral.py ------------------------------------------------------------------------ */
typedef struct {
    int32_t enable, kp_roll, kd_roll, kp_yaw, bank_corr_max, rot_gain, fold_gain, fold_min;
} b2_lateral_cfg;

typedef struct {
    int32_t roll_ref, yaw_ref, tail_rot_ref, retract_r_ref, retract_l_ref;
    int32_t roll, roll_rate, yaw, yaw_zero;
} b2_lateral_inputs;

typedef struct {
    int32_t yaw_rel, roll_err, yaw_err, bank, tail_rot, retract_r, retract_l;
} b2_lateral_outputs;

int32_t b2_fold_travel(const b2_lateral_cfg *cfg);
void b2_lateral_step(const b2_lateral_cfg *cfg, const b2_lateral_inputs *in,
                     b2_lateral_outputs *out);
void b2_lateral_feedforward(const b2_lateral_cfg *cfg, int32_t retract_r_ref,
                            int32_t retract_l_ref, int32_t *retract_r, int32_t *retract_l);

/* ---- trigger.py -------------------------------------------------------------------- */
typedef struct {
    int32_t threshold; /* Q16.16 m/s^2 */
    int32_t count;     /* consecutive samples, >= 1 */
} b2_trigger_cfg;

typedef struct {
    uint64_t fire_time_us;
    int32_t above;
    bool fired;
} b2_trigger_state;

void b2_trigger_init(b2_trigger_state *st);
bool b2_trigger_step(const b2_trigger_cfg *cfg, b2_trigger_state *st, int32_t acc_x,
                     uint64_t time_us);

/* ---- baro.py / baro_table.py ------------------------------------------------------- */
#define B2_PRESSURE_FRAC_BITS 20
#define B2_BARO_MAX_WINDOW 64

typedef struct {
    int32_t window;       /* 1..64 */
    int32_t zero_samples; /* >= 1 */
} b2_baro_cfg;

typedef struct {
    int64_t total;    /* running sum of buf[0..window) */
    int64_t zero_sum; /* sum of readings while zeroing */
    int32_t head, count, h_abs, h_filt, zero_n, h0, alt;
    bool in_range, zeroing, zeroed;
    int32_t buf[B2_BARO_MAX_WINDOW]; /* Python's tuple is buf[0..window) */
} b2_baro_state;

extern const int32_t b2_baro_table[];
extern const uint32_t b2_baro_table_len;
int32_t b2_altitude_from_pressure(int32_t p);
bool b2_pressure_in_range(int32_t p);
void b2_baro_init(b2_baro_state *st);
void b2_baro_start_zeroing(b2_baro_state *st);
int32_t b2_baro_step(const b2_baro_cfg *cfg, b2_baro_state *st, int32_t pressure);

/* ---- state_machine.py -------------------------------------------------------------- */
enum {
    B2_BOOT = 0, B2_IDLE = 1, B2_REFERENCE_LOADED = 2, B2_ARMED = 3,
    B2_FLYING = 4, B2_DONE = 5, B2_ABORT = 6
};
enum {
    B2_R_NONE = 0, B2_R_BOOT_NO_REFERENCE, B2_R_BOOT_WITH_REFERENCE, B2_R_REFERENCE_ACTIVATED,
    B2_R_REFERENCE_LOST, B2_R_ARMED, B2_R_DISARMED, B2_R_TRIGGERED, B2_R_REFERENCE_FINISHED,
    B2_R_PITCH_LIMIT, B2_R_DISARMED_IN_FLIGHT, B2_R_SENSOR_TIMEOUT, B2_R_CLEARED,
    B2_R_ROLL_LIMIT
};
/* Condition bits, in the order of the Conditions dataclass (COND_BIT). */
#define B2_C_BOOT_DONE (1u << 0)
#define B2_C_REFERENCE_VALID (1u << 1)
#define B2_C_ARM_REQUESTED (1u << 2)
#define B2_C_PREARM_OK (1u << 3)
#define B2_C_DISARM_REQUESTED (1u << 4)
#define B2_C_TRIGGERED (1u << 5)
#define B2_C_REFERENCE_FINISHED (1u << 6)
#define B2_C_PITCH_LIMIT (1u << 7)
#define B2_C_SENSOR_TIMEOUT (1u << 8)
#define B2_C_CLEAR_REQUESTED (1u << 9)
#define B2_C_ROLL_LIMIT (1u << 10)

typedef struct {
    uint8_t src, dst, reason, _pad;
    uint16_t need, forbid; /* condition bits that must hold / must not hold */
} b2_transition;

extern const b2_transition b2_transitions[];
extern const uint32_t b2_n_transitions;
uint32_t b2_next_state(uint32_t state, uint32_t mask, uint32_t *reason);

/* ---- prearm.py: failures as a bit mask, bit (code - 1) ----------------------------- */
#define B2_PF_NO_REFERENCE (1u << 0)
#define B2_PF_SENSORS_STALE (1u << 1)
#define B2_PF_BARO_OUT_OF_RANGE (1u << 2)
#define B2_PF_ACCEL_ABOVE_TRIGGER (1u << 3)
#define B2_PF_PITCH_OUTSIDE_LAUNCH_WINDOW (1u << 4)
#define B2_PF_NOT_READY (1u << 5)
#define B2_PF_LATERAL_OFF (1u << 6)
#define B2_PF_NO_ROLL_LIMIT (1u << 7)

uint32_t b2_prearm_checks(bool in_reference_loaded, bool reference_valid, bool sensors_ok,
                          bool baro_in_range, int32_t acc_x, int32_t trigger_threshold,
                          int32_t pitch, int32_t launch_pitch, int32_t pitch_window,
                          bool reference_lateral, bool lateral_enabled, int32_t roll_limit);

/* ---- reference.py: columns in RAM, NULL = a column of zeros ------------------------ */
typedef struct {
    uint32_t ref_id, sample_period_us, n_samples;
    uint32_t lateral; /* roll and yaw planned: the bank loop flies it */
    const int32_t *pitch, *alt, *tail, *throttle, *pitch_rate, *climb, *tail_rot;
    const int32_t *roll, *yaw, *retract_r, *retract_l; /* folds as retraction, Q16.16 m */
} b2_ref;

/* ---- controller.py ----------------------------------------------------------------- */
#define B2_FAULT_PITCH_LIMIT 1
#define B2_FAULT_SENSOR_TIMEOUT 2
#define B2_FAULT_DISARMED_IN_FLIGHT 16
#define B2_FAULT_ROLL_LIMIT 64

typedef struct {
    b2_pd_cfg pd;
    b2_trigger_cfg trigger;
    b2_baro_cfg baro;
    int32_t pitch_abort_limit, sensor_timeout_ticks, prearm_pitch_window;
    int32_t throttle_max_us, tick_us;
    b2_lateral_cfg lateral;
    int32_t roll_abort_limit;
} b2_core_cfg;

typedef struct {
    uint64_t ticks;
    uint64_t trigger_time_us;
    b2_trigger_state trigger;
    b2_baro_state baro;
    int32_t fc_state;
    uint32_t flight_ticks;
    int32_t stale_ticks;
    int32_t pitch, pitch_rate, acc_x;
    int32_t faults;
    b2_pd_state pd;
    int32_t roll, roll_rate, yaw, yaw_rate, yaw_zero;
    bool have_sensors;
} b2_core_state;

typedef struct {
    uint64_t time_us;
    int32_t pitch, pitch_rate, acc_x, pressure;
    int32_t roll, roll_rate, yaw, yaw_rate;
    bool sensor_fresh, arm_request, disarm_request, clear_request, boot_done;
} b2_tick_inputs;

typedef struct {
    uint64_t t_ref_ms;
    uint64_t trigger_time_us;
    int32_t state, prev_state, reason, faults;
    uint32_t prearm_failures; /* B2_PF_* mask */
    int32_t servo_left_us, servo_right_us, throttle_us, ccr_left, ccr_right, ccr_throttle;
    uint32_t ref_index;
    int32_t pitch_meas, pitch_ref, alt_meas, alt_ref, pitch_err, alt_err, tail_cmd, tail_rot_cmd;
    int32_t saturated;
    uint32_t trigger_time_ms;
    int32_t climb_meas;
    int32_t roll_meas, roll_ref, yaw_meas, yaw_rel, yaw_ref, roll_err, yaw_err, bank_cmd;
    int32_t fold_r_cmd, fold_l_cmd, servo_fold_r_us, servo_fold_l_us, ccr_fold_r, ccr_fold_l;
    bool armed, baro_zeroed, lateral_active;
} b2_tick_outputs;

void b2_core_init(b2_core_state *st);
void b2_core_step(const b2_core_cfg *cfg, b2_core_state *st, const b2_tick_inputs *in,
                  const b2_ref *ref, b2_tick_outputs *out);

/* ---- layout pins (abi.py packs exactly these) -------------------------------------- */
_Static_assert(sizeof(b2_pd_cfg) == 60, "b2_pd_cfg layout");
_Static_assert(sizeof(b2_pd_state) == 8, "b2_pd_state layout");
_Static_assert(sizeof(b2_trigger_state) == 16, "b2_trigger_state layout");
_Static_assert(sizeof(b2_baro_state) == 304, "b2_baro_state layout");
_Static_assert(offsetof(b2_baro_state, buf) == 48, "b2_baro_state.buf");
_Static_assert(sizeof(b2_lateral_cfg) == 32, "b2_lateral_cfg layout");
_Static_assert(sizeof(b2_lateral_inputs) == 36, "b2_lateral_inputs layout");
_Static_assert(sizeof(b2_lateral_outputs) == 28, "b2_lateral_outputs layout");
_Static_assert(sizeof(b2_core_cfg) == 132, "b2_core_cfg layout");
_Static_assert(sizeof(b2_core_state) == 400, "b2_core_state layout");
_Static_assert(offsetof(b2_core_state, baro) == 32, "b2_core_state.baro");
_Static_assert(offsetof(b2_core_state, fc_state) == 336, "b2_core_state.fc_state");
_Static_assert(offsetof(b2_core_state, have_sensors) == 392, "b2_core_state.have_sensors");
_Static_assert(sizeof(b2_tick_inputs) == 48, "b2_tick_inputs layout");
_Static_assert(sizeof(b2_tick_outputs) == 168, "b2_tick_outputs layout");
_Static_assert(offsetof(b2_tick_outputs, armed) == 164, "b2_tick_outputs.armed");
_Static_assert(sizeof(b2_ref) == 60, "b2_ref layout");

#endif /* B2_CORE_H */
