"""A campaign flight in a worker thread: refusals and failures are rows, the b2fc is kept."""

from __future__ import annotations

import math
import signal

import pytest

from groundstation.campaign import plants, worker
from groundstation.campaign.space import FlightSpec
from groundstation.hil import reference, refsim
from groundstation.hil.flight import FlightConfig, shared_plant
from groundstation.hil.plant3d import Plant3D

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


def test_plant_parameters_are_inputs_a_point_sets_without_a_compile() -> None:
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5))
    ref = reference.from_bytes(data)
    light, heavy = ((("payload_kg", 0.0),), (("payload_kg", 0.03),))
    try:
        plant = plants.plant_for(ref, dict(light))
        assert isinstance(plant, Plant3D)  # the plant whose parameters are inputs
        rows = [worker.fly_row(FlightSpec(ref.identity, FlightConfig(seed=4), p, ()), data)
                for p in (light, heavy, light)]  # fmt: skip
        assert plants.plant_for(ref, dict(heavy)) is plant  # one compiled plant for all
        assert plant.parameters.payload_kg == 0.03
        a, b, c = (r.values for r in rows)
        assert a["plant.payload_kg"] == 0.0 and b["plant.payload_kg"] == 0.03
        assert a["rms_alt_m"] == c["rms_alt_m"]  # set back: the same flight again
        assert b["rms_alt_m"] != a["rms_alt_m"]  # 30 g more flies otherwise
        # a launch named no plant parameter flies on the longitudinal plant, as b2gs hil
        assert not plants.plant_for(ref, {}).lateral
    finally:
        worker._close_all()
