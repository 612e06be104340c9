"""Cortex-M4 / GCC integer semantics on Python ints: the one module that does arithmetic tricks.

Every other module of the firmware core calls these functions instead of writing its own
masking, shifting or rounding. Each function says which instruction (or C expression compiled
by arm-none-eabi-gcc for a Cortex-M4) it models.

Conventions
-----------
* ``int32`` values are Python ints in ``[INT32_MIN, INT32_MAX]``; ``int64`` likewise.
* ``wrap32`` is two's complement wrap-around (what ``ADD``/``SUB``/``MUL`` do in a register).
* ``asr(x, n)`` is ``ASR``: an arithmetic shift, i.e. floor division by ``2**n``. In C,
  ``x >> n`` on a negative ``int32_t`` is implementation-defined; GCC documents it as
  arithmetic, which is what we model.
* ``div_trunc`` / ``mod_trunc`` are C99 ``/`` and ``%`` (``SDIV`` truncates toward zero;
  the remainder has the sign of the dividend). ``INT32_MIN / -1`` is undefined in C; ARM
  ``SDIV`` returns ``INT32_MIN`` and we define it so (the remainder is then 0).
  Division by zero: ``SDIV`` returns 0 (with ``DIV_0_TRP`` clear); we raise
  ``ZeroDivisionError`` instead, because no code path of the core may divide by zero.

The only float-touching function is :func:`f32_to_q`, the driver-edge conversion.
"""

from __future__ import annotations

import math

import numpy as np

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
UINT32_MAX = 2**32 - 1
INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1

_M32 = 0xFFFFFFFF
_S32 = 0x80000000
_M64 = 0xFFFFFFFFFFFFFFFF
_S64 = 0x8000000000000000


def wrap32(x: int) -> int:
    """Reduce to int32 with two's complement wrap-around."""
    return ((x + _S32) & _M32) - _S32


def wrap64(x: int) -> int:
    """Reduce to int64 with two's complement wrap-around (``int64_t`` arithmetic)."""
    return ((x + _S64) & _M64) - _S64


def u32(x: int) -> int:
    """Reduce to uint32 (``(uint32_t)x``)."""
    return x & _M32


def add32(a: int, b: int) -> int:
    """``ADD``: int32 sum with wrap-around."""
    return ((a + b + _S32) & _M32) - _S32


def sub32(a: int, b: int) -> int:
    """``SUB``: int32 difference with wrap-around."""
    return ((a - b + _S32) & _M32) - _S32


def mul32(a: int, b: int) -> int:
    """``MUL``: low 32 bits of the product, as int32."""
    return ((a * b + _S32) & _M32) - _S32


def add64(a: int, b: int) -> int:
    """``ADDS``/``ADC`` pair: int64 sum with wrap-around."""
    return ((a + b + _S64) & _M64) - _S64


def sub64(a: int, b: int) -> int:
    """``SUBS``/``SBC`` pair: int64 difference with wrap-around."""
    return ((a - b + _S64) & _M64) - _S64


def asr(x: int, n: int) -> int:
    """``ASR #n`` (0 <= n <= 31 for int32, up to 63 for int64): floor(x / 2**n)."""
    if not 0 <= n <= 63:
        raise ValueError(f"shift amount {n} outside 0..63")
    return x >> n


def lsl32(x: int, n: int) -> int:
    """``LSL #n`` on an int32, wrapped (bits shifted out are lost)."""
    if not 0 <= n <= 31:
        raise ValueError(f"shift amount {n} outside 0..31")
    return (((x << n) + _S32) & _M32) - _S32


def div_trunc(a: int, b: int) -> int:
    """C ``a / b`` on int32 (``SDIV``): truncates toward zero; ``INT32_MIN / -1`` wraps."""
    if b == 0:
        raise ZeroDivisionError("division by zero in the firmware core (SDIV would return 0)")
    q = abs(a) // abs(b)
    if (a < 0) != (b < 0):
        q = -q
    return ((q + _S32) & _M32) - _S32


def mod_trunc(a: int, b: int) -> int:
    """C ``a % b`` on int32: remainder with the dividend's sign; ``a == q*b + r``."""
    if b == 0:
        raise ZeroDivisionError("modulo by zero in the firmware core")
    r = abs(a) % abs(b)
    return -r if a < 0 else r


def div64_trunc(a: int, b: int) -> int:
    """C ``a / b`` on int64 (``__aeabi_ldivmod``): truncates toward zero, wraps on overflow."""
    if b == 0:
        raise ZeroDivisionError("64-bit division by zero in the firmware core")
    q = abs(a) // abs(b)
    if (a < 0) != (b < 0):
        q = -q
    return ((q + _S64) & _M64) - _S64


def ssat(x: int, bits: int) -> int:
    """``SSAT #bits``: clamp to the signed range ``[-2**(bits-1), 2**(bits-1) - 1]`` (1..32)."""
    if not 1 <= bits <= 32:
        raise ValueError(f"SSAT width {bits} outside 1..32")
    hi = (1 << (bits - 1)) - 1
    lo = -(1 << (bits - 1))
    return lo if x < lo else hi if x > hi else x


def usat(x: int, bits: int) -> int:
    """``USAT #bits``: clamp to ``[0, 2**bits - 1]`` (0..31)."""
    if not 0 <= bits <= 31:
        raise ValueError(f"USAT width {bits} outside 0..31")
    hi = (1 << bits) - 1
    return 0 if x < 0 else hi if x > hi else x


def sat32(x: int) -> int:
    """``SSAT #32`` of an exact (wider) value: clamp to int32."""
    return INT32_MIN if x < INT32_MIN else INT32_MAX if x > INT32_MAX else x


