"""``ArmCore``: the control core's tick run as Cortex-M4 code under Unicorn, a drop-in for
:func:`firmware_emulator.core.core_step`.

``ArmCore().step(cfg, state, inputs, ref) -> (CoreState, TickOutputs)`` takes and returns the
Python core's own frozen dataclasses. Per call it packs what changed into the mailbox at
0x20000000 (config and reference only when they change, the state unless it is the one it
returned last), runs ``b2_abi_core_step`` and unpacks the state and outputs. The reference's
columns live in the emulated SRAM reference store (``b2_ref_store``, 64 KB, the board's
``REF_STORE_BYTES``); a column of zeros is passed as NULL and costs no RAM, like the absent
optional channels of a ``.b2r``.

With ``count_instructions`` (the default) each tick's executed instruction count is kept
(:attr:`ArmCore.last_instructions`, :attr:`ArmCore.tick_instructions`) and a tick that runs
past :data:`TICK_INSTRUCTION_LIMIT` (the 10 ms budget at 180 MHz, 1.8 M cycles, which no
tick needing more instructions could meet) raises :class:`ArmFaultError`.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Sequence

from firmware_emulator.arm.abi import (
    ABI_BLOCK,
    CORE_STATE,
    REF,
    TICK_OUTPUTS,
    AbiRangeError,
    pack_cfg,
    pack_inputs,
    pack_state,
    unpack_outputs,
    unpack_state,
)
from firmware_emulator.arm.build import build
from firmware_emulator.arm.cycles import CycleModel
from firmware_emulator.arm.elf import ElfImage, read_elf
from firmware_emulator.arm.machine import ArmFaultError, ArmMachine
from firmware_emulator.core.controller import core_step
from firmware_emulator.core.core_types import CoreConfig, CoreState, TickInputs, TickOutputs
from firmware_emulator.core.reference import RefView

SYSCLK_HZ = 180_000_000
TICK_BUDGET_CYCLES = SYSCLK_HZ // 100  # 10 ms at 180 MHz
TICK_INSTRUCTION_LIMIT = TICK_BUDGET_CYCLES

_REF_COLUMNS = (
    "pitch", "alt", "tail", "throttle", "pitch_rate", "climb", "tail_rot",
    "roll", "yaw", "retract_r", "retract_l",
)  # fmt: skip


class CoreMismatchError(AssertionError):
    """The ARM core's state or outputs differ from the Python core's (``check=True``)."""


class AbiMismatchError(RuntimeError):
    """The ELF's mailbox layout differs from firmware_emulator/arm/abi.py (stale build?)."""


def load_image() -> tuple[ElfImage, str]:
    """Build (or take from the cache) the core's ELF and read it: (image, compiler)."""
    built = build()
    return read_elf(built.elf), built.compiler


def check_layout(m: ArmMachine) -> dict[str, int]:
    """Offsets of the mailbox members, after checking them against abi.ABI_BLOCK."""
    raw = m.read(m.image.addr("b2_abi_layout"), 8 * len(ABI_BLOCK))
    words = struct.unpack(f"<{2 * len(ABI_BLOCK)}I", raw)
    offsets = {}
    for k, (name, size) in enumerate(ABI_BLOCK):
        off, c_size = words[2 * k], words[2 * k + 1]
        if c_size != size:
            raise AbiMismatchError(f"mailbox member {name}: C sizeof {c_size}, Python {size}")
        offsets[name] = off
    return offsets


def pack_ref_columns(ref: RefView, base: int, capacity: int) -> tuple[bytes, bytes]:
    """(b2_ref descriptor, column bytes at ``base``); zero columns become NULL pointers."""
    n = ref.n_samples
    blob = bytearray()
    ptrs = []
    for name in _REF_COLUMNS:
        col: Sequence[int] = getattr(ref, name)
        if not col:  # a lateral channel the table lacks
            ptrs.append(0)
            continue
        if len(col) != n:
            raise AbiRangeError(f"reference column {name} has {len(col)} samples, not {n}")
        if not any(col):
            ptrs.append(0)
            continue
        ptrs.append(base + len(blob))
        try:
            blob += struct.pack(f"<{n}i", *col)
        except struct.error as exc:
            raise AbiRangeError(f"reference column {name}: {exc}") from None
    if len(blob) > capacity:
        raise AbiRangeError(
            f"reference columns need {len(blob)} B; the emulated reference store holds {capacity} B"
        )
    try:
        desc = REF.pack(ref.ref_id, ref.sample_period_us, n, int(ref.lateral), *ptrs)
    except struct.error as exc:
        raise AbiRangeError(f"reference header: {exc}") from None
    return desc, bytes(blob)


