"""Launch planner benchmark: prints one JSON object.

Three measurements, each the median of ``--repeat`` runs (5) on a warm cache (a first run,
not counted, compiles and finds the reach):

* **the whole command**: ``b2gs plan launch --altitude 1.0 --json`` in a fresh process, wall
  time, against the build + solve it reports (goals: whole <= 1.3x build + solve, build +
  solve <= 1.5 s at N = 101);
* **the baseline**: the same launch NLP at the optimal t_f (same model, Hermite-Simpson
  defects, bounds, constraint groups and cost) written the straightforward way with
  ``casadi.Opti``: SX dynamics called per knot and midpoint, one constraint per defect,
  IPOPT with its exact Hessian (CasADi's AD of the whole graph), no caching; built and solved
  here, against our one fixed-t_f build + solve of the same problem from the same guess
  (goal: ours >= 10x faster);
* with ``--sweep``: launch plans from 0.25 m to the reach (every one must meet its accuracy
  bounds; the suite checks three of these points).

    python bench/plan_bench.py [--repeat 5] [--sweep]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from groundstation.planning.launch import plan_launch, reach
from groundstation.planning.launch_problem import LaunchOptions, launch_problem, linear_guess
from groundstation.planning.params import B2Params
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.guesses import knot_guess
from groundstation.trajopt.ocp import OptimalControlProblem


def whole_command(repeat: int) -> dict[str, Any]:
    """``b2gs plan launch --altitude 1.0`` in fresh processes: wall time vs build + solve."""
    b2gs = [sys.executable, "-m", "groundstation.cli"]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat + 1):
            out = Path(tmp) / f"launch{i}.b2r"
            start = time.perf_counter()
            proc = subprocess.run(
                [*b2gs, "plan", "launch", "--altitude", "1.0", "--out", str(out), "--json"],
                capture_output=True, text=True, check=True,
            )  # fmt: skip
            wall = time.perf_counter() - start
            s = json.loads(proc.stdout)
            if i:  # the first run warms the caches
                runs.append((wall, s["build_seconds"] + s["solve_seconds"], s["knots"]))
    wall = statistics.median(r[0] for r in runs)
    bs = statistics.median(r[1] for r in runs)
    return {
        "whole_command_s": round(wall, 3),
        "build_plus_solve_s": round(bs, 3),
        "ratio": round(wall / bs, 3),
        "knots": runs[0][2],
        "goal_ratio": 1.3,
        "goal_build_plus_solve_s": 1.5,
        "runs": [[round(a, 3), round(b, 3)] for a, b, _ in runs],
    }


def opti_baseline(ocp: OptimalControlProblem, knots: int, tf: float, guess: Any) -> ca.Opti:
    """The launch NLP written the straightforward way (see the module docstring)."""
    nx, nu, n = ocp.nx, ocp.nu, knots
    f = ocp.f  # an SX function; called on MX symbols it stays one node per call
    opti = ca.Opti()
    X, U = opti.variable(nx, n), opti.variable(nu, n)
    t = np.linspace(ocp.t0, tf, n)
    h = (tf - ocp.t0) / (n - 1)
    cost: Any = 0
    xlo, xhi = ocp.state_bounds(n)
    ulo, uhi = ocp.control_bounds(n)
    for k in range(n):
        for i in range(nx):
            lo, hi = xlo[k, i], xhi[k, i]
            if np.isfinite(lo):
                opti.subject_to(X[i, k] >= lo)
            if np.isfinite(hi):
                opti.subject_to(X[i, k] <= hi)
        for j in range(nu):
            opti.subject_to(opti.bounded(ulo[k, j], U[j, k], uhi[k, j]))
    paths = [g for g in ocp.groups if g.kind == "path"]
    integrals = {g.name: 0 for g in ocp.groups if g.kind == "integral"}
    for k in range(n - 1):
        fk, fk1 = f(X[:, k], U[:, k], t[k]), f(X[:, k + 1], U[:, k + 1], t[k + 1])
        xm = (X[:, k] + X[:, k + 1]) / 2 + h / 8 * (fk - fk1)
        um, tm = (U[:, k] + U[:, k + 1]) / 2, t[k] + h / 2
        xdot_m = -3 / (2 * h) * (X[:, k] - X[:, k + 1]) - (fk + fk1) / 4
        opti.subject_to(f(xm, um, tm) - xdot_m == 0)  # the defect, eq. 7
        for g in paths:
            if g.midpoints:
                opti.subject_to(opti.bounded(g.lower, g.fn(xm, um, tm), g.upper))
        for term in ocp.costs:  # trapezoid (eq. 9)
            a = term.fn(X[:, k], U[:, k], t[k])
            cost += term.weight * h / 2 * (a + term.fn(X[:, k + 1], U[:, k + 1], t[k + 1]))
        for g in ocp.groups:
            if g.kind == "integral":
                assert g.window is not None
                ta, tb = g.window.bounds(ocp.t0, tf)
                overlap = max(0.0, min(tb, t[k + 1]) - max(ta, t[k])) / h
                if overlap:
                    a, b = g.fn(X[:, k], U[:, k], t[k]), g.fn(X[:, k + 1], U[:, k + 1], t[k + 1])
                    val = h / 6 * (a + 4 * g.fn(xm, um, tm) + b)
                    integrals[g.name] += overlap * val / (tb - ta if g.average else 1.0)
    for k in range(n):
        for g in paths:
            opti.subject_to(opti.bounded(g.lower, g.fn(X[:, k], U[:, k], t[k]), g.upper))
    for g in ocp.groups:
        if g.kind == "boundary":
            opti.subject_to(opti.bounded(g.lower, g.fn(X[:, 0], X[:, -1], ocp.t0, tf), g.upper))
        elif g.kind == "integral":
            opti.subject_to(opti.bounded(g.lower, integrals[g.name], g.upper))
    for terminal in ocp.terminal:
        cost += terminal(X[:, -1], tf)
    opti.minimize(cost)
    x0, u0, _ = knot_guess(ocp, n, guess)
    opti.set_initial(X, x0.T)
    opti.set_initial(U, u0.T)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 300})
    return opti


def baseline(repeat: int) -> dict[str, Any]:
    params, options = B2Params(), LaunchOptions()
    plan = plan_launch(options, params)  # warm: compiled blocks cached, the reach found
    tf, n = plan.tf, plan.knots
    guess = linear_guess(params, options, tf)
    ours, theirs = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        ocp = launch_problem(params, options)
        hs = HermiteSimpson(n, jit="auto", lifted=True, solver_options={"max_iter": 300})
        r = hs.solve(ocp, guess, tf=tf)
        ours.append((time.perf_counter() - start, r.iterations, r.cost, r.success))
    for _ in range(max(1, repeat // 2)):
        start = time.perf_counter()
        ocp = launch_problem(params, options)
        ocp_fixed = launch_problem(params, LaunchOptions(tf_guess_s=tf))
        opti = opti_baseline(ocp_fixed, n, tf, guess)
        try:
            sol = opti.solve()
            stats, cost = sol.stats(), float(sol.value(opti.f))
        except RuntimeError:
            stats, cost = opti.stats(), math.nan
        theirs.append((time.perf_counter() - start, stats.get("iter_count"), cost,
                       stats.get("success", False)))  # fmt: skip
        del ocp
    t_ours = statistics.median(o[0] for o in ours)
    t_theirs = statistics.median(o[0] for o in theirs)
    return {
        "knots": n,
        "tf_s": round(tf, 4),
        "ours_build_plus_solve_s": round(t_ours, 3),
        "ours_iterations": ours[0][1],
        "ours_cost": ours[0][2],
        "opti_build_plus_solve_s": round(t_theirs, 3),
        "opti_iterations": theirs[0][1],
        "opti_cost": theirs[0][2],
        "opti_success": bool(theirs[0][3]),
        "speedup": round(t_theirs / t_ours, 1),
        "goal_speedup": 10.0,
    }


def sweep() -> dict[str, Any]:
    params = B2Params()
    top = reach(params).altitude_m
    rows = []
    for h in [*np.arange(0.25, top, 0.25).round(3).tolist(), round(top - 0.02, 3)]:
        start = time.perf_counter()
        try:
            plan = plan_launch(LaunchOptions(altitude_m=h), params)
        except Exception as exc:  # reported as a row: the sweep's point is to find these
            rows.append({"altitude_m": h, "error": str(exc).splitlines()[0]})
            continue
        rows.append({
            "altitude_m": h, "tf_s": round(plan.tf, 4), "knots": plan.knots,
            "launch_angle_deg": round(plan.launch_pitch_deg, 2),
            "meets_bounds": plan.accuracy.ok,
            "checks": {c.name: round(c.value, 4) for c in plan.accuracy.checks},
            "seconds": round(time.perf_counter() - start, 2),
        })  # fmt: skip
    return {"reach_m": top, "plans": rows, "all_meet_bounds": all(r.get("meets_bounds")
                                                                 for r in rows)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sweep", action="store_true", help="also plan 0.25 m .. the reach")
    args = ap.parse_args()
    out: dict[str, Any] = {
        "benchmark": "launch plan (eq. 9): the whole command, and against casadi.Opti",
        "casadi": ca.CasadiMeta.version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_start": [round(x, 2) for x in os.getloadavg()],
    }
    out["command"] = whole_command(args.repeat)
    out["baseline"] = baseline(args.repeat)
    if args.sweep:
        out["sweep"] = sweep()
    out["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
