"""A minimal ELF32 little-endian reader: the loadable segments and the symbol table.

Enough to load the core's image the way a flash programmer would (segments at their load
address, ``p_paddr``), to find functions and data by name, and to disassemble it: the code
sections and the ARM mapping symbols (``$t`` Thumb code, ``$d`` data; AAELF32, "Mapping
symbols") that tell instructions from the literal pools between them, and ``.comment``
(which compiler made the image). No dependency beyond struct.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

_EHDR = struct.Struct("<16sHHIIIIIHHHHHH")
_PHDR = struct.Struct("<IIIIIIII")
_SHDR = struct.Struct("<IIIIIIIIII")
_SYM = struct.Struct("<IIIBBH")
PT_LOAD = 1
SHT_PROGBITS = 1
SHT_SYMTAB = 2
SHF_EXECINSTR = 0x4
EM_ARM = 40


class ElfFormatError(ValueError):
    """Not a 32-bit little-endian ARM ELF, or a truncated one."""


@dataclass(frozen=True, slots=True)
class Segment:
    paddr: int  # load address (flash for .text/.rodata/.data's initial image)
    vaddr: int
    data: bytes  # file bytes (p_filesz)
    memsz: int


@dataclass(frozen=True, slots=True)
class Symbol:
    name: str
    value: int  # address (Thumb functions have bit 0 set)
    size: int
    kind: int  # STT_* (1 object, 2 function)


@dataclass(frozen=True, slots=True)
class CodeSection:
    name: str
    addr: int
    data: bytes


@dataclass(frozen=True, slots=True)
class ElfImage:
    entry: int
    segments: tuple[Segment, ...]
    symbols: dict[str, Symbol]
    code: tuple[CodeSection, ...]  # SHF_EXECINSTR sections, in address order
    #: (address, "t" | "d" | "a"): where Thumb code, data or ARM code starts (sorted)
    mapping: tuple[tuple[int, str], ...]
    comment: str  # the .comment section: compiler and linker identification strings

    def addr(self, name: str) -> int:
        """Address of a symbol with the Thumb bit cleared; KeyError naming it if absent."""
        try:
            return self.symbols[name].value & ~1
        except KeyError:
            raise KeyError(f"symbol {name!r} not in the ARM core image") from None


def read_elf(path: Path) -> ElfImage:
    data = path.read_bytes()
    if len(data) < _EHDR.size or data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ElfFormatError(f"{path}: not a 32-bit little-endian ELF")
    (_, _, machine, _, entry, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum, shstrndx) = (
        _EHDR.unpack_from(data)
    )
    if machine != EM_ARM:
        raise ElfFormatError(f"{path}: e_machine {machine}, not ARM")
    segs = []
    for i in range(phnum):
        p_type, off, vaddr, paddr, filesz, memsz, _, _ = _PHDR.unpack_from(
            data, phoff + i * phentsize
        )
        if p_type == PT_LOAD and (filesz or memsz):
            segs.append(Segment(paddr, vaddr, data[off : off + filesz], memsz))
    shdrs = [_SHDR.unpack_from(data, shoff + i * shentsize) for i in range(shnum)]
    names_at = shdrs[shstrndx][4]
    code, comment = [], ""
    for sh in shdrs:
        sh_name, sh_type, flags, addr, off, size = sh[:6]
        name = _string(data, names_at + sh_name)
        if sh_type == SHT_PROGBITS and flags & SHF_EXECINSTR:
            code.append(CodeSection(name, addr, data[off : off + size]))
        elif name == ".comment":
            comment = " ".join(
                s.decode("ascii", "replace") for s in data[off : off + size].split(b"\0") if s
            )
    symbols: dict[str, Symbol] = {}
    mapping = []
    for sh in shdrs:
        if sh[1] != SHT_SYMTAB:
            continue
        off, size, link, entsize = sh[4], sh[5], sh[6], sh[9]
        str_off = shdrs[link][4]
        for k in range(size // entsize):
            name_off, value, sym_size, info, _, _ = _SYM.unpack_from(data, off + k * entsize)
            if not name_off:
                continue
            name = _string(data, str_off + name_off)
            kind = info & 0xF
            if name[:2] in ("$t", "$d", "$a") and name[2:3] in ("", "."):
                mapping.append((value, name[1]))
            elif name not in symbols or kind in (1, 2):
                symbols[name] = Symbol(name, value, sym_size, kind)
    code.sort(key=lambda c: c.addr)
    return ElfImage(entry, tuple(segs), symbols, tuple(code), tuple(sorted(mapping)), comment)


def _string(data: bytes, at: int) -> str:
    return data[at : data.index(b"\0", at)].decode("ascii", "replace")
