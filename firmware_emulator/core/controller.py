"""The composite 100 Hz control tick: sensors -> baro/trigger -> state machine -> PD -> PWM.

``core_step(cfg, state, inputs, ref)`` is a pure function; the firmware "system" (UARTs, HIL
I/O, params, telemetry) calls it once per tick with sensors already converted at the driver
edge (``firmware_emulator.core.driver``) and the active reference (``ref_view``) or ``None``.
Its configuration, state, inputs and outputs are the dataclasses of ``core_types.py``.

Order inside one tick:

1. A fresh sensor sample replaces the held one (pitch, pitch rate, x-acceleration) and
   feeds the baro filter; a stale tick only counts ``stale_ticks``.
2. In ARMED, once the baro zero is taken, a fresh sample feeds the launch trigger.
3. Conditions are evaluated and the transition table applied (``state_machine.py``).
   Entry actions: ARMED starts the baro zeroing and re-arms the trigger; FLYING stores the
   trigger time and restarts the PD's climb difference; ABORT latches a ``B2_FAULT`` bit;
   a clear request (from DONE/ABORT) clears the latched bits.
4. Outputs by the new state:

   * FLYING: reference sample ``index = (flight_ticks * tick_us) // sample_period_us``
     (the trigger tick is flight tick 0), PD loop, throttle from the reference.
   * ARMED: open loop, the tail pre-positioned at the reference's first sample; throttle off.
   * every other state: servos at neutral + trim, throttle off (the throttle cut at the end
     of the reference and on abort).

Reference finished: the index reaches ``n_samples`` (each sample was used for one sample
period); that tick is already DONE.

Lateral (the banked turn, ``lateral.py``): roll, its rate, yaw and its rate are held like
pitch. The launch trigger's tick stores the heading (``yaw_zero``). In FLYING with a lateral
reference and ``LAT_ENABLE`` the bank loop sets the tail rotation (into the PD's mix) and
the folds; otherwise the reference's tail rotation and folds are fed forward (a launch: no
folds, wings open). ARMED pre-positions the folds at the first sample; every other state
holds the wings open. ``|roll| > roll_abort_limit`` (when not 0) aborts in FLYING as the
pitch limit does.
"""

from __future__ import annotations

from firmware_emulator.core.baro import (
    BaroState,
    baro_init,
    baro_start_zeroing,
    baro_step,
)
from firmware_emulator.core.core_types import CoreConfig, CoreState, TickInputs, TickOutputs
from firmware_emulator.core.fixedpoint import iabs_sat, qsub, u32
from firmware_emulator.core.lateral import (
    LateralInputs,
    feedforward,
    lateral_check,
    lateral_step,
)
from firmware_emulator.core.pd import (
    MixOutputs,
    PdConfig,
    PdInputs,
    mix,
    pd_init,
    pd_reset,
    pd_step,
)
from firmware_emulator.core.prearm import prearm_checks
from firmware_emulator.core.reference import RefView
from firmware_emulator.core.servo import (
    FOLD_OPEN_Q16,
    THROTTLE_FULL_US,
    THROTTLE_OFF_US,
    fold_to_pulse_us,
    pulse_to_ccr,
    throttle_to_pulse_us,
)
from firmware_emulator.core.state_machine import COND_BIT, FcState, Reason, next_state_mask
from firmware_emulator.core.trigger import trigger_init, trigger_step
from protocols.wire import Fault

_FAULT_OF_REASON: dict[Reason, int] = {  # the latched B2_FAULT bit of each abort
    Reason.PITCH_LIMIT: int(Fault.PITCH_LIMIT),
    Reason.ROLL_LIMIT: int(Fault.ROLL_LIMIT),
    Reason.SENSOR_TIMEOUT: int(Fault.SENSOR_TIMEOUT),
    Reason.DISARMED_IN_FLIGHT: int(Fault.DISARMED_IN_FLIGHT),
}
_STALE_CAP = 0xFFFF


def core_init(cfg: CoreConfig) -> CoreState:
    """Power-on state (BOOT); validates the configuration (ValueError naming the field)."""
    if cfg.tick_us <= 0:
        raise ValueError(f"tick_us must be positive, got {cfg.tick_us}")
    if cfg.sensor_timeout_ticks < 1:
        raise ValueError(f"sensor_timeout_ticks must be >= 1, got {cfg.sensor_timeout_ticks}")
    if cfg.pitch_abort_limit <= 0:
        raise ValueError(f"pitch_abort_limit must be positive, got {cfg.pitch_abort_limit}")
    if not THROTTLE_OFF_US <= cfg.throttle_max_us <= THROTTLE_FULL_US:
        raise ValueError(f"throttle_max_us {cfg.throttle_max_us} outside 1000..2000")
    if cfg.roll_abort_limit < 0:
        raise ValueError(f"roll_abort_limit must be >= 0 (0: off), got {cfg.roll_abort_limit}")
    lateral_check(cfg.lateral)
    return CoreState(
        baro=baro_init(cfg.baro), trigger=trigger_init(cfg.trigger), pd=pd_init(cfg.pd)
    )


