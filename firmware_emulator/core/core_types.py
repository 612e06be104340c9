"""The control core's data: its configuration, its state, and one tick's inputs and outputs.

Frozen dataclasses of Q16.16 integers (and counters), the fields ``core_step``
(``controller.py``) reads and returns; the C mirror's structs in ``firmware_emulator/c/b2core.h``
and the ARM ABI (``firmware_emulator/arm/abi.py``) follow them field for field.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from firmware_emulator.core.baro import BaroConfig, BaroState
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.pd import PdConfig, PdState
from firmware_emulator.core.servo import THROTTLE_FULL_US
from firmware_emulator.core.state_machine import FcState
from firmware_emulator.core.trigger import TriggerConfig, TriggerState


@dataclass(frozen=True, slots=True)
class CoreConfig:
    pd: PdConfig = field(default_factory=PdConfig)
    trigger: TriggerConfig = field(default_factory=TriggerConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    pitch_abort_limit: int = 68629  # Q16.16 rad, |pitch| above this in FLYING aborts (60 deg)
    sensor_timeout_ticks: int = 10  # consecutive stale ticks -> sensor timeout (100 ms)
    prearm_pitch_window: int = 0  # Q16.16 rad around the launch pitch; 0 = check off
    throttle_max_us: int = THROTTLE_FULL_US
    tick_us: int = 10_000
    lateral: LateralConfig = field(default_factory=LateralConfig)
    roll_abort_limit: int = 68629  # Q16.16 rad, |roll| above this in FLYING aborts; 0 = off


@dataclass(frozen=True, slots=True)
class CoreState:
    fc_state: int = int(FcState.BOOT)
    ticks: int = 0  # core_step calls since init
    flight_ticks: int = 0  # ticks since the trigger (FLYING), next one to run
    stale_ticks: int = 0  # consecutive ticks without a fresh sensor sample
    have_sensors: bool = False  # at least one fresh sample since init
    pitch: int = 0  # held VN-100 pitch, Q16.16 rad
    pitch_rate: int = 0  # held gyro pitch rate, Q16.16 rad/s
    acc_x: int = 0  # held body x specific force, Q16.16 m/s^2
    baro: BaroState = field(default_factory=BaroState)
    trigger: TriggerState = field(default_factory=TriggerState)
    pd: PdState = field(default_factory=PdState)
    faults: int = 0  # latched B2_FAULT bits owned by the core
    trigger_time_us: int = 0  # board time of the launch trigger (0 before)
    roll: int = 0  # held VN-100 roll, Q16.16 rad (right wing down positive)
    roll_rate: int = 0  # held gyro x (body roll rate), Q16.16 rad/s
    yaw: int = 0  # held VN-100 yaw, Q16.16 rad in [-pi, pi] (nose right positive)
    yaw_rate: int = 0  # held gyro z, Q16.16 rad/s
    yaw_zero: int = 0  # the yaw at the launch trigger: the plan's heading 0


@dataclass(frozen=True, slots=True)
class TickInputs:
    time_us: int  # board time of this tick (HIL time_usec in lockstep)
    sensor_fresh: bool = False  # a new HIL_SENSOR/attitude sample arrived for this tick
    pitch: int = 0  # Q16.16 rad (VN-100 pitch, FRD, nose up positive)
    pitch_rate: int = 0  # Q16.16 rad/s (ygyro)
    acc_x: int = 0  # Q16.16 m/s^2 (xacc, body forward)
    pressure: int = 0  # Q12.20 hPa
    arm_request: bool = False
    disarm_request: bool = False
    clear_request: bool = False
    boot_done: bool = True
    roll: int = 0  # Q16.16 rad (VN-100 roll, FRD)
    roll_rate: int = 0  # Q16.16 rad/s (xgyro)
    yaw: int = 0  # Q16.16 rad (VN-100 yaw)
    yaw_rate: int = 0  # Q16.16 rad/s (zgyro)


@dataclass(frozen=True, slots=True)
class TickOutputs:
    state: int  # FcState value after this tick
    prev_state: int
    reason: int  # Reason value of this tick's transition (0: none)
    faults: int  # latched core B2_FAULT bits
    prearm_failures: tuple[int, ...]  # PrearmFailure values when an arm request was refused
    armed: bool  # ARMED or FLYING (HEARTBEAT / HIL mode flag)
    servo_left_us: int
    servo_right_us: int
    throttle_us: int
    ccr_left: int  # TIM3 CH1
    ccr_right: int  # TIM3 CH2
    ccr_throttle: int  # TIM3 CH3
    t_ref_ms: int  # B2_CONTROL fields from here on
    ref_index: int
    pitch_meas: int
    pitch_ref: int
    alt_meas: int
    alt_ref: int
    pitch_err: int
    alt_err: int
    tail_cmd: int
    tail_rot_cmd: int
    saturated: int  # 0 / 1
    trigger_time_us: int
    trigger_time_ms: int  # uint32, for B2_FC_STATUS
    climb_meas: int  # Q16.16 m/s (FLYING only, else 0)
    baro_zeroed: bool
    roll_meas: int = 0  # lateral telemetry (B2_LATERAL) from here on; Q16.16 rad
    roll_ref: int = 0
    yaw_meas: int = 0  # as measured
    yaw_rel: int = 0  # heading since the launch trigger (FLYING with a lateral reference)
    yaw_ref: int = 0
    roll_err: int = 0  # (roll_ref + heading correction) - roll
    yaw_err: int = 0
    bank_cmd: int = 0  # the bank demand
    fold_r_cmd: int = 0  # commanded wing lengths, Q16.16 m
    fold_l_cmd: int = 0
    servo_fold_r_us: int = 0
    servo_fold_l_us: int = 0
    ccr_fold_r: int = 0  # TIM4 CH1
    ccr_fold_l: int = 0  # TIM4 CH2
    lateral_active: bool = False  # the bank loop ran this tick