class ArmCore:
    """The C control core on an emulated Cortex-M4; same interface as ``core_step``."""

    def __init__(
        self,
        *,
        count_instructions: bool = True,
        record: bool = False,
        check: bool = False,
        image: ElfImage | None = None,
        cycle_model: CycleModel | None = None,
    ) -> None:
        #: the compiler that built the image (None for an image passed in)
        self.compiler: str | None = None
        if image is None:
            image, self.compiler = load_image()
        self.machine = ArmMachine(
            image,
            count_instructions=count_instructions or cycle_model is not None,
            block_cycles=cycle_model.block_bound if cycle_model else None,
        )
        m = self.machine
        self._off = check_layout(m)
        self._base = m.image.addr("b2_abi")
        self._step_addr = m.image.addr("b2_abi_core_step")
        self._store = m.image.addr("b2_ref_store")
        self._store_size = m.image.addr("b2_ref_store_end") - self._store
        self._state_at = self._base + self._off["state"]
        self._in_at = self._base + self._off["in"]
        self._out_at = self._base + self._off["out"]
        if self._in_at != self._state_at + CORE_STATE.size:
            raise AbiMismatchError("mailbox: inputs do not follow the state")
        self._read_len = self._out_at + TICK_OUTPUTS.size - self._state_at
        self._cfg: CoreConfig | None = None
        self._ref: RefView | None = None
        self._ref_present = -1
        self._last_state: CoreState | None = None
        self.record = record
        self.check = check  # also run the Python core_step and compare every tick
        self.checked = 0
        self.histogram: Counter[int] = Counter()  # instructions per tick -> ticks
        self.tick_instructions: list[int] = []
        self.tick_cycle_bounds: list[int] = []  # with a cycle_model and record=True
        self.max_cycle_bound = 0
        self.last_instructions = 0
        self.max_instructions = 0
        self.ticks = 0

    def _set_cfg(self, cfg: CoreConfig) -> None:
        if cfg is self._cfg or cfg == self._cfg:
            return
        self.machine.write(self._base + self._off["cfg"], pack_cfg(cfg))
        self._cfg = cfg

    def _set_ref(self, ref: RefView | None) -> None:
        present = 0 if ref is None else 1
        if ref is not None and ref is not self._ref:
            desc, blob = pack_ref_columns(ref, self._store, self._store_size)
            self.machine.write(self._store, blob)
            self.machine.write(self._base + self._off["ref"], desc)
            self._ref = ref  # held, so its id cannot be reused while cached
        if present != self._ref_present:
            self.machine.write(self._base + self._off["ref_present"], struct.pack("<I", present))
            self._ref_present = present

    def step(
        self, cfg: CoreConfig, st: CoreState, inp: TickInputs, ref: RefView | None
    ) -> tuple[CoreState, TickOutputs]:
        """One control tick on the ARM core (same arguments and results as ``core_step``)."""
        m = self.machine
        self._set_cfg(cfg)
        self._set_ref(ref)
        if st is self._last_state:
            m.write(self._in_at, pack_inputs(inp))
        else:
            m.write(self._state_at, pack_state(st) + pack_inputs(inp))
        m.call(self._step_addr, limit=TICK_INSTRUCTION_LIMIT)
        raw = m.read(self._state_at, self._read_len)
        new = unpack_state(raw[: CORE_STATE.size], len(st.baro.buf))
        out = unpack_outputs(raw[self._out_at - self._state_at :])
        self._last_state = new
        self.ticks += 1
        if m.counting:
            n = m.instructions
            self.last_instructions = n
            self.max_instructions = max(self.max_instructions, n)
            self.histogram[n] += 1
            self.max_cycle_bound = max(self.max_cycle_bound, m.cycles)
            if self.record:
                self.tick_instructions.append(n)
                self.tick_cycle_bounds.append(m.cycles)
        if self.check:
            self._compare(cfg, st, inp, ref, new=new, out=out)
        return new, out

    def _compare(
        self, cfg: CoreConfig, st: CoreState, inp: TickInputs, ref: RefView | None, *,
        new: CoreState, out: TickOutputs,
    ) -> None:  # fmt: skip
        py_state, py_out = core_step(cfg, st, inp, ref)
        if py_state != new or py_out != out:
            diff = [
                f"{name}: python {getattr(py, name)!r}, arm {getattr(arm, name)!r}"
                for py, arm in ((py_state, new), (py_out, out))
                for name in type(py).__slots__
                if getattr(py, name) != getattr(arm, name)
            ]
            raise CoreMismatchError(f"tick {self.ticks}: ARM core differs: {'; '.join(diff)}")
        self.checked += 1

    def median_instructions(self) -> int:
        """Median instructions per tick so far (0 before the first counted tick)."""
        total = sum(self.histogram.values())
        seen = 0
        for n in sorted(self.histogram):
            seen += self.histogram[n]
            if 2 * seen >= total:
                return n
        return 0

    def summary(self) -> str:
        """One line: ticks run, instructions per tick against the 10 ms budget, checks."""
        text = "core: arm (Cortex-M4 under Unicorn)"
        if self.compiler is not None:
            text += f", built with {self.compiler}"
        text += f", {self.ticks} ticks"
        if self.histogram:
            pct = 100.0 * self.max_instructions / TICK_BUDGET_CYCLES
            text += (
                f", instructions per tick max {self.max_instructions} median "
                f"{self.median_instructions()} ({pct:.3f}% of the {TICK_BUDGET_CYCLES}-cycle "
                f"10 ms budget at 180 MHz)"
            )
        if self.check:
            text += f", {self.checked} ticks checked bit-identical with the Python core"
        return text

    __call__ = step

    def init_state(self, window: int) -> CoreState:
        """``b2_core_init`` run on the ARM core (BOOT, everything zero), as a CoreState."""
        self.machine.call("b2_abi_core_init")
        self._last_state = None
        return unpack_state(self.machine.read(self._state_at, CORE_STATE.size), window)


__all__ = [
    "TICK_BUDGET_CYCLES",
    "TICK_INSTRUCTION_LIMIT",
    "ArmCore",
    "ArmFaultError",
    "CoreMismatchError",
]
