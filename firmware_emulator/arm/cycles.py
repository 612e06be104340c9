"""A pessimistic Cortex-M4 cycle bound for the code Unicorn executed.

Unicorn counts instructions, not cycles. This model gives every executed instruction its
worst-case cost from the Cortex-M4 Technical Reference Manual (r0p1, table 3-1, "Cortex-M4
instruction set summary") and charges the STM32F429's flash as if the ART accelerator never
hit: 5 wait states at 180 MHz (RM0090, table 11, 2.7-3.6 V) for every 16-byte flash line a
block touches and for every load (literal pools and the barometer table are in flash; the
state is in SRAM, so this overcharges). The result is an upper bound, not an estimate:
a real tick takes fewer cycles.

Worst cases used (P = pipeline refill, 1..3, taken as 3):

* data processing, MUL, SMULL/UMULL/SMLAL, SMMUL(R), QADD/QSUB, SSAT/USAT, IT, NOP: 1
* MLA/MLS: 2;  SDIV/UDIV: 12 (2..12, early termination not assumed)
* LDR/STR (any size, any addressing): 2;  LDRD/STRD: 3;  LDM/STM/PUSH/POP: 1 + N
* B, BL, BX, BLX, CBZ/CBNZ: 1 + P (every branch taken);  TBB/TBH: 2 + P
* a load or POP that writes the PC: its cost + P
"""

from __future__ import annotations

import re

FLASH_WAIT_STATES = 5  # 180 MHz, 2.7-3.6 V (RM0090)
PIPELINE_REFILL = 3  # worst case of P
FLASH_LINE = 16  # bytes per ART line / flash read (128 bits)

_LINE = re.compile(
    r"^[ \t]*([0-9a-f]+):[ \t]+((?:[0-9a-f]{4} ?){1,2})[ \t]+([a-z][a-z0-9.]*)[ \t]*([^;@\n]*)",
    re.MULTILINE,
)
_COND = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
         "gt", "le", "al")  # fmt: skip
_BRANCH = re.compile(r"^(?:b|bl|bx|blx)(?:" + "|".join(_COND) + r")?$")
_ONE = {
    "adc", "add", "addw", "adr", "and", "asr", "bfc", "bfi", "bic", "clz", "cmn", "cmp", "eor",
    "it", "ite", "itt", "itee", "itet", "itte", "ittt", "iteee", "iteet", "itete", "itett",
    "ittee", "ittet", "ittte", "itttt", "lsl", "lsr", "mov", "movw", "movt", "mul", "mvn", "neg",
    "nop", "orn", "orr", "qadd", "qsub", "rbit", "rev", "ror", "rrx", "rsb", "sbc", "sbfx", "smmul",
    "smmulr", "smull", "smlal", "ssat", "sub", "subw", "sxtb", "sxth", "teq", "tst", "ubfx",
    "umull", "umlal", "usat", "uxtb", "uxth", "sel", "mla", "mls", "sdiv", "udiv", "bkpt",
}  # fmt: skip


def _base(m: str) -> str:
    """The data-processing mnemonic without a condition code or the flag-setting S."""
    cands = [m]
    if len(m) > 2 and m[-2:] in _COND:
        cands.append(m[:-2])
    cands += [c[:-1] for c in list(cands) if c.endswith("s")]
    return next((c for c in cands if c in _ONE), m)


def instruction_bound(mnemonic: str, operands: str) -> int:
    """Worst-case cycles of one instruction (without flash wait states)."""
    m = mnemonic.split(".", maxsplit=1)[0]
    writes_pc = bool(re.match(r"^\s*pc\b", operands)) or ("pc}" in operands.replace(" ", ""))
    p = PIPELINE_REFILL
    if m.startswith(("push", "pop", "ldm", "stm")):
        regs = operands[operands.find("{") + 1 : operands.find("}")]
        n = sum(_count_regs(r) for r in regs.split(",") if r.strip())
        return 1 + n + (p if m.startswith(("pop", "ldm")) and writes_pc else 0)
    if m.startswith(("ldrd", "strd")):
        return 3
    if m.startswith(("ldr", "str")):
        return 2 + (p if m.startswith("ldr") and writes_pc else 0)
    if m.startswith(("tbb", "tbh")):
        return 2 + p
    if m in ("cbz", "cbnz") or _BRANCH.match(m):
        return 1 + p
    base = _base(m)
    if base in ("sdiv", "udiv"):
        return 12
    if base in ("mla", "mls"):
        return 2
    if base in _ONE:
        return 1 + (p if writes_pc else 0)
    raise ValueError(f"no cycle cost for {mnemonic!r} {operands!r}")


def _count_regs(item: str) -> int:
    item = item.strip()
    if "-" in item:
        a, b = (int(x.strip()[1:]) for x in item.split("-"))
        return b - a + 1
    return 1


class CycleModel:
    """Per-block worst-case cycles from the image's listing (``core.dis``, objdump's layout)."""

    def __init__(self, listing: str) -> None:
        self.insns: dict[int, tuple[int, str]] = {}  # address -> (cycles, mnemonic)
        for m in _LINE.finditer(listing):
            addr, mnem, ops = int(m.group(1), 16), m.group(3), m.group(4)
            if mnem.startswith("."):
                continue
            self.insns[addr] = (instruction_bound(mnem, ops), mnem)
        self._blocks: dict[tuple[int, int], int] = {}

    def block_bound(self, address: int, size: int) -> int:
        """Cycles of one execution of the block [address, address + size), worst case."""
        key = (address, size)
        c = self._blocks.get(key)
        if c is None:
            c = 0
            for a in range(address, address + size, 2):
                ins = self.insns.get(a)
                if ins is not None:
                    c += ins[0]
                    if ins[1].startswith(("ldr", "ldm", "pop", "tbb", "tbh")):
                        c += FLASH_WAIT_STATES  # as if the data came from flash, uncached
            first, last = address // FLASH_LINE, (address + size - 1) // FLASH_LINE
            c += (last - first + 1) * FLASH_WAIT_STATES  # every line fetched, no ART hit
            self._blocks[key] = c
        return c
