"""Fields of the telemetry messages, from the firmware's state (see telemetry.py for rates).

Values leave the integer world here, for display only: Q16.16 fields of B2_CONTROL stay
raw; ATTITUDE's pitch is the core's held pitch ``/ 65536``; roll, yaw, rates, pressure and
temperature are the last HIL sample's floats (telemetry only, never the control path).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from firmware_emulator.core import FcState, TickOutputs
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
    FirmwareVersionType,
    MavAutopilot,
    MavModeFlag,
    MavProtocolCapability,
    MavState,
    MavType,
)

if TYPE_CHECKING:
    from firmware_emulator.firmware import Firmware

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


def _boot_ms(fw: Firmware) -> int:
    return ((fw.clock.now_us - fw.boot_us) // 1000) & 0xFFFFFFFF


def control_fields(fw: Firmware, o: TickOutputs) -> dict[str, Any]:
    return {
        "time_boot_ms": _boot_ms(fw),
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


def lateral_fields(fw: Firmware, o: TickOutputs) -> dict[str, Any]:
    """B2_LATERAL from the last tick: the bank loop's Q16.16 values as the core holds them."""
    st = fw.core_state
    return {
        "time_boot_ms": _boot_ms(fw),
        "roll_meas": o.roll_meas,
        "roll_ref": o.roll_ref,
        "yaw_meas": o.yaw_meas,
        "yaw_rel": o.yaw_rel,
        "yaw_ref": o.yaw_ref,
        "roll_err": o.roll_err,
        "yaw_err": o.yaw_err,
        "bank_cmd": o.bank_cmd,
        "roll_rate": st.roll_rate,
        "fold_r_cmd": o.fold_r_cmd,
        "fold_l_cmd": o.fold_l_cmd,
        "servo_fold_r": o.servo_fold_r_us,
        "servo_fold_l": o.servo_fold_l_us,
        "state": o.state,
        "active": 1 if o.lateral_active else 0,
    }


def status_fields(fw: Firmware) -> dict[str, Any]:
    tp, hp = fw.telem_parser.counters, fw.hil_parser.counters
    st = fw.core_state
    return {
        "time_boot_ms": _boot_ms(fw),
        "ref_id": fw.refstore.identity if fw.refstore.active is not None else 0,
        "trigger_time_ms": (st.trigger_time_us // 1000) & 0xFFFFFFFF,
        "faults": st.faults | fw.faults,
        "tx_dropped": min(fw.tx_drops(), 0xFFFFFFFF),
        "uart_overruns": min(fw.telem_uart.overruns + fw.hil_uart.overruns, _U16),
        "rx_bad_crc": min(tp.bad_crc + hp.bad_crc, _U16),
        "rx_bad_signature": min(tp.bad_signature + tp.unsigned_refused + tp.replayed, _U16),
        "rx_dropped_bytes": min(tp.dropped_bytes + hp.dropped_bytes, _U16),
        "state": st.fc_state,
        "signing": 1 if fw.signing.config is not None else 0,
    }


def heartbeat_fields(fw: Firmware) -> dict[str, Any]:
    state = fw.core_state.fc_state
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


def build_stream(fw: Firmware, msgid: int) -> Out:
    """The periodic or requested message ``msgid`` (not B2_CONTROL)."""
    s = fw.latest
    if msgid == HEARTBEAT:
        return Out("HEARTBEAT", heartbeat_fields(fw), priority=True)
    if msgid == B2_FC_STATUS:
        return Out("B2_FC_STATUS", status_fields(fw), priority=False)
    if msgid == ATTITUDE:
        f: dict[str, Any] = {"time_boot_ms": _boot_ms(fw), "pitch": fw.core_state.pitch / 65536}
        if s is not None:
            f.update(roll=s.roll, yaw=s.yaw, rollspeed=s.rollspeed)
            f.update(pitchspeed=s.pitchspeed, yawspeed=s.yawspeed)
        return Out("ATTITUDE", f, priority=False)
    if msgid == SCALED_PRESSURE:
        f = {"time_boot_ms": _boot_ms(fw)}
        if s is not None:
            f["press_abs"] = s.abs_pressure_hpa
            if math.isfinite(s.temperature_c):
                f["temperature"] = max(-32768, min(32767, int(s.temperature_c * 100)))
        return Out("SCALED_PRESSURE", f, priority=False)
    if msgid == SERVO_OUTPUT_RAW:
        left, right, thr, fold_r, fold_l = fw.pwm.pulses()
        f = {"time_usec": fw.clock.now_us & 0xFFFFFFFF}
        f.update(servo1_raw=left, servo2_raw=right, servo3_raw=thr)
        f.update(servo4_raw=fold_r, servo5_raw=fold_l)
        return Out("SERVO_OUTPUT_RAW", f, priority=False)
    if msgid == AUTOPILOT_VERSION:
        f = {"capabilities": CAPABILITIES, "flight_sw_version": FLIGHT_SW_VERSION}
        return Out("AUTOPILOT_VERSION", f, priority=True)
    raise ValueError(f"message id {msgid} is not a telemetry stream")