def core_reset(cfg: CoreConfig) -> CoreState:
    """Same as a reboot: back to BOOT with every block reset."""
    return core_init(cfg)


def core_reconfigure(cfg: CoreConfig, st: CoreState) -> CoreState:
    """Adopt a new configuration (params changed) keeping the state machine's state.

    Resets the blocks whose state depends on their configuration (the baro filter when its
    window changed). The system should only change params outside ARMED / FLYING.
    """
    core_init(cfg)  # validate
    baro = st.baro if len(st.baro.buf) == cfg.baro.window else baro_init(cfg.baro)
    return _replace_baro(st, baro)


def _replace_baro(st: CoreState, baro: BaroState) -> CoreState:
    return CoreState(
        st.fc_state, st.ticks, st.flight_ticks, st.stale_ticks, st.have_sensors, st.pitch,
        st.pitch_rate, st.acc_x, baro, st.trigger, st.pd, st.faults, st.trigger_time_us,
        st.roll, st.roll_rate, st.yaw, st.yaw_rate, st.yaw_zero,
    )  # fmt: skip


_B_BOOT = COND_BIT["boot_done"]
_B_REF = COND_BIT["reference_valid"]
_B_ARM = COND_BIT["arm_requested"]
_B_PREARM = COND_BIT["prearm_ok"]
_B_DISARM = COND_BIT["disarm_requested"]
_B_TRIG = COND_BIT["triggered"]
_B_FIN = COND_BIT["reference_finished"]
_B_PITCH = COND_BIT["pitch_limit"]
_B_TIMEOUT = COND_BIT["sensor_timeout"]
_B_CLEAR = COND_BIT["clear_requested"]
_B_ROLL = COND_BIT["roll_limit"]
_ARMED = int(FcState.ARMED)
_FLYING = int(FcState.FLYING)
_RL = int(FcState.REFERENCE_LOADED)
_NEUTRAL_CACHE: dict[PdConfig, MixOutputs] = {}


def _neutral(cfg: PdConfig) -> MixOutputs:
    m = _NEUTRAL_CACHE.get(cfg)
    if m is None:
        m = _NEUTRAL_CACHE[cfg] = mix(cfg, 0, 0)
    return m


