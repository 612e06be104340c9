"""Integer-only control core of the B2 flight computer (see docs/firmware_core.md).

Public API, re-exported from the block modules:

* ``core_init(cfg) -> CoreState``, ``core_step(cfg, state, inputs, ref) -> (CoreState,
  TickOutputs)``, ``core_reset(cfg)``, ``core_reconfigure(cfg, state)``  (controller.py)
* ``CoreConfig``, ``CoreState``, ``TickInputs``, ``TickOutputs``  (core_types.py)
* ``ref_view(table) -> RefView``  (reference.py)
* ``convert_sensors(pitch, ygyro, xacc, abs_pressure_hpa) -> SensorSample``, ``vn100_pitch``
  (driver.py)
* ``FcState``, ``Reason``, ``REASON_TEXT``, ``Conditions``, ``next_state``  (state_machine.py)
* ``PrearmFailure``, ``PREARM_TEXT``  (prearm.py)
"""

from firmware_emulator.core.baro import BaroConfig, BaroState, altitude_from_pressure
from firmware_emulator.core.controller import core_init, core_reconfigure, core_reset, core_step
from firmware_emulator.core.core_types import CoreConfig, CoreState, TickInputs, TickOutputs
from firmware_emulator.core.driver import SensorSample, convert_sensors, vn100_pitch
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.pd import PdConfig
from firmware_emulator.core.prearm import PREARM_TEXT, PrearmFailure
from firmware_emulator.core.reference import RefView, ref_view
from firmware_emulator.core.servo import (
    SERVO_NEUTRAL_US,
    THROTTLE_OFF_US,
    TIM3_ARR,
    TIM3_PSC,
)
from firmware_emulator.core.state_machine import (
    REASON_TEXT,
    Conditions,
    FcState,
    Reason,
    next_state,
)
from firmware_emulator.core.trigger import TriggerConfig

__all__ = [
    "PREARM_TEXT",
    "REASON_TEXT",
    "SERVO_NEUTRAL_US",
    "THROTTLE_OFF_US",
    "TIM3_ARR",
    "TIM3_PSC",
    "BaroConfig",
    "BaroState",
    "Conditions",
    "CoreConfig",
    "CoreState",
    "FcState",
    "LateralConfig",
    "PdConfig",
    "PrearmFailure",
    "Reason",
    "RefView",
    "SensorSample",
    "TickInputs",
    "TickOutputs",
    "TriggerConfig",
    "altitude_from_pressure",
    "convert_sensors",
    "core_init",
    "core_reconfigure",
    "core_reset",
    "core_step",
    "next_state",
    "ref_view",
    "vn100_pitch",
]
