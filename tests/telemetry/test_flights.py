"""A log of several flights splits into those flights (launch trigger to DONE or ABORT), each
on its own time since its trigger: frames packed by pymavlink (an independent packer), a
constant tracking offset whose RMS and largest error are known exactly."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from groundstation.telemetry.flights import split_flights
from groundstation.telemetry.plots import load_flights
from groundstation.telemetry.tlog import LINK_RX, TlogWriter
from protocols import dialect
from protocols.wire import Fault, FcState

Q = 65536
T0_US = 1_700_000_000_000_000


def two_flights_and_a_third_cut_off(path: Path) -> None:
    m = dialect.load()
    fc = m.MAVLink(None, srcSystem=1, srcComponent=1)
    records: list[bytes] = []

    def add(msg: object) -> None:
        records.append(bytes(msg.pack(fc)))  # type: ignore[attr-defined]
        fc.seq = (fc.seq + 1) % 256

    def control(boot_ms: int, t_ref_ms: int, state: int, offset: float = 0.0) -> None:
        pr, ar = 0.4, 0.1 * t_ref_ms / 1000
        pitch, alt = round((pr + offset) * Q), round((ar - offset) * Q)
        add(m.MAVLink_b2_control_message(boot_ms, t_ref_ms, 0, pitch, round(pr * Q), alt,
                                         round(ar * Q), 0, 0, 0, 0, 1500, 1500, 1700, state,
                                         0))  # fmt: skip

    def status(boot_ms: int, state: int, faults: int = 0) -> None:
        add(m.MAVLink_b2_fc_status_message(boot_ms, 7, 0, faults, 0, 0, 0, 0, 0, state, 0))

    boot = 1000
    for _ in range(20):  # armed, waiting
        control(boot, 0, FcState.ARMED)
        boot += 10
    for k in range(50):  # flight 1: 0.5 s, 0.02 rad pitch offset, ends DONE
        control(boot, 10 * (k + 1), FcState.FLYING, 0.02)
        boot += 10
    control(boot, 510, FcState.DONE)
    status(boot, FcState.DONE)
    for _ in range(30):  # cleared, re-armed
        boot += 10
        control(boot, 0, FcState.ARMED)
    for k in range(30):  # flight 2: 0.3 s, 0.05 rad offset, aborted on pitch
        boot += 10
        control(boot, 10 * (k + 1), FcState.FLYING, 0.05)
        if k % 10 == 0:  # B2_LATERAL at 10 Hz
            add(m.MAVLink_b2_lateral_message(boot, round(0.2 * Q), round(0.25 * Q), 0, 0, 0,
                                             0, 0, 0, 0, 0, 0, 1500, 1500, 4, 1))  # fmt: skip
    status(boot + 5, FcState.ABORT, Fault.PITCH_LIMIT)
    boot += 10
    control(boot, 310, FcState.ABORT)
    for k in range(10):  # flight 3: the log ends in flight
        boot += 10
        control(boot, 10 * (k + 1), FcState.FLYING)
    with TlogWriter(path) as rec:
        for i, raw in enumerate(records):
            rec.record(raw, LINK_RX, T0_US + 10_000 * i)


def test_a_log_of_several_flights_is_those_flights(tmp_path: Path) -> None:
    log = tmp_path / "session.tlog"
    two_flights_and_a_third_cut_off(log)
    flights = split_flights(log)
    assert [f.outcome for f in flights] == ["DONE", "ABORT", "unfinished"]
    assert [f.index for f in flights] == [1, 2, 3]
    assert [f.t.size for f in flights] == [50, 30, 10]
    for f in flights:  # each on its own time since its trigger, never merged
        assert math.isclose(f.t[0], 0.01) and all(b > a for a, b in itertools.pairwise(f.t))
    first, second, third = flights
    assert math.isclose(first.duration_s, 0.51, abs_tol=1e-9)  # to the DONE tick
    assert 0.30 <= second.duration_s <= 0.32
    assert math.isclose(third.duration_s, 0.10)  # unfinished: to its last sample
    # a constant offset: RMS and largest error are the offset (to the Q16.16 step)
    for f, offset in ((first, 0.02), (second, 0.05)):
        rms, peak = f.pitch_error()
        assert abs(rms - offset) < 2 / Q and abs(peak - offset) < 2 / Q
        rms_alt, _ = f.alt_error()
        assert abs(rms_alt - offset) < 2 / Q
    assert first.faults == 0 and second.faults == Fault.PITCH_LIMIT
    assert not first.lateral and second.lateral and second.t_lat.size == 3
    assert np.allclose(second.roll, 0.2, atol=1e-4) and np.all(second.t_lat < 0.32)
    # the figure's loader sees three flights, not one sawtooth of 90 samples
    traces = load_flights(log)
    assert [t.t_s.size for t in traces] == [50, 30, 10]
