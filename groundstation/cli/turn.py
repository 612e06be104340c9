"""``b2gs plan turn``: plan the banked turn and write its reference table.

``b2gs plan turn [--yaw DEG] [--roll0 DEG] [--tmax S] [--knots N] [--params FILE]
--out FILE.b2r [--json] [--plot FIG.png] [--no-cost] [--no-jit]``

Solves the feasibility problem then the minimum-effort turn (paper section III.D), writes the
``.b2r`` table and a CSV beside it, optionally a Fig. 5-style plot, re-simulates the plan with
DOP853 and prints a summary (one JSON object with ``--json``). A turn the model cannot make
ends with :class:`~groundstation.errors.PlanInfeasible` naming the violated constraints
(exit 1).

:func:`add_turn_parser` adds the sub-command to the ``b2gs plan`` sub-parsers;
:func:`register` adds a stand-alone ``plan`` group when no other module does.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from groundstation.errors import ParameterError

DEFAULT_KNOTS = 141  # paper section III.D (groundstation.planning.turn.DEFAULT_KNOTS)


def add_turn_parser(plan_sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = plan_sub.add_parser(
        "turn",
        help="plan the banked turn (3D model) and write its reference table",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    p.add_argument(
        "--yaw",
        type=float,
        default=None,
        metavar="DEG",
        help="final yaw (deg, positive = right; default turn.yaw_final_deg, 90)",
    )
    p.add_argument(
        "--roll0",
        type=float,
        default=None,
        metavar="DEG",
        help="initial roll (deg, positive = right wing down; default 20)",
    )
    p.add_argument(
        "--tmax",
        type=float,
        default=None,
        metavar="S",
        help="longest allowed duration (s; default turn.tf_max_s)",
    )
    p.add_argument(
        "--knots",
        type=int,
        default=DEFAULT_KNOTS,
        metavar="N",
        help=f"collocation points (default {DEFAULT_KNOTS}, as in the paper)",
    )
    p.add_argument(
        "--params",
        default=None,
        metavar="FILE",
        help="parameter override file (TOML, only the keys to change)",
    )
    p.add_argument("--out", required=True, metavar="FILE.b2r", help="reference table to write")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--plot", default=None, metavar="FIG.png", help="write a Fig. 5-style plot")
    p.add_argument(
        "--no-cost", action="store_true", help="stop after the feasibility problem (J = 0)"
    )
    p.add_argument(
        "--no-jit",
        action="store_true",
        help="evaluate the derivatives in CasADi's virtual machine instead of compiled C "
        "(default: compile when gcc is on PATH; the first run of a parameter set compiles)",
    )
    p.set_defaults(func=run_turn)
    return p


def _solves(plan: Any) -> list[Any]:
    """The plan's solves: feasibility, and the effort solve unless it was skipped."""
    if plan.result is plan.feasibility:
        return [plan.feasibility]
    return [plan.feasibility, plan.result]


def _plan_seconds(plan: Any) -> float:
    return float(sum(r.build_seconds + r.solve_seconds for r in _solves(plan)))


def _iterations(plan: Any) -> str:
    solves = _solves(plan)
    if len(solves) == 1:
        return f"{solves[0].iterations} iterations (feasibility only)"
    return f"{solves[0].iterations} + {solves[1].iterations} iterations (feasibility + effort)"


def run_turn(args: argparse.Namespace) -> int:
    # imported here: building CasADi models is only needed by this command
    from groundstation.planning.params import load_params  # noqa: PLC0415
    from groundstation.planning.turn import TurnSpec, plan_turn  # noqa: PLC0415
    from groundstation.planning.turn_export import (  # noqa: PLC0415
        plot_turn,
        resimulate,
        summary,
        write_reference,
    )

    if not str(args.out).endswith(".b2r"):
        raise ParameterError(f"output file {args.out} must end in .b2r")
    if args.plot and not str(args.plot).endswith(".png"):
        raise ParameterError(f"plot file {args.plot} must end in .png")
    params = load_params(args.params)
    spec = TurnSpec(
        yaw_deg=args.yaw, roll0_deg=args.roll0, tmax_s=args.tmax, knots=args.knots,
        cost=not args.no_cost,
    )  # fmt: skip
    plan = plan_turn(params, spec, jit=False if args.no_jit else "auto")
    check = resimulate(plan)
    ref, csv_path, table = write_reference(plan, args.out)
    info = summary(plan, check)
    info["files"] = {"reference": str(ref), "csv": str(csv_path)}
    info["reference"] = {"samples": table.n_samples, "identity": f"0x{table.identity:08x}",
                         "channels": [c.name for c in table.channels]}  # fmt: skip
    if args.plot:
        info["files"]["plot"] = str(plot_turn(plan, args.plot))
    if args.json:
        json.dump(info, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(
            f"turn: yaw {plan.yaw_deg:g} deg from roll {plan.roll0_deg:g} deg: launch pitch "
            f"{plan.launch_pitch_deg:.2f} deg, duration {plan.duration_s:.3f} s, "
            f"{_iterations(plan)}; {_plan_seconds(plan):.1f} s to build and solve"
        )
        print(f"re-simulation (DOP853): max gap {check.max_deviation:.3g}, "
              f"max defect {check.max_defect:.3g}")  # fmt: skip
        print(f"wrote {ref} ({table.n_samples} samples, table 0x{table.identity:08x}), {csv_path}")
    return 0


def register(subparsers: Any) -> None:
    """A ``plan`` group holding ``turn`` (used only when no other module provides ``plan``)."""
    plan = subparsers.add_parser("plan", help="plan maneuvers")
    sub = plan.add_subparsers(dest="plan_command", metavar="MANEUVER", required=True)
    add_turn_parser(sub)
