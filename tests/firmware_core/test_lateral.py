"""The bank loop, against hand-worked answers and a float model, and inside the whole tick:
the heading zeroed at the trigger, the pre-arm refusals of a turn the board cannot fly, the
roll abort, the folds on their timer."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest

from firmware_emulator.core import (
    CoreConfig,
    FcState,
    PrearmFailure,
    Reason,
    TickInputs,
    convert_sensors,
    core_init,
    core_step,
)
from firmware_emulator.core.fixedpoint import INT32_MAX, PI_Q16, wrap_pi_q16
from firmware_emulator.core.lateral import (
    LateralConfig,
    LateralInputs,
    fold_travel,
    lateral_step,
)
from firmware_emulator.core.servo import (
    FOLD_OPEN_Q16,
    FOLD_OPEN_US,
    FOLD_US_PER_M_Q16,
    fold_to_pulse_us,
)
from protocols import hil
from tests.firmware_core.scenarios import Event, launch_table, sensor_ticks, turn_table, turn_ticks

Q = 65536
DEG = math.pi / 180


def q(x: float) -> int:
    return round(x * Q)


def inputs(**kw: int) -> LateralInputs:
    base = {
        "roll_ref": 0,
        "yaw_ref": 0,
        "tail_rot_ref": 0,
        "retract_r_ref": 0,
        "retract_l_ref": 0,
        "roll": 0,
        "roll_rate": 0,
        "yaw": 0,
        "yaw_zero": 0,
    }
    return LateralInputs(**{**base, **kw})


def test_on_the_plan_the_loop_feeds_the_plan_forward() -> None:
    cfg = LateralConfig(rot_gain=q(0.5))
    o = lateral_step(
        cfg,
        inputs(
            roll_ref=q(0.3),
            roll=q(0.3),
            yaw_ref=q(0.5),
            yaw=q(0.5),
            tail_rot_ref=1234,
            retract_r_ref=500,
            retract_l_ref=0,
        ),
    )
    assert (o.roll_err, o.yaw_err, o.bank) == (0, 0, 0)
    assert (o.tail_rot, o.retract_r, o.retract_l) == (1234, 500, 0)


def test_a_bank_short_of_the_plan_retracts_the_right_wing() -> None:
    """Roll positive is right wing down: short of a right bank, the demand is positive, the
    right wing comes in (less lift on the right); the open left wing cannot open further."""
    cfg = LateralConfig(kp_roll=Q, kd_roll=0, fold_gain=q(0.1), rot_gain=q(0.5))
    o = lateral_step(cfg, inputs(roll_ref=q(20 * DEG), roll=q(10 * DEG)))
    assert o.roll_err == q(20 * DEG) - q(10 * DEG)
    assert o.bank == o.roll_err  # Kp = 1
    assert o.retract_r == pytest.approx(0.1 * o.bank, abs=1)  # 1.7 cm
    assert o.retract_l == 0
    assert o.tail_rot == o.bank // 2
    # the other way round: the left wing comes in
    o = lateral_step(cfg, inputs(roll_ref=q(-20 * DEG), roll=q(-10 * DEG)))
    assert o.retract_r == 0 and o.retract_l > 0


def test_the_heading_error_asks_for_bank_up_to_its_limit() -> None:
    cfg = LateralConfig(kp_roll=Q, kd_roll=0, kp_yaw=Q // 2, bank_corr_max=q(20 * DEG))
    # 20 deg behind the plan's heading: 10 deg more bank
    o = lateral_step(
        cfg, inputs(roll_ref=q(30 * DEG), roll=q(30 * DEG), yaw_ref=q(60 * DEG), yaw=q(40 * DEG))
    )
    assert o.yaw_err == q(60 * DEG) - q(40 * DEG)
    assert o.roll_err == pytest.approx(q(10 * DEG), abs=2)
    # 80 deg behind: clamped at 20 deg
    o = lateral_step(cfg, inputs(yaw_ref=q(80 * DEG)))
    assert o.roll_err == q(20 * DEG)


def test_the_heading_is_taken_from_the_trigger_across_plus_minus_180() -> None:
    cfg = LateralConfig(kp_yaw=0)
    o = lateral_step(cfg, inputs(yaw_zero=q(170 * DEG), yaw=q(-170 * DEG), yaw_ref=q(30 * DEG)))
    assert o.yaw_rel == pytest.approx(q(20 * DEG), abs=2)
    assert o.yaw_err == pytest.approx(q(10 * DEG), abs=2)
    # the plan past 180 deg (a 270 deg turn): the error is still the short way round
    o = lateral_step(cfg, inputs(yaw_zero=0, yaw=q(-100 * DEG), yaw_ref=q(250 * DEG)))
    assert o.yaw_err == pytest.approx(q(-10 * DEG), abs=3)


def test_wrap_is_exact_modulo_two_pi_on_every_sign() -> None:
    rng = random.Random(3)
    for x in [0, PI_Q16, -PI_Q16, PI_Q16 + 1, INT32_MAX, -INT32_MAX - 1] + [
        rng.randint(-(2**31), 2**31 - 1) for _ in range(2000)
    ]:
        r = wrap_pi_q16(x)
        assert -PI_Q16 <= r <= PI_Q16
        assert (x - r) % 411_775 == 0


def test_the_d_term_damps_the_measured_roll_rate() -> None:
    cfg = LateralConfig(kp_roll=0, kd_roll=Q // 10, fold_gain=q(0.1))
    o = lateral_step(cfg, inputs(roll_rate=q(2.0)))  # rolling right at 2 rad/s
    assert o.bank == pytest.approx(-q(0.2), abs=2)  # demand to the left
    assert o.retract_l > 0 and o.retract_r == 0


def test_gains_at_zero_leave_the_plan_open_loop() -> None:
    cfg = LateralConfig(kp_roll=0, kd_roll=0, kp_yaw=Q)
    o = lateral_step(
        cfg,
        inputs(
            roll_ref=q(0.5),
            roll=q(-0.5),
            roll_rate=q(3),
            yaw_ref=q(1),
            tail_rot_ref=700,
            retract_r_ref=300,
        ),
    )
    assert (o.bank, o.tail_rot, o.retract_r, o.retract_l) == (0, 700, 300, 0)


def test_retraction_stays_within_the_fold_travel() -> None:
    cfg = LateralConfig(kp_roll=16 * Q, fold_gain=Q, fold_min=q(0.132))
    o = lateral_step(cfg, inputs(roll_ref=q(1.0)))
    assert o.retract_r == fold_travel(cfg) == FOLD_OPEN_Q16 - q(0.132)
    assert fold_to_pulse_us(o.retract_r) == 1000  # 60 % of the span: the servo's 1000 us


def test_against_a_float_model_on_realistic_inputs() -> None:
    """The integer loop against the same law in float64: within a few LSB (floor products)."""
    rng = random.Random(11)
    cfg = LateralConfig(
        kp_roll=q(1.3),
        kd_roll=q(0.07),
        kp_yaw=q(0.6),
        bank_corr_max=q(25 * DEG),
        rot_gain=q(-0.4),
        fold_gain=q(0.08),
    )
    for _ in range(3000):
        v = {
            "roll_ref": rng.uniform(-1, 1),
            "yaw_ref": rng.uniform(-6, 6),
            "tail_rot_ref": rng.uniform(-0.3, 0.3),
            "retract_r_ref": rng.uniform(0, 0.05),
            "retract_l_ref": rng.uniform(0, 0.05),
            "roll": rng.uniform(-1, 1),
            "roll_rate": rng.uniform(-5, 5),
            "yaw": rng.uniform(-3.1, 3.1),
            "yaw_zero": rng.uniform(-3.1, 3.1),
        }
        o = lateral_step(cfg, LateralInputs(**{k: q(x) for k, x in v.items()}))

        def wrap(a: float) -> float:
            return (a + math.pi) % (2 * math.pi) - math.pi

        rel = wrap(v["yaw"] - v["yaw_zero"])
        e_yaw = wrap(v["yaw_ref"] - rel)
        corr = max(-25 * DEG, min(25 * DEG, 0.6 * e_yaw))
        e_roll = v["roll_ref"] + corr - v["roll"]
        bank = 1.3 * e_roll - 0.07 * v["roll_rate"]
        travel = 0.22 - 0.132
        exp = {
            "yaw_err": e_yaw,
            "roll_err": e_roll,
            "bank": bank,
            "tail_rot": v["tail_rot_ref"] - 0.4 * bank,
            "retract_r": max(0.0, min(travel, v["retract_r_ref"] + 0.08 * bank)),
            "retract_l": max(0.0, min(travel, v["retract_l_ref"] - 0.08 * bank)),
        }
        if abs(abs(e_yaw) - math.pi) < 1e-3:
            continue  # on the wrap's seam either side is right
        for name, x in exp.items():
            assert getattr(o, name) / Q == pytest.approx(x, abs=3e-4), (name, v)


def test_fold_pulse_constants_are_the_hil_contract() -> None:
    assert round(hil.FOLD_US_PER_M * Q) == FOLD_US_PER_M_Q16
    assert round(hil.FOLD_OPEN_M * Q) == FOLD_OPEN_Q16 and hil.FOLD_OPEN_US == FOLD_OPEN_US
    for mm in (0, 10, 44, 88):
        pulse = fold_to_pulse_us(q(mm / 1000))
        assert hil.fold_pulse_length_m(pulse) == pytest.approx(0.22 - mm / 1000, abs=1e-4)


# ------------------------------------------------------------------------ in the whole tick


def _fly(cfg: CoreConfig, ticks: list[TickInputs], ref: object) -> list:  # type: ignore[type-arg]
    st = core_init(cfg)
    outs = []
    for t in ticks:
        st, o = core_step(cfg, st, t, ref)  # type: ignore[arg-type]
        outs.append(o)
    return outs


def test_a_turn_is_banked_from_the_heading_at_the_trigger() -> None:
    ev = Event(arm_at=5, launch_at=40)
    outs = _fly(CoreConfig(), turn_ticks(200, ev, seed=2), turn_table())
    flying = [o for o in outs if o.state == FcState.FLYING]
    assert flying and all(o.lateral_active for o in flying)
    assert flying[0].yaw_rel == pytest.approx(0, abs=q(2 * DEG))  # zeroed at the trigger
    assert max(o.yaw_rel for o in flying) > q(80 * DEG)  # it turned through +-180 deg
    assert all(o.yaw_meas != o.yaw_rel for o in flying[5:])  # raw heading ~ 170 deg
    armed = [o for o in outs if o.state == FcState.ARMED]
    assert armed and all(o.fold_r_cmd == FOLD_OPEN_Q16 for o in armed)  # first sample: open
    idle = [o for o in outs if o.state == FcState.REFERENCE_LOADED]
    assert all(o.servo_fold_r_us == o.servo_fold_l_us == 2000 for o in idle)


def test_a_launch_never_runs_the_bank_loop_and_keeps_the_wings_open() -> None:
    outs = _fly(CoreConfig(), sensor_ticks(200, Event(), seed=2), launch_table())
    assert any(o.state == FcState.FLYING for o in outs)
    assert not any(o.lateral_active for o in outs)
    assert {(o.servo_fold_r_us, o.servo_fold_l_us) for o in outs} == {(2000, 2000)}


@pytest.mark.parametrize(
    ("change", "failure"),
    [
        ({"lateral": LateralConfig(enable=0)}, PrearmFailure.LATERAL_OFF),
        ({"roll_abort_limit": 0}, PrearmFailure.NO_ROLL_LIMIT),
    ],
)
def test_a_turn_the_board_cannot_fly_is_refused_at_arming(
    change: dict[str, object], failure: PrearmFailure
) -> None:
    cfg = replace(CoreConfig(), **change)  # type: ignore[arg-type]
    outs = _fly(cfg, turn_ticks(100, Event(arm_at=5, launch_at=40), seed=4), turn_table())
    assert outs[5].prearm_failures == (int(failure),)
    assert all(o.state == FcState.REFERENCE_LOADED for o in outs[1:])  # never armed, no throw
    # the same parameters fly a launch
    outs = _fly(cfg, sensor_ticks(100, Event(arm_at=5, launch_at=40), seed=4), launch_table())
    assert outs[5].prearm_failures == () and any(o.state == FcState.FLYING for o in outs)


def test_roll_beyond_its_limit_aborts_and_latches_the_fault() -> None:
    ev = Event(arm_at=5, launch_at=40, clear_at=120)
    outs = _fly(CoreConfig(), turn_ticks(150, ev, seed=5, roll_spike_at=70), turn_table())
    k = next(i for i, o in enumerate(outs) if o.state == FcState.ABORT)
    assert k == 70 and outs[k].reason == Reason.ROLL_LIMIT
    assert outs[k].faults == 64  # B2_FAULT_ROLL_LIMIT (b2.xml)
    assert outs[k].throttle_us == 1000 and outs[k].servo_fold_r_us == 2000  # cut, wings open
    assert outs[120].reason == Reason.CLEARED and outs[120].faults == 0


def test_a_non_finite_roll_or_yaw_makes_the_sample_stale() -> None:
    for bad in ({"roll_rad": math.nan}, {"yaw_rad": math.inf}, {"xgyro": math.nan}):
        assert not convert_sensors(0.1, 0.0, 0.0, 1000.0, **bad).fresh
    s = convert_sensors(0.1, 0.0, 0.0, 1000.0, roll_rad=-0.5, yaw_rad=3.0)
    assert s.fresh and s.roll == math.trunc(-0.5 * Q) and s.yaw == math.trunc(3.0 * Q)
