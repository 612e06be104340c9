"""A flight on a b2fc kept across flights gives the same result as on a b2fc of its own."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from groundstation.hil import reference, refsim
from groundstation.hil.flight import FlightConfig, fly, shared_plant
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.session import HilSession, UnknownParameter, holds
from groundstation.link.params import Param
from protocols.wire import MavParamType

pytestmark = pytest.mark.slow

#: What describes the link or the host rather than the flight: link health over the flight
#: (the setup before it differs: an upload or a reboot) and when the arm ACK reached the
#: ground (a tick or two of telemetry queue, whose phase the setup sets), the flight
#: computer's own clock (its uptime since the boot, the session's time at the epoch), wall
#: times.
NOT_THE_FLIGHT = {"fc_trigger_time_ms", "telemetry_frames", "telemetry_lost", "fc_tx_dropped",
                  "armed_at_s", "epoch_s", "wall_s", "total_wall_s", "fc_wait_s",
                  "tlog"}  # fmt: skip


def differences(a: FlightResult, b: FlightResult) -> list[str]:
    out = []
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        same = np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
        if not same and f.name not in NOT_THE_FLIGHT:
            out.append(f.name)
    return out


@pytest.fixture(scope="module")
def sim_ref() -> reference.Reference:
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5), duration_s=1.0)
    return reference.from_bytes(data, "simulated")


def test_kept_flight_computer_flies_each_seed_as_a_fresh_one(
    sim_ref: reference.Reference,
) -> None:
    configs = [
        FlightConfig(seed=3),
        # a throw too gentle: the flight computer is still ARMED at the end (disarmed, then
        # rebooted before the next flight)
        FlightConfig(seed=4, speed_ms=0.8, trigger_timeout_s=0.5),
        # a parameter changed for one flight (the trigger needs 5 samples over its threshold)
        FlightConfig(seed=5, fc_params=(("TRIG_COUNT", 5),)),
        FlightConfig(seed=5),  # and set back: it was kept in flash across the reboot
    ]
    fresh = [fly(sim_ref, cfg) for cfg in configs]
    with HilSession() as session:
        kept = [fly(sim_ref, cfg, session=session) for cfg in configs]
        assert session.fc is not None and session.fc.alive() and session.flights == 4
    for cfg, a, b in zip(configs, fresh, kept, strict=True):
        assert differences(a, b) == [], f"seed {cfg.seed}"
    assert [r.fc_state for r in kept] == ["DONE", "ARMED", "DONE", "DONE"]
    # the flights are not all the same flight: the gentle one never triggered, and the
    # changed parameter moved the trigger two samples later
    assert kept[1].trigger_s is None and kept[0].trigger_s is not None
    assert kept[2].trigger_s == pytest.approx(kept[3].trigger_s + 0.02)
    assert kept[2].fc_texts[-1] == "reference finished, throttle cut"


def test_an_unknown_parameter_is_named_before_the_flight(sim_ref: reference.Reference) -> None:
    with HilSession() as session:
        named = r"no parameter 'TRIG_CNT' \(it has: .*TRIG_COUNT"
        with pytest.raises(UnknownParameter, match=named):
            fly(sim_ref, FlightConfig(fc_params=(("TRIG_CNT", 4),)), session=session)
        assert session.driver is not None and session.driver.records
        assert all(r.sample.truth.held for r in session.driver.records)  # never thrown
        assert session.identity is None  # refused before the upload


def test_a_value_is_held_as_the_flight_computer_stores_it() -> None:
    """The flight computer stores 0.05 as the nearest Q16.16 step and echoes 0.0500031: that
    is 0.05, not a change (the same tolerance confirms a set); 0.051 is a change."""
    stored = Param("X", 3277 / 65536, MavParamType.REAL32, 0)
    assert holds(stored, 0.05) and not holds(stored, 0.051)
    count = Param("N", 3.0, MavParamType.REAL32, 1)
    assert holds(count, 3.0) and not holds(count, 4.0)
