"""``b2gs fit-model``: B2's aerodynamic scale factors estimated from on-board flight logs.

The flights are the flight computer's own logs (``b2gs logs download``); the model is the
planner's, driven by the logged commands (``groundstation.fit``). The output is a complete
parameter file for ``b2gs plan launch --params``; ``--plot`` draws each flight against the
model before and after the fit. Outputs are checked before any work, and nothing is written
when a log cannot be used or the fit does not converge (one line naming why).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from groundstation.errors import InputError
from groundstation.fileio import check_output, shown, write_atomic
from groundstation.planning.longitudinal import SCALES
from groundstation.planning.params import load_params


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in SCALES]
    if unknown or not names:
        name = unknown[0] if unknown else text
        raise argparse.ArgumentTypeError(
            f"unknown parameter {name!r}; choose from {', '.join(SCALES)}"
        )
    return names


def _fit_model(args: argparse.Namespace) -> int:
    # heavy dependencies (CasADi, scipy, matplotlib) load only when the command runs
    from groundstation.fit import data, estimator, model, report  # noqa: PLC0415
    from groundstation.telemetry.flightlog import read_flight_log  # noqa: PLC0415

    inputs = [*args.flights, *([args.params] if args.params else [])]
    out = check_output(args.out, force=args.force, inputs=inputs)
    if out.suffix != ".toml":
        raise InputError(f"--out {shown(out)} must end in .toml (a parameter file)")
    plot = check_output(args.plot, force=args.force, inputs=inputs) if args.plot else None
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--plot {shown(plot)}: name it with one of .png, .pdf, .svg")
    params = load_params(args.params)
    g = params.environment.gravity_ms2
    flights = [data.from_log(read_flight_log(p), str(p), gravity=g) for p in args.flights]

    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr)

    progress("building the model (compiled once per parameter set, then cached) ...")
    fm = model.build_fit_model(params)
    opts = estimator.Options(max_relative_error=args.max_relative_error)
    est = estimator.estimate(fm, flights, args.fit, options=opts, progress=progress)
    write_atomic(out, report.params_toml(params, est, [str(p) for p in args.flights]).encode())
    result = report.summary(est)
    result["params"] = str(out)
    if plot is not None:
        result["plot"] = str(report.plot_fit(fm, flights, est, plot))
    if args.json:
        print(json.dumps(result))
        return 0
    for line in report.text_lines(est):
        print(line)
    print(f"wrote {shown(out)}" + (f" and {shown(plot)}" if plot is not None else ""))
    return 0


def _fraction(text: str) -> float:
    value = float(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {text}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit-model",
        help="estimate the model's thrust, lift and drag scales from on-board flight logs",
        description="Fit the planner's model to flights the flight computer logged (.b2l): "
        "multiple shooting over every tick, least squares weighted by the VN-100's noise, "
        "each flight's launch speed and angle as its own unknowns. Parameters the flights "
        "cannot identify are named and kept at their input values (docs/model.md).",
    )
    p.add_argument("flights", nargs="+", type=Path, metavar="FLIGHT.b2l")
    p.add_argument("--params", help="the parameter file the flights flew with (default: ours)")
    p.add_argument("--out", required=True, type=Path, help="fitted parameter file (.toml)")
    p.add_argument("--plot", type=Path, help="each flight against the model (.png/.pdf/.svg)")
    p.add_argument(
        "--fit",
        type=_names,
        default=list(SCALES),
        help=f"comma-separated parameters to estimate (default: {','.join(SCALES)})",
    )
    p.add_argument(
        "--max-relative-error",
        type=_fraction,
        default=0.05,
        help="identified: 3 standard errors within this fraction of the value (0.05)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--force", action="store_true", help="replace existing --out / --plot")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_fit_model)
