"""Whole HIL flights against the real ``b2fc`` child process (lockstep, pty links)."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import HilError
from groundstation.hil import plan_source, reference, refsim
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.flight import FlightConfig, fly, shared_plant
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.ground import VIRTUAL_EPOCH_US
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.lockstep import TickRecord
from groundstation.link.b2_messages import B2Control
from groundstation.link.codec import MavCodec
from groundstation.telemetry.tlog import read_records
from protocols import b2r
from protocols.errors import ReferenceFormatError
from protocols.wire import REF_STORE_BYTES

pytestmark = pytest.mark.slow


def gone(pid: int) -> bool:
    """The child was reaped: no such process any more."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.fixture(scope="module")
def sim_ref() -> reference.Reference:
    """A reference the plant can follow exactly (its own open-loop flight, tail 5 deg)."""
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5), duration_s=1.2)
    return reference.from_bytes(data, "simulated")


@pytest.fixture(scope="module")
def nominal_flight(sim_ref: reference.Reference, tmp_path_factory: pytest.TempPathFactory
                   ) -> FlightResult:  # fmt: skip
    log = tmp_path_factory.mktemp("nominal") / "a.tlog"
    return fly(sim_ref, FlightConfig(seed=5, spread=LaunchSpread.none()), log_path=log)


def test_a_nominal_flight_tracks_its_reference(
    nominal_flight: FlightResult, sim_ref: reference.Reference
) -> None:
    res = nominal_flight
    assert res.outcome == "landed" and res.trigger_s is not None
    # the trigger fires on the throw's spike, before the release (3 samples over 15 m/s^2)
    assert 0.03 <= res.trigger_to_release_s <= 0.08
    assert res.throttle_max == pytest.approx(1.0)
    tk = res.tracking
    # Bounds. The reference is the plant's own open-loop flight from the release, so what is
    # left is what the HIL loop adds: (1) the flight computer starts the reference at the
    # trigger, ~70 ms before release, with the wings only spinning up from there, so the
    # 10 Hz flapping ripple of the pitch (about +-12 deg) runs out of phase with the plan's:
    # raw pitch RMS ~17 deg, of the order of the ripple; averaged over a wingbeat, the slow
    # pitch is followed within a few degrees (measured 5-8 deg over repeated runs; bound 10);
    # (2) the barometer (0.012 hPa noise = 10 cm per sample, 0.01 hPa steps) and its moving
    # average: altitude RMS measured 0.08-0.15 m (bound 0.25 m, max 0.5 m).
    assert tk.rms_pitch_deg < 22.0
    assert tk.rms_pitch_avg_deg < 10.0
    assert tk.rms_alt_m < 0.25
    assert tk.max_alt_m < 0.5
    assert res.telemetry_frames > 100 and res.telemetry_lost == 0
    assert res.fc_state in ("FLYING", "DONE")
    # and the telemetry link was recorded in both directions
    recs = list(read_records(res.tlog))
    assert {r.link for r in recs} == {0, 3}
    # every frame received is in it: those of the flight (from its epoch) and the setup's
    assert sum(1 for r in recs if r.link == 0) > res.telemetry_frames


def test_a_throw_too_gentle_never_triggers(sim_ref: reference.Reference, tmp_path: Path) -> None:
    cfg = FlightConfig(seed=1, spread=LaunchSpread.none(), speed_ms=0.8, trigger_timeout_s=1.0)
    res = fly(sim_ref, cfg, log_path=tmp_path / "gentle.tlog")
    assert res.trigger_s is None
    assert res.outcome in ("trigger never fired", "landed")
    assert res.fc_state == "ARMED"
    assert res.throttle_max == 0.0
    assert math.isnan(res.tracking.rms_pitch_deg)


def test_a_reference_larger_than_the_store_is_refused_before_anything_starts() -> None:
    # valid .b2r, but larger than the flight computer's 64 KiB reference RAM budget: the
    # ground refuses it by the store size in protocols/ before a b2fc is even started (the
    # flight computer's own refusals before the throw: tests/hil/test_turn.py, LAT_ENABLE 0)
    n = 4400
    cols = {"pitch": [0.3] * n, "alt": [0.0] * n, "tail": [0.0] * n, "throttle": [1.0] * n}
    data = b2r.encode(b2r.from_columns(cols, 10_000))
    assert len(data) > REF_STORE_BYTES
    with pytest.raises(ReferenceFormatError, match="larger than the flight computer's"):
        reference.from_bytes(data, "too big")


def test_a_flight_computer_that_fails_to_start(sim_ref: reference.Reference) -> None:
    with pytest.raises(HilError, match="exited"):
        fly(sim_ref, FlightConfig(b2fc=("/bin/sh", "-c", "echo boom >&2; exit 3", "b2fc")))
    with pytest.raises(HilError, match="cannot start"):
        fly(sim_ref, FlightConfig(b2fc=("/nonexistent/b2fc",)))


