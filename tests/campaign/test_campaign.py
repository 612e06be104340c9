"""Campaigns on real b2fc processes: local pool and Dask agree, a killed worker costs nothing,
a rerun flies only what is not recorded."""

from __future__ import annotations

import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import distributed
import psutil
import pyarrow as pa
import pytest

from groundstation.campaign import table
from groundstation.campaign.space import Sweep, parse_assignment, parse_axis
from groundstation.campaign.table import Row
from groundstation.cli.sweep import fly_campaign
from groundstation.hil import reference, refsim
from groundstation.hil.flight import FlightConfig, shared_plant
from tests.processes import exits_within

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ref() -> reference.Reference:
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5), duration_s=0.8)
    return reference.from_bytes(data, "simulated")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:  # fmt: skip
        yield c


def flight_columns(t: pa.Table) -> list[dict[str, Any]]:
    """The table without what describes the run (link health, cost, who flew it), by key."""
    rows = [{k: v for k, v in r.items() if k not in table.RUN_COLUMNS} for r in t.to_pylist()]
    return sorted(rows, key=lambda r: r["key"])


class Quiet:
    def start(self, todo: int, skipped: int) -> None:
        self.todo, self.skipped = todo, skipped

    def row(self, row: Row) -> None:
        return None

    def close(self) -> None:
        return None


def test_local_pool_and_dask_give_the_same_table(
    ref: reference.Reference, cluster: Any, tmp_path: Path
) -> None:
    # two points per flight computer parameter value: kept b2fcs set it and set it back
    sweep = Sweep((parse_axis("speed", "8,10"), parse_assignment("TRIG_COUNT=3,5", "fc.")),
                  runs=1, seed=7, base=FlightConfig())  # fmt: skip
    local = fly_campaign(sweep, ref, tmp_path / "local", workers=2, observer=Quiet())
    dask = fly_campaign(sweep, ref, tmp_path / "dask", executor=cluster.scheduler_address,
                        observer=Quiet())  # fmt: skip
    assert local.flown == dask.flown == 4 and local.failed == dask.failed == 0
    a, b = flight_columns(local.table), flight_columns(dask.table)
    assert a == b
    assert {r["outcome"] for r in a} == {"DONE"}
    assert {r["fc.TRIG_COUNT"] for r in a} == {3.0, 5.0}
    # the parameter did reach the flight computer: two more samples before the trigger
    delay = {(r["speed_ms"], r["fc.TRIG_COUNT"]): r["trigger_delay_s"] for r in a}
    assert delay[(8.0, 3.0)] - delay[(8.0, 5.0)] == pytest.approx(0.02, abs=1e-9)
    assert (tmp_path / "dask" / "maps.png").stat().st_size > 10_000
    assert not list((tmp_path / "dask" / table.PARTS).iterdir())  # compacted


class KillAWorker(Quiet):
    """SIGKILLs one Dask worker process when the first row arrives (it is mid-flight)."""

    def __init__(self, worker_pid: int) -> None:
        self.pid = worker_pid
        self.b2fc: list[int] = []
        self.rows = 0

    def row(self, row: Row) -> None:
        self.rows += 1
        if self.rows == 1:
            self.b2fc = [p.pid for p in psutil.Process(self.pid).children(recursive=True)]
            os.kill(self.pid, signal.SIGKILL)


def test_a_worker_killed_mid_campaign_leaves_the_table_complete_each_flight_once(
    ref: reference.Reference, cluster: Any, tmp_path: Path
) -> None:
    with distributed.Client(cluster.scheduler_address) as client:
        victim = next(iter(client.run(os.getpid).values()))
    sweep = Sweep((parse_axis("angle", "-2,2"),), runs=3, seed=1)
    killer = KillAWorker(victim)
    res = fly_campaign(sweep, ref, tmp_path / "out", executor=cluster.scheduler_address,
                       observer=killer)  # fmt: skip
    assert killer.b2fc, "the killed worker had no b2fc: it was not flying"
    assert all(exits_within(pid, 30.0) for pid in killer.b2fc), "a b2fc outlived its worker"
    keys = res.table.column("key").to_pylist()
    assert sorted(keys) == sorted(s.key for s in sweep.flights(ref.identity))  # each once
    assert res.flown == 6 and res.duplicates == 0 and res.failed == 0
    assert set(res.table.column("outcome").to_pylist()) == {"DONE"}


class Interrupt(Quiet):
    """Ctrl-C after ``n`` rows."""

    def __init__(self, n: int) -> None:
        self.n = n

    def row(self, row: Row) -> None:
        self.n -= 1
        if self.n == 0:
            raise KeyboardInterrupt


def test_a_rerun_flies_only_what_is_not_recorded(
    ref: reference.Reference, cluster: Any, tmp_path: Path
) -> None:
    out, on = tmp_path / "out", cluster.scheduler_address
    first = Sweep((parse_axis("speed", "8,9"),), runs=2, seed=0)
    with pytest.raises(KeyboardInterrupt):  # interrupted: what was flown is kept
        fly_campaign(first, ref, out, executor=on, observer=Interrupt(2))
    assert len(table.recorded(out)) == 2
    seen = Quiet()
    res = fly_campaign(first, ref, out, executor=on, observer=seen)
    assert (res.flown, res.skipped, seen.todo) == (2, 2, 2)
    wider = Sweep((parse_axis("speed", "8,9,10"),), runs=2, seed=0)
    res = fly_campaign(wider, ref, out, executor=on, observer=seen)
    assert (res.flown, res.skipped, seen.todo) == (2, 4, 2)
    assert res.table.num_rows == 6 and len(set(res.table.column("key").to_pylist())) == 6
    # the same seeds at another point are other flights (the key is every input)
    assert sorted(res.table.column("speed_ms").to_pylist()) == [8, 8, 9, 9, 10, 10]
    again = fly_campaign(wider, ref, out, executor=on, observer=Quiet())
    assert (again.flown, again.skipped) == (0, 6)
    assert table.recorded(out) == set(res.table.column("key").to_pylist())


class KillTheFirstWorker(Quiet):
    """SIGKILLs the local pool worker that flew the first row (it is flying the next)."""

    def __init__(self) -> None:
        self.rows = 0
        self.b2fc: list[int] = []

    def row(self, row: Row) -> None:
        self.rows += 1
        if self.rows == 1:
            pid = int(row.values["worker"].rpartition(":")[2])
            self.b2fc = [p.pid for p in psutil.Process(pid).children(recursive=True)]
            os.kill(pid, signal.SIGKILL)


def test_a_local_pool_that_loses_a_worker_is_replaced(
    ref: reference.Reference, tmp_path: Path
) -> None:
    sweep = Sweep((parse_axis("angle", "-2,2"),), runs=2, seed=3)
    killer = KillTheFirstWorker()
    res = fly_campaign(sweep, ref, tmp_path / "out", workers=2, observer=killer)
    assert killer.b2fc and all(exits_within(pid, 30.0) for pid in killer.b2fc)
    assert sorted(res.table.column("key").to_pylist()) == sorted(
        s.key for s in sweep.flights(ref.identity)
    )
    assert res.flown == 4 and res.duplicates == 0
    assert set(res.table.column("outcome").to_pylist()) == {"DONE"}
