"""Fields of the telemetry messages, from a :class:`TelemetrySnapshot` of the firmware's state
(see telemetry.py for rates).

The builders read only the snapshot (the firmware makes one per message it sends), never the
firmware itself. Values leave the integer world here, for display only: Q16.16 fields of
B2_CONTROL stay raw; ATTITUDE's pitch is the core's held pitch ``/ 65536``; roll, yaw, rates,
pressure and temperature are the last HIL sample's floats (telemetry only, never the control
path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from firmware_emulator.core import TickOutputs
from firmware_emulator.hil_io import HilSample
from firmware_emulator.services import Out
from firmware_emulator.services.telemetry import (
    ATTITUDE,
    AUTOPILOT_VERSION,
    B2_FC_STATUS,
    HEARTBEAT,
    SCALED_PRESSURE,
    SERVO_OUTPUT_RAW,
)
from protocols.wire import (
    FcState,
    FirmwareVersionType,
    MavAutopilot,
    MavModeFlag,
    MavProtocolCapability,
    MavState,
    MavType,
)

#: What ``b2fc`` declares in AUTOPILOT_VERSION: MAVLink 2, MAVLink FTP, and parameters as
#: REAL32 under the C-cast encoding. Not COMMAND_INT (answered UNSUPPORTED: every command goes
#: by COMMAND_LONG), no mission, offboard-setpoint, terrain, termination or compass protocol.
CAPABILITIES = (
    MavProtocolCapability.MAVLINK2
    | MavProtocolCapability.FTP
    | MavProtocolCapability.PARAM_ENCODE_C_CAST
)
#: 0.1.0, a development build (major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE).
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | FirmwareVersionType.DEV
_SYSTEM_STATUS = {
    FcState.BOOT: MavState.BOOT,
    FcState.ARMED: MavState.ACTIVE,
    FcState.FLYING: MavState.ACTIVE,
    FcState.ABORT: MavState.CRITICAL,
}
_U16 = 0xFFFF
_U32 = 0xFFFFFFFF


@dataclass(frozen=True, slots=True)
class TelemetrySnapshot:
    """What the telemetry messages report, read from the firmware at one board time."""

    now_us: int  # board clock
    time_boot_ms: int  # since the last boot, uint32 wrap
    fc_state: int
    held_pitch: int  # the core's held VN-100 pitch, Q16.16 rad
    trigger_time_us: int
    faults: int  # core and board B2_FAULT bits
    ref_id: int  # identity of the active table, 0: none
    signing: bool
    tx_dropped: int
    uart_overruns: int
    rx_bad_crc: int
    rx_bad_signature: int  # bad signature + unsigned refused + replayed
    rx_dropped_bytes: int
    pulses: tuple[int, int, int, int, int]  # TIM3/TIM4 pulse widths (PwmOutputs.pulses), us
    sample: HilSample | None  # the last HIL pair


def boot_ms(now_us: int, boot_us: int) -> int:
    """``time_boot_ms`` of a message sent at board time ``now_us``."""
    return ((now_us - boot_us) // 1000) & _U32


def control_fields(time_boot_ms: int, o: TickOutputs) -> dict[str, Any]:
    return {
        "time_boot_ms": time_boot_ms,
        "t_ref_ms": o.t_ref_ms & 0xFFFFFFFF,
        "ref_index": min(o.ref_index, _U16),
        "pitch_meas": o.pitch_meas,
        "pitch_ref": o.pitch_ref,
        "alt_meas": o.alt_meas,
        "alt_ref": o.alt_ref,
        "pitch_err": o.pitch_err,
        "alt_err": o.alt_err,
        "tail_cmd": o.tail_cmd,
        "tail_rot_cmd": o.tail_rot_cmd,
        "servo_left": o.servo_left_us,
        "servo_right": o.servo_right_us,
        "throttle": o.throttle_us,
        "state": o.state,
        "saturated": o.saturated,
    }


def lateral_fields(time_boot_ms: int, roll_rate: int, o: TickOutputs) -> dict[str, Any]:
    """B2_LATERAL from the last tick: the bank loop's Q16.16 values as the core holds them
    (``roll_rate``: the core's held roll rate)."""
    return {
        "time_boot_ms": time_boot_ms,
        "roll_meas": o.roll_meas,
        "roll_ref": o.roll_ref,
        "yaw_meas": o.yaw_meas,
        "yaw_rel": o.yaw_rel,
        "yaw_ref": o.yaw_ref,
        "roll_err": o.roll_err,
        "yaw_err": o.yaw_err,
        "bank_cmd": o.bank_cmd,
        "roll_rate": roll_rate,
        "fold_r_cmd": o.fold_r_cmd,
        "fold_l_cmd": o.fold_l_cmd,
        "servo_fold_r": o.servo_fold_r_us,
        "servo_fold_l": o.servo_fold_l_us,
        "state": o.state,
        "active": 1 if o.lateral_active else 0,
    }


def status_fields(s: TelemetrySnapshot) -> dict[str, Any]:
    return {
        "time_boot_ms": s.time_boot_ms,
        "ref_id": s.ref_id,
        "trigger_time_ms": (s.trigger_time_us // 1000) & _U32,
        "faults": s.faults,
        "tx_dropped": min(s.tx_dropped, _U32),
        "uart_overruns": min(s.uart_overruns, _U16),
        "rx_bad_crc": min(s.rx_bad_crc, _U16),
        "rx_bad_signature": min(s.rx_bad_signature, _U16),
        "rx_dropped_bytes": min(s.rx_dropped_bytes, _U16),
        "state": s.fc_state,
        "signing": 1 if s.signing else 0,
    }


def heartbeat_fields(snap: TelemetrySnapshot) -> dict[str, Any]:
    state = snap.fc_state
    armed = state in (FcState.ARMED, FcState.FLYING)
    # sensors always come over the HIL link: the emulated board is in HIL mode by construction
    base = MavModeFlag.CUSTOM_MODE_ENABLED | MavModeFlag.HIL_ENABLED
    return {
        "type": MavType.FLAPPING_WING,
        "autopilot": MavAutopilot.GENERIC,  # not PX4's or ArduPilot's conventions
        "base_mode": base | (MavModeFlag.SAFETY_ARMED if armed else 0),
        "custom_mode": state,  # B2_FC_STATE
        "system_status": _SYSTEM_STATUS.get(FcState(state), MavState.STANDBY),
        "mavlink_version": 3,
    }


def build_stream(snap: TelemetrySnapshot, msgid: int) -> Out:
    """The periodic or requested message ``msgid`` (not B2_CONTROL)."""
    s = snap.sample
    if msgid == HEARTBEAT:
        return Out("HEARTBEAT", heartbeat_fields(snap), priority=True)
    if msgid == B2_FC_STATUS:
        return Out("B2_FC_STATUS", status_fields(snap), priority=False)
    if msgid == ATTITUDE:
        f: dict[str, Any] = {"time_boot_ms": snap.time_boot_ms, "pitch": snap.held_pitch / 65536}
        if s is not None:
            f.update(roll=s.roll, yaw=s.yaw, rollspeed=s.rollspeed)
            f.update(pitchspeed=s.pitchspeed, yawspeed=s.yawspeed)
        return Out("ATTITUDE", f, priority=False)
    if msgid == SCALED_PRESSURE:
        f = {"time_boot_ms": snap.time_boot_ms}
        if s is not None:
            f["press_abs"] = s.abs_pressure_hpa
            if math.isfinite(s.temperature_c):
                f["temperature"] = max(-32768, min(32767, int(s.temperature_c * 100)))
        return Out("SCALED_PRESSURE", f, priority=False)
    if msgid == SERVO_OUTPUT_RAW:
        left, right, thr, fold_r, fold_l = snap.pulses
        f = {"time_usec": snap.now_us & _U32}
        f.update(servo1_raw=left, servo2_raw=right, servo3_raw=thr)
        f.update(servo4_raw=fold_r, servo5_raw=fold_l)
        return Out("SERVO_OUTPUT_RAW", f, priority=False)
    if msgid == AUTOPILOT_VERSION:
        f = {"capabilities": CAPABILITIES, "flight_sw_version": FLIGHT_SW_VERSION}
        return Out("AUTOPILOT_VERSION", f, priority=True)
    raise ValueError(f"message id {msgid} is not a telemetry stream")
