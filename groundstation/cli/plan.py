"""``b2gs plan <maneuver>`` and ``b2gs fit-thrust``: the planner's command-line front end.

``b2gs plan NAME --out FILE.b2r [options]`` plans one of the registered maneuvers
(:data:`groundstation.planning.registry.MANEUVERS`: ``launch``, ``turn``), whose options
become this command's arguments, verifies it, writes the reference table and a CSV beside
it, and prints a summary (``--json``: one JSON object on stdout). Every long step (compiling,
each search solve, refinements) and the solver's iterations go to stderr. Outputs that exist
are refused unless ``--force``, before any planning. ``b2gs fit-thrust DATA.csv`` fits the
pronation amplitude to load-cell data (paper section II.C) and can write the fitted
parameter file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import fields
from typing import Any

from groundstation.errors import OutputError
from groundstation.fileio import check_output
from groundstation.planning.exports import check_reference_output, write_plot, write_reference
from groundstation.planning.maneuver import Maneuver, Plan
from groundstation.planning.params import B2Params, load_params, write_params
from groundstation.planning.registry import MANEUVERS
from groundstation.trajopt.result import ProgressEvent, Step

#: an IPOPT line every this many iterations (each long step is always announced)
ITERATION_EVERY = 10


def _params(path: str | None) -> B2Params:
    return load_params(path) if path else B2Params()


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def progress(p: ProgressEvent) -> None:
    """What ``b2gs plan`` prints while it works (stderr)."""
    if isinstance(p, Step):
        _stderr("  " + p.text)
    elif p.iteration % ITERATION_EVERY == 0:
        _stderr(f"    ipopt iter {p.iteration:3d}  cost {p.cost:10.4g}  violation {p.inf_pr:.2e}")


def _options(maneuver: Maneuver, args: argparse.Namespace) -> Any:
    return maneuver.options(**{f.name: getattr(args, f.name) for f in maneuver.option_fields()})


def _run_plan(args: argparse.Namespace) -> int:
    maneuver: Maneuver = args.maneuver_obj
    out, _ = check_reference_output(args.out, force=args.force)
    if args.plot:
        plot = check_output(args.plot, force=args.force, what="plot")
        if plot.suffix != ".png":
            raise OutputError(f"plot file {plot} must end in .png")
    params = _params(args.params)
    options = _options(maneuver, args)
    _stderr(f"planning the {maneuver.label} ({maneuver.help})")
    plan = maneuver.plan(options, params, progress=progress)
    written = write_reference(plan, out, force=args.force)
    summary: dict[str, Any] = plan.summary()
    summary["files"] = {"reference": str(written.path), "csv": str(written.csv)}
    summary["reference"] = {
        "samples": written.table.n_samples,
        "identity": f"0x{written.identity:08x}",
        "channels": [c.name for c in written.table.channels],
    }
    if args.plot:
        summary["files"]["plot"] = str(write_plot(maneuver, plan, args.plot, force=args.force))
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(plan, summary)
    return 0


def _print_summary(plan: Plan, s: dict[str, Any]) -> None:
    print(
        f"{plan.maneuver}: {plan.duration_s:.3f} s on {plan.knots} knots "
        f"({plan.intervals_per_cycle:.1f} intervals per flap cycle)"
    )
    for key, value in plan.details.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {key:<28} {text}")
    print("accuracy")
    for line in str(plan.accuracy).splitlines():
        print(f"  {line}")
    print(
        f"solver: {plan.iterations} iterations in {len(plan.solves)} solve(s) "
        f"({len(plan.trials) or len(plan.solves)} tried); build {plan.build_seconds:.2f} s, "
        f"solve {plan.solve_seconds:.2f} s"
    )
    ref = s["reference"]
    files = s["files"]
    print(
        f"wrote {files['reference']} ({ref['samples']} samples, identity {ref['identity']}) "
        f"and {files['csv']}" + (f", {files['plot']}" if "plot" in files else "")
    )


def _fit_thrust(args: argparse.Namespace) -> int:
    from groundstation.planning import thrust_fit  # noqa: PLC0415

    params = _params(args.params)
    inputs = [args.data, *([args.params] if args.params else [])]
    out = check_output(args.out, force=args.force, inputs=inputs) if args.out else None
    plot = check_output(args.plot, force=args.force, inputs=inputs) if args.plot else None
    if out is not None and out.suffix != ".toml":
        raise OutputError(f"output file {out} must end in .toml")
    if plot is not None and plot.suffix != ".png":
        raise OutputError(f"plot file {plot} must end in .png")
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


def _number(kind: type) -> Any:
    """An argparse type for an option of ``kind`` that refuses NaN and infinities."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {kind.__name__}: {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        return value

    parse.__name__ = kind.__name__
    return parse


def add_maneuver_parser(maneuvers: Any, maneuver: Maneuver) -> argparse.ArgumentParser:
    """``b2gs plan <name>``: the maneuver's options as arguments, then the common ones."""
    p: argparse.ArgumentParser = maneuvers.add_parser(maneuver.name, help=maneuver.help)
    for f in fields(maneuver.options):
        if "flag" not in f.metadata:
            continue
        meta = f.metadata
        kind = bool if f.type in ("bool", bool) else None
        if kind is bool:
            p.add_argument(meta["flag"], dest=f.name, action="store_true", help=meta["help"])
            continue
        number = int if "int" in str(f.type) else float if "float" in str(f.type) else str
        extra = dict(meta["argparse"])
        kwargs: dict[str, Any] = {"dest": f.name, "default": f.default, "help": meta["help"]}
        if "choices" not in extra:
            kwargs["metavar"] = meta["flag"].lstrip("-").replace("-", "_").upper()
        if number is not str:
            kwargs["type"] = _number(number)
        p.add_argument(meta["flag"], **kwargs, **extra)
    p.add_argument("--params", metavar="FILE", help="parameter override file (TOML)")
    p.add_argument("--out", required=True, metavar="FILE.b2r", help="reference table to write")
    p.add_argument("--force", action="store_true", help="replace existing output files")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--plot", metavar="FIG.png", help="draw the maneuver's figure to this PNG")
    p.set_defaults(func=_run_plan, maneuver_obj=maneuver)
    return p


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    plan = sub.add_parser("plan", help="plan a maneuver and write its reference table")
    maneuvers = plan.add_subparsers(dest="maneuver", metavar="MANEUVER", required=True)
    for maneuver in MANEUVERS.values():
        add_maneuver_parser(maneuvers, maneuver)

    fit = sub.add_parser("fit-thrust", help="fit the pronation amplitude to load-cell data")
    fit.add_argument("data", help="CSV with columns time_s, fx_n, flap_hz (1 kHz)")
    fit.add_argument("--params", help="parameter file to start from (TOML)")
    fit.add_argument("--out", help="write the fitted parameter file (.toml)")
    fit.add_argument("--plot", help="draw Fig. 3 (data vs model) to this PNG")
    fit.add_argument("--force", action="store_true", help="replace existing output files")
    fit.add_argument("--json", action="store_true", help="print the result as JSON")
    fit.set_defaults(func=_fit_thrust)
