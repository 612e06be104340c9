/*
 * state_machine.py: the transition table as data; b2_next_state is pure.
 * Rows in the Python TRANSITIONS order; the tests read this array out of the ELF and compare
 * it with the Python table row by row, and run all 7 x 2048 (state, conditions) pairs.
 */
#include "b2core.h"

#define ROW(s, need, forbid, d, r) {(s), (d), (r), 0, (need), (forbid)}
#define BOOT B2_C_BOOT_DONE
#define REF B2_C_REFERENCE_VALID
#define ARM B2_C_ARM_REQUESTED
#define PREARM B2_C_PREARM_OK
#define DISARM B2_C_DISARM_REQUESTED
#define TRIG B2_C_TRIGGERED
#define FIN B2_C_REFERENCE_FINISHED
#define PITCH B2_C_PITCH_LIMIT
#define TIMEOUT B2_C_SENSOR_TIMEOUT
#define CLEAR B2_C_CLEAR_REQUESTED
#define ROLL B2_C_ROLL_LIMIT

const b2_transition b2_transitions[] = {
    ROW(B2_BOOT, BOOT, REF, B2_IDLE, B2_R_BOOT_NO_REFERENCE),
    ROW(B2_BOOT, BOOT | REF, 0, B2_REFERENCE_LOADED, B2_R_BOOT_WITH_REFERENCE),
    ROW(B2_IDLE, REF, 0, B2_REFERENCE_LOADED, B2_R_REFERENCE_ACTIVATED),
    ROW(B2_REFERENCE_LOADED, 0, REF, B2_IDLE, B2_R_REFERENCE_LOST),
    ROW(B2_REFERENCE_LOADED, REF | ARM | PREARM, 0, B2_ARMED, B2_R_ARMED),
    ROW(B2_ARMED, 0, REF, B2_IDLE, B2_R_REFERENCE_LOST),
    ROW(B2_ARMED, REF | DISARM, 0, B2_REFERENCE_LOADED, B2_R_DISARMED),
    ROW(B2_ARMED, REF | TIMEOUT, DISARM, B2_ABORT, B2_R_SENSOR_TIMEOUT),
    ROW(B2_ARMED, REF | TRIG, DISARM | TIMEOUT, B2_FLYING, B2_R_TRIGGERED),
    ROW(B2_FLYING, DISARM, 0, B2_ABORT, B2_R_DISARMED_IN_FLIGHT),
    ROW(B2_FLYING, 0, DISARM | REF, B2_ABORT, B2_R_REFERENCE_LOST),
    ROW(B2_FLYING, REF | PITCH, DISARM, B2_ABORT, B2_R_PITCH_LIMIT),
    ROW(B2_FLYING, REF | ROLL, DISARM | PITCH, B2_ABORT, B2_R_ROLL_LIMIT),
    ROW(B2_FLYING, REF | TIMEOUT, DISARM | PITCH | ROLL, B2_ABORT, B2_R_SENSOR_TIMEOUT),
    ROW(B2_FLYING, REF | FIN, DISARM | PITCH | ROLL | TIMEOUT, B2_DONE, B2_R_REFERENCE_FINISHED),
    ROW(B2_DONE, CLEAR, REF, B2_IDLE, B2_R_CLEARED),
    ROW(B2_DONE, CLEAR | REF, 0, B2_REFERENCE_LOADED, B2_R_CLEARED),
    ROW(B2_ABORT, CLEAR, REF, B2_IDLE, B2_R_CLEARED),
    ROW(B2_ABORT, CLEAR | REF, 0, B2_REFERENCE_LOADED, B2_R_CLEARED),
};
const uint32_t b2_n_transitions = sizeof b2_transitions / sizeof b2_transitions[0];

uint32_t b2_next_state(uint32_t state, uint32_t mask, uint32_t *reason)
{
    for (uint32_t k = 0; k < b2_n_transitions; k++) {
        const b2_transition *t = &b2_transitions[k];
        if (t->src == state && (mask & t->need) == t->need && !(mask & t->forbid)) {
            *reason = t->reason;
            return t->dst;
        }
    }
    *reason = B2_R_NONE;
    return state;
}
