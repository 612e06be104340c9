"""The core image's disassembly, by Capstone, laid out like ``objdump -d``.

One disassembler for every toolchain (zig ships no objdump): the listing is what the build's
integer-only check (:func:`vfp_instructions`) and the cycle model
(:class:`firmware_emulator.arm.cycles.CycleModel`) read, and what a person reads in
``core.dis``. Code and data are told apart by the ELF's mapping symbols (``$t`` Thumb code,
``$d`` data), as objdump does, so a literal pool between two functions is printed as
``.word`` and never decoded as instructions. Where GNU objdump is installed, a test checks
that both disassemblers find the same instructions at the same addresses, at the same cost.

Line format, as objdump's::

    08000070 <b2_abi_core_init>:
     8000070:\t4801      \tldr\tr0, [pc, #4]
     8000078:\t20000090 \t.word\t0x20000090
"""

from __future__ import annotations

import re

import capstone

from firmware_emulator.arm.elf import CodeSection, ElfImage

#: Thumb-2 VFP / Advanced SIMD mnemonics all start with "v" (vmov, vldr, vpush, vcvt, ...).
_VFP = re.compile(r"^\s*[0-9a-f]+:\s+(?:[0-9a-f]{4}\s?){1,2}\s+(v[a-z0-9.]+)\b", re.MULTILINE)


def vfp_instructions(listing: str) -> list[str]:
    """Lines of a listing (this module's or ``objdump -d``'s) that hold a VFP/SIMD instruction."""
    return [m.group(0).strip() for m in _VFP.finditer(listing)]


def listing(image: ElfImage) -> str:
    """The disassembly of every code section of ``image``, objdump style."""
    md = capstone.Cs(capstone.CS_ARCH_ARM, capstone.CS_MODE_THUMB | capstone.CS_MODE_MCLASS)
    labels = {
        s.value & ~1: name for name, s in sorted(image.symbols.items()) if s.kind == 2 and s.size
    }
    out = []
    for sec in image.code:
        out.append(f"\nDisassembly of section {sec.name}:")
        for start, end, kind in _runs(sec, image.mapping):
            if kind == "t":
                out += _code(md, sec, start, end, labels)
            else:
                out += _data(sec, start, end, labels)
    return "\n".join(out) + "\n"


def _runs(sec: CodeSection, mapping: tuple[tuple[int, str], ...]) -> list[tuple[int, int, str]]:
    """``(start, end, kind)`` stretches of the section, from the mapping symbols inside it."""
    end = sec.addr + len(sec.data)
    marks = [(a, k) for a, k in mapping if sec.addr <= a < end]
    if not marks or marks[0][0] != sec.addr:
        marks.insert(0, (sec.addr, "d"))  # no mapping symbol yet: data, as objdump assumes
    bounds = [a for a, _ in marks[1:]] + [end]
    return [(a, b, k) for (a, k), b in zip(marks, bounds, strict=True) if b > a]


def _label(labels: dict[int, str], addr: int) -> list[str]:
    name = labels.get(addr)
    return [] if name is None else ["", f"{addr:08x} <{name}>:"]


def _code(
    md: capstone.Cs, sec: CodeSection, start: int, end: int, labels: dict[int, str]
) -> list[str]:
    """Thumb instructions from ``start`` to ``end``, one Capstone pass per stretch (so the
    conditions of an IT block's instructions are known); a halfword that is no instruction
    is shown as ``.short`` and decoding goes on after it, as objdump does."""
    lines: list[str] = []
    addr = start
    while addr < end:
        for ins in md.disasm(sec.data[addr - sec.addr : end - sec.addr], addr):
            lines += _label(labels, ins.address)
            raw = bytes(ins.bytes)
            halves = (int.from_bytes(raw[i : i + 2], "little") for i in range(0, len(raw), 2))
            hexes = " ".join(f"{h:04x}" for h in halves).ljust(9)
            text = f"{ins.mnemonic}\t{ins.op_str}" if ins.op_str else ins.mnemonic
            lines.append(f" {ins.address:7x}:\t{hexes} \t{text}")
            addr = ins.address + ins.size
        if addr < end:
            lines += _label(labels, addr)
            hw = int.from_bytes(sec.data[addr - sec.addr : addr - sec.addr + 2], "little")
            lines.append(f" {addr:7x}:\t{hw:04x}      \t.short\t0x{hw:04x}")
            addr += 2
    return lines


def _data(sec: CodeSection, start: int, end: int, labels: dict[int, str]) -> list[str]:
    lines = []
    addr = start
    while addr < end:
        lines += _label(labels, addr)
        size = 4 if end - addr >= 4 and addr % 4 == 0 else (2 if end - addr >= 2 else 1)
        value = int.from_bytes(sec.data[addr - sec.addr : addr - sec.addr + size], "little")
        directive = {4: ".word", 2: ".short", 1: ".byte"}[size]
        lines.append(f" {addr:7x}:\t{value:0{2 * size}x} \t{directive}\t0x{value:0{2 * size}x}")
        addr += size
    return lines
