"""A campaign flight in a worker thread: refusals and failures are rows, the b2fc is kept."""

from __future__ import annotations

import math
import signal

import pytest

from groundstation.campaign import worker
from groundstation.campaign.space import FlightSpec
from groundstation.hil import reference, refsim
from groundstation.hil.flight import FlightConfig, shared_plant

pytestmark = pytest.mark.slow


def test_refusals_and_a_dead_flight_computer_become_rows() -> None:
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5))
    identity = reference.from_bytes(data).identity
    refused = FlightSpec(identity, FlightConfig(seed=1, fc_params=(("TRIG_COUNT", 999),)))
    ok = FlightSpec(identity, FlightConfig(seed=2))
    try:
        first = worker.fly_row(refused, data)
        fc = worker._local.session.fc
        second = worker.fly_row(refused, data)
        assert [r.values["outcome"] for r in (first, second)] == ["REFUSED", "REFUSED"]
        assert first.values["reason"].startswith("flight computer refused TRIG_COUNT = 999")
        assert worker._local.session.fc is fc and fc.alive()  # the same b2fc flew on
        assert worker.fly_row(ok, data).values["outcome"] == "DONE"

        # a b2fc that dies between flights: flown again on a fresh one, which flies it
        fc.kill(signal.SIGKILL)
        row = worker.fly_row(ok, data)
        assert row.values["outcome"] == "DONE" and row.values["attempts"] == 2
        assert worker._local.session.fc is not fc

        # and one that cannot start at all fails twice: a FAILED row naming the cause
        worker._drop()
        cfg = FlightConfig(seed=3, b2fc=("/bin/sh", "-c", "echo no flash >&2; exit 3", "b2fc"))
        bad = worker.fly_row(FlightSpec(identity, cfg), data)
        assert (bad.values["outcome"], bad.values["attempts"]) == ("FAILED", 2)
        assert "no flash" in bad.values["reason"]
    finally:
        worker._close_all()
