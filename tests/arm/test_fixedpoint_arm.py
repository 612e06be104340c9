"""Every fixed-point helper: the C (as executed on the emulated Cortex-M4) against
``firmware_emulator.core.fixedpoint``, on the golden vectors and on 100 000 random and edge
cases per operation. Several ops are single instructions (QADD, QSUB, SSAT, USAT, SDIV, SMMUL,
SMMULR), so this also checks the Python model against QEMU's instruction semantics.

The cases and the Python results are made once per operation and compared with each
toolchain's build (the ``[gcc]`` and ``[zig]`` copies of a test share them)."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable

import numpy as np
import pytest

from firmware_emulator.core import fixedpoint as fp
from tests.arm.harness import Batch, edge_ints
from tests.firmware_core.make_golden import GOLDEN_DIR

N = 100_000
Q = [65535, 65536, 65537, 32768, 1 << 20, 1 << 30]


def _i64(hi: int, lo: int) -> int:
    return fp.wrap64((hi << 32) | (lo & 0xFFFFFFFF))


OpFn = Callable[[int, int, int, int], int]
# name: (op number in harness.c, Python reference, input generator)
FX_OPS: dict[str, tuple[int, OpFn]] = {
    "add32": (0, lambda a, b, c, d: fp.add32(a, b)),
    "sub32": (1, lambda a, b, c, d: fp.sub32(a, b)),
    "mul32": (2, lambda a, b, c, d: fp.mul32(a, b)),
    "qadd": (3, lambda a, b, c, d: fp.qadd(a, b)),
    "qsub": (4, lambda a, b, c, d: fp.qsub(a, b)),
    "smull": (5, lambda a, b, c, d: fp.smull(a, b)),
    "smmul": (6, lambda a, b, c, d: fp.smmul(a, b)),
    "smmulr": (7, lambda a, b, c, d: fp.smmulr(a, b)),
    "mul_q16": (8, lambda a, b, c, d: fp.mul_q16(a, b)),
    "mul_q16_sat": (9, lambda a, b, c, d: fp.mul_q16_sat(a, b)),
    "mul_q16_round_sat": (10, lambda a, b, c, d: fp.mul_q16_round_sat(a, b)),
    "div_trunc": (11, lambda a, b, c, d: fp.div_trunc(a, b)),
    "mod_trunc": (12, lambda a, b, c, d: fp.mod_trunc(a, b)),
    "asr": (13, lambda a, b, c, d: fp.asr(a, b)),
    "lsl32": (14, lambda a, b, c, d: fp.lsl32(a, b)),
    "ssat_var": (15, lambda a, b, c, d: fp.ssat(a, b)),
    "usat_var": (16, lambda a, b, c, d: fp.usat(a, b)),
    "SSAT1": (17, lambda a, b, c, d: fp.ssat(a, 1)),
    "SSAT8": (18, lambda a, b, c, d: fp.ssat(a, 8)),
    "SSAT16": (19, lambda a, b, c, d: fp.ssat(a, 16)),
    "SSAT31": (20, lambda a, b, c, d: fp.ssat(a, 31)),
    "USAT8": (21, lambda a, b, c, d: fp.usat(a, 8)),
    "USAT16": (22, lambda a, b, c, d: fp.usat(a, 16)),
    "USAT31": (23, lambda a, b, c, d: fp.usat(a, 31)),
    "qneg": (24, lambda a, b, c, d: fp.qneg(a)),
    "clamp": (25, lambda a, b, c, d: fp.clamp(a, b, c)),
    "iabs_sat": (26, lambda a, b, c, d: fp.iabs_sat(a)),
    "smull_asr": (27, lambda a, b, c, d: fp.smull_asr(a, b, c)),
    "smull_asr_round": (28, lambda a, b, c, d: fp.smull_asr_round(a, b, c)),
    "requantize": (29, lambda a, b, c, d: fp.requantize(a, b, c)),
    "sat32": (30, lambda a, b, c, d: fp.sat32(_i64(a, b))),
    "add64": (31, lambda a, b, c, d: fp.add64(_i64(a, b), _i64(c, d))),
    "sub64": (32, lambda a, b, c, d: fp.sub64(_i64(a, b), _i64(c, d))),
    "div64_trunc": (33, lambda a, b, c, d: fp.div64_trunc(_i64(a, b), _i64(c, d))),
    "asr64": (34, lambda a, b, c, d: fp.asr(_i64(a, b), c)),
    "SSAT32": (35, lambda a, b, c, d: fp.ssat(a, 32)),
}


def _cases(name: str, rng: np.random.Generator) -> np.ndarray:
    a = edge_ints(rng, N, extra=Q)
    b = edge_ints(rng, N, extra=Q)
    c = edge_ints(rng, N)
    d = edge_ints(rng, N)
    if name in ("asr", "lsl32"):
        b = rng.integers(0, 32, N)
    elif name == "ssat_var":
        b = rng.integers(1, 33, N)
    elif name == "usat_var":
        b = rng.integers(0, 32, N)
    elif name in ("smull_asr", "asr64"):
        c = rng.integers(0, 64, N)
    elif name == "smull_asr_round":
        c = rng.integers(1, 64, N)
    elif name == "requantize":
        b, c = rng.integers(0, 32, N), rng.integers(0, 32, N)
    elif name == "clamp":
        lo, hi = np.minimum(b, c), np.maximum(b, c)
        b, c = lo, hi
    elif name in ("div_trunc", "mod_trunc"):
        b = np.where(b == 0, 1, b)
        b[: len(b) // 10] = rng.choice([-1, 1, -2, 2, 3, 65536, fp.INT32_MIN], len(b) // 10)
        a[: len(a) // 20] = fp.INT32_MIN
    elif name == "div64_trunc":
        c = np.where((c == 0) & (d == 0), 1, c)
        d[: N // 10] = rng.choice([-1, 1, 7, 10, 64, -3], N // 10)  # small divisors
        c[: N // 10] = np.where(d[: N // 10] < 0, -1, 0)
        a[: N // 40], b[: N // 40] = fp.INT32_MIN, 0  # INT64_MIN / ...
    return np.stack([a, b, c, d], axis=1)


@functools.cache
def _cases_and_expected(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The op's 100 000 cases and the Python results (int64), made once per session."""
    ref = FX_OPS[name][1]
    cases = _cases(name, np.random.default_rng(sum(map(ord, name))))
    return cases, np.array([ref(a, b, c, d) for a, b, c, d in cases.tolist()], dtype=np.int64)


