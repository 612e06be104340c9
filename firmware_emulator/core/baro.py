"""Barometric altitude: table lookup, zeroing after arming, moving-average filter (100 Hz).

Input format: pressure in **Q12.20 hPa** (``PRESSURE_FRAC_BITS = 20``): raw = hPa * 2**20.
The driver converts HIL_SENSOR's float32 ``abs_pressure`` with
``(int32_t)(p * 1048576.0f)`` (:func:`firmware_emulator.core.fixedpoint.f32_to_q`). For any
float32 in [512, 2048) hPa the product is exact and the truncation loses nothing (the float's
step there is >= 2**-14 hPa), so the driver edge is lossless over the whole sensor range.
Range: up to 2048 hPa.

Altitude: linear interpolation in :data:`TABLE` (``baro_table.py``, 1 hPa steps, 300 to
1200 hPa; pressures outside are clamped to the ends and reported out of range)::

    i = (p - P_MIN) >> 20,   f = (p - P_MIN) & 0xFFFFF
    h = T[i] + ((T[i+1] - T[i]) * f + 2**19) >> 20       (SMULL, round half up)

Worst error against the float formula over 900..1100 hPa, measured on a dense sweep in
``tests/firmware_core/test_baro.py``: 1.04 mm at 900.5 hPa (interpolation error h''*step^2/8 is
1.04 mm at 900 hPa, plus under 1 LSB of rounding).

Zeroing: :func:`baro_start_zeroing` (on arming) makes the next ``zero_samples`` readings
average into ``h0`` (int64 sum, C division truncating toward zero); outputs are
``filtered - h0``. Before the first zeroing ``h0`` is 0, so the output is the absolute
(ISA) altitude.

Filter: moving average of the absolute altitude over ``window`` (1..64) readings, a ring
buffer plus a running int64 sum; mean = sum / n truncating toward zero (C ``/`` on
``int64_t``; for a power-of-two window GCC emits a biased shift with the same result), where
n is the number of readings so far until the window is full. The C buffer is
``int32_t buf[64]`` of which the first ``window`` entries are used; here the tuple has
exactly ``window`` entries.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emulator.core.baro_table import P_MAX_HPA, P_MIN_HPA, make_table
from firmware_emulator.core.fixedpoint import add64, div64_trunc, qsub, smull_asr_round, sub64

PRESSURE_FRAC_BITS = 20
MAX_WINDOW = 64

TABLE: tuple[int, ...] = make_table()
_P_MIN_RAW = P_MIN_HPA << PRESSURE_FRAC_BITS
_P_MAX_RAW = P_MAX_HPA << PRESSURE_FRAC_BITS
_FRAC_MASK = (1 << PRESSURE_FRAC_BITS) - 1
_LAST = len(TABLE) - 1


def pressure_in_range(p: int) -> bool:
    """Whether a Q12.20 hPa pressure lies inside the table."""
    return _P_MIN_RAW <= p <= _P_MAX_RAW


def altitude_from_pressure(p: int) -> int:
    """Q12.20 hPa pressure to Q16.16 m absolute altitude (clamped to the table's span)."""
    if p <= _P_MIN_RAW:
        return TABLE[0]
    if p >= _P_MAX_RAW:
        return TABLE[_LAST]
    off = p - _P_MIN_RAW
    i = off >> PRESSURE_FRAC_BITS
    h0 = TABLE[i]
    return h0 + smull_asr_round(TABLE[i + 1] - h0, off & _FRAC_MASK, PRESSURE_FRAC_BITS)


@dataclass(frozen=True, slots=True)
class BaroConfig:
    window: int = 8  # moving-average length, 1..64 readings
    zero_samples: int = 10  # readings averaged into the zero after arming, >= 1


@dataclass(frozen=True, slots=True)
class BaroState:
    buf: tuple[int, ...] = ()  # ring buffer of absolute altitudes, Q16.16 m
    head: int = 0  # next slot to write
    count: int = 0  # readings in the buffer (<= window)
    total: int = 0  # int64 running sum of buf
    h_abs: int = 0  # last unfiltered absolute altitude
    h_filt: int = 0  # last filtered absolute altitude
    in_range: bool = False  # last pressure inside the table
    zero_sum: int = 0  # int64 sum of readings while zeroing
    zero_n: int = 0  # readings summed so far
    zeroing: bool = False
    zeroed: bool = False  # h0 is valid for the current arming
    h0: int = 0  # zero altitude, Q16.16 m
    alt: int = 0  # output: h_filt - h0, Q16.16 m


def baro_init(cfg: BaroConfig) -> BaroState:
    if not 1 <= cfg.window <= MAX_WINDOW:
        raise ValueError(f"baro window must be 1..{MAX_WINDOW}, got {cfg.window}")
    if cfg.zero_samples < 1:
        raise ValueError(f"baro zero_samples must be >= 1, got {cfg.zero_samples}")
    return BaroState(buf=(0,) * cfg.window)


def baro_reset(cfg: BaroConfig) -> BaroState:
    return baro_init(cfg)


def baro_start_zeroing(cfg: BaroConfig, st: BaroState) -> BaroState:
    """Arm the zeroing: the next ``zero_samples`` readings define ``h0``."""
    return BaroState(
        st.buf, st.head, st.count, st.total, st.h_abs, st.h_filt, st.in_range,
        0, 0, True, False, st.h0, st.alt,
    )  # fmt: skip


def baro_step(cfg: BaroConfig, st: BaroState, pressure: int) -> tuple[BaroState, int]:
    """One fresh reading (Q12.20 hPa) -> (new state, altitude above zero, Q16.16 m)."""
    h = altitude_from_pressure(pressure)
    w = cfg.window
    head = st.head
    buf = st.buf
    if st.count == w:
        total = add64(sub64(st.total, buf[head]), h)
        count = w
    else:
        total = add64(st.total, h)
        count = st.count + 1
    buf = (*buf[:head], h, *buf[head + 1 :])
    head = head + 1 if head + 1 < w else 0
    h_filt = div64_trunc(total, count)
    zero_sum, zero_n, zeroing, zeroed, h0 = st.zero_sum, st.zero_n, st.zeroing, st.zeroed, st.h0
    if zeroing:
        zero_sum = add64(zero_sum, h)
        zero_n += 1
        if zero_n >= cfg.zero_samples:
            h0 = div64_trunc(zero_sum, zero_n)
            zeroing, zeroed = False, True
    alt = qsub(h_filt, h0)
    new = BaroState(
        buf, head, count, total, h, h_filt, _P_MIN_RAW <= pressure <= _P_MAX_RAW,
        zero_sum, zero_n, zeroing, zeroed, h0, alt,
    )  # fmt: skip
    return new, alt
