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
reference) and the Fig. 6-style ``fig6.png``. ``b2gs demo --turn`` does the same for the
banked turn (``turn.b2r``, flown on the 3D plant with the bank loop) and draws Fig. 5 flown
against planned, ``fig5.png`` (3D path and its xy projection, roll and yaw against time).

The demo's folder is built beside ``DIR`` and moved into place when whole; an earlier demo's
folder is replaced, a ``DIR`` holding anything else is refused (:data:`DEMO_OUTPUTS`).

A reference with roll and yaw channels (a turn) is flown on the 3D plant; ``--plot`` and the
Monte Carlo figure are then Fig. 5 instead of Fig. 6.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from dataclasses import replace
from pathlib import Path

from groundstation.errors import HilError
from groundstation.fileio import atomic_directory, check_output, check_output_directory, shown
from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.flight_result import FlightResult, summary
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


#: What ``b2gs demo`` writes into its folder (an earlier demo's folder holds nothing else).
DEMO_OUTPUTS = frozenset(
    {"launch.b2r", "turn.b2r", "flight.tlog", "tlog-csv", "flight.csv", "fig5.png", "fig6.png"}
)


def _fly_one(ref: Reference, cfg: FlightConfig, log: Path | None) -> FlightResult:
    res = fly(ref, cfg, log_path=log)
    print(summary(res))
    return res


def _figure(ref: Reference, flights: list[FlightResult], path: Path | str, title: str) -> Path:
    """Fig. 5 for a turn, Fig. 6 for a launch."""
    if ref.lateral:
        from groundstation.hil.turn_plots import figure5  # noqa: PLC0415

        return figure5(ref, flights, path, title=title)
    from groundstation.hil.plots import figure6  # noqa: PLC0415

    return figure6(ref, flights, path, title=title)


def _run_hil(args: argparse.Namespace) -> int:
    inputs = [args.ref] if args.ref else []
    for path, what in ((args.log, "log"), (args.plot, "figure")):
        if path:
            check_output(path, force=args.force, inputs=inputs, what=what)
    ref = _reference(args)
    cfg = _config(args)
    if args.runs == 1:
        res = _fly_one(ref, cfg, Path(args.log) if args.log else None)
        if args.plot:
            print(f"plot: {_figure(ref, [res], args.plot, _default_title(ref, 1))}")
        return 0
    from groundstation.cli.sweep import hil_runs  # noqa: PLC0415

    return hil_runs(args, ref, cfg)


def _default_title(ref: Reference, n: int) -> str:
    what = "banked turn" if ref.lateral else "launch"
    return f"Planned vs HIL-flown {what}" if n == 1 else f"{n} HIL {what}s"


def _run_demo(args: argparse.Namespace) -> int:
    from groundstation.hil.export import write_flight_csv  # noqa: PLC0415
    from groundstation.telemetry.export import export  # noqa: PLC0415

    out = check_output_directory(
        args.out,
        force=True,  # its help says so: an earlier demo's folder is replaced
        ours=lambda entry: entry.name in DEMO_OUTPUTS,
        inputs=[args.ref] if args.ref else [],
        what="demo folder",
    )
    ref = _turn_reference(args) if args.turn else _reference(args)
    extra = ""
    if ref.lateral and ref.yaw is not None:
        extra = (f", bank {math.degrees(ref.launch_roll_rad):.0f} deg, yaw to "
                 f"{math.degrees(ref.yaw[-1]):.0f} deg")  # fmt: skip
    cfg = replace(_config(args), spread=LaunchSpread.none() if args.nominal else LaunchSpread())
    plan, fig = ("turn.b2r", "fig5.png") if ref.lateral else ("launch.b2r", "fig6.png")
    shown_out = shown(args.out)
    with atomic_directory(out, replace=out.exists()) as tmp:
        (tmp / plan).write_bytes(ref.data)
        print(f"plan: {shown_out}/{plan} ({ref.duration_s:.2f} s, launch angle "
              f"{math.degrees(ref.launch_angle_rad):.1f} deg{extra})")  # fmt: skip
        res = _fly_one(ref, cfg, tmp / "flight.tlog")
        tables, _ = export(tmp / "flight.tlog", "csv", tmp / "tlog-csv")
        write_flight_csv(res, ref, tmp / "flight.csv")
        _figure(ref, [res], tmp / fig, _default_title(ref, 1))
    print(f"log: {shown_out}/flight.tlog")
    print(f"csv: {shown_out}/tlog-csv (the .tlog, one CSV per message: {len(tables)} tables)")
    print(f"csv: {shown_out}/flight.csv (plant truth vs reference)")
    print(f"plot: {shown_out}/{fig}")
    return 0


def _turn_reference(args: argparse.Namespace) -> Reference:
    if args.ref:
        ref = load(args.ref)
        if not ref.lateral:
            raise HilError(f"{args.ref} has no roll and yaw channels: it is not a turn")
        return ref
    from groundstation.hil.plan_source import default_reference  # noqa: PLC0415

    return default_reference("turn", log=lambda m: print(m, file=sys.stderr))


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
                   help="replace an existing --log or --plot; Monte Carlo: start afresh where "
                   "--out holds a campaign")  # fmt: skip
    p.set_defaults(func=_run_hil)

    d = sub.add_parser("demo", help="plan the default launch, fly it in HIL, export and plot")
    _common(d)
    d.add_argument(
        "--out",
        default="b2gs-demo",
        help="output folder (./b2gs-demo); an earlier demo's folder there is replaced, a "
        "folder holding other files is refused",
    )
    d.add_argument(
        "--turn",
        action="store_true",
        help="the banked turn instead: plan it (once, cached), fly it on the 3D plant, "
        "draw Fig. 5 flown against planned",
    )
    d.set_defaults(func=_run_demo)
