"""Banked-turn benchmark: build + solve seconds and iterations at 141 knots; prints one JSON.

Variants (each from the documented arc guess, see groundstation.planning.turn.arc_guess):
feasibility (J = 0) with the mapped functions evaluated by CasADi's SX virtual machine on one
thread and on two threads, optionally compiled (``--jit``, H4's jit cache); then the
minimum-effort solve warm-started from the feasibility solution. Usage::

    python bench/turn_bench.py [--jit] [--no-effort]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

from groundstation.planning.model3d import build_model3d
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import turn_dynamics
from groundstation.planning.turn import (
    DEFAULT_KNOTS,
    TurnSpec,
    _solve,
    arc_guess,
    effort,
    solver,
    turn_problem,
)


def _row(name: str, r: Any, build: float) -> dict[str, Any]:
    return {
        "variant": name,
        "status": r.status,
        "iterations": r.iterations,
        "build_s": round(build, 3),
        "solve_s": round(r.solve_seconds, 3),
        "total_s": round(build + r.solve_seconds, 3),
        "tf_s": round(r.tf, 4),
        "launch_pitch_deg": round(float(r.x[0, 1]) * 57.29577951308232, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jit", action="store_true", help="also try compiled derivatives")
    ap.add_argument("--no-effort", action="store_true", help="skip the minimum-effort solve")
    args = ap.parse_args()
    load_start = [round(v, 2) for v in os.getloadavg()]
    p = B2Params()
    t0 = time.perf_counter()
    dyn = turn_dynamics(build_model3d(p))
    model_s = time.perf_counter() - t0
    rows = []
    variants = [("sx, 1 thread", False, 1), ("sx, 2 threads", False, 2)]
    if args.jit:
        variants.append(("jit -O0, 2 threads", True, 2))
    feas = None
    for name, jit, threads in variants:
        ocp = turn_problem(p, TurnSpec(), dyn)
        hs = solver(DEFAULT_KNOTS, feasibility=True, jit=jit, parallel=threads)
        t = time.perf_counter()
        hs.build(ocp)
        build = time.perf_counter() - t
        r = _solve(hs, ocp, arc_guess(p, 90.0, 20.0, ocp.tf_guess))
        rows.append(_row(f"feasibility, {name}", r, build))
        if feas is None and r.success:
            feas = (ocp, r)
    if feas is not None and not args.no_effort:
        ocp, r0 = feas
        cost = effort(p)
        ocp.running_cost(lambda x, u, t: cost(u), weight=TurnSpec().cost_weight)
        for name, jit in [("sx", False)] + ([("jit -O0", True)] if args.jit else []):
            hs = solver(DEFAULT_KNOTS, jit=jit, parallel=2)
            t = time.perf_counter()
            hs.build(ocp)
            build = time.perf_counter() - t
            r = _solve(hs, ocp, r0)
            rows.append(_row(f"minimum effort (warm start), {name}, 2 threads", r, build))
    print(
        json.dumps(
            {
                "benchmark": "turn",
                "knots": DEFAULT_KNOTS,
                "cpus": os.cpu_count(),
                "model_build_s": round(model_s, 3),
                "goal_s": 10.0,
                "load_average_start": load_start,
                "load_average_end": [round(v, 2) for v in os.getloadavg()],
                "runs": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
