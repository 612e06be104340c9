"""``b2gs sweep``: HIL launches over a grid of launch conditions and parameters.

``b2gs sweep --out DIR [--speed 7:11:0.5] [--angle -6:6:1] [--throw ...] [--delay ...]
[--fc NAME=SPEC] [--plant NAME=SPEC] [--runs N] [--executor tcp://host:8786]``: every point
of the grid flown ``--runs`` times with seeds ``--seed ..``; ``DIR/flights.parquet`` (one row
per flight), ``DIR/maps.png`` (success rate and RMS errors over the two main axes) and
``DIR/fig6-*.png`` (Fig. 6 bands at the ``--band`` points). Rerunning the same command on
the same ``DIR`` skips the flights already recorded. Everything is checked before the first
flight (ranges, parameter names and values, size, the scheduler, the output directory).

:func:`fly_campaign` is the machinery ``b2gs hil --runs N`` uses too.
"""

from __future__ import annotations

import argparse
import math
import re
import shlex
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from groundstation.campaign import plants, plots, preflight, runner, table
from groundstation.campaign.space import (
    FC_PREFIX,
    LAUNCH_AXES,
    PLANT_PREFIX,
    Axis,
    Sweep,
    nearest_point,
    parse_assignment,
    parse_axis,
)
from groundstation.campaign.table import Row
from groundstation.errors import HilError, InputError
from groundstation.hil.flight import FlightConfig
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.reference import Reference, load

#: flights a sweep may have without --yes
MAX_FLIGHTS = 2000


def reference(path: str | None) -> Reference:
    if path:
        return load(path)
    from groundstation.hil.plan_source import default_reference  # noqa: PLC0415

    return default_reference(log=lambda m: print(m, file=sys.stderr))


def spread(args: argparse.Namespace) -> LaunchSpread:
    if args.nominal:
        return LaunchSpread.none()
    return LaunchSpread(
        speed_sd_ms=args.speed_sd, angle_sd_deg=args.angle_sd, duration_sd_s=args.timing_sd,
        delay_sd_s=LaunchSpread().delay_sd_s,
    )  # fmt: skip


def _bands(texts: Sequence[str], sweep: Sweep) -> list[dict[str, float]]:
    """``--band speed=9,angle=0``: the grid points nearest to each (default: the middle)."""
    wanted = []
    for text in texts or [""]:
        point: dict[str, float] = {}
        for item in filter(None, (t.strip() for t in text.split(","))):
            name, sep, value = item.partition("=")
            if not sep or name not in {a.name for a in sweep.axes}:
                axes = ", ".join(a.name for a in sweep.axes) or "none"
                raise InputError(f"--band {text!r}: name an axis of the sweep ({axes}) = value")
            try:
                point[name] = float(value)
            except ValueError:
                raise InputError(f"--band {text!r}: {value!r} is not a number") from None
        wanted.append(nearest_point(sweep, point))
    unique: list[dict[str, float]] = []
    for p in wanted:
        if p not in unique:
            unique.append(p)
    return unique


class FlightLines:
    """One line per flight as it lands (``b2gs hil --runs``: a few flights)."""

    def start(self, todo: int, skipped: int) -> None:
        if skipped:
            print(f"  {skipped} flights already recorded in the output: skipped")

    def row(self, row: Row) -> None:
        v = row.values
        if v["outcome"] in ("FAILED", "REFUSED"):
            print(f"  seed {v['seed']}: {v['outcome']}: {v['reason']}")
            return
        trig = "no trigger" if math.isnan(v["trigger_s"]) else (
            f"pitch RMS {v['rms_pitch_deg']:.1f} deg (avg {v['rms_pitch_avg_deg']:.1f}), "
            f"alt RMS {v['rms_alt_m']:.3f} m"
        )  # fmt: skip
        if v.get("final_yaw_error_deg") is not None and not math.isnan(v["trigger_s"]):
            trig += f", final yaw error {v['final_yaw_error_deg']:+.1f} deg"
        print(f"  seed {v['seed']}: {v['end']}, {v['outcome']}, {trig}, "
              f"{v['sim_s'] / v['wall_s']:.1f}x real time")  # fmt: skip

    def close(self) -> None:
        return None


