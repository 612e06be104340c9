"""Pre-arm checks: the reasons an arm request is refused (sent out as STATUSTEXT)."""

from __future__ import annotations

from enum import IntEnum

from firmware_emulator.core.fixedpoint import iabs_sat, qsub


class PrearmFailure(IntEnum):
    """Why arming was refused. Texts in :data:`PREARM_TEXT`."""

    NO_REFERENCE = 1
    SENSORS_STALE = 2
    BARO_OUT_OF_RANGE = 3
    ACCEL_ABOVE_TRIGGER = 4
    PITCH_OUTSIDE_LAUNCH_WINDOW = 5
    NOT_READY = 6
    LATERAL_OFF = 7
    NO_ROLL_LIMIT = 8


#: One-line texts for STATUSTEXT (each under 50 characters).
PREARM_TEXT: dict[PrearmFailure, str] = {
    PrearmFailure.NO_REFERENCE: "PreArm: no valid reference table",
    PrearmFailure.SENSORS_STALE: "PreArm: sensors stale or never received",
    PrearmFailure.BARO_OUT_OF_RANGE: "PreArm: pressure outside baro table",
    PrearmFailure.ACCEL_ABOVE_TRIGGER: "PreArm: x-accel already above trigger",
    PrearmFailure.PITCH_OUTSIDE_LAUNCH_WINDOW: "PreArm: pitch far from launch pitch",
    PrearmFailure.NOT_READY: "PreArm: not in REFERENCE_LOADED",
    PrearmFailure.LATERAL_OFF: "PreArm: turn reference but LAT_ENABLE is 0",
    PrearmFailure.NO_ROLL_LIMIT: "PreArm: turn reference but ROLL_ABORT is 0",
}


def prearm_checks(
    *,
    in_reference_loaded: bool,
    reference_valid: bool,
    sensors_ok: bool,
    baro_in_range: bool,
    acc_x: int,
    trigger_threshold: int,
    pitch: int,
    launch_pitch: int,
    pitch_window: int,
    reference_lateral: bool = False,
    lateral_enabled: bool = True,
    roll_limit: int = 1,
) -> tuple[PrearmFailure, ...]:
    """All failed checks, in enum order (empty tuple: arming allowed).

    ``acc_x``, ``trigger_threshold`` are Q16.16 m/s^2; ``pitch``, ``launch_pitch`` (the
    reference's first pitch sample) and ``pitch_window`` Q16.16 rad; a window of 0 turns
    the launch-pitch check off. A lateral reference (the banked turn) needs the bank loop
    enabled and a roll abort limit (``roll_limit`` > 0): the flight computer never leaves the
    hand with a turn it would not bank, or could not stop.
    """
    out: list[PrearmFailure] = []
    if not reference_valid:
        out.append(PrearmFailure.NO_REFERENCE)
    if not sensors_ok:
        out.append(PrearmFailure.SENSORS_STALE)
    if sensors_ok and not baro_in_range:
        out.append(PrearmFailure.BARO_OUT_OF_RANGE)
    if sensors_ok and acc_x > trigger_threshold:
        out.append(PrearmFailure.ACCEL_ABOVE_TRIGGER)
    if (
        sensors_ok
        and reference_valid
        and pitch_window > 0
        and iabs_sat(qsub(pitch, launch_pitch)) > pitch_window
    ):
        out.append(PrearmFailure.PITCH_OUTSIDE_LAUNCH_WINDOW)
    if not in_reference_loaded:
        out.append(PrearmFailure.NOT_READY)
    if reference_valid and reference_lateral and not lateral_enabled:
        out.append(PrearmFailure.LATERAL_OFF)
    if reference_valid and reference_lateral and roll_limit <= 0:
        out.append(PrearmFailure.NO_ROLL_LIMIT)
    return tuple(out)
