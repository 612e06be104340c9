"""Cortex-M4 / GCC semantics of firmware_emulator.core.fixedpoint, at the edges and by property.

The property tests compare against numpy's fixed-width int32 / int64 arithmetic (an independent
implementation of two's complement wrap-around) and against exact rational arithmetic.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emulator.core import fixedpoint as fp
from firmware_emulator.core.fixedpoint import INT32_MAX, INT32_MIN

i32 = st.integers(INT32_MIN, INT32_MAX)
i64 = st.integers(fp.INT64_MIN, fp.INT64_MAX)
EDGES = [INT32_MIN, INT32_MIN + 1, -65536, -2, -1, 0, 1, 2, 65535, 65536, INT32_MAX - 1, INT32_MAX]
edge_or_any = st.one_of(st.sampled_from(EDGES), i32)
SET = settings(max_examples=400, deadline=None)


def np32(x: int) -> np.int32:
    return np.int32(x)


def test_wrap32_edges() -> None:
    assert fp.wrap32(INT32_MAX + 1) == INT32_MIN
    assert fp.wrap32(INT32_MIN - 1) == INT32_MAX
    assert fp.wrap32(2**32) == 0
    assert fp.wrap32(0xFFFFFFFF) == -1
    assert fp.u32(-1) == 0xFFFFFFFF
    assert fp.wrap64(2**63) == fp.INT64_MIN


def test_add_sub_mul_overflow_wraps() -> None:
    assert fp.add32(INT32_MAX, 1) == INT32_MIN
    assert fp.sub32(INT32_MIN, 1) == INT32_MAX
    assert fp.mul32(INT32_MIN, -1) == INT32_MIN
    assert fp.mul32(65536, 65536) == 0
    assert fp.mul32(46341, 46341) == 46341 * 46341 - 2**32
    assert fp.add64(fp.INT64_MAX, 1) == fp.INT64_MIN
    assert fp.sub64(fp.INT64_MIN, 1) == fp.INT64_MAX


def test_asr_is_arithmetic() -> None:
    assert fp.asr(-1, 1) == -1
    assert fp.asr(-1, 31) == -1
    assert fp.asr(-3, 1) == -2  # floor, not truncation
    assert fp.asr(INT32_MIN, 31) == -1
    assert fp.asr(INT32_MAX, 31) == 0
    assert fp.asr(5, 0) == 5
    with pytest.raises(ValueError, match="shift amount"):
        fp.asr(1, 64)
    assert fp.lsl32(1, 31) == INT32_MIN
    assert fp.lsl32(3, 31) == INT32_MIN  # the upper bit is lost


def test_division_truncates_toward_zero() -> None:
    assert fp.div_trunc(7, 2) == 3
    assert fp.div_trunc(-7, 2) == -3
    assert fp.div_trunc(7, -2) == -3
    assert fp.div_trunc(-7, -2) == 3
    assert fp.mod_trunc(-7, 2) == -1
    assert fp.mod_trunc(7, -2) == 1
    assert fp.div_trunc(INT32_MIN, -1) == INT32_MIN  # SDIV wraps
    assert fp.mod_trunc(INT32_MIN, -1) == 0
    assert fp.div_trunc(INT32_MIN, 1) == INT32_MIN
    assert fp.div64_trunc(fp.INT64_MIN, -1) == fp.INT64_MIN
    assert fp.div64_trunc(-(2**40) - 1, 2**20) == -(2**20)
    with pytest.raises(ZeroDivisionError):
        fp.div_trunc(1, 0)
    with pytest.raises(ZeroDivisionError):
        fp.mod_trunc(1, 0)


def test_saturation_edges() -> None:
    assert fp.ssat(200, 8) == 127
    assert fp.ssat(-200, 8) == -128
    assert fp.ssat(2**40, 32) == INT32_MAX
    assert fp.ssat(5, 1) == 0
    assert fp.ssat(-5, 1) == -1
    assert fp.usat(-1, 8) == 0
    assert fp.usat(300, 8) == 255
    assert fp.usat(7, 0) == 0
    with pytest.raises(ValueError, match="SSAT"):
        fp.ssat(0, 33)
    assert fp.qadd(INT32_MAX, 1) == INT32_MAX
    assert fp.qadd(INT32_MIN, -1) == INT32_MIN
    assert fp.qsub(INT32_MIN, 1) == INT32_MIN
    assert fp.qsub(0, INT32_MIN) == INT32_MAX
    assert fp.qneg(INT32_MIN) == INT32_MAX
    assert fp.iabs_sat(INT32_MIN) == INT32_MAX
    assert fp.iabs_sat(-5) == 5
    assert fp.clamp(5, 0, 3) == 3
    with pytest.raises(ValueError, match="reversed"):
        fp.clamp(0, 3, 1)


def test_multiply_high_words_edges() -> None:
    assert fp.smull(INT32_MIN, INT32_MIN) == 2**62
    assert fp.smull_hilo(INT32_MIN, INT32_MIN) == (2**30, 0)
    assert fp.smull_hilo(-1, 1) == (-1, 0xFFFFFFFF)
    assert fp.smmul(-1, 1) == -1  # floor of -2**-32
    assert fp.smmulr(-1, 1) == 0
    assert fp.smmul(INT32_MIN, INT32_MIN) == 2**30
    assert fp.smmulr(1 << 31 - 1, 1) == 0
    assert fp.mul_q16(-1, 1) == -1  # floor
    assert fp.mul_q16(65536, 65536) == 65536
    assert fp.mul_q16(INT32_MAX, INT32_MAX) == fp.wrap32((INT32_MAX * INT32_MAX) >> 16)
    assert fp.mul_q16_sat(INT32_MAX, INT32_MAX) == INT32_MAX
    assert fp.mul_q16_sat(INT32_MIN, INT32_MAX) == INT32_MIN
    assert fp.mul_q16_round_sat(-1, 32768) == 0  # -0.5 LSB rounds up
    assert fp.mul_q16_round_sat(1, 32768) == 1
    assert fp.smull_asr_round(3, 1, 1) == 2
    assert fp.smull_asr_round(-3, 1, 1) == -1
    assert fp.requantize(-1, 20, 16) == -1
    assert fp.requantize(1 << 20, 20, 16) == 1 << 16
    assert fp.requantize(INT32_MAX, 8, 16) == INT32_MAX


@SET
@given(edge_or_any, edge_or_any)
def test_wrapping_ops_match_numpy_int32(a: int, b: int) -> None:
    with np.errstate(over="ignore"):
        assert fp.add32(a, b) == int(np32(a) + np32(b))
        assert fp.sub32(a, b) == int(np32(a) - np32(b))
        assert fp.mul32(a, b) == int(np32(a) * np32(b))


@SET
@given(edge_or_any, st.integers(0, 31))
def test_asr_matches_numpy_right_shift(a: int, n: int) -> None:
    assert fp.asr(a, n) == int(np32(a) >> np32(n))


@SET
@given(edge_or_any, edge_or_any.filter(lambda b: b != 0))
def test_division_matches_c_definition(a: int, b: int) -> None:
    q = fp.div_trunc(a, b)
    r = fp.mod_trunc(a, b)
    if (a, b) == (INT32_MIN, -1):
        assert (q, r) == (INT32_MIN, 0)
        return
    assert q == int(Fraction(a, b))  # int() of a Fraction truncates toward zero
    assert a == q * b + r
    assert abs(r) < abs(b)
    assert r == 0 or (r < 0) == (a < 0)
    assert q == int(np.fix(np.float64(a) / np.float64(b)))  # float64 is exact enough here


@SET
@given(i64, i64.filter(lambda b: b != 0))
def test_div64_matches_truncation(a: int, b: int) -> None:
    if (a, b) == (fp.INT64_MIN, -1):
        assert fp.div64_trunc(a, b) == fp.INT64_MIN
    else:
        assert fp.div64_trunc(a, b) == int(Fraction(a, b))


@SET
@given(edge_or_any, edge_or_any)
def test_saturating_ops_match_clipped_int64(a: int, b: int) -> None:
    s = np.int64(a) + np.int64(b)
    d = np.int64(a) - np.int64(b)
    assert fp.qadd(a, b) == int(np.clip(s, INT32_MIN, INT32_MAX))
    assert fp.qsub(a, b) == int(np.clip(d, INT32_MIN, INT32_MAX))


@SET
@given(st.integers(-(2**40), 2**40), st.integers(1, 32))
def test_ssat_usat_bounds(x: int, bits: int) -> None:
    s = fp.ssat(x, bits)
    assert -(2 ** (bits - 1)) <= s <= 2 ** (bits - 1) - 1
    assert s == x or (x > s and s == 2 ** (bits - 1) - 1) or (x < s and s == -(2 ** (bits - 1)))
    u = fp.usat(x, bits - 1)
    assert 0 <= u <= 2 ** (bits - 1) - 1
    assert u == x or u in (0, 2 ** (bits - 1) - 1)


@SET
@given(edge_or_any, edge_or_any)
def test_products_match_numpy_int64(a: int, b: int) -> None:
    p = np.int64(a) * np.int64(b)  # never overflows for int32 operands
    assert fp.smull(a, b) == int(p)
    hi, lo = fp.smull_hilo(a, b)
    assert hi == int(p >> np.int64(32))
    assert lo == int(p) & 0xFFFFFFFF
    assert (hi << 32) | lo == int(p)
    assert fp.smmul(a, b) == int(p >> np.int64(32))
    assert fp.smmulr(a, b) == int((Fraction(int(p), 2**32) + Fraction(1, 2)).__floor__())
    with np.errstate(over="ignore"):
        assert fp.mul_q16(a, b) == int(np.int32(np.int64(p >> np.int64(16)).astype(np.int32)))
    assert fp.mul_q16_sat(a, b) == int(np.clip(p >> np.int64(16), INT32_MIN, INT32_MAX))


@SET
@given(st.integers(-(2**23), 2**23), st.integers(-(2**23), 2**23))  # result fits int32
def test_mul_q16_error_is_under_one_lsb(a: int, b: int) -> None:
    exact = Fraction(a * b, 65536)
    r = fp.mul_q16(a, b)
    assert 0 <= exact - r < 1
    rr = fp.mul_q16_round_sat(a, b)
    assert abs(exact - rr) <= Fraction(1, 2)


def test_f32_to_q_truncates_in_float32() -> None:
    assert fp.f32_to_q(1.0, 16) == 65536
    assert fp.f32_to_q(-1.0, 16) == -65536
    assert fp.f32_to_q(1.99999, 0) == 1
    assert fp.f32_to_q(-1.99999, 0) == -1  # toward zero, not floor
    lsb = 2.0**-16
    assert fp.f32_to_q(0.75 * lsb, 16) == 0
    assert fp.f32_to_q(-0.75 * lsb, 16) == 0
    # 0.1 in float32 is 0.100000001490116...; * 65536 = 6553.6001 -> 6553
    assert fp.f32_to_q(0.1, 16) == 6553
    # float64 value that float32 rounds up across an integer boundary
    x = (1 + 2.0**-30) * 3.0  # float32(x) == 3.0 exactly
    assert fp.f32_to_q(x, 0) == 3
    x = 3.0 - 2.0**-30  # float64 just below 3, float32 rounds to 3.0
    assert fp.f32_to_q(x, 0) == 3


def test_f32_to_q_defined_for_undefined_c_cases() -> None:
    assert fp.f32_to_q(math.nan, 16) == 0
    assert fp.f32_to_q(math.inf, 16) == INT32_MAX
    assert fp.f32_to_q(-math.inf, 16) == INT32_MIN
    assert fp.f32_to_q(40000.0, 16) == INT32_MAX
    assert fp.f32_to_q(-40000.0, 16) == INT32_MIN
    assert fp.f32_to_q(-32768.0, 16) == INT32_MIN  # exactly representable
    assert fp.f32_to_q(1e39, 0) == INT32_MAX  # overflows float32 to inf first
    with pytest.raises(ValueError, match="frac_bits"):
        fp.f32_to_q(1.0, 32)


@SET
@given(st.floats(allow_nan=False, allow_infinity=False, width=32, min_value=-3e4, max_value=3e4))
def test_f32_to_q_matches_numpy_cast(x: float) -> None:
    y = np.float32(x) * np.float32(65536.0)
    assert fp.f32_to_q(x, 16) == int(y.astype(np.int32))  # numpy's cast truncates too
