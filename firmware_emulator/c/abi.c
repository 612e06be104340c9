/*
 * The runner's calling convention: one mailbox at a fixed SRAM address (0x20000000, section
 * .abi) holding the config, the reference descriptor, the state, the tick inputs and the
 * outputs. The runner packs them with Python's struct, calls b2_abi_core_step with LR at
 * b2_halt, and reads the state and outputs back. b2_abi_layout tells it the offsets.
 */
#include "b2core.h"

typedef struct {
    b2_core_cfg cfg;
    uint32_t ref_present; /* 0: the core gets ref = NULL (no valid reference) */
    b2_ref ref;
    b2_core_state state;
    b2_tick_inputs in;
    b2_tick_outputs out;
} b2_abi_block;

__attribute__((section(".abi"), used)) b2_abi_block b2_abi;

/* Offsets and sizes, for the runner to check against its struct formats. */
__attribute__((used)) const uint32_t b2_abi_layout[] = {
    offsetof(b2_abi_block, cfg),         sizeof(b2_core_cfg),
    offsetof(b2_abi_block, ref_present), sizeof(uint32_t),
    offsetof(b2_abi_block, ref),         sizeof(b2_ref),
    offsetof(b2_abi_block, state),       sizeof(b2_core_state),
    offsetof(b2_abi_block, in),          sizeof(b2_tick_inputs),
    offsetof(b2_abi_block, out),         sizeof(b2_tick_outputs),
};

void b2_abi_core_step(void)
{
    b2_core_step(&b2_abi.cfg, &b2_abi.state, &b2_abi.in, b2_abi.ref_present ? &b2_abi.ref : 0,
                 &b2_abi.out);
}

void b2_abi_core_init(void) { b2_core_init(&b2_abi.state); }
