"""Real-time factor of whole lockstep HIL flights, the launch and the banked turn: both
processes, pty links, .tlog recording.

Prints one JSON object with a ``launch`` and a ``turn`` section. Each run is one
``groundstation.hil.flight.fly``: ``b2fc`` started as a child process, set up over telemetry
(heartbeat, params, FTP upload, activate, arm), the hand launch flown in lockstep until the
vehicle reaches the floor, the telemetry link recorded to a ``.tlog``. ``rtf`` is simulated
seconds per wall second of the lockstep loop (setup and flight); ``rtf_with_process_start``
also counts starting and stopping ``b2fc``. Each plant is built and compiled once before its
runs (cached across runs and processes). Median of ``--runs`` (3), each run's factor in
``rtf_runs``; ``load_1min`` is the host's load average before and after (the machine is
shared: the factor moves with it).

The launch: the default launch plan when one is cached or can be made, else the plant's own
open-loop flight (1.5 s), on the longitudinal plant (goal 20x). The turn: the flyable banked
turn (the planner's default, ``groundstation.hil.plan_source``, planned once and cached) on
the 3D plant with the bank loop (goal 10x).

    python bench/hil_bench.py [--runs 3] [--only launch|turn]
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
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.launch_profile import LaunchSpread


def _reference() -> tuple[reference.Reference, str]:
    try:
        return plan_source.default_reference(log=lambda _m: None), "default launch plan"
    except HilError:
        data = refsim.simulated_reference(flight.shared_plant(), duration_s=1.5)
        return reference.from_bytes(data, "simulated"), "open-loop simulated reference"


def _measure(
    ref: reference.Reference, plant: flight.Plant | flight.Plant3D, runs: int
) -> list[FlightResult]:
    with tempfile.TemporaryDirectory() as tmp:
        return [
            flight.fly(
                ref,
                flight.FlightConfig(seed=i, spread=LaunchSpread.none()),
                log_path=Path(tmp) / f"{i}.tlog",
                plant=plant,
            )
            for i in range(runs)
        ]


def _section(
    results: list[FlightResult], which: str, goal: float, build_s: float, integrator: str
) -> dict[str, object]:
    med = statistics.median
    ticks = [r.t.size for r in results]
    return {
        "reference": which,
        "sim_s": round(med(r.sim_s for r in results), 3),
        "rtf": round(med(r.realtime_factor for r in results), 2),
        "rtf_runs": [round(r.realtime_factor, 2) for r in results],
        "rtf_with_process_start": round(med(r.sim_s / r.total_wall_s for r in results), 2),
        "goal_rtf": goal,
        "us_per_tick": round(med(r.wall_s / n * 1e6 for r, n in zip(results, ticks, strict=True))),
        "us_per_tick_waiting_for_fc": round(
            med(r.fc_wait_s / n * 1e6 for r, n in zip(results, ticks, strict=True))
        ),
        "telemetry_frames": med(r.telemetry_frames for r in results),
        "fc_states": sorted({r.fc_state for r in results}),
        "integrator": integrator,
        "plant_build_s": round(build_s, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--only", choices=("launch", "turn"))
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    out: dict[str, object] = {"benchmark": "hil_lockstep_flight", "runs": args.runs}
    if args.only in (None, "launch"):
        t0 = time.perf_counter()
        plant = flight.shared_plant()
        build_s = time.perf_counter() - t0
        ref, which = _reference()
        res = _measure(ref, plant, args.runs)
        out["launch"] = _section(res, which, 20.0, build_s, plant.integrator)
    if args.only in (None, "turn"):
        t0 = time.perf_counter()
        plant3d = flight.shared_plant_3d()
        build_s = time.perf_counter() - t0
        turn = plan_source.default_reference("turn", log=lambda _m: None)
        res = _measure(turn, plant3d, args.runs)
        out["turn"] = _section(res, "flyable banked turn (3D plant)", 10.0, build_s,
                               plant3d.integrator)  # fmt: skip
    out["load_1min"] = [round(load0, 2), round(os.getloadavg()[0], 2)]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
