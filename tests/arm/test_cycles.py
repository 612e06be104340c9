"""The worst-case cycle model: per-instruction costs from the Cortex-M4 TRM, every instruction
of the image costed, and a tick's bound above its instruction count but far inside 1.8 M."""

from __future__ import annotations

import pytest

from firmware_emulator.arm.build import ArmBuild
from firmware_emulator.arm.core import ArmCore
from firmware_emulator.arm.cycles import FLASH_WAIT_STATES, CycleModel, instruction_bound
from firmware_emulator.arm.elf import read_elf
from firmware_emulator.core import core_init
from tests.arm.test_core_arm import _golden_flight


@pytest.mark.parametrize(
    ("mnemonic", "operands", "cycles"),
    [
        ("adds", "r0, #1", 1), ("moveq", "r3, #0", 1), ("qadd", "r0, r1, r2", 1),
        ("smmulr", "r0, r1, r2", 1), ("smull", "r0, r1, r2, r3", 1), ("mls", "r0, r1, r2, r3", 2),
        ("sdiv", "r0, r1, r2", 12), ("udiv", "r0, r1, r2", 12), ("ldr", "r0, [r1, #4]", 2),
        ("ldr.w", "pc, [sp], #4", 5), ("ldrd", "r0, r1, [r2]", 3), ("strd", "r0, r1, [r2]", 3),
        ("push", "{r4, r5, r6, lr}", 5), ("pop", "{r4, r5, r6, pc}", 8),
        ("stmdb", "sp!, {r4, r5, r6, r7, r8, lr}", 7), ("ldmia.w", "sp!, {r4-r9, pc}", 11),
        ("b.n", "8000170 <x>", 4), ("bls.n", "8000170 <x>", 4), ("bl", "800144c <y>", 4),
        ("bx", "lr", 4), ("cbz", "r3, 8000200 <z>", 4), ("tbh", "[pc, r3, lsl #1]", 5),
        ("it", "eq", 1),
    ],
)  # fmt: skip
def test_instruction_costs(mnemonic: str, operands: str, cycles: int) -> None:
    assert instruction_bound(mnemonic, operands) == cycles


def test_unknown_instruction_is_refused() -> None:
    with pytest.raises(ValueError, match="no cycle cost"):
        instruction_bound("vadd.f32", "s0, s1, s2")


def test_every_instruction_of_the_image_is_costed(arm_build: ArmBuild) -> None:
    listing = arm_build.disassembly.read_text()
    model = CycleModel(listing)  # raises on any mnemonic without a cost
    code_lines = [ln for ln in listing.splitlines() if ln.startswith(" 80") and "\t." not in ln]
    assert len(model.insns) == len(code_lines) > 1500


def test_block_bound_adds_flash_lines(arm_build: ArmBuild) -> None:
    model = CycleModel(arm_build.disassembly.read_text())
    image = read_elf(arm_build.elf)
    start = image.addr("b2_pulse_to_ccr")
    size = image.symbols["b2_pulse_to_ccr"].size
    insns = [model.insns[a] for a in range(start, start + size, 2) if a in model.insns]
    loads = sum(1 for _, m in insns if m.startswith(("ldr", "ldm", "pop")))
    lines = (start + size - 1) // 16 - start // 16 + 1
    expected = sum(c for c, _ in insns) + (loads + lines) * FLASH_WAIT_STATES
    assert model.block_bound(start, size) == expected


def test_tick_bound_between_instructions_and_budget(arm_build: ArmBuild) -> None:
    fl = _golden_flight("core_nominal.json")
    model = CycleModel(arm_build.disassembly.read_text())
    arm = ArmCore(image=read_elf(arm_build.elf), record=True, cycle_model=model)
    st = core_init(fl.cfg)
    for inp in fl.ticks:
        st, _ = arm.step(fl.cfg, st, inp, fl.ref)
    for n, c in zip(arm.tick_instructions, arm.tick_cycle_bounds, strict=True):
        assert n < c < 10 * n
    assert arm.max_cycle_bound < 1_800_000 // 100
