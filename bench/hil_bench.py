"""Real-time factor of a whole lockstep HIL flight: both processes, pty links, .tlog recording.

Prints one JSON object. Each run is one ``groundstation.hil.flight.fly``: ``b2fc`` started as
a child process, set up over telemetry (heartbeat, params, FTP upload, activate, arm), the
hand launch flown in lockstep until the vehicle reaches the floor, the telemetry link recorded
to a ``.tlog``. ``rtf`` is simulated seconds per wall second of the lockstep loop (setup and
flight); ``rtf_with_process_start`` also counts starting and stopping ``b2fc``. The plant is
built and compiled once before the runs (cached across runs and processes). Median of
``--runs`` (3), each run's factor in ``rtf_runs``; ``load_1min`` is the host's load average
before and after (the machine is shared: the factor moves with it). The reference is the
default launch plan when one is cached or can be made, else the plant's own open-loop
flight (1.5 s).

    python bench/hil_bench.py [--runs 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from groundstation.errors import HilError
from groundstation.hil import flight, plan_source, reference, refsim
from groundstation.hil.launch_profile import LaunchSpread


def _reference() -> tuple[reference.Reference, str]:
    try:
        return plan_source.default_reference(log=lambda _m: None), "default launch plan"
    except HilError:
        data = refsim.simulated_reference(flight.shared_plant(), duration_s=1.5)
        return reference.from_bytes(data, "simulated"), "open-loop simulated reference"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    t0 = time.perf_counter()
    plant = flight.shared_plant()
    build_s = time.perf_counter() - t0
    ref, which = _reference()
    load0 = os.getloadavg()[0]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            cfg = flight.FlightConfig(seed=i, spread=LaunchSpread.none())
            results.append(flight.fly(ref, cfg, log_path=Path(tmp) / f"{i}.tlog", plant=plant))
    med = statistics.median
    ticks = [r.t.size for r in results]
    print(
        json.dumps(
            {
                "benchmark": "hil_lockstep_flight",
                "reference": which,
                "runs": args.runs,
                "sim_s": round(med(r.sim_s for r in results), 3),
                "rtf": round(med(r.realtime_factor for r in results), 2),
                "rtf_runs": [round(r.realtime_factor, 2) for r in results],
                "rtf_with_process_start": round(med(r.sim_s / r.total_wall_s for r in results), 2),
                "goal_rtf": 20.0,
                "us_per_tick": round(
                    med(r.wall_s / n * 1e6 for r, n in zip(results, ticks, strict=True))
                ),
                "us_per_tick_waiting_for_fc": round(
                    med(r.fc_wait_s / n * 1e6 for r, n in zip(results, ticks, strict=True))
                ),
                "telemetry_frames": med(r.telemetry_frames for r in results),
                "integrator": plant.integrator,
                "plant_build_s": round(build_s, 3),
                "load_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
            }
        )
    )


if __name__ == "__main__":
    main()
