"""Launch planner benchmark: prints one JSON object.

For each knot count: the transcription's build time (first, which may compile, and cached),
one fixed-t_f solve at the optimum from the linear guess (seconds, IPOPT iterations) and the
whole ``plan_launch`` (wall time of the call: build, the t_f search, verification; and its
build + search part), with the launch angle and final time to show grid convergence. With
``--cold-cache`` the jit cache is a fresh empty directory (the first-ever build).

    python bench/plan_bench.py [--knots 51 101 201] [--opt=-O0|--opt=-O1] [--cold-cache]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time

import casadi as ca

from groundstation.errors import ParameterError
from groundstation.planning.launch import (
    LaunchOptions,
    _FixedTime,
    launch_problem,
    linear_guess,
    plan_launch,
)
from groundstation.planning.params import B2Params
from groundstation.trajopt.collocation import HermiteSimpson


def _transcription(params: B2Params, opts: LaunchOptions) -> tuple[_FixedTime, float]:
    start = time.perf_counter()
    ocp = launch_problem(params, opts)
    hs = HermiteSimpson(
        opts.knots,
        jit=opts.jit,
        jit_optimization=opts.jit_optimization,
        lifted=opts.lifted,
        solver_options={"max_iter": opts.max_iter},
    )
    fixed = _FixedTime(hs, ocp)
    return fixed, time.perf_counter() - start


def run(knots: list[int], opt: str) -> dict[str, object]:
    params = B2Params()
    out: dict[str, object] = {
        "benchmark": "launch plan (eq. 9), Hermite-Simpson, IPOPT/MUMPS exact Hessian",
        "jit_optimization": opt,
        "lifted": True,
        "casadi": ca.CasadiMeta.version(),
        "machine": platform.machine(),
        "goal": "build + solve <= 2 s at N = 101",
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    rows = []
    for n in knots:
        opts = LaunchOptions(knots=n, jit_optimization=opt)
        _, first = _transcription(params, opts)
        fixed, cached = _transcription(params, opts)
        start = time.perf_counter()
        plan = plan_launch(opts, params)
        whole = time.perf_counter() - start
        single = fixed.solve(plan.tf, linear_guess(params, opts, plan.tf))
        rows.append(
            {
                "knots": n,
                "build_seconds_first": round(first, 3),
                "build_seconds_cached": round(cached, 3),
                "solve_seconds_one_tf": round(single.solve_seconds, 3),
                "iterations_one_tf": single.iterations,
                "build_plus_solve_one_tf": round(cached + single.solve_seconds, 3),
                "plan_seconds_whole": round(whole, 3),
                "plan_build_plus_solve": round(plan.build_seconds + plan.solve_seconds, 3),
                "plan_verify_seconds": round(whole - plan.build_seconds - plan.solve_seconds, 3),
                "plan_solve_seconds": round(plan.solve_seconds, 3),
                "plan_iterations": plan.iterations,
                "plan_tf_evaluations": len(plan.searched),
                "launch_angle_deg": round(plan.launch_angle_deg, 3),
                "final_time_s": round(plan.tf, 4),
                "intervals_per_cycle": round(plan.intervals_per_cycle, 2),
                "max_position_deviation_m": round(plan.summary()["max_position_deviation_m"], 5),
                "max_pitch_deviation_deg": round(plan.summary()["max_pitch_deviation_deg"], 4),
            }
        )
    out["runs"] = rows
    try:
        HermiteSimpson(101, solver="fatrop").build(launch_problem(params, LaunchOptions()))
        out["fatrop"] = "supported"
    except ParameterError as exc:
        out["fatrop"] = f"not available: {exc}"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--knots", type=int, nargs="+", default=[51, 101, 201])
    ap.add_argument("--opt", default="-O0", choices=["-O0", "-O1", "-O2"])
    ap.add_argument("--cold-cache", action="store_true", help="compile into an empty jit cache")
    args = ap.parse_args()
    if args.cold_cache:
        with tempfile.TemporaryDirectory() as tmp:
            os.environ["B2GS_CACHE_DIR"] = tmp
            print(json.dumps(run(args.knots, args.opt)))
    else:
        print(json.dumps(run(args.knots, args.opt)))


if __name__ == "__main__":
    main()
