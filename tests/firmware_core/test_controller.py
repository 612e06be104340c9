"""The composite tick: whole flights, aborts, pre-arm refusals, integer reference time."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import pytest

from firmware_emulator.core import (
    CoreConfig,
    CoreState,
    FcState,
    PrearmFailure,
    Reason,
    RefView,
    TickInputs,
    TickOutputs,
    core_init,
    core_reconfigure,
    core_reset,
    core_step,
    ref_view,
)
from firmware_emulator.core.baro import BaroConfig
from firmware_emulator.core.fixedpoint import f32_to_q
from protocols import b2r
from protocols.b2r import Channel
from protocols.errors import ReferenceFormatError
from protocols.scales import QFormat
from tests.firmware_core.scenarios import N_REF, Event, launch_table, sensor_ticks

CFG = CoreConfig()


def fly(
    inputs: list[TickInputs], ref: RefView | None, cfg: CoreConfig = CFG
) -> tuple[CoreState, list[TickOutputs]]:
    st = core_init(cfg)
    outs = []
    for inp in inputs:
        st, out = core_step(cfg, st, inp, ref)
        outs.append(out)
    return st, outs


def transitions(outs: list[TickOutputs]) -> list[tuple[int, str, str]]:
    return [
        (k, FcState(o.state).name, Reason(o.reason).name) for k, o in enumerate(outs) if o.reason
    ]


def test_nominal_flight_follows_the_reference_to_done() -> None:
    ref = launch_table()
    inputs = sensor_ticks(220, Event(arm_at=5, launch_at=40))
    st, outs = fly(inputs, ref)
    # launch samples 25 +- 0.8 m/s^2: the trigger fires on the 3rd (tick 42)
    assert transitions(outs) == [
        (0, "REFERENCE_LOADED", "BOOT_WITH_REFERENCE"),
        (5, "ARMED", "ARMED"),
        (42, "FLYING", "TRIGGERED"),
        (42 + N_REF, "DONE", "REFERENCE_FINISHED"),
    ]
    flying = [o for o in outs if o.state == FcState.FLYING]
    assert len(flying) == N_REF
    assert [o.ref_index for o in flying] == list(range(N_REF))
    assert [o.t_ref_ms for o in flying] == [10 * k for k in range(N_REF)]
    assert all(o.pitch_ref == ref.pitch[o.ref_index] for o in flying)
    assert all(o.alt_ref == ref.alt[o.ref_index] for o in flying)
    assert all(o.throttle_us == 2000 and o.ccr_throttle == 2000 for o in flying)
    assert all(o.armed for o in flying)
    assert outs[42].trigger_time_us == inputs[42].time_us
    assert outs[42].trigger_time_ms == inputs[42].time_us // 1000
    # the baro zero was taken after arming: altitude about 0 before launch, 1 m at the end
    assert abs(outs[39].alt_meas) < f32_to_q(0.05, 16)
    assert abs(flying[-1].alt_meas - (1 << 16)) < f32_to_q(0.1, 16)
    # errors are reference - measured
    assert all(o.pitch_err == o.pitch_ref - o.pitch_meas for o in flying)
    assert all(o.alt_err == o.alt_ref - o.alt_meas for o in flying)
    # throttle cut and neutral servos after the reference
    done = outs[42 + N_REF :]
    assert all(o.throttle_us == 1000 and not o.armed for o in done)
    assert all(o.servo_left_us == 1500 == o.servo_right_us for o in done)
    assert st.fc_state == FcState.DONE and st.faults == 0


def test_armed_holds_tail_at_first_sample_with_throttle_off() -> None:
    ref = launch_table()
    _, outs = fly(sensor_ticks(40, Event(arm_at=5, launch_at=1000)), ref)
    armed = outs[5:]
    assert all(o.state == FcState.ARMED and o.throttle_us == 1000 for o in armed)
    assert all(o.tail_cmd == ref.tail[0] and o.tail_rot_cmd == ref.tail_rot[0] for o in armed)
    assert all(o.armed and o.t_ref_ms == 0 and o.ref_index == 0 for o in armed)
    # pre-arm states: neutral
    assert all(o.servo_left_us == 1500 and not o.armed for o in outs[:5])


def test_trigger_waits_for_the_baro_zero() -> None:
    cfg = replace(CFG, baro=BaroConfig(window=8, zero_samples=30))
    # throw 10 ticks after arming, before the 30-sample zero is complete: ignored
    _, outs = fly(sensor_ticks(80, Event(arm_at=5, launch_at=15)), launch_table(), cfg)
    assert all(o.state == FcState.ARMED for o in outs[5:])
    assert outs[34].baro_zeroed is False and outs[35].baro_zeroed is True


def test_pitch_limit_aborts_latches_fault_and_clear_recovers() -> None:
    ev = Event(arm_at=5, launch_at=40, pitch_spike_at=60, clear_at=100)
    st, outs = fly(sensor_ticks(120, ev), launch_table())
    assert transitions(outs)[2:] == [
        (42, "FLYING", "TRIGGERED"),
        (60, "ABORT", "PITCH_LIMIT"),
        (100, "REFERENCE_LOADED", "CLEARED"),
    ]
    assert all(o.faults == 1 for o in outs[60:100])  # B2_FAULT_PITCH_LIMIT (b2.xml)
    assert all(o.throttle_us == 1000 and o.servo_left_us == 1500 for o in outs[60:])
    assert outs[100].faults == 0 and st.faults == 0


def test_disarm_in_flight_aborts() -> None:
    _, outs = fly(sensor_ticks(80, Event(launch_at=40, disarm_at=50)), launch_table())
    assert transitions(outs)[-1] == (50, "ABORT", "DISARMED_IN_FLIGHT")
    assert outs[-1].faults == 16  # B2_FAULT_DISARMED_IN_FLIGHT (b2.xml)
    assert outs[50].throttle_us == 1000


def test_sensor_timeout_after_the_configured_stale_ticks() -> None:
    timeout = CFG.sensor_timeout_ticks
    # one tick short of the timeout: keeps flying on held sensors
    _, outs = fly(sensor_ticks(80, Event(stale_from=50, stale_ticks=timeout - 1)), launch_table())
    assert all(o.state == FcState.FLYING for o in outs[42:80])
    assert outs[50].pitch_meas == outs[49].pitch_meas  # held sample
    _, outs = fly(sensor_ticks(80, Event(stale_from=50, stale_ticks=timeout)), launch_table())
    assert transitions(outs)[-1] == (50 + timeout - 1, "ABORT", "SENSOR_TIMEOUT")
    assert outs[-1].faults == 2  # B2_FAULT_SENSOR_TIMEOUT (b2.xml)


def test_prearm_refusals_name_their_reasons() -> None:
    good = sensor_ticks(10, Event(arm_at=None))
    arm = [replace(i, arm_request=k == 3) for k, i in enumerate(good)]
    # no reference: IDLE, refused
    _, outs = fly(arm, None)
    assert outs[3].state == FcState.IDLE
    assert outs[3].prearm_failures == (PrearmFailure.NO_REFERENCE, PrearmFailure.NOT_READY)
    # never any sensor sample
    stale = [replace(i, sensor_fresh=False) for i in arm]
    _, outs = fly(stale, launch_table())
    assert outs[3].prearm_failures == (PrearmFailure.SENSORS_STALE,)
    assert outs[3].state == FcState.REFERENCE_LOADED
    # x-acceleration above the trigger threshold already
    shaken = [replace(i, acc_x=CFG.trigger.threshold + 1) for i in arm]
    _, outs = fly(shaken, launch_table())
    assert outs[3].prearm_failures == (PrearmFailure.ACCEL_ABOVE_TRIGGER,)
    # pressure outside the table
    _, outs = fly([replace(i, pressure=250 << 20) for i in arm], launch_table())
    assert outs[3].prearm_failures == (PrearmFailure.BARO_OUT_OF_RANGE,)
    # launch-pitch window (off by default): pitch 20 deg vs reference 20 deg passes,
    # 0 deg vs 20 deg with a 5 deg window fails
    cfg = replace(CFG, prearm_pitch_window=f32_to_q(0.0873, 16))
    _, outs = fly(arm, launch_table(), cfg)
    assert outs[3].prearm_failures == () and outs[3].state == FcState.ARMED
    _, outs = fly([replace(i, pitch=0) for i in arm], launch_table(), cfg)
    assert outs[3].prearm_failures == (PrearmFailure.PITCH_OUTSIDE_LAUNCH_WINDOW,)
    # a second arm request while armed is not a failure
    twice = [replace(i, arm_request=k in (3, 6)) for k, i in enumerate(good)]
    _, outs = fly(twice, launch_table())
    assert outs[6].state == FcState.ARMED and outs[6].prearm_failures == ()


def test_reference_index_uses_integer_ticks_for_other_sample_periods() -> None:
    ref = launch_table(60, period_us=20_000)  # 50 Hz table, 1.2 s
    _, outs = fly(sensor_ticks(220, Event(launch_at=40)), ref)
    flying = [o for o in outs if o.state == FcState.FLYING]
    assert len(flying) == 120
    assert [o.ref_index for o in flying] == [k // 2 for k in range(120)]


def test_reference_without_optional_channels() -> None:
    ref = launch_table(with_rates=False)
    assert set(ref.climb) == {0} and set(ref.tail_rot) == {0}
    _, outs = fly(sensor_ticks(200, Event(launch_at=40)), ref)
    flying = [o for o in outs if o.state == FcState.FLYING]
    assert len(flying) == N_REF
    assert all(o.tail_rot_cmd == 0 and o.servo_left_us == o.servo_right_us for o in flying)


def test_reference_lost_while_flying_aborts() -> None:
    ref = launch_table()
    inputs = sensor_ticks(60, Event(launch_at=40))
    cfg = CFG
    st = core_init(cfg)
    for k, inp in enumerate(inputs):
        st, out = core_step(cfg, st, inp, ref if k < 50 else None)
    assert (FcState(out.state), out.throttle_us) == (FcState.ABORT, 1000)


def test_step_is_pure_and_deterministic() -> None:
    ref = launch_table()
    inputs = sensor_ticks(200, Event(launch_at=40))
    st1, outs1 = fly(inputs, ref)
    st2, outs2 = fly(inputs, ref)
    assert outs1 == outs2 and st1 == st2
    st = core_init(CFG)
    a = core_step(CFG, st, inputs[0], ref)
    b = core_step(CFG, st, inputs[0], ref)
    assert a == b and st == core_init(CFG)
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.fc_state = 3  # type: ignore[misc]


def test_outputs_fit_the_b2_control_wire_types() -> None:
    _, outs = fly(sensor_ticks(220, Event(launch_at=40)), launch_table())
    i32 = ("pitch_meas", "pitch_ref", "alt_meas", "alt_ref", "pitch_err", "alt_err",
           "tail_cmd", "tail_rot_cmd")  # fmt: skip
    for o in outs:
        assert all(-(2**31) <= getattr(o, f) < 2**31 for f in i32)
        assert all(0 <= v < 2**16 for v in (o.ref_index, o.servo_left_us, o.servo_right_us))
        assert 0 <= o.t_ref_ms < 2**32 and 0 <= o.trigger_time_ms < 2**32
        assert o.saturated in (0, 1)
        assert all(type(getattr(o, f)) in (int, bool) for f in (*i32, "state", "reason"))


def test_config_validation_reset_and_reconfigure() -> None:
    for bad, msg in [
        (replace(CFG, tick_us=0), "tick_us"),
        (replace(CFG, sensor_timeout_ticks=0), "sensor_timeout_ticks"),
        (replace(CFG, pitch_abort_limit=0), "pitch_abort_limit"),
        (replace(CFG, throttle_max_us=2500), "throttle_max_us"),
    ]:
        with pytest.raises(ValueError, match=msg):
            core_init(bad)
    st, _ = fly(sensor_ticks(20, Event(arm_at=5)), launch_table())
    assert st.fc_state == FcState.ARMED
    assert core_reset(CFG) == core_init(CFG)
    cfg2 = replace(CFG, baro=BaroConfig(window=16))
    st2 = core_reconfigure(cfg2, st)
    assert st2.fc_state == st.fc_state and len(st2.baro.buf) == 16
    assert core_reconfigure(CFG, st) == st


def test_ref_view_requantizes_and_refuses_incomplete_tables() -> None:
    q8, q20 = QFormat(8), QFormat(20)
    table = b2r.ReferenceTable(
        10_000,
        (Channel("pitch", q20), Channel("alt", q8), Channel("tail"), Channel("throttle")),
        ((1 << 20, 3 << 8, 5, 1 << 16), (-(1 << 19), -(1 << 7), 6, 0)),
    )
    ref = ref_view(table)
    assert ref.pitch == (1 << 16, -(1 << 15))
    assert ref.alt == (3 << 16, -(1 << 15))
    assert ref.tail == (5, 6) and ref.n_samples == 2
    bare = b2r.ReferenceTable(10_000, (Channel("pitch"),), ((0,),))
    with pytest.raises(ReferenceFormatError, match="required"):
        ref_view(bare)
    chans = tuple(Channel(n) for n in ("pitch", "alt", "tail", "throttle"))
    huge = b2r.ReferenceTable(10_000, chans, ((0, 0, 0, 0),) * 65_537)
    with pytest.raises(ReferenceFormatError, match="uint16"):
        ref_view(huge)
