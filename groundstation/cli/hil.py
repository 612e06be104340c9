"""``b2gs hil`` (HIL flights, Monte Carlo) and ``b2gs demo`` (the main job, no arguments).

``b2gs hil [--ref FILE.b2r] [--seed S] [--log FILE.tlog] [--runs N] [--executor SPEC]``
starts ``b2fc`` on pseudo-terminals, sets it up over telemetry (params, FTP upload, CRC,
activate, arm), flies the hand launch in lockstep and prints a summary. ``--runs N`` flies N
perturbed launches as a campaign (:func:`groundstation.cli.sweep.hil_runs`: the table in
``--out``, resumable) and draws Fig. 6 (planned, mean and min-max of the flown pitch and
altitude).

``b2gs demo [--out DIR]`` plans the default launch (cached after the first time), flies it,
and writes into ``DIR`` (``./b2gs-demo``): the plan ``launch.b2r``, the ``flight.tlog``, its
CSV export ``tlog-csv/`` (one table per message), ``flight.csv`` (plant truth against the
reference) and the Fig. 6-style ``fig6.png``.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from dataclasses import replace
from pathlib import Path

from groundstation.errors import HilError
from groundstation.hil.flight import FlightConfig, FlightResult, fly, summary
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.reference import Reference, load


def _reference(args: argparse.Namespace) -> Reference:
    if args.ref:
        return load(args.ref)
    from groundstation.hil.plan_source import default_reference  # noqa: PLC0415

    return default_reference(log=lambda m: print(m, file=sys.stderr))


def _config(args: argparse.Namespace) -> FlightConfig:
    if args.nominal:
        spread = LaunchSpread.none()
    else:
        spread = LaunchSpread(
            speed_sd_ms=args.speed_sd, angle_sd_deg=args.angle_sd, duration_sd_s=args.timing_sd,
            delay_sd_s=LaunchSpread().delay_sd_s,
        )  # fmt: skip
    return FlightConfig(
        seed=args.seed,
        spread=spread,
        speed_ms=args.speed,
        b2fc=tuple(shlex.split(args.b2fc)) if args.b2fc else None,
        integrator=args.integrator,
    )


def _check_new(path: Path) -> None:
    if path.is_dir():
        raise HilError(f"{path} is a directory; give a file name for the log")
    path.parent.mkdir(parents=True, exist_ok=True)


def _fly_one(ref: Reference, cfg: FlightConfig, log: Path | None) -> FlightResult:
    if log is not None:
        _check_new(log)
    res = fly(ref, cfg, log_path=log)
    print(summary(res))
    return res


def _run_hil(args: argparse.Namespace) -> int:
    ref = _reference(args)
    cfg = _config(args)
    if args.runs == 1:
        res = _fly_one(ref, cfg, Path(args.log) if args.log else None)
        if args.plot:
            from groundstation.hil.plots import figure6  # noqa: PLC0415

            print(f"plot: {figure6(ref, [res], args.plot)}")
        return 0
    from groundstation.cli.sweep import hil_runs  # noqa: PLC0415

    return hil_runs(args, ref, cfg)


def _run_demo(args: argparse.Namespace) -> int:
    from groundstation.hil.export import write_flight_csv  # noqa: PLC0415
    from groundstation.hil.plots import figure6  # noqa: PLC0415
    from groundstation.telemetry.export import export  # noqa: PLC0415

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        ref = _reference(args)
    except HilError as exc:
        if args.ref or "no launch planner" not in str(exc):
            raise
        ref = _fallback_reference()
    ref_path = out / "launch.b2r"
    ref_path.write_bytes(ref.data)
    print(f"plan: {ref_path} ({ref.duration_s:.2f} s, launch angle "
          f"{math.degrees(ref.launch_angle_rad):.1f} deg)")  # fmt: skip
    log = out / "flight.tlog"
    if log.exists():
        log.unlink()  # a demo run replaces the previous one
    cfg = replace(_config(args), spread=LaunchSpread.none() if args.nominal else LaunchSpread())
    res = _fly_one(ref, cfg, log)
    tables, _ = export(log, "csv", out / "tlog-csv")
    print(f"csv: {out / 'tlog-csv'} (the .tlog, one CSV per message: {len(tables)} tables)")
    print(f"csv: {write_flight_csv(res, ref, out / 'flight.csv')} (plant truth vs reference)")
    print(f"plot: {figure6(ref, [res], out / 'fig6.png', title='Planned vs HIL-flown launch')}")
    return 0


def _fallback_reference() -> Reference:
    """Without a launch planner: the plant's own open-loop flight (said so on stderr)."""
    from groundstation.hil import refsim  # noqa: PLC0415
    from groundstation.hil.flight import shared_plant  # noqa: PLC0415
    from groundstation.hil.reference import from_bytes  # noqa: PLC0415

    print(
        "note: no launch planner in this installation; flying the model's open-loop flight "
        "from a 20 deg, 9 m/s launch as the reference instead",
        file=sys.stderr,
    )
    return from_bytes(refsim.simulated_reference(shared_plant()), "open-loop reference")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ref", metavar="FILE.b2r", help="reference to fly (default: the default "
                   "launch plan, planned once and cached)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of launch and sensor noise (0)")
    p.add_argument("--speed", type=float, default=9.0, help="hand-launch speed, m/s (9)")
    p.add_argument("--speed-sd", type=float, default=0.5, help="launch speed sd, m/s (0.5)")
    p.add_argument("--angle-sd", type=float, default=2.0, help="launch angle sd, deg (2)")
    p.add_argument("--timing-sd", type=float, default=0.01, help="throw duration sd, s (0.01)")
    p.add_argument("--nominal", action="store_true", help="no launch perturbation")
    p.add_argument("--b2fc", metavar="CMD", help="flight computer command (default: b2fc)")
    p.add_argument(
        "--integrator",
        choices=("auto", "jit", "vm"),
        default="auto",
        help="plant integrator: compiled C (jit) or CasADi's VM (auto: jit if gcc)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hil", help="fly a reference in HIL against b2fc (Monte Carlo: --runs)")
    _common(p)
    p.add_argument("--log", metavar="FILE.tlog", help="record the telemetry link to FILE")
    p.add_argument("--runs", type=int, default=1, help="perturbed launches to fly (1)")
    p.add_argument(
        "--executor",
        default="local",
        help="'local' process pool or a Dask scheduler tcp://host:8786",
    )
    p.add_argument("--workers", type=int, default=None, help="local worker processes")
    p.add_argument("--out", default=".", help="directory for Monte Carlo outputs (.)")
    p.add_argument("--plot", metavar="FILE.png", help="draw Fig. 6 to FILE")
    p.add_argument("--log-all", action="store_true", help="Monte Carlo: keep every .tlog")
    p.add_argument("--force", action="store_true",
                   help="Monte Carlo: start afresh where --out holds a campaign")  # fmt: skip
    p.set_defaults(func=_run_hil)

    d = sub.add_parser("demo", help="plan the default launch, fly it in HIL, export and plot")
    _common(d)
    d.add_argument("--out", default="b2gs-demo", help="output directory (./b2gs-demo)")
    d.set_defaults(func=_run_demo)
