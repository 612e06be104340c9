"""Banked-turn benchmark: the whole ``b2gs plan turn`` (default: 90 deg from a 20 deg bank,
141 knots, feasibility then effort + time, verification, files) in fresh processes; prints
one JSON object.

Two derivative modes: ``jit`` (compiled C, the default when gcc is on PATH) and ``sx``
(``--no-jit``, CasADi's virtual machine). Per mode the first run starts from an empty cache
(``cold``: every block derived and, with jit, compiled: the first plan of a parameter set) and
the next ``--repeat`` runs reuse it (``warm``); warm figures are medians. Goal: the whole
command <= 10 s warm. Usage::

    python bench/turn_bench.py [--repeat 5] [--modes jit,sx]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

GOAL_S = 10.0


def one_run(mode: str, cache: str, out: Path) -> dict[str, Any]:
    env = {**os.environ, "B2GS_CACHE_DIR": cache}
    argv = [sys.executable, "-m", "groundstation.cli", "plan", "turn", "--out", str(out), "--json"]
    if mode == "sx":
        argv.append("--no-jit")
    start = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"turn_bench: the {mode} run failed:\n{proc.stderr[-2000:]}")
    s = json.loads(proc.stdout)
    return {
        "whole_s": round(wall, 3),
        "build_s": round(s["build_seconds"], 3),
        "solve_s": round(s["solve_seconds"], 3),
        "iterations": [r["iterations"] for r in s["solves"]],
        "duration_s": round(s["duration_s"], 4),
        "launch_pitch_deg": round(s["launch_pitch_deg"], 2),
        "max_roll_deg": round(s["max_roll_deg"], 2),
        "checks": {c["name"]: c["value"] for c in s["accuracy"]["checks"]},
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5, help="warm runs per mode (median)")
    ap.add_argument("--modes", default="jit,sx", help="comma-separated: jit, sx")
    args = ap.parse_args()
    load_start = [round(v, 2) for v in os.getloadavg()]
    results: dict[str, Any] = {}
    for mode in args.modes.split(","):
        with tempfile.TemporaryDirectory(prefix="turn-bench-") as cache:
            out = Path(cache) / "turn.b2r"
            cold = one_run(mode, cache, out)
            warm = []
            for i in range(args.repeat):
                warm.append(one_run(mode, cache, Path(cache) / f"turn{i}.b2r"))
        whole = statistics.median(r["whole_s"] for r in warm)
        results[mode] = {
            "cold": cold,
            "warm_median_whole_s": round(whole, 3),
            "warm_median_build_plus_solve_s": round(
                statistics.median(r["build_s"] + r["solve_s"] for r in warm), 3
            ),
            "warm_runs": warm,
            "meets_goal": whole <= GOAL_S,
        }
    print(
        json.dumps(
            {
                "benchmark": "b2gs plan turn (whole command)",
                "cpus": os.cpu_count(),
                "goal_s": GOAL_S,
                "load_average_start": load_start,
                "load_average_end": [round(v, 2) for v in os.getloadavg()],
                **results,
            }
        )
    )


if __name__ == "__main__":
    main()
