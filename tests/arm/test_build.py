"""The cross-build and the image: toolchain choice (GCC preferred, zig from pip without it,
each on request), cache, missing-tool errors, the image naming its compiler, integer-only (no
VFP, no float helpers, no float in the sources), the disassembly against GNU objdump's, the
tables in flash equal the Python tables, memory map and mailbox layout, and the instruction
counter."""

from __future__ import annotations

import dataclasses
import re
import shutil
import struct
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from unicorn import UC_HOOK_BLOCK, UC_HOOK_CODE

from firmware_emulator.arm import build as arm_build_mod
from firmware_emulator.arm import toolchain as toolchain_mod
from firmware_emulator.arm.build import SRC_DIR, ArmBuild, build
from firmware_emulator.arm.core import ArmCore, check_layout
from firmware_emulator.arm.cycles import CycleModel
from firmware_emulator.arm.disasm import vfp_instructions
from firmware_emulator.arm.elf import ElfImage
from firmware_emulator.arm.machine import FLASH_BASE, SRAM_BASE, SRAM_SIZE, ArmMachine
from firmware_emulator.arm.toolchain import CrossCompilerNotFoundError, find_toolchain
from firmware_emulator.board import REF_STORE_BYTES
from firmware_emulator.core import CoreConfig, core_init
from firmware_emulator.core.baro import TABLE
from firmware_emulator.core.servo import SERVO_US_PER_RAD_Q16
from firmware_emulator.core.state_machine import COND_BIT, TRANSITIONS, _compile
from protocols.hil import SERVO_US_PER_RAD
from tests.arm.test_core_arm import _golden_flight

CONTROL_FUNCTIONS = (
    "b2_core_step", "b2_pd_step", "b2_mix", "b2_angle_to_pulse_us", "b2_throttle_to_pulse_us",
    "b2_trigger_step", "b2_baro_step", "b2_altitude_from_pressure", "b2_next_state",
    "b2_prearm_checks",
)  # fmt: skip