def test_a_crash_mid_flight_is_reported_and_leaves_no_orphan(
    sim_ref: reference.Reference, tmp_path: Path
) -> None:
    started: list[FcProcess] = []
    log = tmp_path / "crash.tlog"

    def kill_at_trigger(rec: TickRecord) -> None:
        if rec.act.throttle > 0 and started[0].alive():
            os.kill(started[0].pid or 0, signal.SIGKILL)

    with pytest.raises(HilError, match=r"exited|closed|stalled"):
        fly(sim_ref, FlightConfig(seed=2, reply_timeout_s=1.0), log_path=log,
            on_started=started.append, on_tick=kill_at_trigger)  # fmt: skip
    pid = started[0].pid
    assert pid is not None and gone(pid)
    recs = list(read_records(log))
    assert len(recs) > 50  # setup and the start of the flight are in the log


def test_same_seed_byte_identical_logs(
    sim_ref: reference.Reference, nominal_flight: FlightResult, tmp_path: Path
) -> None:
    """Against the real ``b2fc``: the same seed gives the same .tlog, byte for byte (both
    sides on the virtual clock: the flight computer's from the plant's ``time_usec``)."""
    assert nominal_flight.tlog is not None
    first = Path(nominal_flight.tlog).read_bytes()
    again = fly(sim_ref, FlightConfig(seed=5, spread=LaunchSpread.none()),
                log_path=tmp_path / "again.tlog")  # fmt: skip
    assert len(first) > 10_000
    assert (tmp_path / "again.tlog").read_bytes() == first
    assert again.launch == nominal_flight.launch
    np.testing.assert_array_equal(again.pitch_meas, nominal_flight.pitch_meas)
    np.testing.assert_array_equal(again.throttle, nominal_flight.throttle)
    other = fly(sim_ref, FlightConfig(seed=6, spread=LaunchSpread.none()),
                log_path=tmp_path / "other.tlog")  # fmt: skip
    assert other.outcome == "landed"
    assert (tmp_path / "other.tlog").read_bytes() != first  # other sensor noise


def test_flight_computer_time_is_the_virtual_time(nominal_flight: FlightResult) -> None:
    """Each B2_CONTROL's ``time_boot_ms`` is its tick's virtual time: it reaches the ground
    (the .tlog record time, virtual too) within a few ticks of telemetry pacing."""
    codec = MavCodec()
    assert nominal_flight.tlog is not None
    lags = []
    for r in read_records(nominal_flight.tlog):
        f = codec.decode_frame(r.raw) if r.link == 0 else None
        if f is not None and isinstance(f.message, B2Control):
            lags.append(r.time_us - VIRTUAL_EPOCH_US - f.message.time_boot_ms * 1000)
    assert len(lags) > 100
    # read after its tick; at most the TX queue's 2 KiB behind (178 ms at 115200 baud, while
    # the FTP upload's replies go first); flying, a tick or two at most
    assert min(lags) >= 10_000 and max(lags) <= 200_000
    assert sorted(lags)[len(lags) // 2] <= 30_000
    assert all(lag % 10_000 == 0 for lag in lags)  # ticks on the plant's 10 ms grid


def test_the_default_launch_tracks_its_plan(tmp_path: Path) -> None:
    """The planner's default launch (planned once, ~25 s, then cached), flown nominally."""
    ref = plan_source.default_reference(log=lambda _m: None)
    assert 15.0 < math.degrees(ref.launch_angle_rad) < 25.0  # the paper's optimizer chose 20
    res = fly(ref, FlightConfig(seed=11, spread=LaunchSpread.none()), log_path=tmp_path / "d.tlog")
    assert res.outcome == "landed" and res.trigger_s is not None
    assert res.fc_state == "DONE"  # the reference ran to its end, then the throttle was cut
    tk = res.tracking
    # Bounds, from repeated nominal flights (pitch RMS 6.7-8.6 deg, wingbeat-averaged
    # 3.3-5.9 deg, altitude RMS 0.05-0.10 m): the plan's pitch ripples +-5 deg at 10 Hz and
    # the flown ripple lags it (reference started at the trigger ~80 ms before release, wings
    # spinning up from there), and the baro altitude carries 10 cm of noise per sample.
    assert tk.rms_pitch_deg < 12.0
    assert tk.rms_pitch_avg_deg < 8.0
    assert tk.rms_alt_m < 0.15
    assert tk.max_alt_m < 0.3
    # and it ends near the planned altitude (the plan's target: 1 m, held)
    end = res.alt[np.searchsorted(res.t, res.trigger_s + ref.duration_s) - 1]
    assert end == pytest.approx(ref.alt[-1], abs=0.2)
