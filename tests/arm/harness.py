"""Drive the batch entry points of ``firmware_emulator/c/harness.c`` and make test inputs.

Arrays of cases go to the SDRAM window, one ``emu_start`` per chunk, results come back as
numpy arrays. ``edge_ints`` mixes INT32 extremes, values around 0 and +-2^16, a given set of
boundaries and uniform draws, so every batch crosses saturation and sign changes.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from firmware_emulator.arm.elf import ElfImage
from firmware_emulator.arm.machine import SDRAM_BASE, SDRAM_SIZE, ArmMachine

I32_MIN, I32_MAX = -(2**31), 2**31 - 1
EDGES = np.array(
    [I32_MIN, I32_MIN + 1, I32_MIN + 2, -65537, -65536, -65535, -32769, -32768, -2, -1, 0, 1, 2,
     32767, 32768, 65535, 65536, 65537, I32_MAX - 2, I32_MAX - 1, I32_MAX],
    dtype=np.int64,
)  # fmt: skip
CTX_SIZE = 64 * 1024
CTX_BASE = SDRAM_BASE + SDRAM_SIZE - CTX_SIZE  # configs and states of sequence runs
HALF = (SDRAM_SIZE - CTX_SIZE) // 2
IN_BASE = SDRAM_BASE
OUT_BASE = SDRAM_BASE + HALF


def edge_ints(
    rng: np.random.Generator,
    n: int,
    lo: int = I32_MIN,
    hi: int = I32_MAX,
    extra: Sequence[int] = (),
) -> np.ndarray:
    """n int64 values in [lo, hi]: a quarter edges (+ ``extra`` +-1), the rest mixed ranges."""
    edges = np.concatenate([EDGES, np.array(list(extra), dtype=np.int64)])
    if len(extra):
        edges = np.concatenate([edges, edges[-len(extra) :] - 1, edges[-len(extra) :] + 1])
    edges = np.clip(edges, lo, hi)
    kind = rng.integers(0, 4, n)
    out = rng.integers(lo, hi, n, endpoint=True, dtype=np.int64)  # kind 0: uniform
    small = rng.integers(-(2**17), 2**17, n, endpoint=True)
    out = np.where(kind == 1, np.clip(small, lo, hi), out)
    out = np.where(kind == 2, edges[rng.integers(0, len(edges), n)], out)
    near = edges[rng.integers(0, len(edges), n)] + rng.integers(-3, 4, n)
    return np.where(kind == 3, np.clip(near, lo, hi), out)


class Batch:
    """An uncounted ArmMachine with SDRAM, for batch calls of the harness functions."""

    def __init__(self, image: ElfImage) -> None:
        self.m = ArmMachine(image, sdram=True)

    def run(
        self,
        func: str,
        records: np.ndarray,
        out_words: int,
        *lead: int,
        out_dtype: str = "<i4",
        chunk: int = 8192,
    ) -> np.ndarray:
        """``func(*lead, n, in, out)`` over the rows of ``records`` (int32 words each)."""
        recs = np.ascontiguousarray(records, dtype="<i4")
        n = recs.shape[0]
        width = np.dtype(out_dtype).itemsize
        per = out_words * width
        chunk = min(chunk, HALF // max(per, recs.itemsize * recs.shape[1]))
        out = np.empty((n, out_words), dtype=out_dtype)
        for k in range(0, n, chunk):
            part = recs[k : k + chunk]
            self.m.write(IN_BASE, part.tobytes())
            self.m.call(func, *lead, len(part), IN_BASE, OUT_BASE, timeout_us=60_000_000)
            raw = self.m.read(OUT_BASE, len(part) * per)
            out[k : k + len(part)] = np.frombuffer(raw, dtype=out_dtype).reshape(-1, out_words)
        return out

    def write(self, addr: int, data: bytes) -> None:
        self.m.write(addr, data)

    def read(self, addr: int, n: int) -> bytes:
        return self.m.read(addr, n)

    def call(self, func: str, *args: int) -> int:
        return self.m.call(func, *args, timeout_us=60_000_000)


def words(*values: int) -> bytes:
    return struct.pack(f"<{len(values)}i", *values)
