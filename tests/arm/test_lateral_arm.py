"""The bank loop (``firmware_emulator/core/lateral.py``) in C on the emulated Cortex-M4 against
the Python block, bit for bit: 200 000 random and edge cases of configuration and inputs
(INT32 extremes, angles around +-pi and beyond, saturating gains), and the angle wrap alone
on 100 000 more. The cases and the Python results are made once per session and compared
with each toolchain's build."""

from __future__ import annotations

import functools

import numpy as np

from firmware_emulator.arm.abi import lateral_cfg_words
from firmware_emulator.core import fixedpoint as fp
from firmware_emulator.core.lateral import LateralConfig, LateralInputs, lateral_step
from firmware_emulator.core.servo import FOLD_OPEN_Q16
from tests.arm.harness import Batch, edge_ints

N = 200_000
PI, TWO_PI = fp.PI_Q16, fp.TWO_PI_Q16
ANGLES = [PI, -PI, TWO_PI, -TWO_PI, PI + 1, -PI - 1, 3 * PI, 0]


def _configs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Valid configurations (lateral_check's): the defaults, realistic ranges, extremes."""
    d = np.array(lateral_cfg_words(LateralConfig()), dtype=np.int64)
    out = np.tile(d, (n, 1))
    out[:, 0] = rng.integers(0, 2, n)
    for col, hi in ((1, 16 << 16), (2, 16 << 16), (3, 16 << 16)):  # the gains
        out[:, col] = np.where(rng.random(n) < 0.5, rng.integers(0, hi, n, endpoint=True),
                               edge_ints(rng, n, extra=[hi]))  # fmt: skip
    out[:, 4] = np.abs(edge_ints(rng, n, lo=0, extra=[22877, 102944]))
    out[:, 5] = edge_ints(rng, n, extra=[1 << 16, -(1 << 16)])
    out[:, 6] = np.where(rng.random(n) < 0.5, rng.integers(0, 1 << 16, n), edge_ints(rng, n))
    out[:, 7] = rng.integers(1, FOLD_OPEN_Q16, n, endpoint=True)
    keep = rng.random(n) < 0.1
    out[keep] = d
    return out


def _inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    cols = []
    for k in range(9):
        wide = edge_ints(rng, n, extra=ANGLES)
        realistic = rng.integers(-4 * PI, 4 * PI, n, endpoint=True)
        if k in (3, 4):  # fold retractions: around 0 .. the travel
            realistic = rng.integers(-2000, 8000, n)
        cols.append(np.where(rng.random(n) < 0.6, realistic, wide))
    return np.stack(cols, 1)


@functools.cache
def _lateral_cases() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(19)
    cases = np.concatenate([_configs(rng, N), _inputs(rng, N)], 1)
    exp = []
    for row in cases.tolist():
        o = lateral_step(LateralConfig(*row[:8]), LateralInputs(*row[8:17]))
        exp.append([o.yaw_rel, o.roll_err, o.yaw_err, o.bank, o.tail_rot, o.retract_r,
                    o.retract_l])  # fmt: skip
    return cases, np.array(exp, dtype=np.int64)


def test_lateral_block_200k_cases_bit_identical(batch: Batch) -> None:
    cases, expected = _lateral_cases()
    got = batch.run("b2_t_lateral", cases, 7)
    bad = np.flatnonzero((got != expected).any(axis=1))
    assert bad.size == 0, [(k, cases[k].tolist(), got[k].tolist(), expected[k].tolist())
                           for k in bad[:3]]  # fmt: skip
    # the cases did cross what they should: saturated sums, wrapped headings, both clamps
    assert np.all(np.abs(got[:, 2]) <= PI)
    assert (got[:, 5] == 0).any() and (got[:, 3] == fp.INT32_MAX).any()


def test_angle_wrap_100k_cases(batch: Batch) -> None:
    rng = np.random.default_rng(23)
    x = np.concatenate([np.array(ANGLES), edge_ints(rng, 100_000, extra=ANGLES)])
    got = batch.run("b2_t_wrap", x[:, None], 1)[:, 0].tolist()
    assert got == [fp.wrap_pi_q16(v) for v in x.tolist()]
    assert all(-PI <= v <= PI for v in got)
