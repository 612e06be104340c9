"""The planning side of the backend: maneuvers, the solve with live progress, ``.b2r`` export.

The launch is :func:`groundstation.planning.launch.plan_launch`. Its ``.b2r`` comes from the
planner's own exporter (``groundstation.planning.reference_export``) when this build has one,
else from the HIL layer's 100 Hz sampling of the plan's Hermite-Simpson interpolant (the same
bytes ``b2gs hil`` flies by default).

The banked turn is :func:`groundstation.planning.turn.plan_turn` (feasibility, then the
minimum-effort solve unless ``feasibility_only``); its ``.b2r`` (and the CSV beside it) comes
from :func:`groundstation.planning.turn_export.write_reference`, as ``b2gs plan turn`` writes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from groundstation.errors import B2Error
from groundstation.fileio import check_output, write_atomic
from groundstation.hil.plan_source import sample_plan
from groundstation.planning import launch, turn, turn_export
from groundstation.planning.params import load_params
from groundstation.planning.result import Progress
from groundstation.tui.model import (
    ManeuverInfo,
    PlanOptions,
    PlanProgress,
    PlanSummary,
    ProgressFn,
)

EXPORT_MODULE = "groundstation.planning.reference_export"
EXPORTER_NAMES = ("reference_bytes", "to_b2r_bytes", "encode_plan")
STATE_PITCH, STATE_ALT, STATE_TAIL = "q_y", "p_z", "q_DV"
LAUNCH, TURN = "launch", "banked turn"


def maneuvers() -> Sequence[ManeuverInfo]:
    return (ManeuverInfo(LAUNCH, True), ManeuverInfo(TURN, True))


def plan(options: PlanOptions, progress: ProgressFn) -> PlanSummary:
    def relay(p: Progress) -> None:
        progress(PlanProgress(p.iteration, p.cost, p.inf_pr, p.inf_du))

    if options.maneuver == TURN:
        return _plan_turn(options, relay)
    if options.maneuver != LAUNCH:
        raise B2Error(f"the {options.maneuver} maneuver cannot be planned from the TUI")
    opts = launch.LaunchOptions(
        altitude_m=options.altitude, speed_ms=options.speed, knots=options.knots
    )
    result = launch.plan_launch(opts, progress=relay)  # PlanInfeasible names the constraints
    r = result.result
    names = list(r.state_names)
    summary = result.summary()

    def column(name: str) -> tuple[float, ...]:
        return tuple(float(v) for v in r.x[:, names.index(name)])

    return PlanSummary(
        success=bool(r.success),
        message=f"launch at {result.launch_angle_deg:.1f} deg, t_f {result.tf:.2f} s",
        cost=float(r.cost),
        iterations=int(result.iterations),
        t=tuple(float(v) for v in r.t),
        pitch=column(STATE_PITCH),
        alt=column(STATE_ALT),
        tail=column(STATE_TAIL),
        sim_gap=float(summary["max_position_deviation_m"]),
        handle=result,
    )


def _plan_turn(options: PlanOptions, relay: Callable[[Progress], None]) -> PlanSummary:
    spec = turn.TurnSpec(
        yaw_deg=options.yaw,
        roll0_deg=options.roll0,
        knots=options.knots,
        cost=not options.feasibility_only,
    )
    # PlanInfeasible (violated constraints named) and ParameterError reach the UI as they are
    plan_obj = turn.plan_turn(load_params(None), spec, progress=relay)
    r = plan_obj.result
    check = turn_export.resimulate(plan_obj)
    solve = "feasible" if options.feasibility_only else "min-effort"
    iterations = r.iterations + (0 if options.feasibility_only else plan_obj.feasibility.iterations)

    def column(name: str) -> tuple[float, ...]:
        return tuple(float(v) for v in plan_obj.column(name))

    return PlanSummary(
        success=bool(r.success),
        message=f"{solve} {plan_obj.yaw_deg:g} deg turn, t_f {plan_obj.duration_s:.2f} s",
        cost=float(r.cost),
        iterations=int(iterations),
        t=tuple(float(v) for v in r.t),
        pitch=column(STATE_PITCH),
        alt=column(STATE_ALT),
        tail=column(STATE_TAIL),
        sim_gap=max(check.deviation(n).max_abs for n in ("p_x", "p_y", "p_z")),  # m
        handle=plan_obj,
        maneuver=TURN,
        roll=column("q_x"),
        yaw=column("q_z"),
        tail_rot=column("q_RO"),
    )


def _exporter() -> Callable[[Any], bytes] | None:
    try:
        module = importlib.import_module(EXPORT_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != EXPORT_MODULE:
            raise
        return None
    for name in EXPORTER_NAMES:
        fn = getattr(module, name, None)
        if fn is not None:
            return fn
    return None


def save(summary: PlanSummary, path: Path, *, force: bool = False) -> Path:
    """Write the plan's ``.b2r`` to ``path`` atomically (a turn also writes the ``.csv``
    beside it); an existing file is replaced only with ``force`` (OutputError otherwise)."""
    plan_obj = summary.handle
    if path.suffix != ".b2r":
        path = path.with_suffix(".b2r")
    check_output(path, force=force, what="plan")
    if isinstance(plan_obj, turn.TurnPlan):
        check_output(path.with_suffix(".csv"), force=force, what="plan's CSV")
        written, _csv, _table = turn_export.write_reference(plan_obj, path)  # atomic, + .csv
        return written
    if not isinstance(plan_obj, launch.LaunchPlan):
        raise B2Error("nothing to save: plan a maneuver first")
    exporter = _exporter()
    data = bytes(exporter(plan_obj)) if exporter else sample_plan(plan_obj.result)
    return write_atomic(path, data)
