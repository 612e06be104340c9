"""Banked-turn benchmark: build + solve seconds and iterations at 141 knots; prints one JSON.

What ``b2gs plan turn`` runs, stage by stage: the model, the feasibility problem (J = 0) from
the documented arc guess (:func:`groundstation.planning.turn.arc_guess`), then the
minimum-effort problem warm-started from the feasibility solution. Two derivative modes:

* ``jit``: the derivatives compiled to C (``plan_turn``'s default when gcc is on PATH);
* ``sx``: CasADi's SX virtual machine (no compiler).

Each run is a fresh process. For each mode the first run uses an empty cache directory
(``cold``: it derives, and with jit compiles, every block) and the next ``--repeat`` runs
reuse it (``warm``: what every later plan of the same parameter set costs); the warm figures
are medians. Usage::

    python bench/turn_bench.py [--repeat 3] [--modes jit,sx]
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
from typing import Any

GOAL_S = 10.0


def one_run(jit: bool) -> dict[str, Any]:
    """One turn plan, timed by stage (run in a child process)."""
    from groundstation.planning.model3d import build_model3d  # noqa: PLC0415
    from groundstation.planning.params import B2Params  # noqa: PLC0415
    from groundstation.planning.pfl3d import turn_dynamics  # noqa: PLC0415
    from groundstation.planning.turn import (  # noqa: PLC0415
        DEFAULT_KNOTS,
        TurnSpec,
        _solve,
        arc_guess,
        effort,
        solver,
        turn_problem,
    )

    p = B2Params()
    spec = TurnSpec()
    t = time.perf_counter()
    dyn = turn_dynamics(build_model3d(p))
    model_s = time.perf_counter() - t
    ocp = turn_problem(p, spec, dyn)
    stages: dict[str, Any] = {}

    def stage(name: str, method: Any, guess: Any) -> Any:
        t = time.perf_counter()
        method.build(ocp)
        build = time.perf_counter() - t
        r = _solve(method, ocp, guess)
        stages[name] = {
            "status": r.status,
            "iterations": r.iterations,
            "build_s": round(build, 3),
            "solve_s": round(r.solve_seconds, 3),
            "total_s": round(build + r.solve_seconds, 3),
            "tf_s": round(r.tf, 4),
            "launch_pitch_deg": round(float(r.x[0, 1]) * 57.29577951308232, 3),
            "cost": r.cost,
            "max_defect": r.max_defect,
        }
        return r

    feas = stage(
        "feasibility",
        solver(DEFAULT_KNOTS, feasibility=True, jit=jit, parallel=2),
        arc_guess(p, 90.0, 20.0, ocp.tf_guess),
    )
    cost = effort(p)
    ocp.running_cost(lambda x, u, t: cost(u), weight=spec.cost_weight)
    stage("effort", solver(DEFAULT_KNOTS, jit=jit, parallel=2), feas)
    total = model_s + sum(s["total_s"] for s in stages.values())
    return {"model_s": round(model_s, 3), **stages, "pipeline_s": round(total, 3)}


def _child(mode: str, cache: str) -> dict[str, Any]:
    env = {**os.environ, "B2GS_CACHE_DIR": cache}
    proc = subprocess.run(
        [sys.executable, __file__, "--one", mode],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(f"turn_bench: the {mode} run failed:\n{proc.stderr[-2000:]}")
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    def med(path: tuple[str, str]) -> float:
        return round(statistics.median(r[path[0]][path[1]] for r in runs), 3)

    out: dict[str, Any] = {"runs": len(runs)}
    for st in ("feasibility", "effort"):
        out[st] = {k: med((st, k)) for k in ("build_s", "solve_s", "total_s")}
        out[st]["iterations"] = sorted({r[st]["iterations"] for r in runs})
    out["pipeline_s"] = round(statistics.median(r["pipeline_s"] for r in runs), 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3, help="warm runs per mode (median)")
    ap.add_argument("--modes", default="jit,sx", help="comma-separated: jit, sx")
    ap.add_argument("--one", choices=("jit", "sx"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one_run(args.one == "jit")))
        return
    load_start = [round(v, 2) for v in os.getloadavg()]
    results: dict[str, Any] = {}
    for mode in args.modes.split(","):
        with tempfile.TemporaryDirectory(prefix="turn-bench-") as cache:
            cold = _child(mode, cache)
            warm = [_child(mode, cache) for _ in range(args.repeat)]
        results[mode] = {
            "cold": cold,
            "warm_median": _median(warm),
            "warm_runs": warm,
            "meets_goal_warm_pipeline": _median(warm)["pipeline_s"] <= GOAL_S,
        }
    print(
        json.dumps(
            {
                "benchmark": "turn",
                "knots": 141,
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