def qadd(a: int, b: int) -> int:
    """``QADD``: int32 sum saturated to the int32 range."""
    s = a + b
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def qsub(a: int, b: int) -> int:
    """``QSUB``: int32 difference saturated to the int32 range."""
    s = a - b
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def qneg(x: int) -> int:
    """``QSUB(0, x)``: saturating negation (``-INT32_MIN`` gives ``INT32_MAX``)."""
    return INT32_MAX if x == INT32_MIN else -x


def clamp(x: int, lo: int, hi: int) -> int:
    """``x < lo ? lo : x > hi ? hi : x`` (requires lo <= hi)."""
    if lo > hi:
        raise ValueError(f"clamp bounds reversed: lo={lo} > hi={hi}")
    return lo if x < lo else hi if x > hi else x


def iabs_sat(x: int) -> int:
    """Saturating absolute value of an int32 (``abs(INT32_MIN)`` gives ``INT32_MAX``)."""
    return INT32_MAX if x == INT32_MIN else (x if x >= 0 else -x)


#: pi and 2 pi in Q16.16 radians (round(pi * 2**16), round(2 pi * 2**16))
PI_Q16 = 205_887
TWO_PI_Q16 = 411_775


def wrap_pi_q16(x: int) -> int:
    """A Q16.16 angle reduced to [-pi, pi]: ``r = x % 2pi`` (C ``%``, SDIV + MLS), then one
    turn added or taken away when ``r`` is beyond pi. Exact for every int32 (|r| < 2pi)."""
    r = mod_trunc(x, TWO_PI_Q16)
    if r > PI_Q16:
        return r - TWO_PI_Q16
    if r < -PI_Q16:
        return r + TWO_PI_Q16
    return r


def smull(a: int, b: int) -> int:
    """``SMULL``: the exact 64-bit signed product of two int32 (never overflows)."""
    return a * b


def smull_hilo(a: int, b: int) -> tuple[int, int]:
    """``SMULL RdLo, RdHi``: the product as (hi int32, lo uint32) register pair."""
    p = (a * b) & _M64
    hi = p >> 32
    return (hi - (1 << 32) if hi & _S32 else hi), p & _M32


def smmul(a: int, b: int) -> int:
    """``SMMUL``: the high 32 bits of the 64-bit product, i.e. floor(a*b / 2**32)."""
    return (a * b) >> 32


def smmulr(a: int, b: int) -> int:
    """``SMMULR``: high 32 bits of ``a*b + 0x80000000``: round half up of a*b / 2**32."""
    return (a * b + _S32) >> 32


def mul_q16(a: int, b: int) -> int:
    """Q16.16 multiply ``(int32_t)(((int64_t)a * b) >> 16)``: SMULL, ASR 16, keep low word.

    Rounds toward minus infinity (floor), error in [-1, 0) LSB; wraps when the result
    leaves int32 (as taking the low register of the shifted pair does).
    """
    return ((((a * b) >> 16) + _S32) & _M32) - _S32


def mul_q16_sat(a: int, b: int) -> int:
    """Q16.16 multiply, floor, then ``SSAT #32`` of the 64-bit result (no wrap)."""
    p = (a * b) >> 16
    return INT32_MIN if p < INT32_MIN else INT32_MAX if p > INT32_MAX else p


def mul_q16_round_sat(a: int, b: int) -> int:
    """Q16.16 multiply rounding half up (``+ 0x8000`` before ASR 16), then saturated."""
    p = (a * b + 0x8000) >> 16
    return INT32_MIN if p < INT32_MIN else INT32_MAX if p > INT32_MAX else p


def smull_asr(a: int, b: int, n: int) -> int:
    """``SMULL`` then a 64-bit ``ASR #n`` (floor), result as int64 (caller narrows it)."""
    return (a * b) >> n


def smull_asr_round(a: int, b: int, n: int) -> int:
    """``SMULL``, add ``1 << (n-1)`` (``ADDS``/``ADC``), 64-bit ``ASR #n``: round half up."""
    if not 1 <= n <= 63:
        raise ValueError(f"shift amount {n} outside 1..63")
    return (a * b + (1 << (n - 1))) >> n


def requantize(x: int, from_bits: int, to_bits: int) -> int:
    """Change fractional bits of an int32: ASR when dropping bits, saturating LSL when adding."""
    if from_bits >= to_bits:
        return x >> (from_bits - to_bits)
    v = x << (to_bits - from_bits)
    return INT32_MIN if v < INT32_MIN else INT32_MAX if v > INT32_MAX else v


def f32_to_q(x: float, frac_bits: int) -> int:
    """Driver-edge conversion ``(int32_t)(x * (float)(1 << frac_bits))`` in float32.

    ``x`` is first rounded to float32 (what the sensor puts on the wire), multiplied by
    ``2**frac_bits`` in float32 (exact unless it overflows to inf) and truncated toward
    zero. C leaves out-of-range and NaN conversions undefined (``VCVT.S32.F32`` saturates
    and maps NaN to 0); we define them the same way: +-inf and out-of-range saturate to
    INT32_MAX / INT32_MIN, NaN gives 0. Drivers check ``math.isfinite`` first and treat a
    non-finite sample as not fresh.
    """
    if not 0 <= frac_bits <= 31:
        raise ValueError(f"frac_bits {frac_bits} outside 0..31")
    with np.errstate(over="ignore", invalid="ignore"):
        y = np.float32(x) * np.float32(1 << frac_bits)
    yf = float(y)
    if math.isnan(yf):
        return 0
    if yf >= 2147483648.0:
        return INT32_MAX
    if yf <= -2147483648.0:
        return INT32_MIN
    return int(yf)  # int() truncates toward zero, like VCVT.S32.F32 (round-to-zero)
