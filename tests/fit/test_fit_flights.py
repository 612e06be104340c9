"""The fit on HIL flights against a plant changed by known amounts, from the flight
computer's own logs (downloaded by FTP after each flight): what it recovers, what it says it
cannot identify, and the plan it makes better (issue 22, "Tests must show")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.errors import FitError
from groundstation.fit.data import FlightData, from_log
from groundstation.fit.estimator import Estimate, Options, estimate
from groundstation.fit.model import FitModel
from groundstation.fit.report import fitted_params
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.plant import Plant
from groundstation.hil.reference import Reference, from_bytes
from groundstation.hil.sensors import SensorParams
from groundstation.planning.launch import plan_launch
from groundstation.planning.longitudinal import SCALES
from groundstation.planning.params import B2Params
from groundstation.telemetry.flightlog import read_flight_log
from protocols import b2r
from tests.fit.flights import TRUE, Logged

pytestmark = pytest.mark.slow


def _data(logs: list[Logged]) -> list[FlightData]:
    return [from_log(read_flight_log(lg.path), lg.path.name) for lg in logs]


@pytest.fixture(scope="module")
def fit(fit_model: FitModel, changed_logs: list[Logged]) -> Estimate:
    return estimate(fit_model, _data(changed_logs), list(SCALES))


def test_the_changed_aerodynamics_are_recovered_within_3_se_and_5_percent(fit: Estimate) -> None:
    assert fit.names == SCALES and not fit.unidentified and not fit.at_bound
    for name in SCALES:
        value, se, true = fit.value(name), fit.se[fit.names.index(name)], TRUE[name]
        assert abs(value - true) <= 3 * se, (name, value, se)
        assert abs(value - true) <= 0.05 * true, (name, value)
        assert 0 < se < 0.01 * true  # two launches identify each to better than 1 %
    # the residuals are as noisy as the VN-100's datasheet says: the model is the plant's
    assert 0.8 < fit.s2 < 1.25
    for f in fit.flights:
        assert all(0.7 < rms < 1.4 for rms in f.rms.values()), f.rms


def test_each_flights_launch_is_its_own_unknown(fit: Estimate, changed_logs: list[Logged]) -> None:
    """The first node (the first tick after the release) holds each flight's launch: its
    speed and flight-path angle agree with the plant's truth at that tick within 3 standard
    errors, and the two launches (different hand throws) are told apart."""
    for f, lg in zip(fit.flights, changed_logs, strict=True):
        data = from_log(read_flight_log(lg.path), lg.path.name)
        t_us = data.start_us + round(data.t_s[data.start] * 1e6)
        tr = lg.truth[t_us]
        assert not tr.held  # free flight
        speed, angle = math.hypot(tr.vx, tr.vz), math.degrees(math.atan2(tr.vz, tr.vx))
        assert abs(f.launch_speed_ms - speed) <= 3 * f.launch_speed_se, (f, speed)
        assert abs(f.launch_angle_deg - angle) <= 3 * f.launch_angle_se_deg, (f, angle)
        assert f.launch_speed_se < 0.01 and f.launch_angle_se_deg < 0.1
    speeds = [f.launch_speed_ms for f in fit.flights]
    assert abs(speeds[0] - speeds[1]) > 0.05


def test_a_glide_is_too_quiet_to_identify_the_thrust(
    fit_model: FitModel, glide_log: Logged
) -> None:
    """No flapping: the thrust amplitude scales what the pronating wing adds, which is then
    nothing. It is named as not identified; lift and drag are still found."""
    assert glide_log.result.throttle_max == 0.0
    est = estimate(fit_model, _data([glide_log]), list(SCALES))
    assert "thrust_scale" not in est.names
    assert "no information" in est.unidentified["thrust_scale"]
    for name in ("lift_scale", "drag_scale"):
        i = est.names.index(name)
        assert abs(est.values[i] - TRUE[name]) <= 3 * est.se[i]


def test_a_flight_aborted_at_the_release_is_too_short(
    fit_model: FitModel, short_log: Logged
) -> None:
    assert short_log.result.fc_state == "ABORT"
    with pytest.raises(FitError, match=r"too short: 0\.0[0-9] s of free flight after the release"):
        estimate(fit_model, _data([short_log]), list(SCALES))


def test_a_fit_that_does_not_converge_says_so(
    fit_model: FitModel, changed_logs: list[Logged]
) -> None:
    with pytest.raises(FitError, match="did not converge in 1 iterations"):
        estimate(fit_model, _data(changed_logs), list(SCALES), options=Options(max_iterations=1))


def _fly_noiseless(ref: Reference, plant: Plant) -> tuple[float, float]:
    cfg = FlightConfig(seed=0, spread=LaunchSpread.none(), sensors=SensorParams.ideal())
    tk = fly(ref, cfg, plant=plant).tracking
    return tk.rms_pitch_deg, tk.rms_alt_m


def test_a_plan_with_the_fitted_parameters_tracks_the_changed_plant_better(
    fit: Estimate, reference: Reference, changed_plant: Plant
) -> None:
    """The default plan and the plan made with the fitted parameters, each flown once against
    the changed plant with a nominal hand launch and ideal sensors (so the difference is the
    plan's): both RMS errors are lower with the fitted one. (bench/fit_bench.py flies the
    noisy multi-seed comparison.)"""
    plan = plan_launch(params=fitted_params(B2Params(), fit))
    fitted_ref = from_bytes(b2r.encode(plan.reference()), "fitted")
    pitch_default, alt_default = _fly_noiseless(reference, changed_plant)
    pitch_fitted, alt_fitted = _fly_noiseless(fitted_ref, changed_plant)
    print(f"RMS pitch {pitch_default:.2f} -> {pitch_fitted:.2f} deg, "
          f"altitude {alt_default:.3f} -> {alt_fitted:.3f} m")  # fmt: skip
    assert pitch_fitted < pitch_default
    assert alt_fitted < 0.95 * alt_default
    assert np.isfinite([pitch_fitted, alt_fitted]).all()
