"""The control core in C, cross-compiled for the Cortex-M4 and run under Unicorn.

``core.ArmCore().step(cfg, state, inputs, ref)`` is a drop-in for
``firmware_emulator.core.core_step`` (see docs/arm_core.md); ``build.build()`` makes the cached
ELF; ``machine.ArmMachine`` is the emulated CPU; ``cycles.CycleModel`` a worst-case cycle bound.
"""
