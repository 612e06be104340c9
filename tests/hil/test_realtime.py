"""The interactive plant: b2fc set up through the link layer's blocking client (as the terminal
UI does it) while the plant ticks paced to the host clock, thrown on demand."""

from __future__ import annotations

import math
import os

import pytest

from groundstation.errors import HilError
from groundstation.hil import refsim
from groundstation.hil.flight import shared_plant
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.realtime import RealtimePlant
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection

pytestmark = pytest.mark.slow


def test_realtime_session_arms_throws_and_keeps_ticking() -> None:
    plant = shared_plant()
    ref = refsim.simulated_reference(plant, duration_s=0.8)
    rt = RealtimePlant(plant, HandLaunch(math.radians(20)), seed=3, speed=4.0)
    with rt:
        assert rt.driver is not None
        with Connection(rt.telemetry_path, 115200) as conn:
            fc = FlightComputer(conn)
            conn.wait_heartbeat(5.0)
            fc.upload_reference(ref)
            fc.arm()  # raises unless the ACK or the status confirms it
            assert fc.wait_status(2.0).state in (3, 4)  # ARMED (or FLYING already)
            rt.throw()
            d = rt.driver
            # each condition is checked after every plant tick (RealtimePlant.wait_for)
            assert rt.wait_for(lambda d: any(r.act.throttle > 0 for r in d.records), 10.0)
            assert rt.wait_for(lambda d: d.vehicle.landed_at is not None, 10.0)
            n = len(d.records)
            assert rt.wait_for(lambda d: len(d.records) > n + 20, 5.0)  # still ticking
            assert d.vehicle.truth.pz == pytest.approx(d.vehicle.floor_z)
            rt.new_launch()
            assert rt.wait_for(lambda d: d.vehicle.landed_at is None and d.vehicle.truth.held, 5.0)
        pid = rt.fc.pid
    assert rt.error is None
    assert pid is not None
    with pytest.raises(HilError, match=r"not running|stopped"):
        rt.wait_for(lambda d: True, 1.0)  # after stop: an error, not a silent False
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
