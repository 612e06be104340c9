"""``b2gs plan launch`` and ``b2gs fit-thrust``: the planner's command-line front end.

``b2gs plan launch --out FILE.b2r`` plans the launch (paper eq. 9), re-simulates it, writes the
reference table and a CSV beside it, and prints a summary (``--json``: one JSON object on
stdout). Solver progress goes to stderr. ``b2gs fit-thrust DATA.csv`` fits the pronation
amplitude to load-cell data (paper section II.C) and can write the fitted parameter file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from groundstation.errors import ParameterError
from groundstation.planning.params import B2Params, load_params, write_params
from groundstation.trajopt.result import ProgressEvent, Step


def _params(path: str | None) -> B2Params:
    return load_params(path) if path else B2Params()


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _progress(p: ProgressEvent) -> None:
    if isinstance(p, Step):
        _stderr("  " + p.text)
    elif p.iteration % 5 == 0:
        _stderr(
            f"    ipopt iter {p.iteration:3d}  cost {p.cost:10.4g}  infeasibility {p.inf_pr:.2e}"
        )


def _check_out(path: str, suffix: str) -> Path:
    out = Path(path)
    if out.suffix != suffix:
        raise ParameterError(f"output file {out} must end in {suffix}")
    if not out.parent.exists():
        raise ParameterError(f"directory {out.parent} does not exist")
    return out


def _plan_launch(args: argparse.Namespace) -> int:
    # imported here: building CasADi models is only needed by this command
    from groundstation.planning.launch import LaunchOptions, plan_launch  # noqa: PLC0415
    from groundstation.planning.reference_export import write_reference  # noqa: PLC0415

    out = _check_out(args.out, ".b2r")
    if args.plot:
        _check_out(args.plot, ".png")
    params = _params(args.params)
    options = LaunchOptions(
        altitude_m=args.altitude,
        speed_ms=args.speed,
        knots=args.knots,
        tf_guess_s=args.tf_guess,
        time_weight=args.time_weight,
        jit_optimization=args.jit_opt,
    )
    _stderr(
        f"planning the launch to {args.altitude:g} m from {args.speed:g} m/s "
        f"({args.knots} knots; the first run compiles the collocation functions)"
    )
    plan = plan_launch(options, params, progress=_progress, log=lambda s: _stderr("  " + s))
    b2r_path, csv_path = write_reference(plan, out)
    summary: dict[str, Any] = plan.summary()
    summary["reference"] = str(b2r_path)
    summary["csv"] = str(csv_path)
    if args.plot:
        from groundstation.planning.plots import plot_launch  # noqa: PLC0415

        summary["plot"] = str(plot_launch(plan, args.plot))
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return 0


def _print_summary(s: dict[str, Any]) -> None:
    print(f"launch angle      {s['launch_angle_deg']:.2f} deg")
    print(
        f"final time        {s['final_time_s']:.3f} s ({s['intervals_per_cycle']:.1f} "
        f"intervals per flap cycle, {s['knots']} knots)"
    )
    print(f"cost              {s['cost']:.4g} (tail effort {s['tail_effort']:.4g})")
    print(f"final tail        {s['final_tail_deg']:.2f} deg at {s['final_speed_ms']:.2f} m/s")
    print(
        f"solver            {s['iterations']} iterations over {s['tf_evaluations']} t_f "
        f"evaluations; build {s['build_seconds']:.2f} s, solve {s['solve_seconds']:.2f} s"
    )
    print(
        f"verification      max defect {s['max_defect']:.2e}, max segment error "
        f"{s['max_segment_error']:.2e}, drift {100 * s['max_position_deviation_m']:.2f} cm, "
        f"pitch {s['max_pitch_deviation_deg']:.3f} deg"
    )
    print(f"reference         {s['reference']} (+ {s['csv']})")
    if "plot" in s:
        print(f"plot              {s['plot']}")


def _fit_thrust(args: argparse.Namespace) -> int:
    from groundstation.planning import thrust_fit  # noqa: PLC0415

    params = _params(args.params)
    out = _check_out(args.out, ".toml") if args.out else None
    plot = _check_out(args.plot, ".png") if args.plot else None
    data = thrust_fit.read_csv(args.data)
    fit = thrust_fit.fit_pronation(data, params)
    fitted = params.with_values(pronation={"amplitude_deg": round(fit.amplitude_deg, 3)})
    result: dict[str, Any] = {
        "pronation_amplitude_deg": fit.amplitude_deg,
        "rms_residual_n": fit.rms_residual_n,
        "bias_n": fit.bias_n,
        "frequencies_hz": list(fit.frequencies_hz),
        "measured_n": list(fit.measured_n),
        "model_n": list(fit.model_n),
    }
    if out is not None:
        write_params(
            fitted,
            out,
            header=(
                f"B2 parameters with the pronation amplitude fitted by b2gs fit-thrust\n"
                f"to {args.data} ({fit.amplitude_deg:.3f} deg, rms residual "
                f"{fit.rms_residual_n:.4f} N)."
            ),
        )
        result["params"] = str(out)
    if plot is not None:
        result["plot"] = str(thrust_fit.plot_fit(fit, fitted, plot))
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"pronation amplitude  {fit.amplitude_deg:.3f} deg  (rms residual "
        f"{1000 * fit.rms_residual_n:.2f} mN, sensor bias {fit.bias_n:.4f} N)"
    )
    print("  flap_hz  measured_N  model_N")
    for f, m, p in zip(fit.frequencies_hz, fit.measured_n, fit.model_n, strict=True):
        print(f"  {f:7.2f}  {m:10.4f}  {p:7.4f}")
    for key in ("params", "plot"):
        if key in result:
            print(f"wrote {result[key]}")
    return 0


def _positive(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    plan = sub.add_parser("plan", help="plan a maneuver and write its reference table")
    maneuvers = plan.add_subparsers(dest="maneuver", metavar="MANEUVER", required=True)
    launch = maneuvers.add_parser("launch", help="launch to an altitude (paper eq. 9)")
    launch.add_argument("--altitude", type=float, default=1.0, help="metres (default 1)")
    launch.add_argument("--speed", type=_positive, default=9.0, help="launch m/s (default 9)")
    launch.add_argument("--knots", type=int, default=101, help="collocation knots (101)")
    launch.add_argument("--params", help="parameter override file (TOML)")
    launch.add_argument("--out", required=True, help="reference table to write (.b2r)")
    launch.add_argument("--json", action="store_true", help="print the summary as JSON")
    launch.add_argument("--plot", help="draw Fig. 4 (p_x, p_z, q_DV) to this PNG")
    launch.add_argument("--tf-guess", type=_positive, default=1.0, help="seconds (1.0)")
    launch.add_argument(
        "--time-weight",
        type=float,
        default=1.0,
        help="cost per second of flight added to the tail effort (1.0)",
    )
    launch.add_argument(
        "--jit-opt",
        default="-O0",
        choices=["-O0", "-O1", "-O2"],
        help="C optimization of the compiled collocation functions (write --jit-opt=-O1)",
    )
    launch.set_defaults(func=_plan_launch)
    from groundstation.cli.turn import add_turn_parser  # noqa: PLC0415

    add_turn_parser(maneuvers)  # b2gs plan turn (banked turn, 3D model)

    fit = sub.add_parser("fit-thrust", help="fit the pronation amplitude to load-cell data")
    fit.add_argument("data", help="CSV with columns time_s, fx_n, flap_hz (1 kHz)")
    fit.add_argument("--params", help="parameter file to start from (TOML)")
    fit.add_argument("--out", help="write the fitted parameter file (.toml)")
    fit.add_argument("--plot", help="draw Fig. 3 (data vs model) to this PNG")
    fit.add_argument("--json", action="store_true", help="print the result as JSON")
    fit.set_defaults(func=_fit_thrust)