@pytest.fixture
def fake_gcc(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An executable named like GCC that $B2_ARM_GCC points at: GCC is "installed"."""
    path = tmp_path / "fake-arm-none-eabi-gcc"
    path.write_text("#!/bin/sh\nexit 1\n")
    path.chmod(0o755)
    monkeypatch.setenv("B2_ARM_GCC", str(path))
    monkeypatch.delenv("B2_ARM_TOOLCHAIN", raising=False)
    return path


def test_gcc_is_preferred_where_installed(fake_gcc: Path) -> None:
    tc = find_toolchain()
    assert tc.name == "gcc" and tc.binary == fake_gcc
    assert "-mgeneral-regs-only" in tc.cflags and "-lgcc" in tc.link


def test_zig_when_gcc_is_absent(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("B2_ARM_GCC", "arm-none-eabi-gcc-not-installed")
    monkeypatch.delenv("B2_ARM_TOOLCHAIN", raising=False)
    tc = find_toolchain()
    assert tc.name == "zig" and tc.driver[1:] == ("cc",)
    assert tc.binary == toolchain_mod.zig_binary() and tc.binary.name == "zig"
    assert {"-target", "thumb-freestanding-eabihf", "-mcpu=cortex_m4", "-fwrapv"} <= set(tc.cflags)


def test_zig_on_request_ignores_an_installed_gcc(
    fake_gcc: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert find_toolchain("zig").name == "zig"
    monkeypatch.setenv("B2_ARM_TOOLCHAIN", "zig")
    assert find_toolchain().name == "zig"
    monkeypatch.setenv("B2_ARM_TOOLCHAIN", "gcc")
    assert find_toolchain().binary == fake_gcc


def test_missing_cross_compiler_names_the_tool(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("B2_ARM_GCC", "arm-none-eabi-gcc-not-installed")
    monkeypatch.setenv("B2_ARM_TOOLCHAIN", "gcc")  # insists on GCC: no fallback to zig
    with pytest.raises(CrossCompilerNotFoundError) as exc:
        build()
    msg = str(exc.value)
    assert "arm-none-eabi-gcc-not-installed not found" in msg
    assert "apt-get install gcc-arm-none-eabi" in msg
    assert isinstance(exc.value, FileNotFoundError)


def test_no_compiler_at_all_names_both_and_how_to_get_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("B2_ARM_GCC", "arm-none-eabi-gcc-not-installed")
    monkeypatch.delenv("B2_ARM_TOOLCHAIN", raising=False)
    monkeypatch.setattr(toolchain_mod, "zig_binary", lambda: None)
    with pytest.raises(CrossCompilerNotFoundError) as exc:
        build()
    msg = str(exc.value)
    assert "apt-get install gcc-arm-none-eabi" in msg and "pip install ziglang" in msg
    with pytest.raises(CrossCompilerNotFoundError, match="pip install ziglang"):
        find_toolchain("zig")
    monkeypatch.setenv("B2_ARM_TOOLCHAIN", "clang")
    with pytest.raises(CrossCompilerNotFoundError, match="unknown ARM toolchain 'clang'"):
        find_toolchain()


def test_second_build_is_a_cache_hit(arm_build: ArmBuild) -> None:
    mtime = arm_build.elf.stat().st_mtime_ns
    again = build(toolchain=find_toolchain(arm_build.toolchain))
    assert again == arm_build  # same paths, key and compiler
    assert again.elf.stat().st_mtime_ns == mtime  # not rebuilt
    assert arm_build.key[:32] == arm_build.elf.parent.name


def test_cache_key_follows_the_sources_flags_and_compiler() -> None:
    tc = find_toolchain("zig")
    header = arm_build_mod.baro_table_header()
    k1 = arm_build_mod.cache_key(tc, header)
    assert arm_build_mod.cache_key(tc, header + " ") != k1  # the table is part of the key
    assert (
        arm_build_mod.cache_key(dataclasses.replace(tc, cflags=(*tc.cflags, "-DX")), header) != k1
    )
    assert arm_build_mod.cache_key(dataclasses.replace(tc, name="gcc"), header) != k1


def test_build_goes_to_the_configured_cache(
    arm_build: ArmBuild, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("B2GS_ARM_CACHE", str(tmp_path))
    b = build(toolchain=find_toolchain(arm_build.toolchain))
    assert b.elf.is_relative_to(tmp_path) and b.elf.exists() and b.disassembly.exists()
    assert b.elf.read_bytes() == arm_build.elf.read_bytes()  # the build is reproducible
    assert (b.elf.parent / "toolchain.txt").read_text().strip() == b.compiler
    assert "b2_core_step" in (b.elf.parent / "core.map").read_text()  # the linker's map
    assert not list(tmp_path.glob(".build-*"))  # no temporary left behind
    assert not list(SRC_DIR.glob("*.elf")) and not (SRC_DIR / "baro_table.h").exists()


def test_the_image_names_the_compiler_that_made_it(
    arm_build: ArmBuild, arm_image: ElfImage
) -> None:
    """ArmBuild says which compiler it used, and the ELF's own .comment agrees: the zig
    build really is clang's, with no GCC object in it."""
    if arm_build.toolchain == "zig":
        assert re.fullmatch(r"zig cc 0\.\d+\.\d+ \(clang \d+\.\d+\.\d+\)", arm_build.compiler)
        assert "clang version" in arm_image.comment and "LLD" in arm_image.comment
        assert "GCC" not in arm_image.comment
    else:
        assert arm_build.compiler.startswith("arm-none-eabi-gcc ")
        assert "GCC: (" in arm_image.comment and "clang" not in arm_image.comment


def test_no_vfp_instruction_anywhere_in_the_image(arm_build: ArmBuild) -> None:
    listing = arm_build.disassembly.read_text()
    for fn in CONTROL_FUNCTIONS:  # the control functions are really in the listing
        assert re.search(rf"^[0-9a-f]+ <{fn}>:$", listing, re.MULTILINE), fn
    assert vfp_instructions(listing) == []
    # the detector itself finds what GCC emits when it moves 64-bit data through d7
    fake = " 80000e0:\ted9f 7b0d \tvldr\td7, [pc, #52]\n 80000e8:\ted80 7b00 \tvstr\td7, [r0]\n"
    assert len(vfp_instructions(fake)) == 2


def test_disassembly_agrees_with_gnu_objdump(arm_build: ArmBuild) -> None:
    """core.dis (Capstone) and GNU objdump find the same instructions at the same addresses,
    literal pools left out by both, and the cycle model costs every one the same from
    either listing."""
    objdump = shutil.which("arm-none-eabi-objdump")
    if objdump is None:
        pytest.skip("arm-none-eabi-objdump not installed: no second disassembler to compare")
    gnu = subprocess.run(
        [objdump, "-d", str(arm_build.elf)], capture_output=True, text=True, check=True
    ).stdout
    ours, theirs = CycleModel(arm_build.disassembly.read_text()), CycleModel(gnu)
    assert ours.insns.keys() == theirs.insns.keys() and len(ours.insns) > 1500
    cost = {a: c for a, (c, _) in ours.insns.items()}
    assert cost == {a: c for a, (c, _) in theirs.insns.items()}
    assert vfp_instructions(gnu) == []


def test_no_soft_float_helpers_linked(arm_image: ElfImage) -> None:
    floaty = [n for n in arm_image.symbols if re.match(r"__aeabi_[fd]|__\w*[sd]f\d", n)]
    assert floaty == []
    assert "__aeabi_ldivmod" in arm_image.symbols  # 64-bit division does come from libgcc


def _strip_comments(src: str) -> str:
    return re.sub(r"/\*.*?\*/|//[^\n]*", "", src, flags=re.DOTALL)


def test_c_sources_have_no_float_types() -> None:
    for path in sorted(SRC_DIR.glob("*.[ch]")):
        code = _strip_comments(path.read_text())
        assert not re.search(r"\b(float|double)\b|\d\.\d*[fF]?\b", code), path.name


def test_baro_table_in_flash_is_the_python_table(arm_image: ElfImage) -> None:
    m = ArmMachine(arm_image)
    sym = arm_image.symbols["b2_baro_table"]
    assert sym.size == 4 * len(TABLE)
    assert FLASH_BASE <= sym.value < FLASH_BASE + 2 * 1024 * 1024  # const: in flash
    assert struct.unpack(f"<{len(TABLE)}i", m.symbol_bytes("b2_baro_table")) == TABLE
    (n,) = struct.unpack("<I", m.symbol_bytes("b2_baro_table_len"))
    assert n == len(TABLE) == 901


def test_transition_table_in_flash_is_the_python_table(arm_image: ElfImage) -> None:
    m = ArmMachine(arm_image)
    (n,) = struct.unpack("<I", m.symbol_bytes("b2_n_transitions"))
    rows = [struct.unpack_from("<BBBxHH", m.symbol_bytes("b2_transitions"), 8 * k)
            for k in range(n)]  # fmt: skip
    assert n == len(TRANSITIONS)
    expected = []
    by_state = _compile(TRANSITIONS)
    for t in TRANSITIONS:  # table order; _compile gives (need, forbid) per source state
        need = sum(COND_BIT[c] for c in t.when)
        forbid = sum(COND_BIT[c] for c in t.unless)
        assert (need, forbid, t.dst, t.reason) in by_state[int(t.src)]
        expected.append((int(t.src), int(t.dst), int(t.reason), need, forbid))
    assert rows == expected


def test_servo_constant_matches_protocols_hil() -> None:
    code = (SRC_DIR / "b2core.h").read_text()
    (value,) = re.findall(r"#define B2_SERVO_US_PER_RAD_Q16 (\d+)", code)
    assert int(value) == SERVO_US_PER_RAD_Q16 == round(SERVO_US_PER_RAD * 65536)


def test_memory_map_and_mailbox(arm_image: ElfImage) -> None:
    m = ArmMachine(arm_image)
    assert arm_image.addr("b2_abi") == SRAM_BASE  # the mailbox sits at a fixed address
    assert arm_image.symbols["_estack"].value == SRAM_BASE + SRAM_SIZE == 0x2003_0000
    store, end = arm_image.addr("b2_ref_store"), arm_image.addr("b2_ref_store_end")
    assert end - store == REF_STORE_BYTES and store > SRAM_BASE and end <= 0x2003_0000 - 8192
    sp0, reset = struct.unpack("<II", m.flash_bytes(FLASH_BASE, 8))  # vector table
    assert sp0 == 0x2003_0000 and reset == arm_image.symbols["b2_reset"].value | 1
    offsets = check_layout(m)
    assert offsets["cfg"] == 0 and offsets["state"] % 8 == 0


def test_block_counter_counts_every_issued_instruction(arm_image: ElfImage) -> None:
    """The block hook's count equals a per-instruction hook's, plus exactly the instructions
    inside IT blocks whose condition failed (the code hook skips those; the M4 still spends an
    issue cycle on each)."""
    fl = _golden_flight("core_nominal.json")
    arm = ArmCore(image=arm_image)
    m = arm.machine
    seen: list[int] = []
    blocks: list[tuple[int, int]] = []
    m.uc.hook_add(UC_HOOK_CODE, lambda uc, a, s, u: seen.append(a))
    m.uc.hook_add(UC_HOOK_BLOCK, lambda uc, a, s, u: blocks.append((a, s)))
    st = core_init(CoreConfig())
    for inp in fl.ticks[:60]:
        seen.clear()
        blocks.clear()
        st, _ = arm.step(fl.cfg, st, inp, fl.ref)
        it_shadow = _it_shadow(m, blocks)
        issued = [a for b in blocks for a in _insn_addrs(m, *b)]
        assert len(issued) == arm.last_instructions
        skipped = Counter(issued)
        skipped.subtract(Counter(seen))
        assert min(skipped.values()) >= 0  # the code hook saw a sub-multiset
        assert {a for a, k in skipped.items() if k} <= it_shadow


def _insn_addrs(m: ArmMachine, addr: int, size: int) -> list[int]:
    out, off = [], addr
    while off < addr + size:
        out.append(off)
        (hw,) = struct.unpack("<H", m.flash_bytes(off, 2))
        off += 4 if (hw >> 11) in (0b11101, 0b11110, 0b11111) else 2
    return out


def _it_shadow(m: ArmMachine, blocks: list[tuple[int, int]]) -> set[int]:
    """Addresses of the instructions governed by an IT instruction in the executed blocks."""
    shadow: set[int] = set()
    for b in blocks:
        addrs = _insn_addrs(m, *b)
        for i, a in enumerate(addrs):
            (hw,) = struct.unpack("<H", m.flash_bytes(a, 2))
            if hw & 0xFF00 == 0xBF00 and hw & 0xF:
                mask = hw & 0xF
                n = 4 - (mask & -mask).bit_length() + 1
                shadow.update(addrs[i + 1 : i + 1 + n])
    return shadow
