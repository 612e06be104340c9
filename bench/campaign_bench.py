"""What a campaign flight costs, and how campaigns scale from one Dask worker to two.

Prints one JSON object. For 1 and then 2 workers (a ``distributed.LocalCluster`` of that many
worker processes, one thread each), a warm-up campaign of a few flights starts each worker's
``b2fc`` and plant; then ``--repeat`` (3) timed campaigns of ``--flights`` (200) perturbed
launches of the default launch plan (the plant's own open-loop flight when no planner is
installed), each into a fresh table, seeds never flown before.

* ``flights_per_min``: flights over the campaign's wall time (median of the repeats);
* ``speedup``: median wall time with 1 worker over that with 2 (the issue's goal: >= 1.6);
* ``cpu_per_flight_s``: CPU seconds of the whole process tree (this process with the Dask
  scheduler and client, the workers, their ``b2fc``) over a campaign, per flight;
* ``lockstep_s``: the median lockstep loop of a flight (its ``wall_s``: from the flight epoch
  to the flight computer's verdict) with one worker, i.e. the flight's own compute;
* ``cpu_over_lockstep``: the ratio of the two (the goal: <= 1.5; a b2fc started per flight,
  as ``b2gs hil --runs`` did, cost about 4).

The host is shared: ``load_1min`` before and after says how loaded it was.

    python bench/campaign_bench.py [--flights 200] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from pathlib import Path
from typing import Any

import psutil
from distributed import LocalCluster

from groundstation.campaign import runner
from groundstation.campaign.space import Sweep
from groundstation.errors import HilError
from groundstation.hil import plan_source, reference, refsim
from groundstation.hil.flight import FlightConfig, shared_plant


def _reference() -> tuple[reference.Reference, str]:
    try:
        return plan_source.default_reference(log=lambda _m: None), "default launch plan"
    except HilError:
        data = refsim.simulated_reference(shared_plant(), duration_s=1.5)
        return reference.from_bytes(data, "simulated"), "open-loop simulated reference"


def _tree_cpu() -> dict[int, float]:
    """CPU seconds (user + system) of this process and every descendant, by pid."""
    me = psutil.Process()
    out = {}
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
        except psutil.NoSuchProcess:
            continue
        out[p.pid] = t.user + t.system
    return out


def _campaign(ref: reference.Reference, backend: runner.Backend, n: int, seed: int
              ) -> tuple[runner.Outcome, float]:  # fmt: skip
    sweep = Sweep((), runs=n, seed=seed, base=FlightConfig())
    with tempfile.TemporaryDirectory(prefix="b2-campaign-bench-") as tmp:
        before = _tree_cpu()
        res = runner.run(sweep.flights(ref.identity), ref.data, backend, Path(tmp))
        after = _tree_cpu()
    cpu = sum(c - before.get(pid, 0.0) for pid, c in after.items())
    if res.failed or res.flown != n:
        raise HilError(f"benchmark campaign: {res.failed} failed, {res.flown} of {n} flown")
    return res, cpu


def _workers(ref: reference.Reference, n_workers: int, flights: int, repeat: int,
             seed0: int) -> dict[str, Any]:  # fmt: skip
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:  # fmt: skip
        backend = runner.DaskCluster(cluster.scheduler_address)
        try:
            _campaign(ref, backend, 2 * n_workers, seed0)  # warm-up: b2fc and plant up
            runs = [_campaign(ref, backend, flights, seed0 + 1000 * (k + 1))
                    for k in range(repeat)]  # fmt: skip
        finally:
            backend.close()
    walls = [r.wall_s for r, _ in runs]
    lockstep = [w for r, _ in runs for w in r.table.column("wall_s").to_pylist()]
    med = statistics.median
    return {
        "wall_s": [round(w, 2) for w in walls],
        "flights_per_min": round(flights / med(walls) * 60, 1),
        "cpu_per_flight_s": round(med(cpu / flights for _, cpu in runs), 4),
        "lockstep_s": round(med(lockstep), 4),
        "sim_s": round(med(v for r, _ in runs for v in r.table.column("sim_s").to_pylist()), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--flights", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    shared_plant()  # compiled once here; the workers load the cached library
    ref, which = _reference()
    load0 = os.getloadavg()[0]
    one = _workers(ref, 1, args.flights, args.repeat, 0)
    two = _workers(ref, 2, args.flights, args.repeat, 100_000)
    print(json.dumps({
        "benchmark": "campaign",
        "reference": which,
        "flights": args.flights,
        "repeat": args.repeat,
        "cores": os.cpu_count(),
        "workers_1": one,
        "workers_2": two,
        "speedup": round(statistics.median(one["wall_s"]) / statistics.median(two["wall_s"]), 2),
        "cpu_over_lockstep": round(one["cpu_per_flight_s"] / one["lockstep_s"], 2),
        "load_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
