"""Fit benchmark and campaign: b2gs fit-model on HIL flights; prints one JSON object.

What it measures (issue 22):

* ``fit``: a fit of the three scale factors from 4 launch flights (goal <= 30 s on this
  machine): the model's build (warm compile cache: loading the cached library) and the
  estimation separately, the Gauss-Newton iterations;
* ``campaign``: ``--groups`` fits of 4 flights each (different seeds: hand-launch spread and
  sensor noise), each against the plant changed by thrust -15 % and lift +10 %: every
  estimate's error in standard errors and in per cent (the issue asks within 3 SE and 5 %);
* ``plan``: the plan made with the first group's fitted parameters and the default plan,
  each flown ``--compare`` times (seeds, nominal hand launch, noisy sensors) against the
  changed plant: mean RMS pitch and altitude error;
* ``log``: the on-board log's bytes per second of flight (from a real log) and its cost per
  control tick on the flight computer (``FlightLogger.record``, the tick's part, and
  ``service``, the flash writes in housekeeping, averaged over a whole flight of the core's
  launch scenario, flash in /dev/shm when there is one).

The flights come from the flight computer's own logs, downloaded by FTP after each flight.
Usage::

    python bench/fit_bench.py [--groups 3] [--compare 4]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.fit.data import from_log
from groundstation.fit.estimator import estimate
from groundstation.fit.model import build_fit_model
from groundstation.fit.report import fitted_params
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.model import planning_model
from groundstation.hil.plan_source import default_reference
from groundstation.hil.plant import Plant
from groundstation.hil.reference import from_bytes
from groundstation.planning.launch import plan_launch
from groundstation.planning.longitudinal import SCALES
from groundstation.planning.params import B2Params
from groundstation.telemetry.flightlog import read_flight_log
from protocols import b2r

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the core tests' launch scenario

TRUE = {"thrust_scale": 0.85, "lift_scale": 1.10, "drag_scale": 1.0}
GOAL_S = 30.0
FLIGHTS_PER_FIT = 4


def _flights(ref: Any, plant: Plant, seeds: list[int], tmp: Path) -> list[Path]:
    out = []
    for s in seeds:
        path = tmp / f"seed-{s}.b2l"
        fly(ref, FlightConfig(seed=s), plant=plant, flight_log=path)
        out.append(path)
    return out


def _fit(model: Any, paths: list[Path]) -> dict[str, Any]:
    data = [from_log(read_flight_log(p), p.name) for p in paths]
    t = time.perf_counter()
    est = estimate(model, data, list(SCALES))
    seconds = time.perf_counter() - t
    params = {}
    for n, v, se in zip(est.names, est.values, est.se, strict=True):
        err = float(v) - TRUE[n]
        params[n] = {"value": float(v), "se": float(se), "error_se": err / float(se),
                     "error_percent": 100 * err / TRUE[n]}  # fmt: skip
    return {"seconds": seconds, "iterations": est.iterations, "s2": est.s2,
            "parameters": params, "unidentified": est.unidentified, "estimate": est}  # fmt: skip


def _tracking(ref: Any, plant: Plant, seeds: list[int]) -> dict[str, float]:
    pitch, alt = [], []
    for s in seeds:
        tk = fly(ref, FlightConfig(seed=s, spread=LaunchSpread.none()), plant=plant).tracking
        pitch.append(tk.rms_pitch_deg)
        alt.append(tk.rms_alt_m)
    return {"rms_pitch_deg": float(np.mean(pitch)), "rms_alt_m": float(np.mean(alt)),
            "per_seed_pitch_deg": pitch, "per_seed_alt_m": alt}  # fmt: skip


def _log_cost(tmp: Path) -> dict[str, float]:
    """The flight computer's logger over the core's launch scenario (tests/firmware_core)."""
    from firmware_emulator.board.flash import FlashStore  # noqa: PLC0415
    from firmware_emulator.core import CoreConfig, SensorSample, core_init, core_step  # noqa: PLC0415
    from firmware_emulator.services.flightlog import FlightLogger  # noqa: PLC0415
    from firmware_emulator.services.params import ParamTable  # noqa: PLC0415
    from firmware_emulator.services.refstore import ReferenceStore  # noqa: PLC0415
    from tests.firmware_core.scenarios import (  # noqa: PLC0415 (needs the repo on the path)
        N_REF,
        Event,
        launch_table,
        sensor_ticks,
    )

    shm = Path("/dev/shm")
    base = Path(tempfile.mkdtemp(dir=shm if shm.is_dir() else tmp))
    record_s = service_s = 0.0
    ticks = 0
    for rep in range(5):
        flash = FlashStore(base / f"f{rep}")
        ref = ReferenceStore(flash)
        ref.active, ref.identity = launch_table(), 1
        logger = FlightLogger(flash, ParamTable(flash), ref, 1, 1, 0)
        cfg = CoreConfig()
        st = core_init(cfg)
        steps = []
        for inp in sensor_ticks(40 + N_REF + 150, Event()):
            st, out = core_step(cfg, st, inp, ref.active)
            steps.append((inp, st, out, SensorSample(True, inp.pitch, inp.pitch_rate,
                                                     inp.acc_x, inp.pressure)))  # fmt: skip
        for inp, s, out, sensor in steps:
            t0 = time.perf_counter()
            logger.record(inp.time_us, s, out, sensor)
            t1 = time.perf_counter()
            logger.service()
            record_s += t1 - t0
            service_s += time.perf_counter() - t1
            ticks += 1
    return {"record_us_per_tick": 1e6 * record_s / ticks,
            "service_us_per_tick": 1e6 * service_s / ticks}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, default=3, help="fits of 4 flights (campaign)")
    ap.add_argument("--compare", type=int, default=4, help="flights per plan compared")
    args = ap.parse_args()
    ref = default_reference(log=lambda _m: None)
    plant = Plant(planning_model(B2Params().with_values(aero=TRUE)))
    with tempfile.TemporaryDirectory() as d:
        log_cost = _log_cost(Path(d))
    t = time.perf_counter()
    model = build_fit_model(B2Params())
    build_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        groups = []
        for g in range(args.groups):
            seeds = list(range(100 + FLIGHTS_PER_FIT * g, 100 + FLIGHTS_PER_FIT * (g + 1)))
            paths = _flights(ref, plant, seeds, tmp)
            groups.append({"seeds": seeds, **_fit(model, paths)})
        log = read_flight_log(paths[0])
        size = paths[0].stat().st_size
        duration = len(log) * log.header.tick_us / 1e6
        first = groups[0]
        plan = plan_launch(params=fitted_params(B2Params(), first["estimate"]))
        fitted_ref = from_bytes(b2r.encode(plan.reference()), "fitted")
        seeds = list(range(200, 200 + args.compare))
        compare = {
            "default": _tracking(ref, plant, seeds),
            "fitted": _tracking(fitted_ref, plant, seeds),
        }
    for g in groups:
        g.pop("estimate")
    worst_se = max(abs(p["error_se"]) for g in groups for p in g["parameters"].values())
    worst_pct = max(abs(p["error_percent"]) for g in groups for p in g["parameters"].values())
    out = {
        "fit": {
            "flights": FLIGHTS_PER_FIT,
            "build_s": build_s,
            "estimate_s": first["seconds"],
            "total_s": build_s + first["seconds"],
            "iterations": first["iterations"],
            "goal_s": GOAL_S,
            "met": build_s + first["seconds"] <= GOAL_S,
        },
        "campaign": {
            "true": TRUE,
            "groups": groups,
            "worst_error_se": worst_se,
            "worst_error_percent": worst_pct,
            "within_3se_and_5pct": worst_se <= 3 and worst_pct <= 5,
            "median_estimate_s": statistics.median(g["seconds"] for g in groups),
        },
        "plan": {
            "seeds": seeds,
            **compare,
            "launch_angle_deg": plan.summary()["launch_angle_deg"],
        },
        "log": {
            "bytes": size,
            "records": len(log),
            "flight_s": duration,
            "bytes_per_s": size / duration,
            **log_cost,
        },
        "load_average": os.getloadavg(),
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