def fly_campaign(
    sweep: Sweep,
    ref: Reference,
    out: Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    force: bool = False,
    bands: Sequence[dict[str, float]] = ({},),
    log_all: bool = False,
    observer: runner.Observer | None = None,
    command: dict[str, Any] | None = None,
    figure: Path | None = None,
) -> runner.Outcome:
    """Check everything, fly what is not recorded in ``out``, compact, draw; prints a
    summary. Raises HilError at the end when flights FAILED (their rows are written)."""
    backend = runner.executor(executor, workers)  # an unreachable scheduler: here
    try:
        preflight.check_plant(sweep)
        preflight.check_fc(sweep, ref, sweep.base.b2fc)
        if backend.name == "local":  # compiled once here: the workers load the library
            plants.plant_for(ref, {} if not sweep.names(PLANT_PREFIX) else {"payload_kg": 0.0},
                             sweep.base.integrator)  # fmt: skip
        specs = sweep.flights(ref.identity)
        describe: dict[str, Any] = {
            "command": command or {}, "reference": f"0x{ref.identity:08x}",
            "reference_path": ref.path, "axes": {a.name: list(a.values) for a in sweep.axes},
            "runs": sweep.runs, "seed": sweep.seed, "flights": len(specs),
        }  # fmt: skip
        resumed = preflight.open_directory(out, force=force, describe=describe)
        log_dir = out / "tlogs" if log_all else None
        if log_dir is not None:
            log_dir.mkdir(exist_ok=True)
        params = [a.name for a in sweep.axes if a.name.startswith((FC_PREFIX, PLANT_PREFIX))]
        points = f"{sweep.n_points} point{'s' if sweep.n_points != 1 else ''}"
        print(f"{'resuming' if resumed else 'flying'} {len(specs)} launches "
              f"({points} x {sweep.runs} runs) on {backend.name} "
              f"({backend.workers} workers) into {out}")  # fmt: skip
        res = runner.run(specs, ref.data, backend, out, params=params, log_dir=log_dir,
                         observer=observer or runner.Progress())  # fmt: skip
    finally:
        backend.close()
    _draw(sweep, ref, out, res, bands=bands, specs=specs, figure=figure)
    flights_per_min = f", {res.per_minute:.0f} flights/min" if res.flown else ""
    print(f"flown {res.flown} in {res.wall_s:.1f} s{flights_per_min}; {res.skipped} recorded "
          f"before; {res.failed} failed, {res.refused} refused")  # fmt: skip
    print(f"table: {out / table.FLIGHTS}")
    if res.failed:
        raise HilError(f"{res.failed} of {res.flown} flights failed (reason column of the table)")
    return res


def _draw(sweep: Sweep, ref: Reference, out: Path, res: runner.Outcome, *,
          bands: Sequence[dict[str, float]], specs: Sequence[Any], figure: Path | None
          ) -> None:  # fmt: skip
    rows = [r for r in res.table.to_pylist() if r["key"] in {s.key for s in specs}]
    ok = sum(bool(r["success"]) for r in rows)
    print(f"success: {ok}/{len(rows)} launches reached DONE airborne to the reference's end")
    drawn = plots.maps(rows, sweep, out / "maps.png")
    if drawn is not None:
        print(f"plot: {drawn}")
    by_key = {r["key"]: r for r in rows}
    for i, point in enumerate(bands):
        at = [s.key for s in specs if dict(s.point) == point]
        traces = table.read_traces(out, at)
        flights = [(traces[k], by_key[k]) for k in at if k in traces and k in by_key]
        where = ", ".join(f"{n} {v:g}" for n, v in point.items())
        what = "banked turns" if ref.lateral else "launches"
        title = f"{len(at)} HIL {what}" + (f" at {where}" if where else "")
        fig = "fig5" if ref.lateral else "fig6"
        name = f"{fig}.png" if len(bands) == 1 else f"{fig}-{i + 1}.png"
        path = figure if figure is not None and len(bands) == 1 else out / name
        print(f"plot: {plots.bands(ref, flights, path, title=title)}")


def _sweep(args: argparse.Namespace) -> Sweep:
    axes: list[Axis] = [
        parse_axis(n, getattr(args, n)) for n in LAUNCH_AXES if getattr(args, n) is not None
    ]
    axes += [parse_assignment(t, FC_PREFIX) for t in args.fc]
    axes += [parse_assignment(t, PLANT_PREFIX) for t in args.plant]
    base = FlightConfig(
        spread=spread(args),
        b2fc=tuple(shlex.split(args.b2fc)) if args.b2fc else None,
        integrator=args.integrator,
    )
    return Sweep(tuple(axes), args.runs, args.seed, base)


def _arguments(args: argparse.Namespace) -> dict[str, Any]:
    """The command's arguments as campaign.json keeps them."""
    return {k: v for k, v in vars(args).items() if k != "func"}