def core_step(
    cfg: CoreConfig, st: CoreState, inp: TickInputs, ref: RefView | None
) -> tuple[CoreState, TickOutputs]:
    """One control tick. Pure: same (cfg, st, inp, ref) -> same result."""
    state = st.fc_state
    fresh = inp.sensor_fresh
    baro = st.baro
    if fresh:
        pitch, pitch_rate, acc_x = inp.pitch, inp.pitch_rate, inp.acc_x
        roll, roll_rate, yaw, yaw_rate = inp.roll, inp.roll_rate, inp.yaw, inp.yaw_rate
        baro, _ = baro_step(cfg.baro, baro, inp.pressure)
        stale = 0
        have = True
    else:
        pitch, pitch_rate, acc_x = st.pitch, st.pitch_rate, st.acc_x
        roll, roll_rate, yaw, yaw_rate = st.roll, st.roll_rate, st.yaw, st.yaw_rate
        stale = st.stale_ticks + 1 if st.stale_ticks < _STALE_CAP else _STALE_CAP
        have = st.have_sensors
    alt = baro.alt

    trig = st.trigger
    if state == _ARMED and fresh and baro.zeroed:
        trig, _ = trigger_step(cfg.trigger, trig, acc_x, inp.time_us)

    mask = 0
    if inp.boot_done:
        mask |= _B_BOOT
    if ref is not None:
        mask |= _B_REF
    if inp.disarm_request:
        mask |= _B_DISARM
    if trig.fired:
        mask |= _B_TRIG
    if inp.clear_request:
        mask |= _B_CLEAR
    sensors_ok = have and stale < cfg.sensor_timeout_ticks
    if not sensors_ok:
        mask |= _B_TIMEOUT
    if iabs_sat(pitch) > cfg.pitch_abort_limit:
        mask |= _B_PITCH
    if cfg.roll_abort_limit > 0 and iabs_sat(roll) > cfg.roll_abort_limit:
        mask |= _B_ROLL
    if (
        state == _FLYING
        and ref is not None
        and (st.flight_ticks * cfg.tick_us) // ref.sample_period_us >= ref.n_samples
    ):
        mask |= _B_FIN
    failures: tuple[int, ...] = ()
    if inp.arm_request:
        mask |= _B_ARM
        if state not in (_ARMED, _FLYING):
            failures = tuple(
                int(f)
                for f in prearm_checks(
                    in_reference_loaded=state == _RL,
                    reference_valid=ref is not None,
                    sensors_ok=sensors_ok,
                    baro_in_range=baro.in_range,
                    acc_x=acc_x,
                    trigger_threshold=cfg.trigger.threshold,
                    pitch=pitch,
                    launch_pitch=ref.pitch[0] if ref is not None else 0,
                    pitch_window=cfg.prearm_pitch_window,
                    reference_lateral=ref is not None and ref.lateral,
                    lateral_enabled=cfg.lateral.enable != 0,
                    roll_limit=cfg.roll_abort_limit,
                )
            )
            if not failures:
                mask |= _B_PREARM

    new_state, reason = next_state_mask(state, mask)
    new = int(new_state)
    faults = st.faults
    flight_ticks = st.flight_ticks
    trigger_time_us = st.trigger_time_us
    pd_state = st.pd
    yaw_zero = st.yaw_zero
    if reason:
        if new == _ARMED:
            baro = baro_start_zeroing(cfg.baro, baro)
            trig = trigger_init(cfg.trigger)
            trigger_time_us = 0
            flight_ticks = 0
        elif new == _FLYING:
            trigger_time_us = trig.fire_time_us
            flight_ticks = 0
            pd_state = pd_reset(cfg.pd, alt)
            yaw_zero = yaw
        elif reason == Reason.CLEARED:
            faults = 0
        faults |= _FAULT_OF_REASON.get(reason, 0)

    pitch_ref = alt_ref = pitch_err = alt_err = climb = 0
    t_ref_ms = index = 0
    roll_ref = yaw_ref = yaw_rel = roll_err = yaw_err = bank = 0
    retract_r = retract_l = 0
    active = False
    throttle = THROTTLE_OFF_US
    if new == _FLYING and ref is not None:
        k = flight_ticks
        index = (k * cfg.tick_us) // ref.sample_period_us
        if index >= ref.n_samples:
            index = ref.n_samples - 1
        t_ref_ms = (k * cfg.tick_us) // 1000
        pitch_ref = ref.pitch[index]
        alt_ref = ref.alt[index]
        rot_ref = ref.tail_rot[index]
        rr = ref.retract_r[index] if ref.retract_r else 0
        rl = ref.retract_l[index] if ref.retract_l else 0
        if ref.lateral:
            roll_ref, yaw_ref = ref.roll[index], ref.yaw[index]
        if ref.lateral and cfg.lateral.enable:
            lat = lateral_step(
                cfg.lateral,
                LateralInputs(roll_ref, yaw_ref, rot_ref, rr, rl, roll, roll_rate, yaw, yaw_zero),
            )
            rot_ref, retract_r, retract_l = lat.tail_rot, lat.retract_r, lat.retract_l
            yaw_rel, roll_err, yaw_err, bank = lat.yaw_rel, lat.roll_err, lat.yaw_err, lat.bank
            active = True
        else:
            retract_r, retract_l = feedforward(cfg.lateral, rr, rl)
        pd_state, pdo = pd_step(
            cfg.pd,
            pd_state,
            PdInputs(
                pitch_ref,
                alt_ref,
                ref.tail[index],
                pitch,
                pitch_rate,
                alt,
                ref.pitch_rate[index],
                ref.climb[index],
                rot_ref,
            ),
        )
        m = pdo.mix
        pitch_err, alt_err, climb = pdo.pitch_err, pdo.alt_err, pdo.climb
        throttle = throttle_to_pulse_us(ref.throttle[index], cfg.throttle_max_us)
        flight_ticks = k + 1
    elif new == _ARMED and ref is not None:
        pitch_ref = ref.pitch[0]
        alt_ref = ref.alt[0]
        pitch_err = qsub(pitch_ref, pitch)
        alt_err = qsub(alt_ref, alt)
        m = mix(cfg.pd, ref.tail[0], ref.tail_rot[0])
        retract_r, retract_l = feedforward(
            cfg.lateral,
            ref.retract_r[0] if ref.retract_r else 0,
            ref.retract_l[0] if ref.retract_l else 0,
        )
        if ref.lateral:
            roll_ref, yaw_ref = ref.roll[0], ref.yaw[0]
    else:
        m = _neutral(cfg.pd)

    fold_r_us, fold_l_us = fold_to_pulse_us(retract_r), fold_to_pulse_us(retract_l)
    new_st = CoreState(
        new, st.ticks + 1, flight_ticks, stale, have, pitch, pitch_rate, acc_x,
        baro, trig, pd_state, faults, trigger_time_us, roll, roll_rate, yaw, yaw_rate, yaw_zero,
    )  # fmt: skip
    out = TickOutputs(
        new, state, int(reason), faults, failures, new in (_ARMED, _FLYING),
        m.servo_left_us, m.servo_right_us, throttle, m.ccr_left, m.ccr_right, throttle,
        t_ref_ms, index, pitch, pitch_ref, alt, alt_ref, pitch_err, alt_err,
        m.tail_cmd, m.tail_rot_cmd, 1 if m.saturated else 0,
        trigger_time_us, u32(trigger_time_us // 1000), climb, baro.zeroed,
        roll, roll_ref, yaw, yaw_rel, yaw_ref, roll_err, yaw_err, bank,
        qsub(FOLD_OPEN_Q16, retract_r), qsub(FOLD_OPEN_Q16, retract_l),
        fold_r_us, fold_l_us, pulse_to_ccr(fold_r_us), pulse_to_ccr(fold_l_us), active,
    )  # fmt: skip
    return new_st, out
