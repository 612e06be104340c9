"""The B2 dialect's own messages as frozen dataclasses (see :mod:`groundstation.link.messages`).

B2_FC_STATUS (the flight computer's state and link health), B2_CONTROL (the longitudinal
loop, each tick) and B2_LATERAL (the bank loop, 10 Hz). The two loop messages keep the raw
Q16.16 integers the firmware sent (``protocols.scales``) and offer them in SI units through
their ``si`` property.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from groundstation.link.messages import Message
from protocols.scales import B2_CONTROL_Q, B2_LATERAL_Q, from_q


@dataclass(frozen=True, slots=True)
class B2FcStatus(Message):
    NAME: ClassVar[str] = "B2_FC_STATUS"
    time_boot_ms: int
    ref_id: int  # identity of the active table (protocols.b2r.identity), 0: none
    trigger_time_ms: int
    faults: int
    tx_dropped: int
    uart_overruns: int
    rx_bad_crc: int
    rx_bad_signature: int
    rx_dropped_bytes: int
    state: int
    signing: int


@dataclass(frozen=True, slots=True)
class B2ControlSI:
    """B2_CONTROL in SI units: seconds, rad, m; pulses stay in microseconds."""

    time_boot_s: float
    t_ref_s: float
    ref_index: int
    pitch_meas: float
    pitch_ref: float
    alt_meas: float
    alt_ref: float
    pitch_err: float
    alt_err: float
    tail_cmd: float
    tail_rot_cmd: float
    servo_left: int
    servo_right: int
    throttle: int
    state: int
    saturated: bool


@dataclass(frozen=True, slots=True)
class B2Control(Message):
    """B2_CONTROL as sent: Q16.16 raw integers (see ``protocols.scales.B2_CONTROL_Q``)."""

    NAME: ClassVar[str] = "B2_CONTROL"
    time_boot_ms: int
    t_ref_ms: int
    ref_index: int
    pitch_meas: int
    pitch_ref: int
    alt_meas: int
    alt_ref: int
    pitch_err: int
    alt_err: int
    tail_cmd: int
    tail_rot_cmd: int
    servo_left: int
    servo_right: int
    throttle: int
    state: int
    saturated: int

    @property
    def si(self) -> B2ControlSI:
        q = {name: from_q(getattr(self, name), fmt) for name, fmt in B2_CONTROL_Q.items()}
        return B2ControlSI(
            time_boot_s=self.time_boot_ms / 1000.0,
            t_ref_s=self.t_ref_ms / 1000.0,
            ref_index=self.ref_index,
            servo_left=self.servo_left,
            servo_right=self.servo_right,
            throttle=self.throttle,
            state=self.state,
            saturated=bool(self.saturated),
            **q,
        )


@dataclass(frozen=True, slots=True)
class B2LateralSI:
    """B2_LATERAL in SI units: seconds, rad, rad/s, m; pulses stay in microseconds."""

    time_boot_s: float
    roll_meas: float
    roll_ref: float
    yaw_meas: float
    yaw_rel: float
    yaw_ref: float
    roll_err: float
    yaw_err: float
    bank_cmd: float
    roll_rate: float
    fold_r_cmd: float
    fold_l_cmd: float
    servo_fold_r: int
    servo_fold_l: int
    state: int
    active: bool


@dataclass(frozen=True, slots=True)
class B2Lateral(Message):
    """B2_LATERAL as sent (the bank loop, 10 Hz): Q16.16 raw integers
    (``protocols.scales.B2_LATERAL_Q``)."""

    NAME: ClassVar[str] = "B2_LATERAL"
    time_boot_ms: int
    roll_meas: int
    roll_ref: int
    yaw_meas: int
    yaw_rel: int
    yaw_ref: int
    roll_err: int
    yaw_err: int
    bank_cmd: int
    roll_rate: int
    fold_r_cmd: int
    fold_l_cmd: int
    servo_fold_r: int
    servo_fold_l: int
    state: int
    active: int

    @property
    def si(self) -> B2LateralSI:
        q = {name: from_q(getattr(self, name), fmt) for name, fmt in B2_LATERAL_Q.items()}
        return B2LateralSI(
            time_boot_s=self.time_boot_ms / 1000.0,
            servo_fold_r=self.servo_fold_r,
            servo_fold_l=self.servo_fold_l,
            state=self.state,
            active=bool(self.active),
            **q,
        )
