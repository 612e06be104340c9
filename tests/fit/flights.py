"""What the fit's tests share: the changed plant's truth and a logged flight."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from groundstation.hil.flight_result import FlightResult
from groundstation.hil.plant import Truth

#: The plant flown: the model's aerodynamics changed by known amounts.
TRUE = {"thrust_scale": 0.85, "lift_scale": 1.10, "drag_scale": 1.0}
#: PITCH_ABORT 25 deg (rad): the nominal launch (21 deg) aborts just after the release
SHORT_ABORT = 0.4363323


@dataclass(frozen=True)
class Logged:
    path: Path
    result: FlightResult
    truth: dict[int, Truth]  # the plant's state at each sample time (time_usec)
