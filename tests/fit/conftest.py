"""HIL flights for the fit's tests, flown once per session against a changed plant.

The plant's aerodynamics differ from the model's by known amounts (thrust amplitude -15 %,
lift +10 %: :data:`TRUE`); each flight's log is the flight computer's own, downloaded by FTP
after the flight (``fly(flight_log=...)``), never the plant's truth.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.fit.model import FitModel, build_fit_model
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.model import planning_model
from groundstation.hil.plan_source import default_reference
from groundstation.hil.plant import Plant, Truth
from groundstation.hil.reference import Reference
from groundstation.planning.params import B2Params
from tests.fit.flights import SHORT_ABORT, TRUE, Logged


@pytest.fixture(scope="session")
def reference() -> Reference:
    return default_reference(log=lambda _m: None)


@pytest.fixture(scope="session")
def changed_plant() -> Plant:
    return Plant(planning_model(B2Params().with_values(aero=TRUE)))


@pytest.fixture(scope="session")
def logs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("flight-logs")


def _fly(reference: Reference, plant: Plant, path: Path, cfg: FlightConfig) -> Logged:
    truth: dict[int, Truth] = {}
    result = fly(reference, cfg, plant=plant, flight_log=path,
                 on_tick=lambda rec: truth.setdefault(rec.time_usec, rec.sample.truth))  # fmt: skip
    return Logged(path, result, truth)


@pytest.fixture(scope="session")
def changed_logs(reference: Reference, changed_plant: Plant, logs_dir: Path) -> list[Logged]:
    """Two launches (hand-launch spread and sensor noise of seeds 1 and 2)."""
    return [
        _fly(reference, changed_plant, logs_dir / f"changed-{seed}.b2l", FlightConfig(seed=seed))
        for seed in (1, 2)
    ]


@pytest.fixture(scope="session")
def glide_log(reference: Reference, changed_plant: Plant, logs_dir: Path) -> Logged:
    """THR_MAX at 1000 us: the motor never runs, the wings do not flap (a quiet flight)."""
    cfg = FlightConfig(seed=5, fc_params=(("THR_MAX", 1000),))
    return _fly(reference, changed_plant, logs_dir / "glide.b2l", cfg)


@pytest.fixture(scope="session")
def short_log(reference: Reference, changed_plant: Plant, logs_dir: Path) -> Logged:
    """A 25 deg pitch limit: the flight computer aborts a few ticks after the release."""
    limit = (("PITCH_ABORT", SHORT_ABORT),)
    cfg = FlightConfig(seed=6, spread=LaunchSpread.none(), fc_params=limit)
    return _fly(reference, changed_plant, logs_dir / "short.b2l", cfg)


@pytest.fixture(scope="session")
def fit_model() -> FitModel:
    return build_fit_model(B2Params())
