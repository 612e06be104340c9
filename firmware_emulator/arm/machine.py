"""The emulated STM32F429 CPU for the C core: Unicorn in Thumb + M-class mode, Cortex-M4.

Memory map (the part's): 2 MB flash at 0x08000000 (the ELF's load image), 192 KB contiguous
SRAM at 0x20000000 (SRAM1 112 KB + SRAM2 16 KB + SRAM3 64 KB; stack at its top). For the batch
tests only, ``sdram=True`` also maps 8 MB at 0xD0000000, the F429's FMC SDRAM bank 2 window,
for case and result arrays; the control core never touches it.

A call sets r0-r3 and LR = ``b2_halt`` (a loop in flash) and runs until the PC gets there.
With ``count_instructions=True`` a block hook adds up the instructions of every translation
block executed (a Thumb block's instruction count is decoded once from the flash bytes and
cached), which is exact for straight-line blocks (Unicorn ends a block at every branch) and
much cheaper than a per-instruction hook. A call that reaches ``b2_fault`` (every fault
vector), touches unmapped memory or exceeds its instruction limit raises :class:`ArmFaultError`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from unicorn import UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_CODE, UC_MODE_MCLASS, UC_MODE_THUMB, Uc
from unicorn import UcError as _UcError
from unicorn import arm_const as _arm

from firmware_emulator.arm.elf import ElfImage

FLASH_BASE = 0x0800_0000
FLASH_SIZE = 2 * 1024 * 1024
SRAM_BASE = 0x2000_0000
SRAM_SIZE = 192 * 1024
SDRAM_BASE = 0xD000_0000
SDRAM_SIZE = 8 * 1024 * 1024

_ARG_REGS = (_arm.UC_ARM_REG_R0, _arm.UC_ARM_REG_R1, _arm.UC_ARM_REG_R2, _arm.UC_ARM_REG_R3)
_M32 = 0xFFFF_FFFF


class ArmFaultError(RuntimeError):
    """The ARM code did not return normally (fault vector, bad access, runaway loop)."""


class ArmMachine:
    """One emulated Cortex-M4 with the core's image loaded and its reset handler run."""

    def __init__(
        self,
        image: ElfImage,
        *,
        count_instructions: bool = False,
        sdram: bool = False,
        block_cycles: Callable[[int, int], int] | None = None,
    ) -> None:
        self.image = image
        uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(_arm.UC_CPU_ARM_CORTEX_M4)  # unicorn >= 2.1 (pyproject.toml)
        uc.mem_map(FLASH_BASE, FLASH_SIZE)
        uc.mem_map(SRAM_BASE, SRAM_SIZE)
        if sdram:
            uc.mem_map(SDRAM_BASE, SDRAM_SIZE)
        self._flash = bytearray(FLASH_SIZE)
        for seg in image.segments:
            if not seg.data:  # .bss-like: zeroed by b2_reset
                continue
            if not FLASH_BASE <= seg.paddr < FLASH_BASE + FLASH_SIZE:
                raise ArmFaultError(f"ELF segment at 0x{seg.paddr:08x} is outside flash")
            off = seg.paddr - FLASH_BASE
            self._flash[off : off + len(seg.data)] = seg.data
        uc.mem_write(FLASH_BASE, bytes(self._flash))
        self.uc = uc
        self.halt_addr = image.addr("b2_halt")
        self.fault_addr = image.addr("b2_fault")
        self.stack_top = image.symbols["_estack"].value
        self.instructions = 0  # of the last call (when counting)
        self.cycles = 0  # of the last call: sum of block_cycles(address, size), if given
        self._block_cycles = block_cycles
        self.calls = 0
        self._faulted = False
        self._limit = 0
        self._block_len: dict[tuple[int, int], tuple[int, int]] = {}
        uc.hook_add(UC_HOOK_CODE, self._on_fault, begin=self.fault_addr, end=self.fault_addr)
        self.counting = count_instructions
        if count_instructions:
            uc.hook_add(UC_HOOK_BLOCK, self._on_block)
        self.call("b2_reset")

    # --- hooks --------------------------------------------------------------------------
    def _on_fault(self, uc: Uc, address: int, size: int, user: object) -> None:
        self._faulted = True
        uc.emu_stop()

    def _on_block(self, uc: Uc, address: int, size: int, user: object) -> None:
        key = (address, size)
        nc = self._block_len.get(key)
        if nc is None:
            bc = self._block_cycles
            nc = self._block_len[key] = (
                self.count_thumb(address, size),
                bc(address, size) if bc else 0,
            )
        self.instructions += nc[0]
        self.cycles += nc[1]
        if self._limit and self.instructions > self._limit:
            uc.emu_stop()

    def count_thumb(self, address: int, size: int) -> int:
        """Instructions in ``size`` bytes of Thumb code at ``address`` (16- or 32-bit each)."""
        off = address - FLASH_BASE
        if not 0 <= off < FLASH_SIZE:
            return max(1, size // 2)
        end, n, fl = off + size, 0, self._flash
        while off < end:
            hw = fl[off] | fl[off + 1] << 8
            off += 4 if (hw >> 11) in (0b11101, 0b11110, 0b11111) else 2
            n += 1
        return n

    # --- calls --------------------------------------------------------------------------
    def call(self, func: str | int, *args: int, limit: int = 0, timeout_us: int = 0) -> int:
        """Run ``func(args...)`` (32-bit int args, AAPCS: r0-r3 then the stack) to its return;
        r0 as uint32.

        ``limit``: instruction budget (only enforced when counting); ``timeout_us``: wall-clock
        guard for uncounted batch runs. Raises ArmFaultError when the call does not return.
        """
        addr = self.image.addr(func) if isinstance(func, str) else func & ~1
        uc = self.uc
        for reg, val in zip(_ARG_REGS, args, strict=False):
            uc.reg_write(reg, val & _M32)
        sp = self.stack_top
        extra = args[len(_ARG_REGS) :]
        if extra:
            sp = (sp - 4 * len(extra)) & ~7
            uc.mem_write(sp, b"".join((v & _M32).to_bytes(4, "little") for v in extra))
        uc.reg_write(_arm.UC_ARM_REG_SP, sp)
        uc.reg_write(_arm.UC_ARM_REG_LR, self.halt_addr | 1)
        self.instructions = self.cycles = 0
        self._limit = limit
        self._faulted = False
        try:
            uc.emu_start(addr | 1, self.halt_addr, timeout=timeout_us)
        except _UcError as exc:
            pc = uc.reg_read(_arm.UC_ARM_REG_PC)
            raise ArmFaultError(f"{func!r}: {exc} at pc=0x{pc:08x}") from exc
        pc = uc.reg_read(_arm.UC_ARM_REG_PC) & ~1
        self.calls += 1
        if self._faulted:
            raise ArmFaultError(f"{func!r}: reached the fault handler (b2_fault)")
        if pc != self.halt_addr:
            why = "instruction limit" if self._limit and self.instructions > limit else "timeout"
            raise ArmFaultError(f"{func!r}: stopped at pc=0x{pc:08x} ({why}) without returning")
        return int(uc.reg_read(_arm.UC_ARM_REG_R0))

    # --- memory -------------------------------------------------------------------------
    def read(self, addr: int, n: int) -> bytes:
        return bytes(self.uc.mem_read(addr, n))

    def write(self, addr: int, data: bytes | bytearray | memoryview) -> None:
        self.uc.mem_write(addr, bytes(data))

    def flash_bytes(self, addr: int, n: int) -> bytes:
        off = addr - FLASH_BASE
        return bytes(self._flash[off : off + n])

    def symbol_bytes(self, name: str, n: int | None = None) -> bytes:
        sym = self.image.symbols[name]
        return self.read(sym.value & ~1, sym.size if n is None else n)

    def regs(self, names: Sequence[str] = ("R0", "R1", "PC", "SP", "LR")) -> dict[str, int]:
        return {n: int(self.uc.reg_read(getattr(_arm, f"UC_ARM_REG_{n}"))) for n in names}