@pytest.mark.parametrize("name", sorted(FX_OPS))
def test_op_matches_python_on_100k_cases(batch: Batch, name: str) -> None:
    cases, expected = _cases_and_expected(name)
    got = batch.run("b2_t_fixedpoint", cases, 1, FX_OPS[name][0], out_dtype="<i8")[:, 0]
    bad = np.flatnonzero(got != expected)
    assert bad.size == 0, (
        f"{name}: {bad.size} mismatches, first {cases[bad[0]].tolist()}: C {got[bad[0]]}, "
        f"Python {expected[bad[0]]}"
    )


def test_golden_fixedpoint_vectors(batch: Batch) -> None:
    data = json.loads((GOLDEN_DIR / "fixedpoint.json").read_text())
    pairs = np.array(data["inputs"], dtype=np.int64)
    zeros = np.zeros((len(pairs), 2), dtype=np.int64)
    checked = 0
    for key, expected in data["outputs"].items():
        if key.startswith(("asr_", "ssat_")):
            kind, n = key.split("_")
            op = 13 if kind == "asr" else 15
            cases = np.concatenate([pairs[:, :1], np.full((len(pairs), 1), int(n)), zeros], 1)
        else:
            op = FX_OPS[key][0]
            cases = np.concatenate([pairs, zeros], axis=1)
        keep = [i for i, e in enumerate(expected) if e is not None]
        got = batch.run("b2_t_fixedpoint", cases[keep], 1, op, out_dtype="<i8")[:, 0].tolist()
        assert got == [expected[i] for i in keep], key
        checked += len(keep)
    assert checked > 20 * 300


def test_edge_semantics_as_documented(batch: Batch) -> None:
    """The documented corner cases, as the ARM executes them."""
    mn, mx = fp.INT32_MIN, fp.INT32_MAX
    rows = np.array(
        [[mn, -1, 0, 0], [mn, -1, 0, 0], [mx, 1, 0, 0], [mn, 0, 0, 0], [mn, mn, 63, 0]],
        dtype=np.int64,
    )
    ops = [11, 12, 3, 24, 28]  # SDIV, MLS remainder, QADD, QNEG, round of 2^62 >> 63
    got = [batch.run("b2_t_fixedpoint", rows[i : i + 1], 1, op, out_dtype="<i8")[0, 0]
           for i, op in enumerate(ops)]  # fmt: skip
    assert got == [mn, 0, mx, mx, 1]
