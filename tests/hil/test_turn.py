"""The banked turn flown closed loop: the 3D plant against the real ``b2fc`` (lockstep, pty
links), its bank loop shown to do the work, and what the flight computer does with a turn
it must not fly."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import CommandRefused
from groundstation.hil import flight as flight_mod
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.flight_result import FlightResult, summary
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.reference import Reference
from groundstation.hil.sensors import SensorModel, SensorSample
from groundstation.link.b2_messages import B2Lateral
from groundstation.link.codec import MavCodec
from groundstation.telemetry.tlog import read_records
from protocols import dialect
from protocols.wire import Fault
from tests.hil.turn_ref import turn_reference

pytestmark = pytest.mark.slow

ROLL_ABORT_DEG = 60.0  # the flight computer's default ROLL_ABORT (68629 = 60 deg in Q16.16)
LOOP_OFF = (("LAT_KP_ROLL", 0), ("LAT_KD_ROLL", 0))
NOMINAL = FlightConfig(seed=3, spread=LaunchSpread.none())


@pytest.fixture(scope="module")
def ref() -> Reference:
    r = turn_reference()
    assert r.lateral and r.roll is not None and r.yaw is not None
    return r


@pytest.fixture(scope="module")
def seeded(ref: Reference, tmp_path_factory: pytest.TempPathFactory) -> FlightResult:
    return fly(ref, NOMINAL, log_path=tmp_path_factory.mktemp("turn") / "turn.tlog")


def test_a_seeded_turn_reaches_done_on_its_heading(seeded: FlightResult, ref: Reference) -> None:
    res = seeded
    print(summary(res))
    assert res.fc_state == "DONE" and res.fc_faults == 0
    lat = res.lateral
    assert lat is not None and res.trigger_s is not None
    assert abs(lat.final_yaw_error_deg) < 15.0, summary(res)
    # the plan's 90 deg turn (1 deg tolerance), its last 10 ms sample at the final yaw rate
    assert lat.final_yaw_ref_deg == pytest.approx(90, abs=2.5)
    # the bank stayed off its abort: the plan banks to its 40 deg limit (the abort less the
    # 20 deg bank margin of [flight_computer]); flown nominal, 45 deg (seed 3)
    assert lat.max_abs_roll_deg < ROLL_ABORT_DEG - 10
    flying = (res.t >= res.trigger_s) & (res.t <= res.trigger_s + ref.duration_s)
    assert np.degrees(np.abs(res.roll[flying])).max() < ROLL_ABORT_DEG  # the plant's truth
    # it really turned: flown to the right, well off the launch line (the plan: 2.14 m)
    k = np.searchsorted(res.t, res.trigger_s + ref.duration_s) - 1
    assert res.py[k] < -1.0


def test_the_turns_telemetry_reaches_a_stock_parser(seeded: FlightResult, ref: Reference) -> None:
    """B2_LATERAL (10 Hz) decoded by pymavlink's own parser from the .tlog: the bank loop ran
    in flight, and its roll is the plant's (the VN-100's noise and bias apart)."""
    assert seeded.tlog is not None and seeded.trigger_s is not None
    mav = dialect.load().MAVLink(None)
    mav.robust_parsing = True
    lateral = []
    for rec in read_records(seeded.tlog):
        if rec.link != 0:
            continue
        for m in mav.parse_buffer(rec.raw) or []:
            if m.get_type() == "B2_LATERAL":
                lateral.append(m)
    active = [m for m in lateral if m.active == 1]
    assert len(active) >= 10 * ref.duration_s - 1  # the turn's flight at 10 Hz
    for m in active:
        # board time is the plant's time_usec; FlightResult.t counts from the flight epoch
        truth = np.interp(m.time_boot_ms / 1000, seeded.t + seeded.epoch_s, seeded.roll)
        assert math.degrees(m.roll_meas / 65536 - truth) == pytest.approx(0, abs=3.0)
        assert 1000 <= m.servo_fold_r <= 2000 and 1000 <= m.servo_fold_l <= 2000
    assert max(m.yaw_rel / 65536 for m in active) > math.radians(60)
    # and through the ground station's own codec: frozen dataclasses in SI units
    codec = MavCodec()
    ours = [
        f.message
        for rec in read_records(seeded.tlog)
        if rec.link == 0
        for f in codec.feed(rec.raw)
        if isinstance(f.message, B2Lateral)
    ]
    assert len(ours) == len(lateral)
    si = [m.si for m in ours if m.active]
    assert si[-1].yaw_rel == pytest.approx(active[-1].yaw_rel / 65536)
    assert all(0.13 <= s.fold_r_cmd <= 0.2201 for s in si)


def test_same_seed_same_turn_log(seeded: FlightResult, ref: Reference, tmp_path: Path) -> None:
    again = fly(ref, NOMINAL, log_path=tmp_path / "again.tlog")
    assert seeded.tlog is not None
    assert (tmp_path / "again.tlog").read_bytes() == Path(seeded.tlog).read_bytes()
    np.testing.assert_array_equal(again.roll, seeded.roll)


def test_a_bank_off_by_5_deg_is_flown_back_by_the_loop(ref: Reference) -> None:
    """Launched with the bank 5 deg off the plan's either way: with the bank loop the turn
    still ends on its heading and the launch bank matters less; with the loop's gains at
    zero (the plan's tail rotation and folds fed forward alone) the heading ends measurably
    further off each way, and where it ends depends on the launch bank: the loop does the
    work.

    Measured on the default turn (1.15 s, banked to 40 deg), seeds 3 and 0: +5 deg: -7.5,
    -5.1 deg with the loop, +13.8, +13.4 without; -5 deg: -0.7, +0.9 with, -27.1, -27.3
    without (docs/turn.md)."""
    errors: dict[tuple[float, bool], float] = {}
    for offset in (5.0, -5.0):
        cfg = replace(NOMINAL, roll_offset_deg=offset)
        for loop in (True, False):
            res = fly(ref, cfg if loop else replace(cfg, fc_params=LOOP_OFF))
            assert res.lateral is not None and res.fc_state == "DONE", summary(res)
            errors[offset, loop] = res.lateral.final_yaw_error_deg
    report = ", ".join(
        f"{o:+g} deg: yaw error {errors[o, True]:+.1f} deg with the loop, "
        f"{errors[o, False]:+.1f} deg without"
        for o in (5.0, -5.0)
    )
    print(f"bank offsets: {report}")
    for offset in (5.0, -5.0):
        assert abs(errors[offset, True]) < 15.0, report
        assert abs(errors[offset, False]) > abs(errors[offset, True]) + 5.0, report
    spread_on = abs(errors[5.0, True] - errors[-5.0, True])
    spread_off = abs(errors[5.0, False] - errors[-5.0, False])
    assert spread_on < 0.25 * spread_off, report  # measured: 6.0-6.8 deg against 40.7-40.9


@pytest.mark.parametrize(
    ("params", "why"),
    [
        ((("LAT_ENABLE", 0),), "LAT_ENABLE is 0"),  # the longitudinal-only parameter set
        ((("ROLL_ABORT", 0),), "ROLL_ABORT is 0"),  # no roll limit
    ],
)
def test_a_turn_the_parameters_cannot_fly_is_refused_before_the_throw(
    ref: Reference, params: tuple[tuple[str, int], ...], why: str
) -> None:
    ticks: list[object] = []
    with pytest.raises(CommandRefused, match=why):
        fly(ref, replace(NOMINAL, fc_params=params), on_tick=ticks.append)
    assert ticks and all(t.sample.truth.held for t in ticks)  # type: ignore[attr-defined]


def test_a_plant_nan_aborts_the_flight_computer_cleanly(
    ref: Reference, seeded: FlightResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The plant's sensors go NaN in flight (as a diverging model's would): the flight
    computer treats the samples as stale, aborts on its sensor timeout with the throttle cut
    and the reason latched in B2_FC_STATUS, and goes on answering (the flight ends normally)."""

    assert seeded.trigger_s is not None
    start = seeded.trigger_s + ref.duration_s / 2  # halfway through the turn (same seed)

    class Diverging(SensorModel):
        def sample(self, time_usec: int, truth: object) -> SensorSample:  # type: ignore[override]
            s = super().sample(time_usec, truth)  # type: ignore[arg-type]
            if s.truth.held or s.truth.t_s < start:
                return s
            return replace(s, roll_meas=math.nan, xgyro=math.nan)

    monkeypatch.setattr(flight_mod, "SensorModel", Diverging)
    res = fly(ref, NOMINAL)
    assert res.fc_state == "ABORT"
    assert res.fc_faults & Fault.SENSOR_TIMEOUT
    assert res.trigger_s is not None
    cut = res.t[np.flatnonzero(res.throttle > 0)[-1]]
    assert start < cut < start + 0.2  # 10 stale ticks after the NaNs began, the motor is off
    assert res.outcome in ("landed", "time limit")
