"""A campaign flight in a worker thread: refusals and failures are rows, the b2fc is kept."""

from __future__ import annotations

import math
import signal

import pytest

from groundstation.campaign import worker
from groundstation.campaign.space import FlightSpec
from groundstation.hil import reference, refsim
from groundstation.hil.flight import FlightConfig, shared_plant
from protocols import b2r

pytestmark = pytest.mark.slow


def test_refusals_and_a_dead_flight_computer_become_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    # valid .b2r, larger than the flight computer's 64 KiB reference budget: refused
    n = 4400
    cols = {"pitch": [0.3] * n, "alt": [0.0] * n, "tail": [0.0] * n, "throttle": [1.0] * n}
    big = b2r.encode(b2r.from_columns(cols, 10_000))
    spec = FlightSpec(b2r.identity(big), FlightConfig(seed=1))
    try:
        first = worker.fly_row(spec, big)
        fc = worker._local.session.fc
        second = worker.fly_row(spec, big)
        assert [r.values["outcome"] for r in (first, second)] == ["REFUSED", "REFUSED"]
        assert first.values["reason"].startswith("flight computer refused")
        assert worker._local.session.fc is fc and fc.alive()  # the same b2fc flew on

        # a b2fc that dies mid-flight: flown again on a fresh one, which flies it
        data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5))
        ok = FlightSpec(reference.from_bytes(data).identity, FlightConfig(seed=2))
        fc.kill(signal.SIGKILL)
        row = worker.fly_row(ok, data)
        assert row.values["outcome"] == "DONE" and row.values["attempts"] == 2
        assert worker._local.session.fc is not fc

        # and one that cannot start at all fails twice: a FAILED row naming the cause
        worker._drop()
        cfg = FlightConfig(seed=3, b2fc=("/bin/sh", "-c", "echo no flash >&2; exit 3", "b2fc"))
        bad = worker.fly_row(FlightSpec(ok.reference, cfg), data)
        assert (bad.values["outcome"], bad.values["attempts"]) == ("FAILED", 2)
        assert "no flash" in bad.values["reason"]
    finally:
        worker._close_all()