def _run_sweep(args: argparse.Namespace) -> int:
    sweep = _sweep(args)
    preflight.check_size(sweep, args.max_flights, args.yes)
    bands = _bands(args.band, sweep)
    ref = reference(args.ref)
    fly_campaign(sweep, ref, Path(args.out), executor=args.executor, workers=args.workers,
                 force=args.force, bands=bands, log_all=args.log_all,
                 command=_arguments(args))  # fmt: skip
    return 0


def add_launch_spread(p: argparse.ArgumentParser) -> None:
    p.add_argument("--speed-sd", type=float, default=0.5, help="launch speed sd, m/s (0.5)")
    p.add_argument("--angle-sd", type=float, default=2.0, help="launch angle sd, deg (2)")
    p.add_argument("--timing-sd", type=float, default=0.01, help="throw duration sd, s (0.01)")
    p.add_argument("--nominal", action="store_true", help="no launch perturbation")


def add_executor(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", default="local",
                   help="'local' process pool or a Dask scheduler tcp://host:8786")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, help="local worker processes (cores)")
    p.add_argument("--log-all", action="store_true", help="keep every flight's .tlog")
    p.add_argument("--force", action="store_true",
                   help="start afresh in an output directory that holds a campaign")  # fmt: skip


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="HIL launches over a grid of launch conditions/parameters")
    # ``--angle -6:6:1`` is a value, not an option: argparse takes only a plain negative number
    # for one, so widen its test (an attribute of this parser alone; no option starts "-<digit>")
    p._negative_number_matcher = re.compile(r"^-\.?\d")
    p.add_argument("--out", required=True, metavar="DIR", help="campaign directory")
    p.add_argument("--ref", metavar="FILE.b2r", help="reference (default: the launch plan)")
    for name, (_, unit, what) in LAUNCH_AXES.items():
        p.add_argument(f"--{name}", metavar="SPEC",
                       help=f"{what}, {unit}: START:STOP:STEP, A,B,C or A")  # fmt: skip
    p.add_argument("--fc", action="append", default=[], metavar="NAME=SPEC",
                   help="a flight computer parameter axis (repeatable)")  # fmt: skip
    p.add_argument("--plant", action="append", default=[], metavar="NAME=SPEC",
                   help="a 3D plant parameter axis, e.g. payload_kg=0:0.02:0.005")  # fmt: skip
    p.add_argument("--runs", type=int, default=10, help="flights per point (10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (0)")
    add_launch_spread(p)
    p.add_argument("--band", action="append", default=[], metavar="AXIS=V,...",
                   help="Fig. 6 at the grid point nearest this (default: the middle)")  # fmt: skip
    p.add_argument("--max-flights", type=int, default=MAX_FLIGHTS,
                   help=f"refuse a larger sweep without --yes ({MAX_FLIGHTS})")  # fmt: skip
    p.add_argument("--yes", action="store_true", help="fly a sweep above --max-flights")
    add_executor(p)
    p.add_argument("--b2fc", metavar="CMD", help="flight computer command (default: b2fc)")
    p.add_argument("--integrator", choices=("auto", "jit", "vm"), default="auto",
                   help="plant integrator (auto: compiled C if gcc)")  # fmt: skip
    p.set_defaults(func=_run_sweep)


def hil_runs(args: argparse.Namespace, ref: Reference, cfg: FlightConfig) -> int:
    """``b2gs hil --runs N``: one point (the command's launch) flown N times as a campaign
    in ``--out``; Fig. 6 to ``--plot`` or ``OUT/fig6.png``."""
    sweep = Sweep((), args.runs, cfg.seed, replace(cfg, seed=0))
    out = Path(args.out)
    res = fly_campaign(sweep, ref, out, executor=args.executor, workers=args.workers,
                       force=args.force, log_all=args.log_all, observer=FlightLines(),
                       command=_arguments(args),
                       figure=Path(args.plot) if args.plot else None)  # fmt: skip
    rows = res.table.to_pylist()
    flown = [r for r in rows if r["trigger_s"] is not None and not math.isnan(r["trigger_s"])]
    if flown:
        rp = [r["rms_pitch_deg"] for r in flown]
        ra = [r["rms_alt_m"] for r in flown]
        print(f"{len(flown)}/{args.runs} flights triggered: pitch RMS error "
              f"{min(rp):.2f}..{max(rp):.2f} deg, altitude RMS error "
              f"{min(ra):.3f}..{max(ra):.3f} m")  # fmt: skip
        ye = [r["final_yaw_error_deg"] for r in flown if r["final_yaw_error_deg"] is not None]
        if ye:
            print(f"final yaw error {min(ye):+.1f}..{max(ye):+.1f} deg (the plan's heading)")
    return 0
