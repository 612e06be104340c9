"""Barometric altitude: integer table lookup vs the paper's float formula, filter vs numpy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from firmware_emulator.core.baro import (
    MAX_WINDOW,
    PRESSURE_FRAC_BITS,
    TABLE,
    BaroConfig,
    altitude_from_pressure,
    baro_init,
    baro_reset,
    baro_start_zeroing,
    baro_step,
    pressure_in_range,
)
from firmware_emulator.core.baro_table import P_MAX_HPA, P_MIN_HPA, altitude_m, make_table
from firmware_emulator.core.fixedpoint import f32_to_q

Q16 = 65536.0
P_SCALE = 2**PRESSURE_FRAC_BITS


def _formula(p_raw: np.ndarray) -> np.ndarray:
    p = p_raw.astype(np.float64) / P_SCALE
    return 44330.0 * (1.0 - (p / 1013.25) ** 0.1903)


def test_table_is_the_paper_formula_every_hpa() -> None:
    assert len(TABLE) == P_MAX_HPA - P_MIN_HPA + 1
    assert make_table() == TABLE
    assert all(isinstance(v, int) for v in TABLE)
    for p in (300, 900, 1013, 1100, 1200):
        assert abs(TABLE[p - P_MIN_HPA] / Q16 - altitude_m(float(p))) <= 0.5 / Q16
    # sea level is 0 m and the formula decreases with pressure
    assert abs(altitude_m(1013.25)) < 1e-12
    assert all(a > b for a, b in itertools.pairwise(TABLE))


def test_worst_error_over_900_to_1100_hpa_below_2_mm() -> None:
    """Dense sweep: every 1/64 hPa plus random points; documented worst error ~1.1 mm."""
    rng = np.random.default_rng(7)
    grid = np.arange(900 * P_SCALE, 1100 * P_SCALE + 1, P_SCALE // 64, dtype=np.int64)
    rand = rng.integers(900 * P_SCALE, 1100 * P_SCALE, size=20000, dtype=np.int64)
    p_raw = np.concatenate([grid, rand])
    h = np.array([altitude_from_pressure(int(p)) for p in p_raw], dtype=np.float64) / Q16
    err = np.abs(h - _formula(p_raw))
    worst = float(err.max())
    assert worst < 0.002  # goal was <= 1 cm
    assert worst > 0.0009  # the interpolation error is really there (~1 mm near 900 hPa)
    # interpolation error bound h'' * step^2 / 8 + 1.5 LSB of rounding, per point
    p = p_raw / P_SCALE
    h2 = 44330.0 * 0.1903 * 0.8097 / 1013.25**2 * (np.floor(p) / 1013.25) ** -1.8097
    assert np.all(err <= h2 / 8 + 1.5 / Q16)


def test_outside_the_table_clamps_and_reports() -> None:
    assert altitude_from_pressure(0) == TABLE[0]
    assert altitude_from_pressure(2047 * P_SCALE) == TABLE[-1]
    assert not pressure_in_range(P_MIN_HPA * P_SCALE - 1)
    assert pressure_in_range(P_MIN_HPA * P_SCALE)
    assert pressure_in_range(P_MAX_HPA * P_SCALE)
    assert not pressure_in_range(P_MAX_HPA * P_SCALE + 1)
    # on the grid points the lookup is the table entry
    assert altitude_from_pressure(1000 * P_SCALE) == TABLE[1000 - P_MIN_HPA]


def test_driver_edge_pressure_conversion_is_lossless() -> None:
    rng = np.random.default_rng(3)
    for x in rng.uniform(512.0, 2047.0, 2000).astype(np.float32):
        assert f32_to_q(float(x), PRESSURE_FRAC_BITS) == int(np.float64(x) * P_SCALE)
        assert f32_to_q(float(x), PRESSURE_FRAC_BITS) / P_SCALE == float(x)


@pytest.mark.parametrize("window", [1, 5, 8, 10, 64])
def test_moving_average_matches_numpy_with_truncating_division(window: int) -> None:
    cfg = BaroConfig(window=window, zero_samples=1)
    st = baro_init(cfg)
    rng = np.random.default_rng(window)
    p = (1013.0 + np.cumsum(rng.normal(0, 0.05, 400))) * P_SCALE
    h_seen: list[int] = []
    for raw in p.astype(np.int64):
        st, alt = baro_step(cfg, st, int(raw))
        h_seen.append(altitude_from_pressure(int(raw)))
        recent = np.array(h_seen[-window:], dtype=np.int64)
        total = int(recent.sum())
        n = len(recent)
        mean_trunc = int(np.fix(total / n)) if abs(total) < 2**52 else None
        assert st.h_filt == mean_trunc
        assert st.total == total
        assert alt == st.h_filt  # never zeroed: h0 = 0, absolute altitude
        # within one LSB of the float moving average
        assert abs(st.h_filt - recent.mean()) < 1.0


def test_negative_altitudes_truncate_toward_zero() -> None:
    cfg = BaroConfig(window=3, zero_samples=1)
    st = baro_init(cfg)
    for raw in (1050 * P_SCALE, 1050 * P_SCALE + 1, 1050 * P_SCALE + 7):
        st, _ = baro_step(cfg, st, raw)
    assert st.total < 0
    assert st.h_filt == -((-st.total) // 3)  # truncation, not floor


def test_zeroing_averages_the_first_readings_after_arming() -> None:
    cfg = BaroConfig(window=4, zero_samples=5)
    st = baro_init(cfg)
    base = 1000 * P_SCALE
    for _ in range(10):
        st, _ = baro_step(cfg, st, base)
    assert not st.zeroed
    assert st.alt == TABLE[1000 - P_MIN_HPA]  # absolute before any zeroing
    st = baro_start_zeroing(cfg, st)
    seen = []
    for k in range(5):
        raw = base - k * (P_SCALE // 10)  # climbing
        st, alt = baro_step(cfg, st, raw)
        seen.append(altitude_from_pressure(raw))
        assert st.zeroed == (k == 4)
    assert st.h0 == int(np.fix(sum(seen) / 5))
    assert alt == st.h_filt - st.h0
    # after zeroing, holding the same pressure: filtered altitude above the zero
    for _ in range(4):
        st, alt = baro_step(cfg, st, base - 4 * (P_SCALE // 10))
    assert alt == seen[-1] - st.h0
    assert alt > 0  # lower pressure than the zeroing average: above the arming point


def test_config_validation_and_reset() -> None:
    with pytest.raises(ValueError, match="window"):
        baro_init(BaroConfig(window=MAX_WINDOW + 1))
    with pytest.raises(ValueError, match="window"):
        baro_init(BaroConfig(window=0))
    with pytest.raises(ValueError, match="zero_samples"):
        baro_init(BaroConfig(zero_samples=0))
    cfg = BaroConfig()
    st, _ = baro_step(cfg, baro_init(cfg), 1000 * P_SCALE)
    assert baro_reset(cfg) == baro_init(cfg) != st
