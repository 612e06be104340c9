"""The load-cell thrust fit recovers the pronation amplitude the data were made with."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.planning.params import B2Params
from groundstation.planning.thrust_fit import (
    DEFAULT_DATA,
    RESOLUTION_N,
    ClampedThrust,
    LoadCellData,
    fit_pronation,
    mean_forces,
    read_csv,
    synthesize,
)

TOLERANCE_DEG = 0.5  # stated: the fit recovers the amplitude within 0.5 deg


def test_shipped_data_set_recovers_its_amplitude() -> None:
    data = read_csv(DEFAULT_DATA)
    assert DEFAULT_DATA.stat().st_size < 400_000
    # quantized to the sensor resolution, 1 kHz
    assert np.allclose(np.round(data.fx_n / RESOLUTION_N) * RESOLUTION_N, data.fx_n, atol=1e-9)
    assert np.allclose(np.diff(data.time_s), 1e-3, atol=1e-6)
    start = B2Params().with_values(pronation={"amplitude_deg": 12.0})  # far from the answer
    fit = fit_pronation(data, start)
    assert fit.amplitude_deg == pytest.approx(30.0, abs=TOLERANCE_DEG)
    assert fit.bias_n == pytest.approx(0.137, abs=0.002)
    assert fit.rms_residual_n < 0.005
    # thrust grows with the flapping frequency (Fig. 3)
    assert np.all(np.diff(fit.measured_n) > 0)


def test_other_amplitude_and_noise_are_recovered() -> None:
    p = B2Params()
    data = synthesize(p, amplitude_deg=22.0, frequencies_hz=(5.0, 7.0, 9.0), seed=11, noise_n=0.02)
    fit = fit_pronation(data, p)
    assert fit.amplitude_deg == pytest.approx(22.0, abs=TOLERANCE_DEG)


def test_clamped_thrust_comes_from_pronation() -> None:
    model = ClampedThrust(B2Params())
    assert abs(model.mean(10.0, 0.0)) < 1e-9  # symmetric strokes: no net thrust
    assert 0 < model.mean(6.0, 30.0) < model.mean(10.0, 30.0)


def test_processing_refuses_data_without_a_bias_segment() -> None:
    t = np.arange(2000) / 1000.0
    data = LoadCellData(t, np.zeros_like(t), np.full_like(t, 8.0))
    with pytest.raises(ParameterError, match="flap_hz == 0"):
        mean_forces(data)
