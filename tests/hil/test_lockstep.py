"""The lockstep driver and the tick-pumped ground session against a pymavlink peer."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import HilError
from groundstation.hil.ground import GroundSession, SyncLink, WaitHeartbeat
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.lockstep import LockstepDriver
from groundstation.hil.model import ballistic_model
from groundstation.hil.plant import Plant
from groundstation.hil.port import FdPort
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.vehicle import Vehicle
from groundstation.link import commands
from groundstation.link.codec import MavCodec
from groundstation.telemetry.tlog import TlogWriter, read_records
from tests.hil.fake_fc import FakeFc


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(ballistic_model(), integrator="vm")


class Rig:
    def __init__(self, plant: Plant, fc: FakeFc, seed: int, log: Path | None) -> None:
        self.fc = fc
        rng = np.random.default_rng(seed)
        plant.set_state(np.zeros(13))
        self.vehicle = Vehicle(plant, HandLaunch(math.radians(20), delay_s=0.1))
        self.hil = FdPort(fc.hil_path)
        self.tel = FdPort(fc.tel_path)
        self.rec = TlogWriter(log, exclusive=False) if log else None
        self.session = GroundSession(
            SyncLink(self.tel, recorder=self.rec),
            [("hb", WaitHeartbeat(2.0)), ("arm", commands.arm(True))],
        )
        self.session.on_done = self.on_done
        self.driver = LockstepDriver(self.hil, self.vehicle, SensorModel(SensorParams(), rng),
                                     after_tick=self.session.on_tick, reply_timeout_s=5.0,
                                     first_reply_timeout_s=10.0)  # fmt: skip

    def on_done(self, name: str, _r: object) -> None:
        if name == "arm":
            self.vehicle.schedule_throw(self.vehicle.t + self.vehicle.launch.delay_s)

    def close(self) -> None:
        self.fc.stop.set()
        self.fc.join(timeout=2)
        for p in (self.hil, self.tel):
            p.close()
        if self.rec:
            self.rec.close()
        self.fc.close_slaves()


@pytest.fixture
def rigs(plant: Plant) -> Iterator[list[Rig]]:
    made: list[Rig] = []
    yield made
    for r in made:
        r.close()


def make(rigs: list[Rig], plant: Plant, seed: int = 1, log: Path | None = None, **kw: int) -> Rig:
    fc = FakeFc(**kw)
    fc.start()
    rig = Rig(plant, fc, seed, log)
    rigs.append(rig)
    return rig


def fly(rig: Rig) -> None:
    rig.driver.run(lambda: rig.vehicle.landed_at is not None, max_ticks=400)


def test_lockstep_flight_triggers_and_lands(rigs: list[Rig], plant: Plant) -> None:
    rig = make(rigs, plant)
    fly(rig)
    recs = rig.driver.records
    assert rig.vehicle.landed_at is not None
    assert [r.time_usec for r in recs] == [10_000 * (k + 1) for k in range(len(recs))]
    assert all(r.act.time_usec == r.time_usec for r in recs)
    on = [r for r in recs if r.act.throttle > 0]
    assert on and on[0].sample.xacc > 15.0  # fired on the throw's spike
    assert rig.session.results["arm"].result == 0
    # the servo command was applied: tail angle follows +0.1 normalized (6 deg)
    assert rig.vehicle.truth.tail == pytest.approx(math.radians(6.0), rel=1e-3)


def test_same_seed_byte_identical_logs(rigs: list[Rig], plant: Plant, tmp_path: Path) -> None:
    logs = []
    for i, seed in enumerate((7, 7, 8)):
        log = tmp_path / f"{i}.tlog"
        rig = make(rigs, plant, seed=seed, log=log)
        fly(rig)
        rig.close()
        rigs.remove(rig)
        logs.append(log.read_bytes())
    assert len(logs[0]) > 1000
    assert logs[0] == logs[1]  # timestamps from the virtual clock: same bytes
    assert logs[0] != logs[2]  # another seed: other sensor noise, other telemetry
    recs = list(read_records(tmp_path / "0.tlog"))
    assert {r.link for r in recs} == {0, 3}
    assert recs[0].time_us >= 1_767_225_600_000_000  # the virtual epoch


def test_a_stalled_flight_computer_is_an_error(rigs: list[Rig], plant: Plant) -> None:
    rig = make(rigs, plant, stall_after=20)
    rig.driver.reply_timeout_s = 0.3  # (generous elsewhere: the machine may be loaded)
    with pytest.raises(HilError, match="stalled"):
        fly(rig)
    assert len(rig.driver.records) == 20


def test_a_dead_flight_computer_is_an_error(rigs: list[Rig], plant: Plant) -> None:
    rig = make(rigs, plant, die_after=15)
    with pytest.raises(HilError, match=r"closed|exited|stalled"):
        fly(rig)
    assert len(rig.driver.records) == 15


def test_stale_answers_are_skipped_and_counted(rigs: list[Rig], plant: Plant) -> None:
    rig = make(rigs, plant, stale_reply_at=5)
    rig.driver.run(lambda: False, max_ticks=10)
    assert rig.driver.stale_replies == 1
    assert all(r.act.time_usec == r.time_usec for r in rig.driver.records)


def test_realtime_pacing_and_throw_on_demand(rigs: list[Rig], plant: Plant) -> None:
    rig = make(rigs, plant)
    rig.session.steps.clear()  # no arming: only the hand and the pacing
    clock = [0.0]
    waits: list[float] = []

    def sleep(s: float) -> None:
        waits.append(s)
        clock[0] += s

    stop = threading.Event()
    calls = [0]

    def monotonic() -> float:
        calls[0] += 1
        if calls[0] == 20:
            rig.driver.request_throw()
        if calls[0] >= 120:
            stop.set()
        return clock[0]

    n = rig.driver.run_realtime(stop, speed=2.0, monotonic=monotonic, sleep=sleep)
    assert n > 50
    # paced at half the 10 ms tick on the (fake) host clock, never ahead of it
    assert clock[0] == pytest.approx(0.005 * n, abs=1e-9)
    assert rig.vehicle.throw_at is not None and rig.vehicle.throw_at > 0


def test_the_fast_pair_encoding_is_the_codecs(rigs: list[Rig], plant: Plant) -> None:
    """The driver packs HIL frames straight from the dataclass fields; same bytes as the
    link layer's generic encoder (guards the field order against pymavlink's)."""
    rig = make(rigs, plant)
    sample = rig.driver.sensors.sample(123_000, rig.vehicle.truth)
    ref = MavCodec(sysid=1, compid=26)
    expected = ref.encode(sample.hil_sensor(20.0)) + ref.encode(sample.hil_state(SensorParams()))
    assert rig.driver._encode_pair(sample) == expected
